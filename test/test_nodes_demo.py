"""
``ascurve demo`` end to end (shortened to the S-curve and crater cases to keep the run short).

The demo runs as a subprocess, as a user starts it: it must exit 0, show progress, write the
table, the JSON results and the trace figure, and its settling instants must equal the core's
exact prediction within ``SETTLING_TOL_S`` (see ``test_nodes_stream.py`` for why not exactly).
"""

import json
from pathlib import Path
import subprocess
import sys

import pytest

SETTLING_TOL_S = 0.006


@pytest.mark.ros
def test_demo_runs_the_paper_cases(tmp_path):
    out = tmp_path / 'demo'
    exe = Path(sys.executable).parent / 'ascurve'
    done = subprocess.run([str(exe), 'demo', '--out', str(out), '--cases', 'scurve,crater'],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert 'nodes connected' in done.stdout and '[4/4]' in done.stdout, done.stdout
    doc = json.loads((out / 'demo.json').read_text())
    rows = doc['results']
    assert [(r['case'], r['true_fn_hz']) for r in rows] == [
        ('scurve', 15.87), ('crater', 15.87), ('scurve', 14.28), ('crater', 14.28)]
    for r in rows:
        assert abs(r['settled_at_s'] - r['core_settled_at_s']) <= SETTLING_TOL_S, r
        assert abs(r['settling_time_s'] - r['core_settling_time_s']) <= SETTLING_TOL_S, r
        assert abs(abs(r['target_position'] - r['start_position']) - 0.27) < 1e-12
        assert abs(r['fn_estimate_hz'] - r['true_fn_hz']) < 0.05, r
    comps = {c['key']: c for c in doc['comparisons']}
    assert set(comps) == {'crater_vs_scurve', 'crater_fn_error'}
    for c in comps.values():
        assert abs(c['demo_percent'] - c['core_percent']) < 1.0, c
    assert comps['crater_vs_scurve']['paper_percent'] == -28.7
    assert comps['crater_vs_scurve']['demo_percent'] < -20.0
    # Beyond the paper, on the 14.28 Hz beam: robust tuning settles at the end of the move;
    # with adapt_frequency the first crater move rings, the second is tuned to the fit.
    robust, ring, adapted = doc['beyond_the_paper']
    assert robust['model_fn_hz'] == 15.87 and robust['settling_time_s'] < 0.01, robust
    assert ring['model_fn_hz'] == 15.87 and ring['settling_time_s'] > 0.3, ring
    assert abs(adapted['model_fn_hz'] - 14.28) / 14.28 < 0.01, adapted
    assert adapted['settling_time_s'] < 0.01, adapted
    table = (out / 'demo_table.txt').read_text()
    assert 'Beyond the paper' in table
    assert 'crater (0.5, 1.26)' in table and 'paper' in table and '+22.01%' in table
    png = out / 'demo_traces.png'
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and png.stat().st_size > 20000


def test_demo_rejects_an_unknown_case(tmp_path):
    exe = Path(sys.executable).parent / 'ascurve'
    done = subprocess.run([str(exe), 'demo', '--out', str(tmp_path), '--cases', 'sine'],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert 'unknown case(s) sine; choose from scurve, crater, chasm' in done.stderr


@pytest.mark.parametrize('extra, named', [
    (['--bag', 'b'], '--bag is'), (['--cases', 'crater'], '--cases is'),
    (['--no-beyond', '--bag', 'b'], '--bag, --no-beyond are')])
def test_the_xy_demo_refuses_the_paper_demos_options(tmp_path, extra, named):
    # They were parsed and ignored: no bag written, --cases not even checked.
    exe = Path(sys.executable).parent / 'ascurve'
    done = subprocess.run([str(exe), 'demo', '--setup', 'xy_stage', '--out', str(tmp_path)]
                          + extra, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and done.stdout == ''
    assert done.stderr == ('ascurve demo: error: %s only for the paper demo (--setup paper); '
                           'the XY demo runs its four cases\n' % named)


@pytest.mark.parametrize('setup', ['paper', 'xy_stage'])
def test_unusable_output_paths_are_refused_before_any_node_starts(tmp_path, setup):
    exe = Path(sys.executable).parent / 'ascurve'
    taken = tmp_path / 'taken'
    taken.write_text('a file\n')
    done = subprocess.run([str(exe), 'demo', '--setup', setup, '--out', str(taken)],
                          capture_output=True, text=True, timeout=60)
    assert (done.returncode, done.stdout) == (2, '')
    assert done.stderr == 'ascurve demo: error: --out %s is not a directory\n' % taken
    if setup == 'paper':
        out = tmp_path / 'out'
        done = subprocess.run([str(exe), 'demo', '--out', str(out), '--bag', str(tmp_path)],
                              capture_output=True, text=True, timeout=60)
        assert (done.returncode, done.stdout) == (2, '')
        assert done.stderr == 'ascurve demo: error: bag output %s already exists\n' % tmp_path
        assert not out.exists()  # nothing started, nothing written
