"""The rule by which the servo and the monitor tell their own hold-ups from a stopped stream."""

from ascurve_ros.core.stream import HELD_UP_PERIODS, SilenceCheck


def test_a_check_on_time_judges_up_to_now_and_a_late_one_up_to_the_check_before():
    check = SilenceCheck(period=1.0)
    assert check.since(10.0, timeout=10.0) == 10.0  # the first: none before it
    assert check.since(11.0, timeout=10.0) == 11.0
    assert check.since(11.0 + HELD_UP_PERIODS, timeout=10.0) == 11.0 + HELD_UP_PERIODS
    assert check.since(13.5 + HELD_UP_PERIODS, timeout=10.0) == 11.0 + HELD_UP_PERIODS
    assert check.hold_ups == 1


def test_a_timeout_shorter_than_the_period_judges_every_check_up_to_the_one_before():
    # Ticks 1 s apart, a timeout of 0.5: every tick judges back, none is counted as a hold-up.
    check = SilenceCheck(period=1.0)
    judged = [check.since(t, timeout=0.5) for t in range(6)]
    assert judged == [0, 0, 1, 2, 3, 4]
    assert check.hold_ups == 0


def test_a_hold_up_judged_up_to_now_adds_at_most_half_the_timeout():
    check = SilenceCheck(period=1.0)
    check.since(0.0, timeout=1.0)
    assert check.since(0.5, timeout=1.0) == 0.5
    assert check.since(1.0 + 1e-9, timeout=1.0) == 0.5


def test_repeated_hold_ups_still_move_the_judged_instant_on():
    # Every check late: a stop is told one check later, never hidden for good.
    check = SilenceCheck(period=1)
    judged = [check.since(t, timeout=100) for t in range(0, 50, 5)]
    assert judged == [0] + list(range(0, 45, 5))
    assert check.hold_ups == 9


def test_the_first_check_is_never_a_hold_up():
    check = SilenceCheck(period=1.0)
    assert check.since(1e18, timeout=0.0) == 1e18
    assert check.hold_ups == 0
