"""The process-test harness itself: domain leases, node processes, the probe."""

import subprocess
import sys

import pytest
from ros_harness import DomainLease, NodeProcess, WaitTimeout
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64


def test_leases_are_exclusive_and_rest_after_release():
    a = DomainLease()
    b = DomainLease()
    try:
        assert a.domain_id != b.domain_id
        released = a.domain_id
        a.release()
        c = DomainLease()
        try:
            assert c.domain_id not in (released, b.domain_id)
        finally:
            c.release()
    finally:
        a.release()
        b.release()


def test_leases_are_exclusive_across_processes(monkeypatch):
    held = DomainLease()
    try:
        monkeypatch.setenv('ASCURVE_ROS_DOMAINS', '%d-%d' % (held.domain_id, held.domain_id))
        code = ('from ascurve_ros.launching.processes import DomainLease\n'
                'try:\n    DomainLease(timeout=0.5)\nexcept RuntimeError as e:\n'
                '    print(e)\n    raise SystemExit(3)\n')
        done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                              timeout=30)
        assert done.returncode == 3, done.stdout + done.stderr
        assert 'no free ROS domain in %d..%d' % (held.domain_id, held.domain_id) in done.stdout
    finally:
        held.release()


def test_bad_domain_range_is_named(monkeypatch):
    monkeypatch.setenv('ASCURVE_ROS_DOMAINS', '5-300')
    with pytest.raises(ValueError, match='ASCURVE_ROS_DOMAINS must be "lo-hi" within 0..232'):
        DomainLease()


@pytest.mark.ros
def test_probe_round_trip_and_bounded_wait(probe):
    rec = probe.subscribe(Float64, 'harness_check')
    pub = probe.publisher(Float64, 'harness_check')
    probe.wait_for_subscribers(pub, timeout=10)
    pub.publish(Float64(data=1.5))
    assert rec.wait_for_count(1, 5)[0].data == 1.5
    with pytest.raises(WaitTimeout, match='timed out after 0.2 s waiting for 2 message'):
        rec.wait_for_count(2, 0.2)


@pytest.mark.ros
def test_node_process_stops_and_keeps_its_log(ros_domain, tmp_path):
    node = NodeProcess('servo_sim', ros_domain.domain_id, tmp_path / 'servo.log')
    from ros_harness import Probe
    with Probe(ros_domain.domain_id) as p:
        # The node logs its set-up at the end of construction and publishes joint_states only
        # once it spins, so a joint_states message means the set-up line has been written.
        p.subscribe(JointState, 'joint_states').wait_for_count(1, 20)
    with pytest.raises(RuntimeError, match='servo_sim was started without read_lines'):
        node.wait_for_line(lambda line: True, timeout=1)
    assert node.stop() == 0
    assert 'simulating stage' in node.log()
    assert 'servo_sim (exited 0)' in node.describe()


STUCK_CHILD = """
import signal, time
signal.signal(signal.SIGINT, signal.SIG_IGN)
def stuck_in_cleanup():
    print('ready', flush=True)
    while True:
        time.sleep(0.05)
stuck_in_cleanup()
"""


def test_a_child_deaf_to_sigint_has_its_stacks_in_its_log(tmp_path):
    # A node that hangs in its clean-up is the one failure whose log says nothing by itself.
    node = NodeProcess([sys.executable, '-c', STUCK_CHILD], None, tmp_path / 'stuck.log',
                       read_lines=True)
    assert node.wait_for_line(lambda line: line.strip() == 'ready', timeout=20)
    assert node.stop(sigint_wait=1.0, sigterm_wait=5.0) == -15
    log = node.log()
    assert 'did not end 1 s after SIGINT; its stacks (py-spy dump --native)' in log, log
    assert 'stuck_in_cleanup (<string>:' in log, log  # a frame of its stack, not its argv
