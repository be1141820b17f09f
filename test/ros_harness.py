"""
Harness for process tests: each test gets a ROS domain of its own, real node processes, a probe.

Fixtures (from ``test/conftest.py``; mark such tests ``@pytest.mark.ros``):

``ros_domain``
    A :class:`DomainLease` held for the test's lifetime: ``ros_domain.domain_id`` and
    ``ros_domain.env`` (environment dict for any subprocess you start yourself).  Domains come
    from 1..100 (``$ASCURVE_ROS_DOMAINS=lo-hi`` overrides), one ``flock`` per domain under
    ``/tmp/ascurve_ros_domains``, so concurrent pytest runs on this machine never share one.
``launch``
    ``launch(exe, params=None, params_file=None, name=None, remaps=None)`` starts
    ``<venv>/bin/<exe> --ros-args ...`` in the test's domain, output captured to
    ``<tmp_path>/<exe>.log``; returns a :class:`NodeProcess` (``.stop()`` -> exit code,
    ``.log()``, ``.running()``).  Every node still running at teardown is stopped (SIGINT, then
    SIGTERM, then SIGKILL, bounded waits); if the test failed, the logs are printed.
``probe``
    A :class:`Probe` (own rclpy Context, in the test's domain): ``subscribe(type, topic)`` ->
    :class:`Recorder` (``.messages``, ``.wait_for_count(n, timeout)``, ``.wait_for(pred,
    timeout)``), ``publisher(type, topic)``, ``wait_for_subscribers(pub)``,
    ``wait_for_publishers(rec)``, ``wait_for_node(name)``, ``wait_until(pred, timeout)``,
    ``set_parameters(node, {name: value})``, ``get_parameters(node, names)``.
    All waits are bounded and raise :class:`WaitTimeout` (an AssertionError) naming what was
    awaited.

Helpers: :func:`node_failure_report` (logs of a list of nodes for an assertion message),
:func:`wait_until_importing_numpy` (a child process has begun its imports: signal it then).
"""

import time

from ascurve_ros.launching.probe import Probe, Recorder, reliable_qos, WaitTimeout
from ascurve_ros.launching.processes import DomainLease, node_env, NodeProcess, ros_args

__all__ = ['DomainLease', 'node_env', 'NodeProcess', 'ros_args', 'Probe', 'Recorder',
           'reliable_qos', 'WaitTimeout', 'node_failure_report', 'wait_until_importing_numpy']


def node_failure_report(nodes, tail=4000):
    """
    Return the state and log tail of each node, for a failure message.

    Parameters
    ----------
    nodes : iterable of NodeProcess
        The nodes.
    tail : int
        Characters of each log.

    Returns
    -------
    str
        One block per node.

    """
    return '\n'.join(n.describe(tail) for n in nodes)


def _importing_numpy(pid):
    """Tell whether numpy's compiled core is mapped into process ``pid``."""
    try:
        with open('/proc/%d/maps' % pid) as f:
            return '_multiarray_umath' in f.read()
    except OSError:
        return False


def wait_until_importing_numpy(proc, timeout=30.0):
    """
    Wait until numpy's compiled core is mapped into ``proc``: it is importing its modules.

    Parameters
    ----------
    proc : subprocess.Popen
        The child.
    timeout : float
        Seconds.

    Returns
    -------
    bool
        True once it is mapped; False if the child exited first or ``timeout`` passed.

    """
    deadline = time.monotonic() + timeout
    while proc.poll() is None and time.monotonic() < deadline:
        if _importing_numpy(proc.pid):
            return True
        time.sleep(0.002)  # polling /proc: nothing to wait on for a mapping
    return False
