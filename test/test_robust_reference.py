"""Robust tuning against the exact brute-force reference of benchmarks/robust_reference.py."""

from pathlib import Path
import sys

from ascurve_ros.core.ringing import Mode
from ascurve_ros.core.robust import tune_robust
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'benchmarks'))
import robust_reference  # noqa: E402

#: Plants of the issue with the brute force's optimum, as printed by
#: ``benchmarks/robust_reference.py`` (regenerate with ``brute_force(plant)``).
FIXED = [
    (robust_reference.PAPER_PLANT, 2.098967),
    (robust_reference.Plant(0.5, 0.2, 1.0, (Mode(12.3, 0.02, 0.15),), 0.1, 12.5), 2.793950),
    (robust_reference.Plant(0.12, 0.3, 3.0, (Mode(22.0, 0.01, 0.08),), 0.2, 100.0), 0.608258),
]


def _tune(plant):
    mode = plant.modes[0]
    return tune_robust(mode.frequency_hz, plant.vmax, plant.amax, plant.distance,
                       jmax=plant.jmax, tol=plant.tol, modes=plant.modes)


@pytest.mark.parametrize('plant, reference', FIXED)
def test_within_a_thousandth_of_the_brute_force_on_fixed_plants(plant, reference):
    r = _tune(plant)
    assert 0.999 < r.worst_settled_at_s / reference <= 1.001
    assert r.beta >= plant.beta_min and r.gamma >= 1.0


@pytest.mark.slow
def test_random_plants_against_a_fresh_brute_force():
    # The reference is recomputed here (minutes). The tuner may find a pocket the reference's
    # grid missed (ratio a hair below 1) but must never be far from it.
    ratios = []
    for plant in robust_reference.random_plants(8, seed=2013):
        ref = robust_reference.brute_force(plant)['worst_settled_at_s']
        ratios.append(_tune(plant).worst_settled_at_s / ref)
    ratios = np.array(ratios)
    assert ratios.min() > 0.995
    assert np.median(ratios) <= 1.001
