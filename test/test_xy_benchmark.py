"""Smoke run of benchmarks/xy_stage.py and the facts the README takes from it."""

from pathlib import Path
import sys

import numpy as np
import pytest

BENCH = Path(__file__).resolve().parents[1] / 'benchmarks'
sys.path.insert(0, str(BENCH))

import xy_stage  # noqa: E402, I100


class _Args:
    no_plot = True


@pytest.fixture(scope='module')
def result():
    return xy_stage.run(_Args())


def test_every_case_is_measured_on_both_plants(result):
    names = [r['name'] for r in result['rows']]
    assert names[0] == 'S-curve (0.5, 1)' and len(names) == 8
    for r in result['rows']:
        for key in ('model', 'softer'):
            m = r[key]
            assert m['settled'], (r['name'], key)
            assert m['settled_at_s'] >= r['duration_s']
            assert m['settled_at_s'] == max(r['duration_s'], m['x_settled_at_s'],
                                            m['y_settled_at_s'])
            if r['shape']:
                # The sampled instant is never later than the exact one by more than a sample.
                for got, exact in zip((m['x_settled_at_s'], m['y_settled_at_s']),
                                      m['exact_settled_at_s']):
                    assert got <= exact + xy_stage.DT


def test_tuning_for_both_beams_beats_each_axis_crater(result):
    rows = {r['name']: r for r in result['rows']}
    craters = [rows['X crater (15.87 Hz) on the path'], rows['Y crater (12.5 Hz) on the path']]
    for name in ('dual, both beams', 'robust, both beams'):
        tuned = rows[name]['model']['settled_at_s']
        assert all(tuned < c['model']['settled_at_s'] for c in craters)
    softer = rows['robust, both beams, band 0.1']['softer']['settled_at_s']
    assert softer == pytest.approx(rows['robust, both beams, band 0.1']['duration_s'])


def test_ruckig_phase_sync_is_the_straight_s_curve():
    motions = {m.label: m for m, _ in xy_stage.cases()}
    s, r = motions['S-curve (0.5, 1)'], motions['Ruckig phase sync']
    assert r.duration == pytest.approx(s.duration, rel=1e-9)
    t = np.linspace(0.0, s.duration, 1001)
    np.testing.assert_allclose(np.asarray(r.sample(t)[0]), s.sample(t)[0], atol=1e-9)
    time_sync = motions['Ruckig time sync'].sample(t)[0]
    ratio = time_sync[1:-1, 1] / time_sync[1:-1, 0]
    assert np.ptp(ratio) > 0.01  # not on the straight line y = x / 2
