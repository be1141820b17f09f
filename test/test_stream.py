"""The windowed setpoint stream: exact grid offsets, each sample played once at its time."""

from ascurve_ros.core.stream import check_window, Playback, SampleGrid
from ascurve_ros.core.validation import AscurveValueError
from hypothesis import given, settings, strategies as st
import pytest

MS = 1_000_000


def window(grid, first, count, value=lambda n: float(n)):
    """Return ``(stamp, offsets, p, v, a)`` of grid samples ``first .. first + count - 1``."""
    offsets = grid.offsets_ns(first, count)
    p = [value(first + k) for k in range(count)]
    return grid.stamp_ns(first), offsets, p, [0.0] * count, [0.0] * count


def test_grid_offsets_are_exact_stamp_differences():
    grid = SampleGrid(10**15 + 7, 333.0)
    for first in (0, 1, 332, 333, 10**6 + 5):
        offsets = grid.offsets_ns(first, 40)
        assert offsets[0] == 0
        assert [grid.stamp_ns(first) + o for o in offsets] == [
            grid.stamp_ns(first + k) for k in range(40)]
    with pytest.raises(AscurveValueError, match='rate_hz must be finite and > 0, got 0'):
        SampleGrid(0, 0)


@pytest.mark.parametrize('args, reason', [
    (([], [], [], []), 'no trajectory points'),
    (([0, 1], [0.0], [0.0, 0.0], [0.0, 0.0]), '2 points but 1 positions'),
    (([-1], [0.0], [0.0], [0.0]), 'the first point is -1 ns before the stamp'),
    (([0, 5, 5], [0.0] * 3, [0.0] * 3, [0.0] * 3),
     'time_from_start of point 2 \\(5 ns\\) is not after point 1 \\(5 ns\\)'),
    (([0, 5], [0.0, float('nan')], [0.0] * 2, [0.0] * 2), 'non-finite position nan at point 1'),
    (([0], [0.0], [float('inf')], [0.0]), 'non-finite velocity inf at point 0'),
])
def test_malformed_windows_are_named(args, reason):
    import re
    assert re.search(reason, check_window(*args))
    play = Playback()
    assert re.search(reason, play.add(10**9, *args, now_ns=0))
    assert play.windows == 0 and play.pending() == 0


def test_one_point_messages_play_on_arrival():
    grid = SampleGrid(5 * 10**9, 333.0)
    play = Playback()
    played = []
    for n in range(10):
        now = 77 * MS + n * 3 * MS + (n % 3) * MS  # jitter in arrival
        assert play.add(*window(grid, n, 1), now_ns=now) is None
        played += play.take_due(now)
    assert [s for s, *_ in played] == [grid.stamp_ns(n) for n in range(10)]
    assert play.pending() == 0 and play.samples_received == 10 and play.repeated == 0


def test_overlapping_windows_play_every_sample_once_at_its_time():
    grid = SampleGrid(0, 333.0)
    play = Playback()
    played = []
    # Windows of 34 samples (0.1 s) starting at the due sample, every 10 samples; arrival 1 ms
    # after the window's first sample is due; the player looks every 3.3 samples.
    sends = {n: grid.stamp_ns(n) + MS for n in range(0, 300, 10)}
    clock = 0
    while clock < grid.stamp_ns(300):
        for n, at in list(sends.items()):
            if at <= clock:
                assert play.add(*window(grid, n, 34), now_ns=at) is None
                del sends[n]
        got = play.take_due(clock)
        for stamp, *_ in got:
            # Played no earlier than its time (on the receiver's clock) and at most one look late.
            assert stamp + MS <= clock + 1 and clock - (stamp + MS) < 10 * MS
        played += got
        clock += 10 * MS
    stamps = [s for s, *_ in played]
    assert stamps == [grid.stamp_ns(n) for n in range(len(stamps))]
    assert len(stamps) >= 290
    assert [p for _, p, _, _ in played] == [float(n) for n in range(len(stamps))]
    assert play.repeated > 0


def test_a_stall_shorter_than_the_lead_costs_nothing_and_a_longer_one_plays_late_in_order():
    grid = SampleGrid(0, 333.0)
    play = Playback()
    assert play.add(*window(grid, 0, 34), now_ns=0) is None
    # 60 ms without a message, the player looking every 10 ms: the samples were already there.
    took = [len(play.take_due(t * MS)) for t in range(0, 70, 10)]
    assert sum(took) == 20 and play.max_late_ns < 10 * MS
    # A stall well past the lead: the samples run out, then arrive late and play at once.
    assert len(play.take_due(200 * MS)) == 14
    assert play.lead_ns(200 * MS) < 0
    assert play.add(*window(grid, 34, 40), now_ns=250 * MS) is None
    late = play.take_due(250 * MS)
    assert [s for s, *_ in late] == [grid.stamp_ns(n) for n in range(34, 34 + len(late))]
    assert play.max_late_ns > 100 * MS


def test_out_of_order_and_repeated_windows_are_refused_without_changing_anything():
    grid = SampleGrid(0, 333.0)
    play = Playback()
    assert play.add(*window(grid, 10, 5), now_ns=0) is None
    assert 'is not after the previous one' in play.add(*window(grid, 10, 5), now_ns=1)
    assert 'is not after the previous one' in play.add(*window(grid, 3, 5), now_ns=2)
    assert play.windows == 1 and play.pending() == 5


def test_a_newer_window_stands_for_its_span_and_played_samples_never_change():
    grid = SampleGrid(0, 333.0)
    play = Playback()
    assert play.add(*window(grid, 0, 10, lambda n: 1.0), now_ns=0) is None
    first = play.take_due(grid.stamp_ns(3))
    assert len(first) == 4
    assert play.add(*window(grid, 2, 10, lambda n: 2.0), now_ns=grid.stamp_ns(2)) is None
    rest = play.take_due(grid.stamp_ns(20))
    assert [s for s, *_ in rest] == [grid.stamp_ns(n) for n in range(4, 12)]
    assert {p for _, p, _, _ in rest} == {2.0}
    # Counted: samples 2, 3 (played, kept as played) and 4..9 (pending, replaced).
    assert (play.changed, play.changed_played, play.last_changed) == (8, 2, (8, 2))
    # An overlap with the same values changes nothing.
    assert play.add(*window(grid, 12, 10, lambda n: 2.0), now_ns=grid.stamp_ns(12)) is None
    assert play.add(*window(grid, 14, 10, lambda n: 2.0), now_ns=grid.stamp_ns(14)) is None
    assert play.last_changed == (0, 0) and play.changed == 8


def test_a_window_far_ahead_of_the_due_sample_is_refused_and_the_stream_goes_on():
    from ascurve_ros.core.stream import MAX_AHEAD_NS
    grid = SampleGrid(0, 333.0)
    play = Playback()
    assert play.add(*window(grid, 0, 34), now_ns=0) is None
    stray = window(grid, 10 * 3600 * 333, 34)  # an hour ahead: a wrong clock
    assert 's ahead of the sample due now (limit 1 s)' in play.add(*stray, now_ns=MS)
    # Just inside the limit is taken (a sender may start a window a little ahead).
    near = grid.stamp_ns(5) + MAX_AHEAD_NS - MS
    assert play.add(near, [0], [0.0], [0.0], [0.0], now_ns=grid.stamp_ns(5)) is None
    play2 = Playback()
    assert play2.add(*window(grid, 0, 34), now_ns=0) is None
    assert play2.add(*stray, now_ns=MS) is not None
    assert play2.add(*window(grid, 10, 34), now_ns=grid.stamp_ns(10)) is None
    played = play2.take_due(grid.stamp_ns(43))
    assert [s for s, *_ in played] == [grid.stamp_ns(n) for n in range(44)]


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.integers(1, 50),
       st.lists(st.tuples(st.integers(1, 30), st.integers(0, 40)), min_size=1, max_size=40))
def test_windows_of_one_length_play_every_sent_sample_once_in_order(length, sends):
    """The server's pattern, any spacing (also gaps) and any delay: every sample once."""
    grid = SampleGrid(10**12, 333.0)
    play = Playback()
    first, clock, played, sent = 0, 0, [], set()
    for step, delay in sends:
        first += step
        clock = max(clock, grid.stamp_ns(first) - grid.t0_ns + delay * MS)
        assert play.add(*window(grid, first, length), now_ns=clock) is None
        sent.update(range(first, first + length))
        played += play.take_due(clock)
    played += play.take_due(clock + 10**10)
    assert [s for s, *_ in played] == [grid.stamp_ns(n) for n in sorted(sent)]
    assert all(p == float(round((s - grid.t0_ns) * 333.0 / 1e9)) for s, p, _, _ in played)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.lists(st.tuples(st.integers(1, 30), st.integers(1, 50), st.integers(0, 40)),
                min_size=1, max_size=40))
def test_windows_of_any_length_never_play_a_sample_twice_or_out_of_order(sends):
    """A shorter window replaces what was pending after its start; the last one plays whole."""
    grid = SampleGrid(10**12, 333.0)
    play = Playback()
    first, clock, played = 0, 0, []
    for step, length, delay in sends:
        first += step
        clock = max(clock, grid.stamp_ns(first) - grid.t0_ns + delay * MS)
        assert play.add(*window(grid, first, length), now_ns=clock) is None
        played += play.take_due(clock)
    played += play.take_due(clock + 10**10)
    stamps = [s for s, *_ in played]
    assert stamps == sorted(set(stamps))
    assert stamps[-1] == grid.stamp_ns(first + length - 1)


def test_schedule_samples_are_a_function_of_the_index_alone():
    from ascurve_ros.core.profile import plan_move
    from ascurve_ros.core.stream import Schedule
    import numpy as np
    rate = 333.0
    sched = Schedule(0.0, rate)
    m1 = plan_move(0.0, 0.27, vmax=0.14, amax=1.4, beta=0.5, gamma=1.26)
    last1 = sched.place(m1, 50)
    assert last1 == 50 + Schedule.last_k(m1, rate) == 50 + int(np.ceil(m1.duration * rate))
    with pytest.raises(AscurveValueError, match='overlaps the one ending at %d' % last1):
        sched.place(m1, last1)
    m2 = plan_move(0.27, 0.1, vmax=0.14, amax=1.4, beta=0.5, gamma=1.0)
    last2 = sched.place(m2, last1 + 40)
    p, v, a = sched.samples(0, last2 + 10)
    k = np.arange(0, last1 - 50 + 1)
    want = m1.sample(k / rate)
    np.testing.assert_array_equal(p[:50], 0.0)
    np.testing.assert_array_equal(p[50:last1], want[0][:-1])
    np.testing.assert_array_equal(v[50:last1], want[1][:-1])
    assert (p[last1], v[last1], a[last1]) == (0.27, 0.0, 0.0)
    np.testing.assert_array_equal(p[last1:last1 + 41], 0.27)
    assert (p[last2], v[last2], a[last2]) == (0.1, 0.0, 0.0)
    # Any sub-window gives the same values, and forgetting a finished move changes nothing
    # for the samples after it.
    for first in (0, 49, 50, 300, last1, last2 - 23):
        sub = sched.samples(first, first + 33)
        for got, full in zip(sub, (p, v, a)):
            np.testing.assert_array_equal(got, full[first:first + 34])
    sched.forget_before(last1 + 1)
    assert len(sched.moves) == 1 and sched.hold == 0.27
    for got, full in zip(sched.samples(last1 + 1, last2 + 10), (p, v, a)):
        np.testing.assert_array_equal(got, full[last1 + 1:])
