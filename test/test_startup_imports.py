"""What the executables import before they start: scipy and numba are imported where used."""

import subprocess
import sys

import pytest


@pytest.mark.parametrize('module', ['ascurve_ros.nodes.profile_server',
                                    'ascurve_ros.nodes.servo_sim',
                                    'ascurve_ros.nodes.vibration_monitor',
                                    'ascurve_ros.nodes.bag_recorder', 'ascurve_ros.core'])
def test_importing_a_node_or_the_core_leaves_scipy_and_numba_for_first_use(module):
    # scipy.optimize and scipy.linalg took about a second of CPU to import here, which every
    # node paid at start-up (ascurve_ros.core's docstring says which nodes need them); numba
    # (the robust tuner's kernels) about half a second.
    code = ('import sys, %s; print(sorted(m for m in sys.modules if m.split(".")[0] in '
            '("scipy", "numba")))' % module)
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=120, check=True)
    assert done.stdout.strip() == '[]', done.stdout
