"""What the executables import before they start: scipy is imported where it is used."""

import subprocess
import sys

import pytest


@pytest.mark.parametrize('module', ['ascurve_ros.nodes.profile_server',
                                    'ascurve_ros.nodes.servo_sim',
                                    'ascurve_ros.nodes.vibration_monitor',
                                    'ascurve_ros.nodes.bag_recorder', 'ascurve_ros.core'])
def test_importing_a_node_or_the_core_leaves_scipy_for_first_use(module):
    # scipy.optimize and scipy.linalg took about a second of CPU to import here, which every
    # node paid at start-up (ascurve_ros.core's docstring says which nodes need them).
    code = ('import sys, %s; print(sorted(m for m in sys.modules if m.split(".")[0] == "scipy"))'
            % module)
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=120, check=True)
    assert done.stdout.strip() == '[]', done.stdout


def test_the_functions_that_need_scipy_still_find_it():
    from ascurve_ros.core import Beam, plan_move, settling
    from ascurve_ros.core.plant import BeamPlant
    move = plan_move(0.0, 0.27, vmax=0.14, amax=1.4, beta=0.5, gamma=1.26)
    assert 2.0 < settling(move, Beam(14.28, 0.015), 0.1).settled_at_s < 3.0  # brentq
    assert BeamPlant(15.87, 0.015, 0.003).step(1.4) != 0.0  # expm
