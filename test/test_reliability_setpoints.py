"""
Promise: a malformed or out-of-order setpoint message never crashes servo_sim, and is counted.

servo_sim runs alone; the test is the sender.  It streams windows of 34 samples every 10
samples (the server's default pattern: 0.1 s ahead every 30 ms) of a hold, a 0.05 m move and a
hold, each window starting at the sample due now (or, after a stall of the sender, at the first
sample not sent yet, so the good stream has no gap).  Between good windows it sends one of each
kind of bad message:

- a wrong joint name; a NaN position; a ``time_from_start`` that does not increase; a window
  stamped before samples already played; one stamped an hour ahead (a wrong clock); no points;
  positions shorter than ``joint_names``: each is refused, logged with its reason and counted in
  ``ignored_setpoints`` on /diagnostics (exactly seven);
- a window that overlaps the pending samples with other values, followed at once by a good
  window from the next sample: both are taken (the newer values stand for their span, as
  joint_trajectory_controller does), the change is logged and counted in ``changed_samples``.

Afterwards servo_sim is still running and has played the good stream exactly: one tip sample
per good sample, each once, in order, equal to an exact replay of the good samples through
``core.plant.BeamPlant``.

A second test sends one sample per message, stops for 0.5 s and goes on at the sample rate,
every sample then 0.5 s late: the stop is one setpoint timeout, the lateness is lag on
/diagnostics (no timeout or underrun per tick), and every sample is played exactly.
"""

import math
import re
import time

from ascurve_ros.core.plant import BeamPlant
from ascurve_ros.core.profile import plan_move
from ascurve_ros.core.stream import Schedule
from ascurve_ros.messages import tip_batch_of
from ascurve_ros.nodes.runtime import to_stamp, values_of
from ascurve_ros.nodes.servo_sim import DEFAULT_DT_NS
from builtin_interfaces.msg import Duration
from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import pytest
from reliability_util import CONFIG, RATE_HZ
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

WINDOW = 34
EVERY = 10
#: Samples of the good stream, and where its move starts.
TOTAL = 700
MOVE_AT = 150


def duration(ns):
    return Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class Sender:
    """The good stream on a grid from now, and the bad messages."""

    def __init__(self, pub):
        self.pub = pub
        self.t0 = time.time_ns()
        self.schedule = Schedule(0.0, RATE_HZ)
        self.schedule.place(plan_move(0.0, 0.05, vmax=0.14, amax=1.4, beta=0.5, gamma=1.26),
                            MOVE_AT)
        self.p, self.v, self.a = self.schedule.samples(0, TOTAL + WINDOW)
        self.sent_last = -1
        self.first = 0

    def stamp(self, n):
        return self.t0 + int(round(n * 1e9 / RATE_HZ))

    def message(self, first, count=WINDOW, stamp=None, joint='stage', p=None):
        p = self.p[first:first + count] if p is None else p
        msg = JointTrajectory(joint_names=[joint])
        msg.header.stamp = to_stamp(self.stamp(first) if stamp is None else stamp)
        msg.points = [JointTrajectoryPoint(
            positions=[float(p[k])], velocities=[float(self.v[first + k])],
            accelerations=[float(self.a[first + k])],
            time_from_start=duration(self.stamp(first + k) - self.stamp(first)))
            for k in range(count)]
        return msg

    def due(self):
        return int((time.time_ns() - self.t0) * RATE_HZ // 1_000_000_000)

    def good(self, first=None):
        first = min(self.due(), self.sent_last + 1) if first is None else first
        self.pub.publish(self.message(first))
        self.first = first
        self.sent_last = max(self.sent_last, first + WINDOW - 1)

    def bad(self):
        """Return ``(message, reason)`` of each refused kind, built from the last window."""
        f = self.first
        nan = self.message(f + 1)
        nan.points[5].positions = [math.nan]
        flat = self.message(f + 1)
        flat.points[3].time_from_start = flat.points[2].time_from_start
        empty = self.message(f + 1)
        empty.points = []
        short = self.message(f + 1)
        short.points[4].positions = []
        return [
            (self.message(f + 1, joint='elbow'), "do not include 'stage'"),
            (nan, 'non-finite position nan at point 5'),
            (flat, 'time_from_start of point 3'),
            (self.message(max(f - 30, 0)), 'is not after the previous one'),
            (self.message(f + 1, stamp=time.time_ns() + 3600 * 10**9),
             's ahead of the sample due now (limit 1 s)'),
            (empty, 'no trajectory points'),
            (short, 'point 4: arrays are shorter than joint_names'),
        ]

    def changed(self):
        """Send a window changing pending samples, then a good one from the next sample."""
        f = self.first
        p = np.array(self.p[f + 1:f + 1 + WINDOW])
        p[19:] += 1e-3  # samples f + 20 ... differ; they are due 60 ms after f
        self.pub.publish(self.message(f + 1, p=p))
        self.good(first=f + 2)


def replay(stamps, accelerations):
    """Tip acceleration of the exact plant driven by the samples (from rest)."""
    beam = BeamPlant(15.87, 0.015, DEFAULT_DT_NS * 1e-9)  # as servo_sim builds it
    beam.reset(0.0, 0.0, accelerations[0])
    out = [beam.tip_acc]
    for k in range(1, len(stamps)):
        out.append(beam.step(accelerations[k], dt=(stamps[k] - stamps[k - 1]) * 1e-9))
    return np.array(out)


def servo_reports(diag):
    """Return servo_sim's statuses on /diagnostics: ``(message, values)`` each."""
    return [(s.message, values_of(s)) for arr in diag.snapshot() for s in arr.status
            if s.name.endswith('/servo_sim')]


def servo_status(diag):
    """Return the values of servo_sim's statuses on /diagnostics."""
    return [values for _, values in servo_reports(diag)]


@pytest.mark.ros
def test_bad_setpoint_messages_are_counted_and_the_good_stream_plays_exactly(launch, probe):
    servo = launch('servo_sim', params_file=CONFIG, params={'diagnostics_period_s': 0.2})
    batches = probe.subscribe(JointTrajectory, 'tip_accel_batch', depth=100000)
    diag = probe.subscribe(DiagnosticArray, '/diagnostics')
    pub = probe.publisher(JointTrajectory, 'setpoint', depth=1000)
    probe.wait_for_subscribers(pub, timeout=20)
    probe.wait_until(lambda: probe.node.count_publishers('tip_accel_batch') >= 1, 20,
                     'servo_sim to publish tip_accel_batch')
    # Seeing the publisher does not mean its writer has matched this reader, and a batch sent
    # before is lost (volatile), failing the check from sample 0.  servo_sim's status arriving
    # on /diagnostics, whose reader was made after the batch reader, shows it has matched both.
    probe.wait_until(lambda: servo_status(diag), 20, 'a servo_sim status on /diagnostics')
    sender = Sender(pub)
    reasons = []
    windows = 0
    while sender.sent_last < TOTAL:
        sender.good()
        windows += 1
        if windows >= 8 and windows % 3 == 2 and len(reasons) < 7:
            msg, reason = sender.bad()[len(reasons)]
            pub.publish(msg)
            reasons.append(reason)
        elif windows == 40:
            sender.changed()
        # Pace the sender: the next window when its first sample is due.
        time.sleep(max(0.0, (sender.stamp(sender.first + EVERY) - time.time_ns()) * 1e-9))
    last = sender.stamp(sender.sent_last)

    def played_all():
        msgs = batches.snapshot()
        return bool(msgs) and tip_batch_of(msgs[-1])[-1][0] >= last
    probe.wait_until(played_all, 20, 'servo_sim to play the last sample sent')
    probe.wait_until(lambda: any(int(s['ignored_setpoints']) == 7
                                 and int(s['changed_samples']) >= 14
                                 for s in servo_status(diag)), 10,
                     lambda: 'servo_sim diagnostics counting 7 ignored setpoints, 14 changed '
                     'samples: %s' % servo_status(diag)[-1:])
    assert servo.running(), servo.describe()

    log = servo.log()
    ignored = [ln for ln in log.splitlines() if 'setpoint ignored: ' in ln]
    assert len(ignored) == 7, log
    for line, reason in zip(ignored, reasons):
        assert reason in line, (reason, line)
    assert re.search(r'setpoint window at \d+ ns changes \d+ samples received before', log), log
    status = servo_status(diag)[-1]
    assert int(status['ignored_setpoints']) == 7, status
    assert 'arrays are shorter' in status['last_ignored'], status

    tips = [t for m in batches.snapshot() for t in tip_batch_of(m)]
    stamps = np.array([s for s, _ in tips], dtype=np.int64)
    want = np.array([sender.stamp(n) for n in range(sender.sent_last + 1)], dtype=np.int64)
    np.testing.assert_array_equal(stamps, want, err_msg='tip samples missing, repeated or '
                                  'out of order')
    got = np.array([a for _, a in tips])
    sim = replay(want, sender.a[:sender.sent_last + 1])
    err = float(np.max(np.abs(got - sim)))
    assert err <= 1e-12, 'tip samples differ from the exact replay by %g m/s^2' % err
    assert float(np.max(np.abs(got))) > 0.1  # the move rang the beam


#: Late-stream test: one sample per message, a pause of PAUSE_S at sample PAUSE_AT, then the
#: stream goes on at its rate, every message PAUSE_S late, for LATE samples.
PAUSE_AT = 200
PAUSE_S = 0.5
LATE = 500


@pytest.mark.ros
def test_a_stream_that_stops_is_one_timeout_and_a_late_one_is_lag(launch, probe):
    """
    One sample per message; the sender stops for 0.5 s, then goes on at the sample rate.

    The stop is one setpoint timeout (logged once, counted once).  Afterwards every sample
    arrives 0.5 s after its time: that is lag (on /diagnostics), not a timeout per tick.  It
    used to be: servo_sim logged a timeout and a resumption on each of its 100 Hz ticks, and
    that logging kept it behind (seen in CI, where a point-mode stream fell 2 s behind).
    """
    servo = launch('servo_sim', params_file=CONFIG, params={'diagnostics_period_s': 0.2})
    batches = probe.subscribe(JointTrajectory, 'tip_accel_batch', depth=100000)
    diag = probe.subscribe(DiagnosticArray, '/diagnostics')
    pub = probe.publisher(JointTrajectory, 'setpoint', depth=1000)
    probe.wait_for_subscribers(pub, timeout=20)
    probe.wait_until(lambda: servo_status(diag), 20, 'a servo_sim status on /diagnostics')
    sender = Sender(pub)
    for n in range(PAUSE_AT + LATE):
        delay = PAUSE_S if n >= PAUSE_AT else 0.0
        time.sleep(max(0.0, (sender.stamp(n) - time.time_ns()) * 1e-9 + delay))
        pub.publish(sender.message(n, count=1))
    last = sender.stamp(PAUSE_AT + LATE - 1)

    def played_all():
        msgs = batches.snapshot()
        return bool(msgs) and tip_batch_of(msgs[-1])[-1][0] >= last
    probe.wait_until(played_all, 20, 'servo_sim to play the last sample sent')
    probe.wait_until(lambda: any(float(v['lag_s']) >= 0.8 * PAUSE_S
                                 for _, v in servo_reports(diag)), 10,
                     lambda: 'servo_sim diagnostics showing its lag: %s'
                     % [v['lag_s'] for _, v in servo_reports(diag)])
    # The end of the stream is a stop too: wait for a status in its timeout, every sample
    # played, and for the log to hold as many timeouts as that status counts.
    total = PAUSE_AT + LATE
    probe.wait_until(lambda: any('setpoint timeout' in m and int(v['samples']) == total
                                 for m, v in servo_reports(diag)), 10,
                     lambda: 'a servo_sim status in the timeout at the end: %s'
                     % servo_reports(diag)[-1:])

    def timeouts():
        return [ln for ln in servo.log().splitlines() if 'setpoint timeout:' in ln]
    probe.wait_until(lambda: len(timeouts()) == int(servo_reports(diag)[-1][1][
        'setpoint_timeouts']), 5, lambda: 'the log to hold the %s timeouts counted'
        % servo_reports(diag)[-1][1]['setpoint_timeouts'])
    assert servo.running(), servo.describe()
    lines = timeouts()
    # The pause and the end; a stall of this machine longer than the timeout (of the sender,
    # or of servo_sim) is one too.  Before, the late stream alone made about 150.
    assert 2 <= len(lines) <= 10, (len(lines), lines[:5])
    pause = 'holding %g m' % sender.p[PAUSE_AT - 1]
    assert any(pause in ln for ln in lines), (pause, lines)
    assert 'holding %g m' % sender.p[total - 1] in lines[-1], lines[-1]
    _, status = servo_reports(diag)[-1]
    assert int(status['stamp_gaps']) == 0 and int(status['ignored_setpoints']) == 0, status
    # Late samples, one per message, are no underrun on each 100 Hz tick either (counted so,
    # they were 157 here); a gap between arrivals longer than 1.5 samples still is one (23 in
    # a run beside a busy loop).
    ticks = LATE / RATE_HZ * 100.0
    assert int(status['underruns']) < ticks / 2, status
    tips = [t for m in batches.snapshot() for t in tip_batch_of(m)]
    stamps = np.array([s for s, _ in tips], dtype=np.int64)
    want = np.array([sender.stamp(n) for n in range(total)], dtype=np.int64)
    np.testing.assert_array_equal(stamps, want, err_msg='tip samples missing, repeated or '
                                  'out of order')
    got = np.array([a for _, a in tips])
    err = float(np.max(np.abs(got - replay(want, sender.a[:total]))))
    assert err <= 1e-12, 'tip samples differ from the exact replay by %g m/s^2' % err
    assert np.median([len(m.points) for m in batches.snapshot()]) >= 2
