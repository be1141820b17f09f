"""
``bag_recorder`` against a live 333 Hz stream: nothing lost, content intact, clean stops.

The stream comes from a small publisher process (this file run as a script, see
``publish_main``) in the test's own ROS domain: ``N`` samples on ``setpoint`` and ``tip_accel``
at 3 ms intervals, each carrying its index, so the bag can be checked message by message.
"""

import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from ascurve_ros.bag import read_bag
from ascurve_ros.launching.processes import start_recorder
import pytest

HERE = Path(__file__).resolve()
N = 500                       # samples per topic: 1.5 s at 333 Hz
DT_NS = 3_000_000
T0_NS = 1_000 * 1_000_000_000  # stamp of sample 0 (a fixed time, not the clock)
TYPES = {'/setpoint': 'trajectory_msgs/msg/JointTrajectory', '/tip_accel': 'sensor_msgs/msg/Imu'}


def expected_setpoint(k):
    """Values the publisher puts in setpoint sample ``k``."""
    return math.sin(0.01 * k), 1e-3 * k, -0.5 * k


def expected_tip(k):
    """Values the publisher puts in tip_accel sample ``k``."""
    return math.cos(0.02 * k), float(k)


def publish_main(count, period_s):
    """Publish ``count`` indexed samples on both topics, one per period, then exit 0."""
    import rclpy
    from sensor_msgs.msg import Imu
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    rclpy.init()
    node = rclpy.create_node('bag_test_publisher')
    pub_sp = node.create_publisher(JointTrajectory, 'setpoint', 10)
    pub_tip = node.create_publisher(Imu, 'tip_accel', 10)
    deadline = time.monotonic() + 20.0
    while pub_sp.get_subscription_count() < 1 or pub_tip.get_subscription_count() < 1:
        if time.monotonic() > deadline:
            print('publisher: no subscriber', flush=True)
            return 3
        rclpy.spin_once(node, timeout_sec=0.05)
    state = {'k': 0, 't0': time.monotonic()}

    def tick():
        due = min(count, int((time.monotonic() - state['t0']) / period_s) + 1)
        while state['k'] < due:  # every sample whose time has come, each exactly once
            k = state['k']
            stamp = T0_NS + k * DT_NS
            sp = JointTrajectory()
            sp.header.stamp.sec, sp.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
            sp.header.frame_id = 'base'
            sp.joint_names = ['stage']
            p, v, a = expected_setpoint(k)
            sp.points = [JointTrajectoryPoint(positions=[p], velocities=[v], accelerations=[a])]
            tip = Imu()
            tip.header = sp.header
            tip.linear_acceleration.x, tip.linear_acceleration.y = expected_tip(k)
            pub_sp.publish(sp)
            pub_tip.publish(tip)
            state['k'] += 1

    node.create_timer(period_s, tick)
    while state['k'] < count:
        rclpy.spin_once(node, timeout_sec=0.1)
    acked = pub_sp.wait_for_all_acked(rclpy.duration.Duration(seconds=5.0)) and \
        pub_tip.wait_for_all_acked(rclpy.duration.Duration(seconds=5.0))
    print('publisher: sent %d acked %s' % (count, acked), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def run_publisher(env, count=N):
    """Start the publisher process in the test's domain."""
    return subprocess.Popen([sys.executable, str(HERE), 'publish', str(count)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def record_stream(tmp_path, env, storage, stop_signal):
    """Record the publisher's stream; return (bag dir, recorder exit code, publisher output)."""
    out = tmp_path / ('bag_' + storage)
    rec = start_recorder(out, storage, ['setpoint', 'tip_accel', 'never_published'], env=env,
                         log_path=tmp_path / 'recorder.log')
    try:
        pub = run_publisher(env)
        assert rec.wait_subscribed(['/setpoint', '/tip_accel'], timeout=20.0), rec.lines
        pub_out, _ = pub.communicate(timeout=30.0)
        assert pub.returncode == 0, pub_out
        assert 'acked True' in pub_out, pub_out
    finally:
        code = rec.stop(stop_signal, timeout=10.0)
    return out, code, rec


def check_content(raw):
    """Every sample 0..N-1 on both topics, once, with the values that were published."""
    from rosbags.typesys import get_typestore, Stores
    store = get_typestore(Stores.ROS2_JAZZY)
    for topic, msgtype in TYPES.items():
        assert raw.types[topic] == msgtype
        msgs = [store.deserialize_cdr(data, msgtype) for _, data in raw.messages[topic]]
        assert len(msgs) == N, '%s: %d of %d messages in the bag' % (topic, len(msgs), N)
        stamps = [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in msgs]
        ks = sorted((s - T0_NS) // DT_NS for s in stamps)
        assert ks == list(range(N))
        for m, s in zip(msgs, stamps):
            k = (s - T0_NS) // DT_NS
            if topic == '/setpoint':
                assert list(m.joint_names) == ['stage'] and m.header.frame_id == 'base'
                pt = m.points[0]
                assert (pt.positions[0], pt.velocities[0], pt.accelerations[0]) == \
                    expected_setpoint(k)
            else:
                assert (m.linear_acceleration.x, m.linear_acceleration.y) == expected_tip(k)
    recv = [t for t, _ in raw.messages['/setpoint']]
    assert recv == sorted(recv)
    # Receive stamps are the recorder's clock (now), not the messages' header stamps.
    assert abs(recv[-1] / 1e9 - time.time()) < 120.0


@pytest.mark.ros
@pytest.mark.parametrize('storage, stop_signal', [('mcap', signal.SIGINT),
                                                  ('sqlite3', signal.SIGTERM)])
def test_live_stream_recorded_without_loss(tmp_path, ros_domain, storage, stop_signal):
    out, code, rec = record_stream(tmp_path, ros_domain.env, storage, stop_signal)
    assert code == 0, (rec.lines, (tmp_path / 'recorder.log').read_text())
    assert (out / 'metadata.yaml').is_file()
    raw = read_bag(out)
    assert raw.complete and raw.warnings == [], raw.warnings
    assert raw.storage == storage
    check_content(raw)
    # The topic that never appeared is reported, and the closing line counts what was written.
    assert 'bag_recorder: topic /never_published never appeared' in rec.lines
    closing = [ln for ln in rec.lines if ln.startswith('bag_recorder: closed')]
    assert closing and ('%d messages' % (2 * N)) in closing[0], rec.lines


@pytest.mark.ros
def test_metadata_is_what_jazzy_rosbag2_reads(tmp_path, ros_domain):
    out, code, _ = record_stream(tmp_path, ros_domain.env, 'mcap', signal.SIGINT)
    assert code == 0
    from ruamel.yaml import YAML
    info = YAML(typ='safe').load((out / 'metadata.yaml').read_text())
    info = info['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['message_count'] == 2 * N
    assert info['relative_file_paths'] == [out.name + '.mcap']
    assert isinstance(info['custom_data'], dict)  # never null: older yaml-cpp readers choke
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert set(topics) == set(TYPES)
    from rosbags.typesys import get_typestore, Stores
    store = get_typestore(Stores.ROS2_JAZZY)
    for name, msgtype in TYPES.items():
        meta = topics[name]['topic_metadata']
        assert meta['type'] == msgtype and meta['serialization_format'] == 'cdr'
        assert topics[name]['message_count'] == N
        assert meta['type_description_hash'] == store.hash_rihs01(msgtype)
        qos = meta['offered_qos_profiles']
        assert qos and qos[0]['reliability'] == 'reliable' and qos[0]['durability'] == 'volatile'
    start = info['starting_time']['nanoseconds_since_epoch']
    assert abs(start / 1e9 - time.time()) < 120.0


@pytest.mark.ros
def test_killed_recorder_leaves_a_bag_analysis_can_read(tmp_path, ros_domain):
    """SIGKILL: no metadata.yaml, no mcap summary; the flushed part is read with a warning."""
    out, _, rec = record_stream(tmp_path, ros_domain.env, 'mcap', signal.SIGKILL)
    assert rec.proc.returncode == -signal.SIGKILL
    assert not (out / 'metadata.yaml').exists()
    raw = read_bag(out)
    assert not raw.complete and raw.warnings
    # The recorder flushes every second and the stream lasted 1.5 s before the kill came
    # (after the publisher's acknowledgements), so at least the first second is on disk.
    got = len(raw.messages.get('/tip_accel', ()))
    assert 0 < got <= N


@pytest.mark.ros
def test_a_topic_with_only_subscribers_waits_for_its_publisher(tmp_path, ros_domain, probe):
    # servo_sim's subscription makes `setpoint` visible before profile_server publishes it;
    # the recorder must not subscribe then (it would pick best effort), but once the reliable
    # publisher is there, and with the publisher's QoS.
    from rclpy.qos import ReliabilityPolicy
    from std_msgs.msg import Float64
    from trajectory_msgs.msg import JointTrajectory
    probe.subscribe(JointTrajectory, 'setpoint')
    marker = probe.publisher(Float64, 'marker')
    rec = start_recorder(tmp_path / 'bag', 'mcap', ['setpoint', 'marker'], env=ros_domain.env,
                         log_path=tmp_path / 'recorder.log')
    try:
        # The discovery pass that found `marker` saw `setpoint` (subscriber only) too.
        assert rec.wait_subscribed(['/marker'], timeout=20.0), rec.lines
        assert not any('subscribed /setpoint' in line for line in rec.lines), rec.lines
        probe.publisher(JointTrajectory, 'setpoint')
        assert rec.wait_subscribed(['/setpoint'], timeout=20.0), rec.lines
        node = probe.node
        probe.wait_until(lambda: len(node.get_subscriptions_info_by_topic('/setpoint')) >= 2,
                         10, "the recorder's setpoint subscription")
        theirs = [i for i in node.get_subscriptions_info_by_topic('/setpoint')
                  if i.node_name != node.get_name()]
        assert [i.qos_profile.reliability for i in theirs] == [ReliabilityPolicy.RELIABLE]
        del marker
    finally:
        assert rec.stop(signal.SIGINT, timeout=10.0) == 0


@pytest.mark.ros
def test_a_namespace_moves_the_recorded_topics(tmp_path, ros_domain, probe):
    # `bag_recorder --ros-args -r __ns:=/robot`: relative topic names resolve in /robot.
    from std_msgs.msg import Float64
    pub = probe.publisher(Float64, '/robot/marker')
    rec = start_recorder(tmp_path / 'bag', 'mcap', ['marker'], env=ros_domain.env,
                         log_path=tmp_path / 'recorder.log', ros_args=['-r', '__ns:=/robot'])
    try:
        assert rec.wait_subscribed(['/robot/marker'], timeout=20.0), rec.lines
        probe.wait_for_subscribers(pub, timeout=20)
        for i in range(5):
            pub.publish(Float64(data=float(i)))
        assert rec.wait_for_count('/robot/marker', 5, timeout=20.0), rec.lines
    finally:
        assert rec.stop(signal.SIGINT, timeout=10.0) == 0
    raw = read_bag(tmp_path / 'bag')
    assert raw.counts() == {'/robot/marker': 5}


def test_existing_output_is_refused(tmp_path):
    out = tmp_path / 'bag'
    out.mkdir()
    (out / 'keep.txt').write_text('precious')
    exe = Path(sys.executable).parent / 'bag_recorder'
    res = subprocess.run([str(exe), '-o', str(out)], capture_output=True, text=True,
                         timeout=30)
    assert res.returncode != 0
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and 'already exists' in lines[0] and str(out) in lines[0]
    assert sorted(p.name for p in out.iterdir()) == ['keep.txt']
    with pytest.raises(FileExistsError, match='already exists'):
        start_recorder(out)


def test_bad_storage_is_refused(tmp_path):
    exe = Path(sys.executable).parent / 'bag_recorder'
    res = subprocess.run([str(exe), '-o', str(tmp_path / 'b'), '-s', 'rosbag_v2'],
                         capture_output=True, text=True, timeout=30)
    assert res.returncode == 2 and 'invalid choice' in res.stderr
    assert not (tmp_path / 'b').exists()


def test_bad_topic_name_is_refused_in_one_line(tmp_path):
    exe = Path(sys.executable).parent / 'bag_recorder'
    res = subprocess.run([str(exe), '-o', str(tmp_path / 'b'), 'setpoint', 'bad topic'],
                         capture_output=True, text=True, timeout=30)
    assert res.returncode == 2, res.stderr
    assert "topic 'bad topic': Invalid topic name: topic name must not contain" in res.stderr
    assert 'Traceback' not in res.stderr
    assert not (tmp_path / 'b').exists()


if __name__ == '__main__':
    if len(sys.argv) >= 3 and sys.argv[1] == 'publish':
        sys.exit(publish_main(int(sys.argv[2]), DT_NS / 1e9))
    sys.exit('usage: %s publish COUNT' % os.path.basename(sys.argv[0]))
