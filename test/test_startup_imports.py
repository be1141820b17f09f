"""What the executables import before they start: scipy and numba are imported where used."""

import json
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


def test_prepare_loads_every_kernel_the_tuners_then_call():
    # numba compiles a kernel per type of its arguments (a read-only view is another type):
    # after robust.prepare(), tuning the benchmark's 61 plants (settled edges, valleys, short
    # moves, jerk limits) with both searches, an undamped mode, two modes (thorough too) and a
    # dual placement must not compile or load anything more, else the goal that first needs
    # it waits seconds.
    code = """if True:
        import json, sys
        sys.path.insert(0, 'benchmarks')
        import numba
        from ascurve_ros.core import ringing, robust
        from ascurve_ros.core.ringing import Mode
        import robust_tuning as rt

        def compiled():
            k = ringing.kernels()
            return {n: [str(s) for s in getattr(k, n).signatures] for n in dir(k)
                    if isinstance(getattr(k, n), numba.core.registry.CPUDispatcher)}

        robust.prepare()
        before = compiled()
        for row in rt.reference_rows():
            plant = rt.robust_reference.Plant.from_dict(row['plant'])
            plant.tune()
            plant.tune('thorough')
        robust.tune_robust(15.87, 0.14, 1.4, 0.27, band=0.1, damping_ratio=0.0, jmax=28.0,
                           tol=0.3)
        two = (Mode(15.87, 0.015, 0.05), Mode(12.5, 0.015, 0.05))
        robust.tune_robust(15.87, 0.14, 1.4, 0.27, jmax=28.0, tol=0.1, modes=two)
        robust.tune_robust(15.87, 0.14, 1.4, 0.27, jmax=28.0, tol=0.1, modes=two,
                           search='thorough')
        robust.tune_dual(two, 0.14, 1.4, 0.27, jmax=28.0, tol=0.1)
        print(json.dumps([before, compiled()]))
    """
    # As on a user's machine, the kernels are compiled once before (scripts/setup does it): a
    # process that compiles them also lists the helpers its kernels call, per caller's types.
    subprocess.run([sys.executable, '-c', 'from ascurve_ros.core import robust; '
                    'robust.prepare()'], capture_output=True, timeout=300, check=True)
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=300, check=True)
    before, after = json.loads(done.stdout)
    assert after == before
    assert max(len(s) for s in after.values()) == 1
    assert len(after['windows_worst']) == 1 and len(after['walk_search']) == 1
