"""Shared pytest fixtures: ROS domain per test, node processes, an rclpy probe."""

# rclpy is imported lazily (only by the probe fixture), so plain core tests never load it.
from ascurve_ros.launching.processes import DomainLease, node_env, NodeProcess
import pytest


@pytest.hookimpl(tryfirst=True, hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """Remember each phase's outcome on the item, so fixtures can tell a failed test."""
    outcome = yield
    rep = outcome.get_result()
    setattr(item, 'rep_' + rep.when, rep)


@pytest.fixture
def ros_domain():
    """Hold a ROS_DOMAIN_ID of this test's own; ``.domain_id`` and ``.env``."""
    lease = DomainLease()
    lease.env = node_env(lease.domain_id)
    try:
        yield lease
    finally:
        lease.release()


@pytest.fixture
def launch(request, ros_domain, tmp_path):
    """Start node executables in the test's domain; all are stopped at teardown."""
    started = []

    def start(exe, params=None, params_file=None, name=None, remaps=None, extra=None):
        log = tmp_path / ('%s-%d.log' % (name or exe, len(started)))
        node = NodeProcess(exe, ros_domain.domain_id, log, params=params,
                           params_file=params_file, name=name, remaps=remaps, extra=extra)
        started.append(node)
        return node

    yield start
    for node in started:
        node.stop()
    rep = getattr(request.node, 'rep_call', None)
    if rep is not None and rep.failed and started:
        print('\n'.join(n.describe() for n in started))


@pytest.fixture
def probe(ros_domain):
    """Return an rclpy probe node (own Context) in the test's domain."""
    from ros_harness import Probe
    p = Probe(ros_domain.domain_id)
    try:
        yield p
    finally:
        p.close()


@pytest.fixture(scope='session')
def ros2(tmp_path_factory):
    """Return the real ``ros2`` CLI with this package built by colcon (test/ros2_tools.py)."""
    from ros2_tools import ros2_workspace
    return ros2_workspace(tmp_path_factory)
