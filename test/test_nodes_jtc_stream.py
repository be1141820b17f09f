"""
The setpoint windows of a running profile_server, as received over DDS, fed to the JTC model.

The probe subscribes to ``setpoint`` as a controller would; each message is given to the model
of joint_trajectory_controller's update loop (``jtc_model.Controller``, 1 kHz) at the time it
arrived: the middleware's receive timestamp, taken when the DDS layer of the probe's process
received it.  The probe's callback runs later, once its executor thread gets the CPU, which on
a busy machine is this process's delay, not the stream's (a controller in its own process does
not wait for it).  With ``allow_nonzero_velocity_at_trajectory_end`` every window is accepted
and the controller follows the planned move as the README says; with JTC's defaults the
windows of the move are refused.
"""

from ascurve_ros.core.planning import plan_goal
from ascurve_ros.messages import to_ns
from ascurve_ros.nodes.runtime import values_of
from ascurve_ros.params import defaults
from diagnostic_msgs.msg import DiagnosticStatus
import jtc_model as jtc
import numpy as np
import pytest
from std_msgs.msg import Float64
from test_jtc_stream import DEFAULT, follow, LENIENT, SMOOTH_TOL_M
from trajectory_msgs.msg import JointTrajectory

pytestmark = pytest.mark.ros


def test_the_servers_windows_are_followed_by_the_jtc_model(launch, probe):
    server = launch('profile_server', params={'start_position_timeout_s': 0.0})
    plans = probe.subscribe(DiagnosticStatus, 'move_plan', history=True)
    setpoints = probe.subscribe(JointTrajectory, 'setpoint')
    goal = probe.publisher(Float64, 'move_goal')
    probe.wait_for_subscribers(goal, timeout=20)
    setpoints.wait_for_count(5, timeout=20)
    goal.publish(Float64(data=0.27))
    plan = plans.wait_for(lambda m: True, 10, 'the plan')
    assert plan.level == DiagnosticStatus.OK, plan.message
    start_ns = int(values_of(plan)['start_stamp_ns'])
    end_ns = int(values_of(plan)['last_sample_stamp_ns'])
    setpoints.wait_for(lambda m: to_ns(m.header.stamp) > end_ns + 200_000_000, 15,
                       'windows after the move')
    with probe.cond:
        msgs = list(setpoints.messages)
        at = np.array(setpoints.received_ns[:len(msgs)], dtype=np.int64)
        sent = np.array(setpoints.source_ns[:len(msgs)], dtype=np.int64)
        called = np.array(setpoints.arrivals_ns[:len(msgs)], dtype=np.int64)
    assert np.all(at > 0) and np.all(sent > 0), 'the rmw gave no receive/source timestamps'
    received = [(int(t), jtc.from_message(m)) for t, m in zip(at, msgs)]
    stamps = np.array([w.stamp_ns for _, w in received], dtype=np.int64)
    reach = np.array([w.points[-1].time_from_start_ns for _, w in received], dtype=np.int64)
    # How late each window was (after its stamp) when published, when received, and when the
    # probe's callback ran [ms]; a window received later than its reach would be refused.
    lateness = ('late by at most %.1f ms sent, %.1f ms received, %.1f ms at the callback; '
                'reach %.1f ms' % tuple(np.max(x - stamps) * 1e-6
                                        for x in (sent, at, called, stamps + reach)))
    print(lateness)
    move = plan_goal(dict(defaults('profile_server')), 0.0, 0.27).profile
    delays = np.zeros(len(received))  # given at their arrival times

    times, desired, ctl = follow(received, LENIENT, delays)
    assert ctl.rejections == [] and ctl.accepted == len(received), (ctl.rejections[:3], lateness)
    # 33 samples from the one due (96 ms); a window sent behind its time also carries the
    # samples due since the last one (the first after a start-up that lagged, seen: 91).
    counts = np.array([len(w.points) for _, w in received])
    assert counts.min() == 33 and np.median(counts) == 33, np.unique(counts, return_counts=True)
    during = (times >= start_ns) & (times <= end_ns)
    assert during.sum() > 2000
    want = move.sample((times - start_ns) * 1e-9)[0]
    assert np.max(np.abs(desired - want)) < SMOOTH_TOL_M

    times, desired, ctl = follow(received, DEFAULT, delays)
    assert len(ctl.rejections) > 60 and all('not zero' in r for r in ctl.rejections)
    assert server.running() and 'Traceback' not in server.log()
