"""
The setpoint stream as windows of upcoming samples: the sender's grid, the receiver's playback.

A ``setpoint`` message carries the samples ``n .. n + k`` of the server's sample grid (sample
``n`` at ``t0 + n / rate_hz``): its stamp is sample ``n``'s time and each point's offset is
its time after that, exactly (integer nanoseconds), as MoveIt Servo streams to a
joint_trajectory_controller.  The sender sends each window when its first sample is due, a few
times per window length, so consecutive windows overlap; a sample's value never changes once
sent.  One point per message is the special case ``k = 0``.

The receiver (:class:`Playback`) keeps the samples that have not been played and plays each
exactly once, in order, when its time has come.  "Its time" is judged on the receiver's own
steady clock: every window's first sample is due when it is sent, so
``stamp - arrival`` of the earliest arriving window maps stamps to the local clock (the
smallest transport delay seen); a late message plays its overdue samples at once.  A transport
stall shorter than the window's lead therefore costs nothing: the samples are already there.
:class:`SilenceCheck` tells the receiver's periodic check of the stream when its own hold-up
is no stop.  Pure Python, no rclpy.
"""

import bisect
import math

from ascurve_ros.core.validation import AscurveValueError
import numpy as np


class SampleGrid:
    """
    The server's sample grid: sample ``n`` at ``t0_ns + round(n * 1e9 / rate_hz)``.

    Parameters
    ----------
    t0_ns : int
        Time of sample 0 [ns].
    rate_hz : float
        Samples per second.

    """

    def __init__(self, t0_ns, rate_hz):
        if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0):
            raise AscurveValueError('rate_hz must be finite and > 0, got %r' % (rate_hz,))
        self.t0_ns = int(t0_ns)
        self.rate_hz = float(rate_hz)

    def stamp_ns(self, index):
        """Return the time of sample ``index`` [ns]."""
        return self.t0_ns + int(round(index * 1e9 / self.rate_hz))

    def offsets_ns(self, first, count):
        """Return the times of samples ``first .. first + count - 1`` after sample ``first``."""
        base = self.stamp_ns(first)
        return [self.stamp_ns(first + k) - base for k in range(count)]


class Schedule:
    """
    What the stream sends for each grid sample: holds and the moves placed on the grid.

    A sample's value is a function of its index alone, so a sample sent again in a later,
    overlapping window is sent with the same value.  A move's ``k``-th sample is the profile at
    ``k / rate_hz``, from ``k = 0`` (the start at rest) to ``last_k = ceil(duration * rate_hz)``
    (the target at rest); before a move the stage holds the position it started from, after it
    the target.

    Parameters
    ----------
    position : float or array_like
        Position held before the first move [m]; one per joint for moves of several joints
        (``SyncMove``), whose samples then have one value per joint.
    rate_hz : float
        Samples per second.

    """

    def __init__(self, position, rate_hz):
        self.rate_hz = float(rate_hz)
        self.hold = float(position) if np.ndim(position) == 0 else np.array(position, float)
        self.moves = []  # (first_index, last_index, profile), in grid order

    @staticmethod
    def last_k(profile, rate_hz):
        """Return the index of a move's last sample (the target at rest) from its first."""
        return int(math.ceil(profile.duration * rate_hz - 1e-9))

    def place(self, profile, first_index):
        """
        Put a move on the grid from sample ``first_index`` on.

        Parameters
        ----------
        profile : MoveProfile
            The move (any object with ``start``, ``target``, ``duration`` and
            ``sample(t) -> (p, v, a, j)``).
        first_index : int
            Its first sample; after the last placed move's last sample.

        Returns
        -------
        int
            Index of its last sample.

        Raises
        ------
        AscurveValueError
            When it would overlap the move before it.

        """
        first_index = int(first_index)
        if self.moves and first_index <= self.moves[-1][1]:
            raise AscurveValueError('a move placed at sample %d overlaps the one ending at %d'
                                    % (first_index, self.moves[-1][1]))
        last = first_index + self.last_k(profile, self.rate_hz)
        self.moves.append((first_index, last, profile))
        return last

    def replace_last(self, profile):
        """
        Give the last placed move a new profile from the same first sample (a stop).

        The new profile must equal the old one on the samples already sent (a stop from the
        first sample not sent yet does); returns the index of its last sample.

        Parameters
        ----------
        profile : MoveProfile
            The move's new profile.

        Returns
        -------
        int
            Index of its last sample.

        """
        first, _, _ = self.moves[-1]
        last = first + self.last_k(profile, self.rate_hz)
        self.moves[-1] = (first, last, profile)
        return last

    def samples(self, first, last):
        """
        Return the positions, velocities and accelerations of samples ``first .. last``.

        Parameters
        ----------
        first, last : int
            Grid indices (inclusive).

        Returns
        -------
        tuple of numpy.ndarray
            ``(p, v, a)``.

        """
        return self.at(np.arange(int(first), int(last) + 1))

    def at(self, indices):
        """
        Return the positions, velocities and accelerations of any grid samples.

        Parameters
        ----------
        indices : array_like of int
            Grid indices.

        Returns
        -------
        tuple of numpy.ndarray
            ``(p, v, a)``, in the order of ``indices``.

        """
        n = np.asarray(indices, dtype=np.int64)
        shape = n.shape + np.shape(self.hold)
        p = np.full(shape, self.hold)
        v = np.zeros(shape)
        a = np.zeros(shape)
        for start, end, profile in self.moves:
            p[n > end] = profile.target
            inside = (n >= start) & (n <= end)
            if inside.any():
                k = n[inside] - start
                pk, vk, ak, _ = profile.sample(k / self.rate_hz)
                p[inside], v[inside], a[inside] = pk, vk, ak
                # The last sample is the target at rest, exactly.
                at_end = n == end
                p[at_end], v[at_end], a[at_end] = profile.target, 0.0, 0.0
        return p, v, a

    def forget_before(self, index):
        """Drop the moves that ended before sample ``index`` (no window reaches them)."""
        while self.moves and self.moves[0][1] < index:
            self.hold = self.moves.pop(0)[2].target


def check_window(offsets_ns, positions, velocities, accelerations):
    """
    Return why a window of samples is malformed, or None.

    Parameters
    ----------
    offsets_ns : sequence of int
        Each sample's time after the window's stamp [ns].
    positions, velocities, accelerations : sequence of float
        The samples (one value each).

    Returns
    -------
    str or None
        The reason, naming the bad value.

    """
    n = len(offsets_ns)
    if n == 0:
        return 'no trajectory points'
    if not len(positions) == len(velocities) == len(accelerations) == n:
        return ('%d points but %d positions, %d velocities, %d accelerations'
                % (n, len(positions), len(velocities), len(accelerations)))
    if offsets_ns[0] < 0:
        return 'the first point is %d ns before the stamp' % offsets_ns[0]
    for k in range(1, n):
        if offsets_ns[k] <= offsets_ns[k - 1]:
            return ('time_from_start of point %d (%d ns) is not after point %d (%d ns)'
                    % (k, offsets_ns[k], k - 1, offsets_ns[k - 1]))
    for name, values in (('position', positions), ('velocity', velocities),
                         ('acceleration', accelerations)):
        for k, x in enumerate(values):
            # One value per point, or one per joint (a tuple) for several joints.
            if not all(math.isfinite(y) for y in (x if isinstance(x, tuple) else (x,))):
                return 'non-finite %s %r at point %d' % (name, x, k)
    return None


#: How far ahead of the sample due now a window may start [ns]: a sender sends each window
#: when its first sample is due, so a stamp much later than that is a wrong clock or a stray
#: message, and taking it would leave every later (correct) window "not after" it.
MAX_AHEAD_NS = 1_000_000_000

#: Played samples kept to compare a repeated copy with [samples].
PLAYED_HISTORY = 256


class Playback:
    """
    Samples received ahead of their time, each played once, in order, when it is due.

    A newer window stands for its own span: the pending samples it carries again are replaced
    by its values (as joint_trajectory_controller replaces a trajectory), played ones are
    never changed.  A copy whose value differs from the one received before is counted in
    :attr:`changed` (the server never sends one: a sample's value is fixed once sent).

    Attributes
    ----------
    last_played_ns : int or None
        Stamp of the last sample played.
    windows, samples_received, repeated : int
        Windows accepted; new samples taken from them; samples already received or played
        that arrived again (the overlap of consecutive windows).
    changed, changed_played : int
        Samples that arrived again with another value; of those, the ones already played
        (kept as played).
    last_changed : tuple
        ``(changed, changed_played)`` of the last accepted window.
    late_ns : int
        How late the last played sample was, on the receiver's clock [ns] (0 when on time).
    max_late_ns : int
        The largest ``late_ns`` since :meth:`reset_max_late`.

    """

    def __init__(self):
        self.stamps = []
        self.values = []
        self.last_played_ns = None
        self.last_first_ns = None
        self.anchor_ns = None
        self.windows = 0
        self.samples_received = 0
        self.repeated = 0
        self.late_ns = 0
        self.max_late_ns = 0
        self.changed = 0
        self.changed_played = 0
        self.last_changed = (0, 0)
        self._played_stamps = []
        self._played_values = []

    def add(self, stamp_ns, offsets_ns, positions, velocities, accelerations, now_ns):
        """
        Take a window of samples.

        Parameters
        ----------
        stamp_ns : int
            The window's stamp: its first sample's time [ns].
        offsets_ns : sequence of int
            Each sample's time after ``stamp_ns``.
        positions, velocities, accelerations : sequence of float
            The samples.
        now_ns : int
            Arrival time on the receiver's steady clock [ns].

        Returns
        -------
        str or None
            Why the window was refused (malformed, not after the previous one, or starting
            more than :data:`MAX_AHEAD_NS` after the sample due now), or None.

        """
        problem = check_window(offsets_ns, positions, velocities, accelerations)
        if problem:
            return problem
        stamp_ns = int(stamp_ns)
        if self.last_first_ns is not None and stamp_ns <= self.last_first_ns:
            return ('stamp %d ns is not after the previous one (%d ns)'
                    % (stamp_ns, self.last_first_ns))
        due = self.due_ns(now_ns)
        if due is not None and stamp_ns - due > MAX_AHEAD_NS:
            return ('stamp %d ns is %.3f s ahead of the sample due now (limit %g s)'
                    % (stamp_ns, (stamp_ns - due) * 1e-9, MAX_AHEAD_NS * 1e-9))
        self.last_first_ns = stamp_ns
        self.windows += 1
        anchor = stamp_ns - int(now_ns)
        if self.anchor_ns is None or anchor > self.anchor_ns:
            self.anchor_ns = anchor
        stamps = [stamp_ns + int(o) for o in offsets_ns]
        values = list(zip(positions, velocities, accelerations))
        after = self.last_played_ns
        k0 = 0 if after is None else bisect.bisect_right(stamps, after)
        self.repeated += k0
        played_changed = 0
        if k0:
            h = bisect.bisect_left(self._played_stamps, stamps[0])
            played_changed = self._count_changed(stamps[:k0], values[:k0],
                                                 self._played_stamps[h:],
                                                 self._played_values[h:])
        if k0 == len(stamps):
            self._note_changed(played_changed, played_changed)
            return None
        # The newer window stands for its own time span; what was pending before it stays.
        cut = bisect.bisect_left(self.stamps, stamps[k0])
        pending_changed = self._count_changed(stamps[k0:], values[k0:], self.stamps[cut:],
                                              self.values[cut:])
        self._note_changed(played_changed + pending_changed, played_changed)
        self.repeated += len(self.stamps) - cut
        new = len(stamps) - k0 - (len(self.stamps) - cut)
        self.samples_received += max(new, 0)
        del self.stamps[cut:]
        del self.values[cut:]
        self.stamps.extend(stamps[k0:])
        self.values.extend(values[k0:])
        return None

    @staticmethod
    def _count_changed(stamps, values, old_stamps, old_values):
        """Count the samples of ``stamps`` whose value differs from their copy in ``old``."""
        if not stamps or not old_stamps:
            return 0
        old = dict(zip(old_stamps, old_values))
        return sum(1 for s, v in zip(stamps, values) if s in old and tuple(old[s]) != v)

    def _note_changed(self, changed, played):
        self.changed += changed
        self.changed_played += played
        self.last_changed = (changed, played)

    def due_ns(self, now_ns):
        """Return the stamp whose time has come at ``now_ns`` (None before any window)."""
        return None if self.anchor_ns is None else int(now_ns) + self.anchor_ns

    def take_due(self, now_ns):
        """
        Remove and return the samples whose time has come, in order.

        Parameters
        ----------
        now_ns : int
            The receiver's steady clock [ns].

        Returns
        -------
        list of tuple
            ``(stamp_ns, position, velocity, acceleration)`` per sample.

        """
        due = self.due_ns(now_ns)
        if due is None or not self.stamps or self.stamps[0] > due:
            return []
        k = bisect.bisect_right(self.stamps, due)
        out = [(s,) + tuple(v) for s, v in zip(self.stamps[:k], self.values[:k])]
        del self.stamps[:k]
        del self.values[:k]
        self.last_played_ns = out[-1][0]
        self._played_stamps.extend(o[0] for o in out)
        self._played_values.extend(tuple(o[1:]) for o in out)
        if len(self._played_stamps) > 2 * PLAYED_HISTORY:
            del self._played_stamps[:-PLAYED_HISTORY]
            del self._played_values[:-PLAYED_HISTORY]
        self.late_ns = max(0, due - out[0][0])
        self.max_late_ns = max(self.max_late_ns, self.late_ns)
        return out

    def pending(self):
        """Return how many received samples wait for their time."""
        return len(self.stamps)

    def lead_ns(self, now_ns):
        """
        Return how far ahead of their time the received samples reach [ns].

        Parameters
        ----------
        now_ns : int
            The receiver's steady clock [ns].

        Returns
        -------
        int or None
            The last pending (or played) stamp minus the stamp due now; negative when the
            stream is behind (nothing left to play); None before any window.

        """
        due = self.due_ns(now_ns)
        if due is None:
            return None
        last = self.stamps[-1] if self.stamps else self.last_played_ns
        return None if last is None else last - due

    def reset_max_late(self):
        """Start a new period for :attr:`max_late_ns`."""
        self.max_late_ns = 0


#: A check more than this many of its periods after the one before: the node was held up.
HELD_UP_PERIODS = 2


class SilenceCheck:
    """
    Up to when a periodic check of a stream may judge the stream's silence.

    After a node was held up (a long callback of its own, no CPU), rclpy's single-threaded
    executor runs a timer that fell due meanwhile before the messages that came meanwhile:
    judged at that instant, a live stream looks stopped.  So a check that comes more than
    ``limit`` after the one before judges the silence only up to that one before (the messages
    that came before it have been taken by now), ``limit`` being the smaller of
    :data:`HELD_UP_PERIODS` periods and half the timeout.  A hold-up up to ``limit`` adds at
    most half the timeout to the silence judged, and a stream that has stopped is still told,
    at most one check later.

    Parameters
    ----------
    period : float
        The check's period, in the unit of the instants (s or ns).

    Attributes
    ----------
    hold_ups : int
        Checks more than :data:`HELD_UP_PERIODS` periods after the one before (the first
        check, with none before it, is never one).

    Examples
    --------
    >>> check = SilenceCheck(period=1.0)
    >>> [check.since(t, timeout=10.0) for t in (0.0, 1.0, 2.5, 6.0)]
    [0.0, 1.0, 2.5, 2.5]
    >>> check.hold_ups
    1

    """

    def __init__(self, period):
        self.period = period
        self.last = None
        self.hold_ups = 0

    def since(self, now, timeout):
        """Return up to when the check at ``now`` may judge a silence (``now`` or before)."""
        before, self.last = self.last, now
        if before is None:
            return now
        gap, late = now - before, HELD_UP_PERIODS * self.period
        if gap > late:
            self.hold_ups += 1
        return before if gap > min(late, 0.5 * timeout) else now


def flatten_windows(windows):
    """
    Turn a recorded stream of windows (or single points) into one value per sample.

    Parameters
    ----------
    windows : sequence of tuple
        ``(stamp_ns, offsets_ns, positions, velocities, accelerations)`` per message, in
        arrival order (as ``messages.window_of`` returns them).

    Returns
    -------
    dict
        ``stamp_ns`` (sorted, unique), ``p``, ``v``, ``a`` (numpy arrays), ``copies`` (how
        many messages carried each sample) and ``first_message`` (the index of the message
        that carried it first).

    Raises
    ------
    AscurveValueError
        When two messages carry different values for one sample (naming it).

    """
    seen = {}
    for m, (stamp, offsets, p, v, a) in enumerate(windows):
        for k, off in enumerate(offsets):
            s = int(stamp) + int(off)
            value = (p[k], v[k], a[k])
            if s in seen:
                if seen[s][0] != value:
                    raise AscurveValueError('sample at %d ns sent as %r, then as %r (message %d)'
                                            % (s, seen[s][0], value, m))
                seen[s][2] += 1
            else:
                seen[s] = [value, m, 1]
    stamps = np.array(sorted(seen), dtype=np.int64)
    values = np.array([seen[s][0] for s in stamps], dtype=float).reshape(-1, 3)
    return {'stamp_ns': stamps, 'p': values[:, 0], 'v': values[:, 1], 'a': values[:, 2],
            'copies': np.array([seen[s][2] for s in stamps], dtype=int),
            'first_message': np.array([seen[s][1] for s in stamps], dtype=int)}
