"""
Promise: bad input never crashes a node and is always answered.

- A flood of goals (seeded random floats: NaN, +-inf, huge, subnormal, -0.0, on the limits,
  outside them, the current position, many repeats), published back to back as fast as the
  probe can, gets exactly one ``move_plan`` per goal, each with the goal's target and
  accepted (OK) or rejected (ERROR) with a reason (matched by ``move_id``: a plan computed on
  the planner thread may arrive after the rejections of goals that came meanwhile); the
  setpoint stream stays gap-free meanwhile and a good goal is accepted afterwards.
- Every parameter of every node is sent invalid values derived from the parameter table (wrong
  type, NaN, inf, outside the range, unknown choice, read-only) in one request per node, and
  atomic sets pairing a valid change with an invalid one: every one is refused with a reason,
  and afterwards every parameter of every node reads back unchanged.
"""

import math
import time

from ascurve_ros import params
from ascurve_ros.messages import to_ns
from ascurve_ros.nodes.runtime import values_of
from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
import pytest
from rcl_interfaces.srv import SetParameters, SetParametersAtomically
from rclpy.parameter import Parameter
from reliability_util import figures, RATE_HZ, sample_stamps
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory

NODES = ('profile_server', 'servo_sim', 'vibration_monitor')
#: Goals in the flood (CI, and the slow variant).
FLOOD_GOALS = 600
FLOOD_GOALS_FULL = 5000


def flood_targets(n, seed=5):
    """Return ``n`` seeded goal targets mixing every kind of bad and good value."""
    rng = np.random.default_rng(seed)
    specials = [math.nan, math.inf, -math.inf, 1e308, -1e308, 1.7976931348623157e308, 5e-324,
                -5e-324, -0.0, 0.0, 0.5, 0.5000000001, -1e-12, 0.27, 0.27, 0.27]
    out = []
    while len(out) < n:
        kind = rng.integers(5)
        if kind == 0:
            out.append(specials[rng.integers(len(specials))])
        elif kind == 1:
            out.append(float(rng.uniform(-1.0, 1.5)))
        elif kind == 2:
            out.append(float(10.0 ** rng.uniform(-320, 308) * rng.choice([-1, 1])))
        elif kind == 3 and out:
            out.extend([out[-1]] * int(rng.integers(1, 6)))  # repeats
        else:
            out.append(float(rng.uniform(0.0, 0.5)))
    return out[:n]


def same(a, b):
    return (math.isnan(a) and math.isnan(b)) or a == b


@pytest.mark.ros
@pytest.mark.parametrize('n_goals', [FLOOD_GOALS, pytest.param(FLOOD_GOALS_FULL,
                                                               marks=pytest.mark.slow)])
def test_goal_flood_gets_exactly_one_plan_per_goal(launch, probe, n_goals):
    server = launch('profile_server', params={'start_position_timeout_s': 0.0})  # no servo
    plans = probe.subscribe(DiagnosticStatus, 'move_plan', history=True)
    setpoints = probe.subscribe(JointTrajectory, 'setpoint', depth=100000)
    goal = probe.publisher(Float64, 'move_goal', depth=n_goals + 100)
    probe.wait_for_subscribers(goal, timeout=20)
    probe.wait_for_publishers(plans, timeout=20)
    probe.wait_for_publishers(setpoints, timeout=20)
    setpoints.wait_for_count(10, timeout=10)

    targets = flood_targets(n_goals)
    t0 = time.monotonic()
    for x in targets:
        goal.publish(Float64(data=x))
    rate = len(targets) / (time.monotonic() - t0)
    got = plans.wait_for_count(len(targets), timeout=60 + len(targets) / 50)
    answered = time.monotonic() - t0
    # A plan computed on the planner thread is published when ready, after the rejections of
    # goals that arrived meanwhile: match plans to goals by move_id, not by arrival order.
    got = sorted(got, key=lambda m: int(values_of(m)['move_id']))
    ids = [int(values_of(m)['move_id']) for m in got]
    assert ids == list(range(1, len(targets) + 1)), 'plans missing or repeated'
    levels = {DiagnosticStatus.OK: 0, DiagnosticStatus.ERROR: 0}
    for x, plan in zip(targets, got):
        v = values_of(plan)
        assert same(float(v['target_position']), x), (x, v)
        assert plan.level in levels, plan
        levels[plan.level] += 1
        if plan.level == DiagnosticStatus.OK:
            assert math.isfinite(x) and 0.0 <= x <= 0.5, (x, plan.message)
        else:
            assert v['reason'] and plan.message == 'rejected: ' + v['reason']
    assert levels[DiagnosticStatus.OK] >= 1 and levels[DiagnosticStatus.ERROR] > 0.9 * len(got)
    figures('goal_flood', goals=len(targets), publish_rate_hz=round(rate),
            answered_in_s=round(answered, 2), accepted=levels[DiagnosticStatus.OK],
            rejected=levels[DiagnosticStatus.ERROR])
    assert server.running(), server.describe()

    # The stream kept its pace through the flood: no gap, no repeat.
    stamps = sample_stamps(setpoints.snapshot())
    steps = np.rint(np.diff(stamps) * RATE_HZ / 1e9).astype(int)
    assert np.all(steps == 1), 'stream gaps/repeats at %s' % np.flatnonzero(steps != 1)[:10]

    # Once the accepted move is over, a good goal is accepted.
    last_ok = [values_of(m) for m in got if m.level == DiagnosticStatus.OK][-1]
    end = int(last_ok['last_sample_stamp_ns'])
    probe.wait_until(lambda: to_ns(setpoints.messages[-1].header.stamp) > end, 15,
                     'the end of the accepted move')
    here = float(last_ok['target_position'])
    goal.publish(Float64(data=0.1 if here > 0.3 else 0.4))
    plan = plans.wait_for_count(len(targets) + 1, timeout=20)[-1]
    assert plan.level == DiagnosticStatus.OK, plan.message
    assert server.stop() == 0, server.describe()
    assert 'Traceback' not in server.log()


def invalid_values(p):
    """Return values the parameter ``p`` must refuse (derived from its table entry)."""
    if p.read_only:
        return [p.default if p.kind != 'double' else p.default + 1.0]
    wrong_type = {'double': ['fast', True, 1], 'integer': ['fast', 1.5],
                  'string': [1.0, True], 'bool': [1.0, 'yes']}[p.kind]
    out = list(wrong_type)
    if p.kind == 'double':
        out += [math.nan, math.inf, -math.inf]
    if p.bounds is not None:
        lo, hi = p.bounds
        out += [lo - max(1.0, abs(lo)), hi + max(1.0, abs(hi))]
    if p.choices is not None:
        out += ['nope', '', p.choices[0].upper() + '!']
    return out


def read_all(probe):
    return {n: probe.get_parameters(n, [p.name for p in params.specs(n)], timeout=20)
            for n in NODES}


def atomic(probe, node, values):
    req = SetParametersAtomically.Request(
        parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values])
    return probe.call(SetParametersAtomically, '%s/set_parameters_atomically' % node, req,
                      timeout=20).result


@pytest.mark.ros
def test_invalid_parameter_sets_are_refused_and_change_nothing(launch, probe):
    nodes = [launch(n) for n in NODES]
    # The server streams once it knows where the stage is (servo_sim's joint_states, 0 m):
    # until then no position is there to keep inside the travel limits, and position_min 0.2
    # is rightly accepted (it was, once, beside a busy loop).
    probe.subscribe(JointTrajectory, 'setpoint').wait_for_count(1, timeout=30)
    before = read_all(probe)
    assert before['profile_server']['vmax'] == 0.14
    refused = 0
    for n in NODES:
        pairs = [(p.name, v) for p in params.specs(n) for v in invalid_values(p)]
        if n == 'profile_server':
            pairs += [('position_min', 0.5), ('position_max', 0.0), ('position_min', 0.2)]
        if n == 'vibration_monitor':
            pairs += [('settle_hold_s', 3.5), ('observation_window_s', 0.5)]
        req_results = []
        for i in range(0, len(pairs), 40):
            req = SetParameters.Request(
                parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in pairs[i:i + 40]])
            req_results += probe.call(SetParameters, '%s/set_parameters' % n, req,
                                      timeout=20).results
        assert len(req_results) == len(pairs)
        for (name, value), res in zip(pairs, req_results):
            assert not res.successful, '%s accepted %s=%r' % (n, name, value)
            assert res.reason.strip(), (n, name, value)
            refused += 1
        # A valid change together with an invalid one: the whole set is refused.
        valid = {'profile_server': ('vmax', 0.2), 'servo_sim': ('damping_ratio', 0.02),
                 'vibration_monitor': ('tolerance', 0.2)}[n]
        for bad in pairs[::7]:
            res = atomic(probe, n, [valid, bad])
            assert not res.successful and res.reason.strip(), (n, valid, bad)
            refused += 1
    assert read_all(probe) == before, 'a refused set changed a parameter'
    assert refused > 150
    for node in nodes:
        assert node.running(), node.describe()
        assert node.stop() == 0, node.describe()
        assert 'Traceback' not in node.log()
