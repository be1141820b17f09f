"""
``cli.xy_demo.RestWatch``: when both beams of the XY demo are at rest before the next case.

Pure (no nodes): ``tip_accel`` samples as ``sensor_msgs/Imu`` in a list, as the probe holds them.
"""

from types import SimpleNamespace

from ascurve_ros.cli.xy_demo import RestWatch
from ascurve_ros.nodes.runtime import to_stamp
from sensor_msgs.msg import Imu

MS = 1_000_000


def imu(t_ms, x, y):
    m = Imu()
    m.header.stamp = to_stamp(t_ms * MS)
    m.linear_acceleration.x = x
    m.linear_acceleration.y = y
    return m


def test_rest_needs_a_quiet_stretch_on_both_axes_after_the_move():
    tips = SimpleNamespace(messages=[])
    watch = RestWatch(tips, limit=0.001)
    assert not watch.at_rest(0, hold_s=0.3)  # no sample yet
    tips.messages += [imu(t, 0.0, 0.0) for t in range(0, 200, 3)]
    assert not watch.at_rest(0, hold_s=0.3)  # quiet, but only for 0.198 s
    tips.messages.append(imu(201, 0.0, -0.002))  # Y still rings
    tips.messages += [imu(t, 0.0005, 0.0) for t in range(204, 501, 3)]
    assert not watch.at_rest(0, hold_s=0.3)  # 0.297 s since the Y sample beyond the limit
    tips.messages.append(imu(504, 0.0, 0.0))
    assert watch.at_rest(0, hold_s=0.3)
    assert watch.loud_ns == 201 * MS
    # Quiet only counts after the move's end.
    assert not watch.at_rest(300 * MS, hold_s=0.3)


def test_an_x_sample_beyond_the_limit_counts_and_a_cleared_list_is_read_anew():
    tips = SimpleNamespace(messages=[imu(t, 0.0, 0.0) for t in range(0, 400, 3)])
    watch = RestWatch(tips, limit=0.001)
    assert watch.at_rest(0, hold_s=0.3)
    tips.messages = [imu(400, 0.01, 0.0)]  # the probe's list cleared, a new loud sample
    assert not watch.at_rest(0, hold_s=0.3)
    assert watch.loud_ns == 400 * MS
