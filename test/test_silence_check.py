"""The rule by which the servo and the monitor tell their own hold-ups from a stopped stream."""

from ascurve_ros.nodes.runtime import SilenceCheck


def test_a_check_on_time_judges_up_to_now_and_a_late_one_up_to_the_check_before():
    check = SilenceCheck()
    assert check.since(10.0, held_up=2.0) == 10.0  # the first: none before it
    assert check.since(11.0, held_up=2.0) == 11.0
    assert check.since(13.0, held_up=2.0) == 13.0  # exactly the limit is on time
    assert check.since(15.5, held_up=2.0) == 13.0
    assert check.hold_ups == 1


def test_repeated_hold_ups_still_move_the_judged_instant_on():
    # Every check late: a stop is told one check later, never hidden for good.
    check = SilenceCheck()
    judged = [check.since(t, held_up=1) for t in range(0, 50, 5)]
    assert judged == [0] + list(range(0, 45, 5))
    assert check.hold_ups == 9


def test_the_first_check_is_never_a_hold_up():
    check = SilenceCheck()
    assert check.since(1e18, held_up=0) == 1e18
    assert check.hold_ups == 0
