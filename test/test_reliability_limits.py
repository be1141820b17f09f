"""
Promise: no setpoint ever leaves ``[position_min, position_max]``, whatever the goals and params.

- Property test (hypothesis, derandomised) over the planner and the server's own sampling code
  (``core.stream.Schedule``, what every window and point is built from): any limits, start
  and target inside them (often exactly on a limit), any vmax/amax/beta/gamma the parameters
  allow: every grid sample lies inside the limits, exactly (no rounding tolerance).
- Process test: ``profile_server`` with limits ``[-0.29, 0.08]`` and a shape whose exact
  evaluation ends a few 1e-17 m beyond the target on both ends; both moves run, a flood of
  goals outside the limits is rejected meanwhile, limit changes that would leave the held
  position or the running move outside the limits are refused; every setpoint recorded is
  inside the limits.
"""

import math
import re

from ascurve_ros.core.profile import plan_move
from ascurve_ros.core.stream import Schedule
from ascurve_ros.core.validation import AscurveValueError
from ascurve_ros.messages import to_ns
from ascurve_ros.nodes.runtime import values_of
from diagnostic_msgs.msg import DiagnosticStatus
from hypothesis import assume, given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory

RATE_HZ = 333.0
#: Samples checked per move at most (all of them for shorter moves).
MAX_CHECKED = 6000


def log_uniform(lo, hi):
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda e: 10.0 ** e)


@st.composite
def moves(draw):
    lo = draw(st.floats(-1000.0, 999.0))
    hi = min(1000.0, lo + draw(log_uniform(1e-6, 2000.0)))
    assume(lo < hi)
    place = st.one_of(st.just(lo), st.just(hi), st.floats(lo, hi))
    start, target = draw(place), draw(place)
    assume(abs(target - start) > 1e-9)
    vmax = draw(log_uniform(1e-4, 100.0))
    amax = draw(log_uniform(1e-4, 1000.0))
    beta = draw(st.one_of(st.just(0.0), st.just(1.0), st.floats(0.0, 1.0)))
    gamma = draw(st.one_of(st.just(1.0), log_uniform(0.05, 50.0)))
    return lo, hi, start, target, vmax, amax, beta, gamma


def server_samples(profile, indices):
    """Return the positions the server streams for a move starting at grid index 0."""
    schedule = Schedule(profile.start, RATE_HZ)
    schedule.place(profile, 0)
    return schedule, schedule.at(indices)[0]


@settings(derandomize=True, max_examples=600, deadline=None)
@given(moves())
def test_server_samples_never_leave_the_limits(args):
    lo, hi, start, target, vmax, amax, beta, gamma = args
    try:
        profile = plan_move(start, target, vmax=vmax, amax=amax, beta=beta, gamma=gamma)
    except AscurveValueError:
        return  # unrepresentable moves are rejected by the server (ERROR move_plan)
    last_k = int(math.ceil(profile.duration * RATE_HZ - 1e-9))
    if last_k + 1 <= MAX_CHECKED:
        indices = np.arange(last_k + 1)
    else:
        # The start, the end (where rounding shows) and an even spread in between.
        indices = np.unique(np.concatenate([
            np.arange(2000), np.arange(last_k - 1999, last_k + 1),
            np.linspace(0, last_k, 2000).astype(np.int64)]))
    _, p = server_samples(profile, indices)
    assert np.all(np.isfinite(p))
    assert p.min() >= lo and p.max() <= hi, (
        'setpoint outside [%r, %r]: min %r, max %r (%s case)' % (lo, hi, p.min(), p.max(),
                                                                 profile.case))
    assert p[-1] == target


def test_known_rounding_overshoot_is_held_inside():
    # The polynomial of this move evaluates 4e-17 m past the target near its end; the core
    # holds its samples within [start, target], and so the server's stream.
    profile = plan_move(-0.29, 0.08, vmax=0.23, amax=0.6, beta=0.25, gamma=1.26)
    t = np.arange(int(math.ceil(profile.duration * RATE_HZ))) / RATE_HZ
    assert profile.sample(t)[0].max() <= 0.08
    move, p = server_samples(profile, np.arange(int(profile.duration * RATE_HZ) + 2))
    assert p.max() <= 0.08 and p.min() >= -0.29


# -- process test ----------------------------------------------------------------------------

LIMITS = (-0.29, 0.08)
SERVER = {'position_min': LIMITS[0], 'position_max': LIMITS[1],
          'initial_position': LIMITS[0], 'vmax': 0.23, 'amax': 0.6, 'profile': 'ascurve',
          'tuning': 'manual', 'beta': 0.25, 'gamma': 1.26,
          'start_position_timeout_s': 0.0}  # no servo: start at initial_position at once
FLOOD = [0.0800001, -0.2900001, 1e300, -1e300, 5e-324 + 0.08, 0.5, -1.0, math.inf, math.nan]


def wait_done(probe, setpoints, plan, timeout=10.0):
    last = int(values_of(plan)['last_sample_stamp_ns'])
    probe.wait_until(lambda: setpoints.messages
                     and to_ns(setpoints.messages[-1].header.stamp) > last, timeout,
                     'the end of move %s' % values_of(plan)['move_id'])


@pytest.mark.ros
def test_process_setpoints_stay_inside_the_limits(launch, probe):
    server = launch('profile_server', params=SERVER)
    plans = probe.subscribe(DiagnosticStatus, 'move_plan', history=True)
    setpoints = probe.subscribe(JointTrajectory, 'setpoint', depth=100000)
    goal = probe.publisher(Float64, 'move_goal', depth=1000)
    probe.wait_for_subscribers(goal, timeout=20)
    probe.wait_for_publishers(plans, timeout=20)
    probe.wait_for_publishers(setpoints, timeout=20)

    sent = 0
    refused = []
    for target, narrowed in ((LIMITS[1], {'position_max': 0.0}),
                             (LIMITS[0], {'position_min': -0.1})):
        goal.publish(Float64(data=target))
        sent += 1
        plan = plans.wait_for_count(sent, 10)[sent - 1]
        assert plan.level == DiagnosticStatus.OK, plan.message
        # While moving: out-of-range goals, and limits that would cut the running move.
        for x in FLOOD:
            goal.publish(Float64(data=x))
        sent += len(FLOOD)
        refused += probe.set_parameters('profile_server', narrowed)
        wait_done(probe, setpoints, plan)
        # Holding at the target: limits that would leave the held position outside.
        refused += probe.set_parameters('profile_server', {'position_max': target - 0.01}
                                        if target == LIMITS[1]
                                        else {'position_min': target + 0.01})
    got = plans.wait_for_count(sent, 10)
    assert len(got) == sent
    assert sum(p.level == DiagnosticStatus.OK for p in got) == 2
    for res in refused:
        assert not res.successful, 'a limit change excluding the stage was accepted'
        assert re.match(r'travel limits \[.*\] m would leave .* outside them', res.reason), (
            res.reason)
    now = probe.get_parameters('profile_server', ['position_min', 'position_max'])
    assert (now['position_min'], now['position_max']) == LIMITS

    pos = np.array([pt.positions[0] for m in setpoints.snapshot() for pt in m.points])
    assert pos.size > 2 * 2.15 * RATE_HZ
    assert pos.min() >= LIMITS[0] and pos.max() <= LIMITS[1], (
        'setpoints outside %s: min %r max %r' % (LIMITS, pos.min(), pos.max()))
    assert pos.max() == LIMITS[1] and pos[-1] == LIMITS[0]
    assert server.running(), server.describe()
