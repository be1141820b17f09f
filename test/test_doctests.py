"""The Examples in the package's docstrings run and give what they show (they cannot rot)."""

import doctest
import importlib
import pkgutil

import ascurve_ros
import pytest

#: Modules that need rclpy at import (their docstrings carry no examples): not imported here,
#: so this test also runs where only the pure part of the package is installed.
NEEDS_RCLPY = ('ascurve_ros.nodes', 'ascurve_ros.launching.probe')


def _modules():
    names = [m.name for m in pkgutil.walk_packages(ascurve_ros.__path__, 'ascurve_ros.')]
    return [n for n in ['ascurve_ros'] + names if not n.startswith(NEEDS_RCLPY)]


@pytest.mark.parametrize('name', _modules())
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, '%d of %d examples in %s failed' % (
        result.failed, result.attempted, name)


#: Core modules whose docstrings are being reworked on their own (robust tuning).
NOT_CHECKED = ('ascurve_ros.core.tuning', 'ascurve_ros.core.robust')


def test_the_core_api_has_examples():
    import inspect
    import ascurve_ros.core as core
    finder = doctest.DocTestFinder()
    functions = [name for name in core.__all__ if inspect.isfunction(getattr(core, name))
                 and getattr(core, name).__module__ not in NOT_CHECKED]
    assert 'plan_move' in functions and 'observe_move' in functions
    missing = [name for name in functions
               if not any(t.examples for t in finder.find(getattr(core, name), name))]
    assert not missing, 'public core API without an Examples section: %s' % ', '.join(missing)
