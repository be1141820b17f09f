"""The parameter table's cross-checks (pure: no ROS)."""

from ascurve_ros.params import defaults, validate


def test_limits_can_be_narrowed_around_a_stage_that_has_moved():
    values = dict(defaults('profile_server'), position_min=0.2)   # initial_position 0.0
    # At start-up the read-only initial position must lie inside the limits ...
    assert any('initial_position must be in' in e for e in validate('profile_server', values))
    # ... but a later change of the limits is judged against where the stage is (by the
    # server), not against where it started.
    assert validate('profile_server', values, changed=['position_min']) == []
    bad = dict(values, position_max=0.1)
    assert validate('profile_server', bad, changed=['position_max']) == [
        'position_min must be < position_max, got 0.2 >= 0.1']
