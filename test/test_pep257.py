"""Static check: docstrings follow the ament pep257 conventions."""

from pathlib import Path

from ament_pep257.main import main
import pytest

ROOT = Path(__file__).resolve().parents[1]
LINTED = ['ascurve_ros', 'test', 'benchmarks', 'setup.py']


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    paths = [str(ROOT / p) for p in LINTED if (ROOT / p).exists()]
    assert main(argv=paths) == 0, 'Found code style errors / warnings'
