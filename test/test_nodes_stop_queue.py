"""
The profile server driving a real machine: ``~/stop``, ``goal_policy: queue``, the start position.

Real processes over DDS.  Checked:

- a stop mid-move ends the stream as the core's stop of that move (sample by sample), at rest
  where the stop service and the republished plan say, never reversing; a second stop and a
  goal during the stop are refused with the reason; a stop while idle answers false;
- the ``joint_trajectory`` messages (the move, then the rest of the stopped move, each stamped
  with a sample already due) are accepted by the JTC model with its defaults and reproduce what
  was streamed;
- queued goals run in order from where the one before ended, an overflow is refused, every goal
  is answered exactly once, and a stop clears the queue (each cleared goal answered); planned
  during the move before, the next move starts a sample after its end, and the monitor's report
  of the move before says it was seen only until then;
- the server streams from the first ``joint_states`` position of its joint (messages without
  it, or with NaN, are ignored with a reason), or after the wait from ``initial_position`` with
  a WARN saying so.
"""

from ascurve_ros.core.planning import plan_goal, plan_goal_stop
from ascurve_ros.core.tuning import MoveContext, tune
from ascurve_ros.messages import MovePlan, to_ns
from ascurve_ros.nodes.runtime import values_of
from ascurve_ros.params import defaults
from diagnostic_msgs.msg import DiagnosticStatus
import jtc_model as jtc
import numpy as np
import pytest
from reliability_util import by_id, start_stack, wait_monitor_hears_tips
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

pytestmark = pytest.mark.ros

RATE_HZ = 333.0
NO_WAIT = {'start_position_timeout_s': 0.0}


def samples(messages):
    """Return ``{stamp_ns: (p, v, a)}`` of setpoint messages (one point or a window each)."""
    out = {}
    for msg in messages:
        base = to_ns(msg.header.stamp)
        for pt in msg.points:
            t = base + pt.time_from_start.sec * 1_000_000_000 + pt.time_from_start.nanosec
            out.setdefault(t, (pt.positions[0], pt.velocities[0], pt.accelerations[0]))
    return out


def answers(recs):
    """Return the move_plan messages by move_id (a list per id)."""
    out = {}
    for m in recs.snapshot():
        out.setdefault(int(values_of(m)['move_id']), []).append(m)
    return out


def start_server(launch, probe, params):
    server = launch('profile_server', params=params)
    # joint_trajectory (one message per move, volatile) is subscribed before setpoint, so the
    # setpoints arriving below show the server has taken this probe's readers.
    recs = {'plan': probe.subscribe(DiagnosticStatus, 'move_plan', history=True),
            'trajectory': probe.subscribe(JointTrajectory, 'joint_trajectory'),
            'setpoint': probe.subscribe(JointTrajectory, 'setpoint')}
    goal = probe.publisher(Float64, 'move_goal')
    probe.wait_for_subscribers(goal, timeout=20)
    probe.wait_for_publishers(recs['trajectory'], timeout=20)
    recs['setpoint'].wait_for_count(5, timeout=20)
    # The stop client is matched now, so a stop sent mid-move reaches the server at once.
    probe.wait_for_service(Trigger, '/profile_server/stop', timeout=20)
    return server, recs, goal


def assert_robust_plan(msg, vmax, distance, search):
    """Check a robust plan of the paper's beam: its shape and the summary naming the search."""
    want = tune('robust', 15.87, vmax, 1.4, context=MoveContext(
        distance=distance, band=0.1, damping_ratio=0.015, search=search))
    values = values_of(msg)
    assert (float(values['beta']), float(values['gamma'])) == pytest.approx(
        (want.beta, want.gamma), abs=1e-9)
    assert ('; robust, %s search: worst settling %.4g s from the start over the band, at '
            '%.4g Hz' % (search, want.worst_settled_at_s, want.worst_frequency_hz)
            ) in msg.message


def stop(probe, timeout=10.0):
    return probe.call(Trigger, '/profile_server/stop', Trigger.Request(), timeout=timeout)


def test_stop_mid_move_ends_as_the_cores_stop(launch, probe):
    server, recs, goal = start_server(launch, probe, NO_WAIT)
    assert not stop(probe).success  # idle: nothing to stop
    goal.publish(Float64(data=0.27))
    # Stop during the cruise: wait for samples 0.07 m on (about 0.55 s into the move). Read
    # from the live setpoints, not timed from the plan's arrival: move_plan keeps its last
    # message for a reader that matches late, which on a loaded machine can get it seconds
    # after the move began.
    recs['setpoint'].wait_for(lambda m: m.points and m.points[0].positions[0] > 0.07, 10,
                              'cruise samples')
    answer = stop(probe)
    assert answer.success, answer.message
    assert 'decelerating now' in answer.message and 'at rest at' in answer.message
    again = stop(probe)
    assert not again.success and 'already stopping' in again.message, again.message
    goal.publish(Float64(data=0.1))
    refused = recs['plan'].wait_for(lambda m: values_of(m)['move_id'] == '2', 10)
    assert refused.level == DiagnosticStatus.ERROR
    assert 'is being stopped' in values_of(refused)['reason']

    plan = recs['plan'].wait_for(lambda m: m.level == DiagnosticStatus.OK, 10)
    start_ns = int(values_of(plan)['start_stamp_ns'])
    stopped_msg = recs['plan'].wait_for(
        lambda m: values_of(m).get('stopped') == 'True', 10, 'the stopped plan')
    stopped = MovePlan.from_values(values_of(stopped_msg))
    assert stopped.move_id == 1 and stopped.stop_kind == 'deceleration'
    assert 0.0 < stopped.end_position < 0.27
    assert 'at rest at %.6g m' % stopped.end_position in answer.message, answer.message
    end_ns = int(values_of(stopped_msg)['last_sample_stamp_ns'])
    recs['setpoint'].wait_for(lambda m: to_ns(m.header.stamp) > end_ns + 100_000_000, 10)

    # The stream is the core's stop of the same move, sampled on the grid.
    settings = dict(defaults('profile_server'))
    move = plan_goal(settings, 0.0, 0.27).profile
    t_stop = round((stopped.stop_stamp_ns - start_ns) * RATE_HZ / 1e9) / RATE_HZ  # a sample
    core = plan_goal_stop(settings, move, t_stop).stopped
    got = samples(recs['setpoint'].snapshot())
    stamps = np.array(sorted(t for t in got if start_ns <= t <= end_ns))
    k = np.round((stamps - start_ns) * RATE_HZ / 1e9)
    assert np.array_equal(k, np.arange(len(k))), 'a sample of the move is missing or repeated'
    p, v, a = (np.array([got[t][i] for t in stamps]) for i in range(3))
    want = core.sample(np.minimum(k / RATE_HZ, core.duration))
    np.testing.assert_allclose(p, want[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(v, want[1], rtol=0, atol=1e-12)
    assert p[-1] == stopped.end_position and v[-1] == 0.0 and a[-1] == 0.0
    assert np.all(v >= 0.0) and np.all(np.diff(p) >= 0.0)
    assert np.all(np.abs(a) <= 1.4 * (1 + 1e-9))
    after = [got[t] for t in sorted(got) if t > end_ns]
    assert after and all(x == (stopped.end_position, 0.0, 0.0) for x in after)

    # joint_trajectory: the move, then the rest of the stopped move, each stamped with a sample
    # already due when it arrives and beginning with the motion before the change; JTC's model
    # (defaults) accepts both and its splines give what was streamed.
    trajs = recs['trajectory'].snapshot()
    assert len(trajs) == 2, [len(t.points) for t in trajs]
    arrivals = recs['trajectory'].arrivals_ns[:2]
    params = jtc.Params(joints=['stage'])
    whole, rest = (jtc.from_message(t) for t in trajs)
    for traj, now in zip((whole, rest), arrivals):
        assert jtc.rejection(traj, params, now_ns=now) is None
        assert 0 < traj.stamp_ns <= now and traj.points[0].time_from_start_ns == 0
    assert whole.stamp_ns <= start_ns and whole.stamp_ns < rest.stamp_ns <= stopped.stop_stamp_ns

    def followed(traj, want):
        times = np.arange(traj.stamp_ns, traj.stamp_ns + traj.points[-1].time_from_start_ns,
                          1_000_000)
        np.testing.assert_allclose([jtc.sample(traj, traj.stamp_ns, int(t))[0] for t in times],
                                   want((times - start_ns) * 1e-9), rtol=0, atol=1e-6)

    followed(whole, lambda t: move.sample(t)[0])
    followed(rest, lambda t: core.sample(np.minimum(t, core.duration))[0])
    assert rest.points[-1].positions[0] == stopped.end_position

    idle = stop(probe)
    assert not idle.success and 'idle at %r m' % stopped.end_position in idle.message
    assert server.stop() == 0, server.describe()
    assert 'Traceback' not in server.log()


def test_queued_goals_run_in_order_and_a_stop_clears_the_queue(launch, probe):
    server, recs, goal = start_server(launch, probe,
                                      dict(NO_WAIT, goal_policy='queue', queue_size=2))
    for x in (0.1, 0.05, 0.12, 0.3):  # one runs, two wait, one too many
        goal.publish(Float64(data=x))
    recs['plan'].wait_for(lambda m: values_of(m)['move_id'] == '4', 10)
    full = answers(recs['plan'])[4][0]
    assert full.level == DiagnosticStatus.ERROR
    assert 'the goal queue is full: 2 goals wait (queue_size 2)' in values_of(full)['reason']
    recs['plan'].wait_for(lambda m: values_of(m)['move_id'] == '3', 20, 'the third goal')
    got = answers(recs['plan'])
    starts = [float(values_of(got[i][0])['start_position']) for i in (1, 2, 3)]
    assert starts == [0.0, 0.1, 0.05]  # each from where the one before ended
    assert all(got[i][0].level == DiagnosticStatus.OK for i in (1, 2, 3))

    # Three more: one runs, two wait; a stop clears the two, each answered.
    last_end = int(values_of(got[3][0])['last_sample_stamp_ns'])
    recs['setpoint'].wait_for(lambda m: to_ns(m.header.stamp) > last_end, 10)
    # joint_trajectory: one message per move, each placed while the one before still runs
    # and beginning with its rest; JTC's model (defaults) accepts each on arrival and its
    # splines give the streamed samples, across every change of message.
    trajs = [jtc.from_message(t) for t in recs['trajectory'].snapshot()]
    assert len(trajs) == 3
    streamed = samples(recs['setpoint'].snapshot())
    params = jtc.Params(joints=['stage'])
    for i, (traj, now) in enumerate(zip(trajs, recs['trajectory'].arrivals_ns)):
        assert jtc.rejection(traj, params, now_ns=now) is None and traj.stamp_ns <= now
        until = trajs[i + 1].stamp_ns if i + 1 < len(trajs) else last_end
        stamps = [t for t in sorted(streamed) if traj.stamp_ns <= t <= until]
        assert len(stamps) > 100
        np.testing.assert_allclose([jtc.sample(traj, traj.stamp_ns, t)[0] for t in stamps],
                                   [streamed[t][0] for t in stamps], rtol=0, atol=1e-6)
    for x in (0.4, 0.2, 0.25):
        goal.publish(Float64(data=x))
    recs['plan'].wait_for(lambda m: values_of(m)['move_id'] == '5', 10)
    probe.wait_until(lambda: 'goal 7 (0.25 m) queued: 2 waiting' in server.log(), 10,
                     'goal 7 to be queued')
    answer = stop(probe)
    assert answer.success and '2 queued goals cleared' in answer.message, answer.message
    recs['plan'].wait_for(lambda m: values_of(m)['move_id'] == '7', 10, 'the answer to goal 7')
    recs['plan'].wait_for(lambda m: values_of(m).get('stopped') == 'True', 10, 'the stop')
    got = answers(recs['plan'])
    for i in (6, 7):
        assert len(got[i]) == 1 and got[i][0].level == DiagnosticStatus.ERROR
        assert values_of(got[i][0])['reason'] == 'cleared from the queue by a stop'
    # Every goal answered exactly once (a stopped move's plan is published again, marked).
    for i, msgs in got.items():
        assert len([m for m in msgs if values_of(m).get('stopped') != 'True']) == 1, i
    assert server.running() and 'Traceback' not in server.log()


def test_a_queued_goal_is_planned_during_the_move_before_it(launch, probe):
    # A robust tuning takes tens of ms: the first queued goal is planned during the move
    # before it, from that move's target, and used when its turn comes; with a parameter
    # that shapes the move changed meanwhile it is planned again with the new value, while a
    # change of one that does not (diagnostics_period_s) keeps the plan. With robust_search
    # auto, a goal planned when due gets the fast search, one planned ahead the thorough one.
    server, recs, goal = start_server(launch, probe,
                                      dict(NO_WAIT, goal_policy='queue', tuning='robust',
                                           robust_search='auto'))
    for x in (0.27, 0.0):
        goal.publish(Float64(data=x))
    recs['plan'].wait_for(lambda m: values_of(m)['move_id'] == '1', 30, 'the plan of goal 1')
    # The robust tuner's kernels are loaded at start, in the background.
    probe.wait_until(lambda: 'compiled kernels of the robust tuner ready in' in server.log(),
                     30, 'the log line of the kernels loaded')
    result = probe.set_parameters('profile_server', {'diagnostics_period_s': 0.5})
    assert result[0].successful, result[0].reason
    # Goal 2 was planned ahead when move 1 was accepted: the change came after that.
    assert not [m for m in recs['plan'].snapshot() if values_of(m)['move_id'] == '2']
    recs['plan'].wait_for(lambda m: values_of(m)['move_id'] == '2', 30, 'the plan of goal 2')
    got = answers(recs['plan'])
    one, two = (values_of(got[i][0]) for i in (1, 2))
    assert got[1][0].level == got[2][0].level == DiagnosticStatus.OK
    # The summary names the search and the tuning's worst case over the band.
    assert_robust_plan(got[1][0], 0.14, 0.27, 'fast')
    assert_robust_plan(got[2][0], 0.14, 0.27, 'thorough')
    assert (float(one['start_position']), float(two['start_position'])) == (0.0, 0.27)
    gap_s = (int(two['start_stamp_ns']) - int(one['last_sample_stamp_ns'])) / 1e9
    print('gap between move 1 and move 2: %.4f s' % gap_s)
    assert 'goal 2 was planned during the move before it' in server.log()
    # Its plan ready (a tuning of tens of ms during a move of seconds), move 2 starts on the
    # sample after move 1's last one, inside the window that sends it (window mode).
    assert round(gap_s * float(one['rate_hz'])) == 1, gap_s
    # Goal 4 is planned during move 3 with vmax 0.14 (and, auto, the thorough search); vmax
    # and the search change before move 3 ends.
    last_end = int(two['last_sample_stamp_ns'])
    recs['setpoint'].wait_for(lambda m: to_ns(m.header.stamp) > last_end, 20, 'move 2 to end')
    for x in (0.1, 0.2):
        goal.publish(Float64(data=x))
    recs['plan'].wait_for(lambda m: values_of(m)['move_id'] == '3', 20, 'the plan of goal 3')
    result = probe.set_parameters('profile_server', {'vmax': 0.1, 'robust_search': 'thorough'})
    assert all(r.successful for r in result), [r.reason for r in result]
    recs['plan'].wait_for(lambda m: values_of(m)['move_id'] == '4', 30, 'the plan of goal 4')
    got = answers(recs['plan'])
    three, four = (values_of(got[i][0]) for i in (3, 4))
    assert (float(three['vmax']), float(four['vmax'])) == (0.14, 0.1)
    assert float(four['start_position']) == 0.1
    assert_robust_plan(got[4][0], 0.1, 0.1, 'thorough')
    assert 'goal 4 was planned during the move before it' not in server.log()
    assert server.running() and 'Traceback' not in server.log()


def test_the_monitor_says_a_queued_move_was_seen_until_the_next_began(launch, probe):
    # Back to back, move 1 is observed only until move 2 starts, one sample after its end:
    # too short to show it settled, and its WARN says why; move 2 is reported settled.
    _, recs, goal = start_stack(launch, probe, params={'goal_policy': 'queue'})
    wait_monitor_hears_tips(probe, recs)
    for x in (0.05, 0.0):
        goal.publish(Float64(data=x))
    rep1, rep2 = (by_id(recs['report'], i, 30) for i in (1, 2))
    one, two = (values_of(by_id(recs['plan'], i, 10)) for i in (1, 2))
    gap_s = (int(two['start_stamp_ns']) - int(one['last_sample_stamp_ns'])) / 1e9
    assert round(gap_s * float(one['rate_hz'])) == 1, gap_s
    print('report of move 1: %s' % rep1.message)
    assert rep1.level == DiagnosticStatus.WARN, rep1.message
    assert 'when the next move began' in rep1.message, rep1.message
    assert float(values_of(rep1)['observed_after_end_s']) < 0.01, values_of(rep1)
    assert rep2.level == DiagnosticStatus.OK, rep2.message


def test_start_from_joint_states_ignoring_bad_ones(launch, probe):
    states = probe.publisher(JointState, 'joint_states')
    server = launch('profile_server', params={'start_position_timeout_s': 30.0})
    plans = probe.subscribe(DiagnosticStatus, 'move_plan', history=True)
    setpoints = probe.subscribe(JointTrajectory, 'setpoint')
    goal = probe.publisher(Float64, 'move_goal')
    probe.wait_for_subscribers(states, timeout=20)
    probe.wait_for_subscribers(goal, timeout=20)
    goal.publish(Float64(data=0.4))  # before the position is known: it waits
    # One goal waits with the default goal_policy (reject); the next is refused, saying so.
    goal.publish(Float64(data=0.3))
    refused = plans.wait_for(lambda m: True, 10, 'the plan of the second goal')
    assert refused.level == DiagnosticStatus.ERROR, refused.message
    assert values_of(refused)['reason'] == (
        '1 goal already waits for the stage position (goal_policy reject: one goal waits)')

    def published_until_logged(msg, text):
        # joint_states is read best effort (as a sensor stream): the first messages after
        # matching may be lost, so send them as a driver would, repeatedly.
        def check():
            states.publish(msg)
            return text in server.log()
        probe.wait_until(check, 10, text)

    published_until_logged(JointState(name=['other'], position=[0.3]),
                           "joint_states without stage (names ['other']): ignored")
    published_until_logged(JointState(name=['stage'], position=[float('nan')]),
                           'joint_states position of stage is nan: ignored')
    published_until_logged(JointState(name=['stage'], position=[]),
                           'joint_states without a position for stage (1 names, 0 positions)')
    assert not setpoints.snapshot()  # nothing streamed before the position is known
    assert server.running()
    published_until_logged(JointState(name=['other', 'stage'], position=[9.0, 0.2]),
                           'from 0.2 m (joint_states)')
    first = setpoints.wait_for_count(1, timeout=10)[0]
    assert first.points[0].positions[0] == 0.2 and first.points[0].velocities[0] == 0.0
    plan = plans.wait_for(lambda m: m.level == DiagnosticStatus.OK, 10, 'the waiting goal')
    assert float(values_of(plan)['start_position']) == 0.2
    assert float(values_of(plan)['target_position']) == 0.4
    assert 'streaming stage setpoints at 333 Hz from 0.2 m (joint_states)' in server.log()
    assert server.running() and 'Traceback' not in server.log()


def test_without_joint_states_it_starts_from_initial_position_with_a_warning(launch, probe):
    server = launch('profile_server', params={'start_position_timeout_s': 0.5,
                                              'initial_position': 0.1})
    setpoints = probe.subscribe(JointTrajectory, 'setpoint')
    first = setpoints.wait_for_count(1, timeout=20)[0]
    assert first.points[0].positions[0] == 0.1
    log = server.log()
    assert ('[WARN] [profile_server]: no joint_states with the position of stage within 0.5 s: '
            'starting from initial_position 0.1 m' in log), log
