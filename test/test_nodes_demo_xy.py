"""
``ascurve demo --setup xy_stage`` end to end: the XY diagonal through the nodes as processes.

The demo runs as a subprocess, as a user starts it: it must exit 0 with every node exiting 0,
print the per-axis table, write it, the JSON results and the figure, and each axis's measured
settling instant must be within one 3 ms sample of the plan's prediction (each case starts with
both beams at rest, as the prediction assumes; the S-curve's Y ring, whose last peak grazes the
band between samples, within half a ring period); the dual and robust tunings settle both axes
by the end of the motion, the X crater leaves Y ringing.  Before the demo waited for the beams
to come to rest, the robust case's Y instant varied by 0.5 ms from run to run and once ended
0.2 ms after the motion.
"""

import json
from pathlib import Path
import subprocess
import sys

import pytest

#: One stream sample [s].
SAMPLE_S = 1.0 / 333.0
#: Half the period of the slower (Y, 12.5 Hz) ring, and a sample.
HALF_PERIOD_S = 0.5 / 12.5 + SAMPLE_S


@pytest.mark.ros
def test_demo_runs_the_xy_cases(tmp_path):
    out = tmp_path / 'xy'
    exe = Path(sys.executable).parent / 'ascurve'
    done = subprocess.run([str(exe), 'demo', '--setup', 'xy_stage', '--out', str(out)],
                          capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert '| dual, both beams ' in done.stdout and 'X settled [s]' in done.stdout
    doc = json.loads((out / 'xy_demo.json').read_text())
    assert set(doc['exit_codes'].values()) == {0}
    rows = {r['name']: r for r in doc['rows']}
    assert list(rows)[0] == 'S-curve (0.5, 1)' and len(rows) == 4
    for r in rows.values():
        for axis in 'xy':
            # The S-curve's last Y peak grazes the band between samples.
            limit = HALF_PERIOD_S if (r['name'], axis) == ('S-curve (0.5, 1)', 'y') else SAMPLE_S
            error = r['%s_settled_at_s' % axis] - r['%s_predicted_s' % axis]
            assert abs(error) <= limit, (axis, error, r)
        assert r['settled'], r
    crater = rows['crater of the joint moving farthest (X)']
    assert crater['y_settled_at_s'] > crater['x_settled_at_s'] + 0.3
    for name in ('dual, both beams', 'robust, both beams'):
        r = rows[name]
        assert max(r['x_settled_at_s'], r['y_settled_at_s']) <= r['duration_s'] + 1e-9, r
        assert r['vs_scurve'] < 0.65, r
    assert (out / 'xy_table.txt').read_text().count('\n|') >= 5
    png = out / 'xy_traces.png'
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and png.stat().st_size > 20000
