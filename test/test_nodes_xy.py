"""
The XY stage end to end (config/xy_stage.yaml): three real processes over DDS.

A ``joint_goal`` of both joints runs as one synchronized move: ``move_plan`` carries both joints,
the setpoints and ``joint_trajectory`` every joint on the straight line, servo_sim the two
beams, and the monitor reports each axis's settling, the move settled when both are, at the
instants the plan predicted.  Bad ``joint_goal`` messages are ERROR plans with the reason.
"""

import math
from pathlib import Path
import re
import subprocess

from ascurve_ros.nodes.runtime import values_of
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import pytest
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory

CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'xy_stage.yaml'
DT = 1.0 / 333.0


def _goal(names, positions):
    return JointState(name=list(names), position=[float(x) for x in positions])


def _ok(recorder, timeout):
    return recorder.wait_for(lambda m: m.level == DiagnosticStatus.OK, timeout, 'an OK status')


def _hears_tips(diagnostics, node):
    """Return whether ``node``'s /diagnostics counted a received tip sample."""
    return any(s.name == '/' + node and int(values_of(s).get('samples_received', 0)) > 0
               for arr in diagnostics.messages for s in arr.status)


@pytest.mark.ros
def test_xy_move_is_synchronized_and_settles_per_axis(launch, probe):
    nodes = [launch(exe, params_file=CONFIG) for exe in ('servo_sim', 'profile_server',
                                                         'vibration_monitor')]
    # A second monitor reading the Imu topic, as from a real sensor: .x and .y are the joints.
    nodes.append(launch('vibration_monitor', params_file=CONFIG, name='imu_monitor',
                        params={'tip_topic': 'tip_accel'},
                        remaps={'vibration_report': 'imu_report'}))
    plans = probe.subscribe(DiagnosticStatus, 'move_plan', history=True)
    reports = probe.subscribe(DiagnosticStatus, 'vibration_report')
    imu_reports = probe.subscribe(DiagnosticStatus, 'imu_report')
    setpoints = probe.subscribe(JointTrajectory, 'setpoint')
    trajectories = probe.subscribe(JointTrajectory, 'joint_trajectory')
    states = probe.subscribe(JointState, 'joint_states')
    imu = probe.subscribe(Imu, 'tip_accel')
    diagnostics = probe.subscribe(DiagnosticArray, '/diagnostics')
    goal = probe.publisher(JointState, 'joint_goal')
    probe.wait_for_subscribers(goal, timeout=30)
    probe.wait_for_publishers(plans, timeout=30)
    probe.wait_for_publishers(reports, timeout=30)
    # The server streams once it has the servo's joint_states of both joints.
    setpoints.wait_for(lambda m: list(m.joint_names) == ['x', 'y'], 30, 'setpoints of x, y')
    # A monitor may match the servo after the probe does: both must hear the tip before the
    # move, or they measure a move whose start they missed.
    probe.wait_until(lambda: all(_hears_tips(diagnostics, n)
                                 for n in ('vibration_monitor', 'imu_monitor')), 30,
                     'both monitors to count tip samples on /diagnostics')
    goal.publish(_goal(['x', 'y'], [0.2, 0.1]))
    plan = _ok(plans, 30)
    v = values_of(plan)
    assert v['joint_names'] == 'x,y' and v['tuning'] == 'dual'
    assert '; dual: worst settling ' in plan.message and ' s from the start over the band, at ' \
        in plan.message, plan.message
    assert 'target_position' not in v
    assert (float(v['x.start_position']), float(v['y.start_position'])) == (0.0, 0.0)
    assert (float(v['x.target_position']), float(v['y.target_position'])) == (0.2, 0.1)
    # The dual shape: C2 on X's 15.87 Hz, C1 on Y's 12.5 Hz, on the path's tau_m = 0.1 s.
    beta, gamma = float(v['beta']), float(v['gamma'])
    assert gamma * 15.87 * 0.1 == pytest.approx(2.0, rel=1e-9)
    assert beta * gamma * 12.5 * 0.1 == pytest.approx(1.0, rel=1e-9)
    report = reports.wait_for(lambda m: True, 30, 'a vibration_report')
    r = values_of(report)
    assert report.level == DiagnosticStatus.OK, report.message
    assert r['move_id'] == v['move_id'] and r['joint_names'] == 'x,y'
    assert r['settled'] == 'True' and r['x.settled'] == 'True' and r['y.settled'] == 'True'
    for j in 'xy':
        # Measured on the sampled tip of each axis against the exact prediction.
        assert float(r[j + '.settled_at_s']) == pytest.approx(
            float(v[j + '.predicted_settled_at_s']), abs=2 * DT)
    assert float(r['settled_at_s']) == max(float(r['x.settled_at_s']),
                                           float(r['y.settled_at_s']))
    # The Imu monitor measures the same samples: the same instants per axis.
    i = values_of(imu_reports.wait_for(lambda m: True, 30, 'the Imu monitor report'))
    for j in 'xy':
        assert float(i[j + '.settled_at_s']) == float(r[j + '.settled_at_s']), j
    # Both joints at the target on joint_states; the tip's .x and .y move.
    states.wait_for(lambda m: list(m.name) == ['x', 'y']
                    and all(abs(a - b) < 1e-9 for a, b in zip(m.position, (0.2, 0.1))),
                    10, 'joint_states at the target')
    assert max(abs(m.linear_acceleration.y) for m in imu.snapshot()) > 0.1
    assert max(abs(m.linear_acceleration.x) for m in imu.snapshot()) > 0.1
    # The setpoints and the JTC trajectory carry both joints on the straight line y = x / 2.
    moving = [pt for m in setpoints.snapshot() for pt in m.points
              if list(m.joint_names) == ['x', 'y'] and 0.0 < pt.positions[0] < 0.2]
    assert len(moving) > 100
    for pt in moving:
        assert pt.positions[1] == pytest.approx(pt.positions[0] / 2.0, abs=1e-12)
    traj = trajectories.wait_for(lambda m: True, 10, 'a joint_trajectory')
    assert list(traj.joint_names) == ['x', 'y']
    assert list(traj.points[-1].positions) == [0.2, 0.1]
    assert list(traj.points[-1].velocities) == [0.0, 0.0]
    for n in nodes:
        assert n.running(), n.describe()
        assert 'Traceback' not in n.log()


@pytest.mark.ros
def test_bad_joint_goals_are_rejected_and_an_unnamed_joint_stays_put(launch, probe):
    server = launch('profile_server', params_file=CONFIG,
                    params={'start_position_timeout_s': 0.0})
    plans = probe.subscribe(DiagnosticStatus, 'move_plan', history=True)
    setpoints = probe.subscribe(JointTrajectory, 'setpoint')
    goal = probe.publisher(JointState, 'joint_goal')
    single = probe.publisher(Float64, 'move_goal')
    probe.wait_for_subscribers(goal, timeout=30)
    probe.wait_for_subscribers(single, timeout=30)
    probe.wait_for_publishers(plans, timeout=30)
    setpoints.wait_for(lambda m: True, 30, 'setpoints')
    bad = [
        (_goal(['x', 'z'], [0.1, 0.1]), r'joint_goal names z, not joints of this server \(x, y\)'),
        (_goal(['x', 'x'], [0.1, 0.2]), r'joint_goal names x twice'),
        (_goal(['y'], [math.nan]), r'target of y must be finite, got nan'),
        (_goal(['x', 'y'], [0.1, 0.4]),
         r'target 0.4 m of y is outside \[y.min_position, y.max_position\] = \[0.0, 0.3\] m'),
        (_goal(['x', 'y'], [0.1]), r'joint_goal has 2 names but 1 positions'),
        (_goal([], []), r'joint_goal names no joint'),
        (_goal(['x', 'y'], [0.0, 0.0]), r'target \[0, 0\] m equals the current position'),
    ]
    for i, (msg, reason) in enumerate(bad):
        goal.publish(msg)
        got = plans.wait_for_count(i + 1, 10)[i]
        assert got.level == DiagnosticStatus.ERROR, got.message
        assert re.search(reason, values_of(got)['reason']), values_of(got)
        assert values_of(got)['joint_names'] == 'x,y'
    single.publish(Float64(data=0.1))
    got = plans.wait_for_count(len(bad) + 1, 10)[-1]
    assert got.level == DiagnosticStatus.ERROR
    assert 'send their targets on joint_goal' in values_of(got)['reason']
    # Only y named: x stays where it is.
    goal.publish(_goal(['y'], [0.05]))
    plan = _ok(plans, 30)
    v = values_of(plan)
    assert float(v['x.target_position']) == float(v['x.start_position']) == 0.0
    assert float(v['y.target_position']) == 0.05
    assert server.running(), server.describe()
    assert 'Traceback' not in server.log()


@pytest.mark.ros
def test_a_stop_ends_the_xy_move_on_its_line(launch, probe):
    from std_srvs.srv import Trigger
    launch('servo_sim', params_file=CONFIG)
    server = launch('profile_server', params_file=CONFIG)
    plans = probe.subscribe(DiagnosticStatus, 'move_plan', history=True)
    setpoints = probe.subscribe(JointTrajectory, 'setpoint')
    states = probe.subscribe(JointState, 'joint_states')
    goal = probe.publisher(JointState, 'joint_goal')
    probe.wait_for_subscribers(goal, timeout=30)
    setpoints.wait_for(lambda m: list(m.joint_names) == ['x', 'y'], 30, 'setpoints of x, y')
    # The service is there before the move (a stop while idle is refused with the reason),
    # and the probe keeps that client, so the stop below reaches the server at once.
    idle = probe.call(Trigger, '/profile_server/stop', Trigger.Request(), timeout=20)
    assert not idle.success and idle.message == 'no move is running: idle at [0, 0] m'
    states.wait_for_count(1, 30)  # joint_states reaches the probe: what it reads below is live
    goal.publish(_goal(['x', 'y'], [0.45, 0.225]))  # 3.4 s
    # Stop once the stage cruises (x past 0.05 m on joint_states). Not timed from the plan's
    # arrival: move_plan keeps its last message for a reader that matches late, which on a
    # loaded machine can get it seconds after the move began.
    states.wait_for(lambda m: list(m.name) == ['x', 'y'] and m.position[0] > 0.05, 10,
                    'x past 0.05 m')
    answer = probe.call(Trigger, '/profile_server/stop', Trigger.Request(), timeout=10)
    assert answer.success, answer.message
    _ok(plans, 30)
    stopped = plans.wait_for(lambda m: values_of(m).get('stopped') == 'True', 10,
                             'the stopped plan')
    v = values_of(stopped)
    x_end, y_end = float(v['x.end_position']), float(v['y.end_position'])
    assert 0.05 < x_end < 0.45 and y_end == pytest.approx(x_end / 2.0, abs=1e-12)
    rest = states.wait_for(lambda m: list(m.name) == ['x', 'y'] and list(m.velocity) == [0, 0]
                           and m.position[0] > 0.05, 10, 'both joints at rest after the stop')
    assert list(rest.position) == pytest.approx([x_end, y_end], abs=1e-12)
    # Every setpoint stayed on the line y = x / 2.
    for m in setpoints.snapshot():
        for pt in m.points:
            assert pt.positions[1] == pytest.approx(pt.positions[0] / 2.0, abs=1e-12)
    assert server.running() and 'Traceback' not in server.log(), server.describe()


@pytest.mark.ros
def test_a_single_joint_server_takes_joint_goal_too(launch, probe):
    launch('profile_server', params={'start_position_timeout_s': 0.0})
    # The probe may see the server's publisher before the server has matched the probe's
    # subscription; the answer comes at once, and only a subscription asking for the kept
    # plans (transient local, as move_plan is) is sure to get it.
    plans = probe.subscribe(DiagnosticStatus, 'move_plan', history=True)
    goal = probe.publisher(JointState, 'joint_goal')
    probe.wait_for_subscribers(goal, timeout=30)
    probe.wait_for_publishers(plans, timeout=30)
    goal.publish(_goal(['x'], [0.1]))
    bad = plans.wait_for(lambda m: True, 10, 'the answer to a goal for joint x')
    assert bad.level == DiagnosticStatus.ERROR
    assert values_of(bad)['reason'] == 'joint_goal names x, not joints of this server (stage)'
    goal.publish(_goal(['stage'], [0.27]))
    v = values_of(_ok(plans, 30))
    assert float(v['target_position']) == 0.27 and v['tuning'] == 'crater'
    assert 'joint_names' not in v


@pytest.mark.ros
def test_queued_joint_goals_keep_unnamed_joints_where_the_move_before_left_them(launch, probe):
    launch('servo_sim', params_file=CONFIG)
    server = launch('profile_server', params_file=CONFIG, params={'goal_policy': 'queue'})
    plans = probe.subscribe(DiagnosticStatus, 'move_plan', history=True)
    setpoints = probe.subscribe(JointTrajectory, 'setpoint')
    goal = probe.publisher(JointState, 'joint_goal')
    probe.wait_for_subscribers(goal, timeout=30)
    setpoints.wait_for(lambda m: list(m.joint_names) == ['x', 'y'], 30, 'setpoints of x, y')
    goal.publish(_goal(['x', 'y'], [0.2, 0.1]))
    goal.publish(_goal(['y'], [0.05]))  # queued: x stays where the first move leaves it
    second = plans.wait_for(lambda m: values_of(m).get('move_id') == '2', 30, 'the second plan')
    v = values_of(second)
    assert second.level == DiagnosticStatus.OK, second.message
    assert float(v['x.start_position']) == float(v['x.target_position']) == 0.2
    assert (float(v['y.start_position']), float(v['y.target_position'])) == (0.1, 0.05)
    # Planned during the first move, from its target (the same plan as at its turn).
    assert 'goal 2 was planned during the move before it' in server.log()


@pytest.mark.ros
def test_settings_read_once_with_several_joints_are_refused_at_run_time(launch, probe):
    # With several joints the node-wide vmax, beam and servo settings only give the <joint>.*
    # defaults, read at start: a set was accepted ("they apply from the next move") and
    # changed nothing.  Now it is refused and the reason says where to set them.
    diagnostics = probe.subscribe(DiagnosticArray, '/diagnostics')
    nodes = [launch(exe, params_file=CONFIG) for exe in ('profile_server', 'servo_sim')]
    # Their /diagnostics give each joint's beam, not the node-wide defaults.
    want = {'profile_server': {'model_fn_hz': 'x 15.87, y 12.5'},
            'servo_sim': {'natural_frequency_hz': 'x 15.87, y 12.5',
                          'damping_ratio': 'x 0.015, y 0.015'}}

    def statuses(node):
        return [values_of(s) for arr in diagnostics.messages for s in arr.status
                if s.name == '/' + node]
    probe.wait_until(lambda: all(statuses(n) for n in want), 30, "both nodes' statuses")
    for node, values in want.items():
        got = statuses(node)[-1]
        assert {k: got[k] for k in values} == values, (node, got)
    refused = {
        'profile_server': {
            'vmax': 'vmax cannot change at run time on a node of several joints (x, y): it is '
                    'only the default of x.max_velocity, y.max_velocity, read at start',
            'natural_frequency_hz': 'x.natural_frequency_hz, y.natural_frequency_hz',
            'position_max': 'x.max_position, y.max_position',
            'adapt_frequency': 'adapt_frequency is for a single joint; this server has 2 (x, y)'},
        'servo_sim': {
            'natural_frequency_hz': 'natural_frequency_hz cannot change at run time on a node '
                                    'of several joints (x, y)',
            'tracking': 'tracking cannot change at run time on a node of several joints'},
    }
    new = {'vmax': 0.2, 'natural_frequency_hz': 14.0, 'position_max': 0.4,
           'adapt_frequency': True, 'tracking': 'servo'}
    for node, reasons in refused.items():
        before = probe.get_parameters(node, list(reasons), timeout=30)
        for name, reason in reasons.items():
            result = probe.set_parameters(node, {name: new[name]}, timeout=30)[0]
            assert not result.successful, (node, name)
            assert reason in result.reason, (node, name, result.reason)
        assert probe.get_parameters(node, list(reasons)) == before, node
    # A set to the value it already has changes nothing and is accepted (``ros2 param load``
    # of the node's own dump).
    assert probe.set_parameters('profile_server', {'vmax': 0.14})[0].successful
    # What a node of several joints does read per move still changes.
    assert probe.set_parameters('profile_server', {'tuning': 'robust'})[0].successful
    assert probe.get_parameters('profile_server', ['tuning']) == {'tuning': 'robust'}
    for n in nodes:
        assert n.running(), n.describe()
        assert 'Traceback' not in n.log()


@pytest.mark.ros
def test_adaptation_asked_at_start_of_several_joints_is_one_error_line(ros_domain):
    # The <joint>.* parameters are declared only once the node-wide values are valid: an
    # error there must not also call each of them "not a parameter".
    from ascurve_ros.launching.processes import executable
    done = subprocess.run([executable('profile_server'), '--ros-args', '--params-file',
                           str(CONFIG), '-p', 'adapt_frequency:=true'], env=ros_domain.env,
                          capture_output=True, text=True, timeout=60)
    errors = [ln for ln in (done.stdout + done.stderr).splitlines() if ln.startswith('error')]
    assert done.returncode == 2 and errors == [
        'error: profile_server cannot start: adapt_frequency is for a single joint; this server '
        'has 2 (x, y)'], done.stdout + done.stderr
