"""
The ``setpoint`` stream fed to joint_trajectory_controller, against the model of its update loop.

The stream is built as profile_server sends it (``core.stream.Schedule`` on the 333 Hz grid):
in window mode every ``send_period_s`` a message stamped with the sample due then, carrying the
samples from it to ``window_s`` ahead; in point mode one sample per message, stamped with its
time.  Each message reaches the controller after a transport delay (in order, as a reliable
DDS writer delivers), and the model (``jtc_model.Controller``) runs JTC's update at 1 kHz.
What the README says about wiring ``setpoint`` to JTC rests on these tests.
"""

import math

from ascurve_ros.core.profile import plan_move
from ascurve_ros.core.stream import Schedule
from ascurve_ros.core.trajectory import schedule_points, trajectory_points
from ascurve_ros.core.tuning import tune
from ascurve_ros.params import defaults
import jtc_model as jtc
import numpy as np
import pytest

JOINT = 'stage'
SETTINGS = defaults('profile_server')
RATE_HZ = SETTINGS['rate_hz']
WINDOW = max(int(round(SETTINGS['window_s'] * RATE_HZ)), 1)  # samples per window
SEND_NS = int(round(SETTINGS['send_period_s'] * 1e9))
UPDATE_NS = 1_000_000  # a 1 kHz controller
T0_NS = 1_000_000_000  # the grid's sample 0 (the server's clock = the controller's)
MOVE_AT = 100  # the move's first sample
LENIENT = jtc.Params(joints=[JOINT], allow_nonzero_velocity_at_trajectory_end=True)
DEFAULT = jtc.Params(joints=[JOINT])
#: How closely the quintic through 3 ms samples follows a jerk-limited move [m]; the
#: trapezoid's acceleration steps are not jerk-limited and get their own bound.
SMOOTH_TOL_M = 1e-8
TRAPEZOID_TOL_M = 1e-6


def stamp(index):
    return T0_NS + int(round(index * 1e9 / RATE_HZ))


def message(schedule, first, last):
    """Return the setpoint message of samples ``first .. last`` (as the server builds it)."""
    p, v, a = schedule.samples(first, last)
    base = stamp(first)
    points = [jtc.Point(stamp(first + k) - base, [float(p[k])], [float(v[k])], [float(a[k])])
              for k in range(last - first + 1)]
    return jtc.Trajectory(base, [JOINT], points)


def stream(move, mode='window', until_index=None):
    """Return ``[(send_ns, message)]`` of the server's stream over a move placed at MOVE_AT."""
    schedule = Schedule(move.start, RATE_HZ)
    last_index = schedule.place(move, MOVE_AT)
    until_index = last_index + 2 * WINDOW if until_index is None else until_index
    out = []
    if mode == 'point':
        for n in range(until_index):
            out.append((stamp(n), message(schedule, n, n)))
        return out
    next_index, send_ns = 0, T0_NS
    while next_index <= until_index:
        due = int(math.floor((send_ns - T0_NS) * RATE_HZ / 1e9))
        # profile_server._tick: from the sample due now to WINDOW - 1 samples ahead.
        first, last = min(due, next_index), max(due + WINDOW - 1, next_index - 1)
        out.append((send_ns, message(schedule, first, last)))
        next_index = last + 1
        send_ns += SEND_NS
    return out


def follow(messages, params, delays_ns, from_desired=False):
    """
    Run the controller over the stream until 0.2 s after the last arrival (``jtc.follow``).

    ``delays_ns[i]`` delays message ``i``; messages arrive in order (a late one holds back
    those after it).  Returns the times, the desired positions and the controller.
    """
    return jtc.follow(messages, params, delays_ns, from_desired, UPDATE_NS)


def error(move, times, desired):
    """Return the largest distance of the desired positions from the planned move [m]."""
    want = move.sample((times - stamp(MOVE_AT)) * 1e-9)[0]
    return float(np.max(np.abs(desired - want)))


def moves():
    crater = tune('crater', 15.87, 0.14, 1.4)
    return [('crater', plan_move(0.0, 0.27, vmax=0.14, amax=1.4, beta=crater.beta,
                                 gamma=crater.gamma)),
            ('scurve_back', plan_move(0.3, 0.05, vmax=0.14, amax=1.4, beta=0.5, gamma=1.0)),
            ('short', plan_move(0.1, 0.1015, vmax=0.14, amax=1.4, beta=0.5, gamma=1.26)),
            ('trapezoid', plan_move(0.0, 0.27, vmax=0.14, amax=1.4, beta=0.0, gamma=1.0))]


MOVES = moves()


def tolerance(move):
    return TRAPEZOID_TOL_M if move.beta == 0.0 else SMOOTH_TOL_M


@pytest.mark.parametrize('from_desired', [False, True])
@pytest.mark.parametrize('label,move', MOVES, ids=[m[0] for m in MOVES])
def test_windows_are_followed_with_nonzero_end_velocity_allowed(label, move, from_desired):
    # Transport delays up to 20 ms: every window is accepted, each one replaces the one
    # before mid-window, and the controller follows the move through the 333 Hz samples;
    # interpolate_from_desired_state changes nothing (a window's first point is already due
    # when it arrives, so the state before it is never used).
    msgs = stream(move)
    delays = np.random.default_rng(7).uniform(0.0, 20e6, len(msgs))
    times, desired, ctl = follow(msgs, LENIENT, delays, from_desired)
    assert ctl.rejections == [] and ctl.accepted == len(msgs)
    assert error(move, times, desired) < tolerance(move)
    # Each window replaced the one before while that one still had points to come.
    for (_, before), arrival in zip(msgs[:-1], ctl.arrivals[1:]):
        assert arrival < before.stamp_ns + before.points[-1].time_from_start_ns


def test_windows_during_a_move_are_refused_with_jtcs_defaults():
    # allow_nonzero_velocity_at_trajectory_end false (JTC's default): every window whose last
    # point moves is refused, so the controller holds the last accepted window's end and
    # then jumps to a window that ends at rest, late in the move.
    move = MOVES[0][1]
    msgs = stream(move)
    times, desired, ctl = follow(msgs, DEFAULT, np.full(len(msgs), 2e6))
    moving = sum(1 for _, m in msgs if abs(m.points[-1].velocities[0]) > jtc.FLOAT32_EPS)
    assert moving > 60 and len(ctl.rejections) == moving
    assert all('not zero' in r for r in ctl.rejections)
    assert error(move, times, desired) > 0.1  # most of the move is skipped, then a step
    steps = np.abs(np.diff(desired))
    assert steps.max() > 0.265  # [m] in one 1 ms update (0.268 m)


@pytest.mark.parametrize('from_desired', [False, True])
def test_a_window_may_be_late_until_the_one_before_runs_out(from_desired):
    move = MOVES[0][1]
    msgs = stream(move)
    reach_ns = msgs[0][1].points[-1].time_from_start_ns  # about window_s
    # One window held back (and the ones behind it) by up to the reach less a send period and
    # a sample (a window's stamp is the last sample due, up to a sample before it is sent),
    # 96 - 30 - 3 ms with the defaults: nothing changes.
    k = 40  # during the cruise
    slack = reach_ns - SEND_NS - 1e9 / RATE_HZ
    delays = np.zeros(len(msgs))
    delays[k] = slack - 1e6
    times, desired, ctl = follow(msgs, LENIENT, delays, from_desired)
    assert ctl.rejections == []
    assert error(move, times, desired) < SMOOTH_TOL_M
    # Later than that, the window before runs out: the controller holds its last point and
    # jumps when the late one arrives; later than the reach, the late one is refused too.
    delays[k] = slack + 13e6
    times, desired, ctl = follow(msgs, LENIENT, delays, from_desired)
    assert ctl.rejections == [] and error(move, times, desired) > 1e-3
    delays[k] = reach_ns + 40e6
    times, desired, ctl = follow(msgs, LENIENT, delays, from_desired)
    assert any('ends in the past' in r for r in ctl.rejections)
    assert error(move, times, desired) > 1e-3


def test_when_the_stream_stops_the_controller_keeps_the_last_point_velocity_included():
    move = MOVES[0][1]
    msgs = [(t, m) for t, m in stream(move) if t < stamp(MOVE_AT + 200)]  # stops mid-cruise
    last = msgs[-1][1]
    ctl = jtc.Controller(LENIENT)
    ctl.receive(last, msgs[-1][0])
    end = last.stamp_ns + last.points[-1].time_from_start_ns
    ctl.update(msgs[-1][0], UPDATE_NS, jtc.Point(0, [0.0], [0.0]))
    for t in range(msgs[-1][0] + UPDATE_NS, end + 500_000_000, UPDATE_NS):
        desired, _ = ctl.update(t, UPDATE_NS, jtc.Point(0, [0.0], [0.0]))
    assert desired == (last.points[-1].positions[0], last.points[-1].velocities[0],
                       last.points[-1].accelerations[0])
    assert desired[1] == pytest.approx(0.14)  # still commanding the cruise velocity


@pytest.mark.parametrize('params', [DEFAULT, LENIENT], ids=['default', 'nonzero_end_allowed'])
def test_point_mode_is_refused_whatever_the_parameters(params):
    # One sample per message at time_from_start 0, stamped with its own time: it has ended
    # when it arrives, after any transport delay.
    move = MOVES[0][1]
    msgs = stream(move, mode='point', until_index=MOVE_AT + 200)
    ctl = jtc.Controller(params)
    for (send_ns, msg), d in zip(msgs, np.random.default_rng(3).uniform(1e3, 5e6, len(msgs))):
        ctl.receive(msg, send_ns + int(d))
    assert ctl.accepted == 0 and len(ctl.rejections) == len(msgs)
    assert all('ends in the past' in r or 'not zero' in r for r in ctl.rejections)
    if params is LENIENT:
        assert all('ends in the past' in r for r in ctl.rejections)


def test_a_controller_clock_ahead_by_more_than_the_reach_refuses_every_window():
    # The stamps are the server's clock; JTC compares them with its own.
    move = MOVES[0][1]
    msgs = stream(move)
    reach_ns = msgs[0][1].points[-1].time_from_start_ns
    ctl = jtc.Controller(LENIENT)
    for send_ns, msg in msgs:
        ctl.receive(msg, send_ns + reach_ns + 1_000_000)
    assert ctl.accepted == 0 and all('ends in the past' in r for r in ctl.rejections)


# ---------------------------------------------------------------- joint_trajectory messages

def trajectory_message(schedule, due):
    """Return the joint_trajectory message the server sends when sample ``due`` is due."""
    return jtc.from_points(schedule_points(schedule, due), JOINT, stamp_ns=stamp(due))


def reference(parts, times):
    """Return the exact positions of moves ``[(first_index, profile)]`` run one after another."""
    return jtc.planned(parts, times, stamp)


@pytest.mark.parametrize('from_desired', [False, True])
@pytest.mark.parametrize('delay_ms', [0.0, 4.0, 25.0])
def test_a_queued_move_replaces_the_running_one_without_a_seam(from_desired, delay_ms):
    # In window mode the next move is placed when the one before has been sent, about a
    # window before it ends: the new message carries that move's rest, then the next one.
    a = MOVES[0][1]
    b = plan_move(0.27, 0.1, vmax=0.14, amax=1.4, beta=0.5, gamma=1.0)
    schedule = Schedule(a.start, RATE_HZ)
    last_a = schedule.place(a, MOVE_AT)
    first_msg = trajectory_message(schedule, MOVE_AT - WINDOW)
    due = last_a - WINDOW + 2
    schedule.place(b, last_a + 1)
    second_msg = trajectory_message(schedule, due)
    msgs = [(stamp(MOVE_AT - WINDOW), first_msg), (stamp(due), second_msg)]
    times, desired, ctl = follow(msgs, DEFAULT, [delay_ms * 1e6] * 2, from_desired)
    assert ctl.rejections == [] and ctl.accepted == 2
    got = np.max(np.abs(desired - reference([(MOVE_AT, a), (last_a + 1, b)], times)))
    assert got < 1e-6
    # A message of the next move alone, with a zero stamp ("start now", as the server sent
    # it before): the controller drops the running move's last ~0.1 s and steps to its end.
    only_b = jtc.from_points(trajectory_points(b), JOINT, stamp_ns=0)
    times, desired, ctl = follow([msgs[0], (stamp(due), only_b)], DEFAULT,
                                 [delay_ms * 1e6] * 2, from_desired)
    assert np.max(np.abs(desired - reference([(MOVE_AT, a), (last_a + 1, b)], times))) > 9e-3


@pytest.mark.parametrize('from_desired', [False, True])
@pytest.mark.parametrize('fraction', [0.05, 0.3, 0.6, 0.9])
def test_a_stop_replaces_the_running_move_without_a_seam(from_desired, fraction):
    # The stop acts from the first sample not sent yet (a window ahead of the one due); its
    # message begins at the sample due, with the part of the move before the stop.
    from ascurve_ros.core.planning import plan_goal_stop
    a = MOVES[0][1]
    schedule = Schedule(a.start, RATE_HZ)
    schedule.place(a, MOVE_AT)
    first_msg = trajectory_message(schedule, MOVE_AT - WINDOW)
    due = MOVE_AT + int(fraction * a.duration * RATE_HZ)
    k_stop = due + WINDOW - MOVE_AT
    stopped = plan_goal_stop(SETTINGS, a, k_stop / RATE_HZ).stopped
    schedule.replace_last(stopped)
    msgs = [(stamp(MOVE_AT - WINDOW), first_msg), (stamp(due), trajectory_message(schedule, due))]
    times, desired, ctl = follow(msgs, DEFAULT, [3e6, 3e6], from_desired)
    assert ctl.rejections == []
    assert np.max(np.abs(desired - reference([(MOVE_AT, stopped)], times))) < 1e-6
