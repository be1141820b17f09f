"""The parameter table's cross-checks (pure: no ROS)."""

from ascurve_ros.core.planning import plan_goal, plan_sync_goal, search_of
from ascurve_ros.params import defaults, joint_settings, shape_parameters, specs, validate
import pytest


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


def test_settings_read_once_are_refused_at_run_time_with_several_joints_only():
    xy = dict(defaults('profile_server'), joint_names=['x', 'y'])
    # At start-up they are the defaults of the <joint>.* parameters: fine.
    assert validate('profile_server', dict(xy, vmax=0.2)) == []
    assert validate('profile_server', dict(xy, vmax=0.2), changed=['vmax']) == [
        'vmax cannot change at run time on a node of several joints (x, y): it is only the '
        'default of x.max_velocity, y.max_velocity, read at start: set those in the parameter '
        'file']
    assert validate('profile_server', dict(xy, adapt_frequency=True),
                    changed=['adapt_frequency']) == [
        'adapt_frequency is for a single joint; this server has 2 (x, y)']
    # Turning adaptation off, and what is read per move, still change.
    for name, value in (('adapt_frequency', False), ('tuning', 'robust'),
                        ('frequency_band', 0.05), ('beta', 0.7)):
        assert validate('profile_server', dict(xy, **{name: value}), changed=[name]) == []
    # One joint: all of them change at run time as before.
    one = defaults('profile_server')
    for name, value in (('vmax', 0.2), ('adapt_frequency', True), ('natural_frequency_hz', 14.0)):
        assert validate('profile_server', dict(one, **{name: value}), changed=[name]) == []
    sim = dict(defaults('servo_sim'), joint_names=['x', 'y'])
    for name, value in (('natural_frequency_hz', 14.0), ('mode2_frequency_hz', 30.0),
                        ('tracking', 'servo'), ('servo_bandwidth_hz', 20.0)):
        errors = validate('servo_sim', dict(sim, **{name: value}), changed=[name])
        assert len(errors) == 1 and errors[0].startswith(
            '%s cannot change at run time on a node of several joints (x, y)' % name), errors
    assert validate('servo_sim', dict(defaults('servo_sim'), tracking='servo'),
                    changed=['tracking']) == []


def test_a_stall_limit_shorter_than_two_message_periods_is_refused():
    server = defaults('profile_server')   # window mode, send_period_s 0.03, stall 0.3 s
    assert validate('profile_server', dict(server, stall_timeout_s=0.06),
                    changed=['stall_timeout_s']) == []
    assert validate('profile_server', dict(server, stall_timeout_s=0.05),
                    changed=['stall_timeout_s']) == [
        'stall_timeout_s must be >= 2 setpoint message periods (send_period_s = 0.03 s in '
        'window mode): 0.06 s, got 0.05']
    # Point mode sends one message per sample: rate_hz sets the period.
    slow = dict(server, setpoint_mode='point', rate_hz=5.0)
    assert validate('profile_server', slow) == [
        'stall_timeout_s must be >= 2 setpoint message periods (1 / rate_hz = 0.2 s in point '
        'mode): 0.4 s, got 0.3']


def test_adaptation_on_a_server_of_several_joints_is_refused_at_start_too():
    xy = dict(defaults('profile_server'), joint_names=['x', 'y'], adapt_frequency=True)
    assert validate('profile_server', xy) == [
        'adapt_frequency is for a single joint; this server has 2 (x, y)']


class _Reads(dict):
    """A settings dict that remembers which names were read."""

    def __init__(self, values):
        super().__init__(values)
        self.read = set()

    def __getitem__(self, name):
        self.read.add(name)
        return super().__getitem__(name)

    def get(self, name, default=None):
        self.read.add(name)
        return super().get(name, default)


@pytest.mark.parametrize('changes', [
    {}, {'tuning': 'chasm'}, {'tuning': 'manual', 'gamma': 1.3},
    {'tuning': 'robust', 'jerk_max': 28.0}, {'profile': 'scurve'}, {'profile': 'trapezoid'},
    {'tuning': 'dual', 'mode2_frequency_hz': 12.5},
    {'tuning': 'robust', 'mode2_frequency_hz': 12.5},
    {'tuning': 'robust', 'robust_search': 'thorough'}])
def test_planning_reads_only_the_shape_parameters(changes):
    # The server reuses a plan made ahead when these are unchanged (profile_server._plan): a
    # parameter that planning reads must be among them, or fixed at start (read-only).
    allowed = set(shape_parameters('profile_server')) | {
        p.name for p in specs('profile_server') if p.read_only}
    settings = _Reads(dict(defaults('profile_server'), **changes))
    plan_goal(settings, 0.0, 0.27)
    assert settings.read and settings.read <= allowed, settings.read - allowed
    xy = _Reads(dict(defaults('profile_server'), joint_names=['x', 'y'], **changes))
    joints = list(joint_settings('profile_server', dict(xy)).values())
    # (Dual tuning of a synchronized move takes the two modes of one moving joint.)
    y = 0.0 if changes.get('tuning') == 'dual' else 0.1
    plan_sync_goal(xy, joints, [0.0, 0.0], [0.2, y])
    assert xy.read and xy.read <= allowed, xy.read - allowed


def test_robust_search_reaches_the_tuner_of_single_and_synchronized_moves():
    # A plant of the held-out references (seed 29, plant 30, rounded) on which the two
    # searches end apart (test_robust_reference.py).
    plant = dict(defaults('profile_server'), tuning='robust', natural_frequency_hz=4.939,
                 damping_ratio=0.0167, frequency_band=0.1828, vmax=4.065, amax=4.732,
                 jerk_max=15.01, settling_tolerance=0.0992, position_max=20.0)
    out = {}
    for search in ('fast', 'thorough'):
        settings = dict(plant, robust_search=search)
        single = plan_goal(settings, 0.0, 9.226).shape.tuning
        xy = dict(settings, joint_names=['x', 'y'])
        joints = list(joint_settings('profile_server', xy).values())
        sync = plan_sync_goal(xy, joints, [0.0, 0.0], [9.226, 0.0]).shape.tuning
        out[search] = single, sync
    for fast, thorough in zip(out['fast'], out['thorough']):
        assert (fast.search, thorough.search) == ('fast', 'thorough')
        assert thorough.worst_settled_at_s < 0.99 * fast.worst_settled_at_s
    assert validate('profile_server', dict(plant, robust_search='slow')) != []
    # auto: the server's policy, fast for a goal planned when due, thorough planned ahead.
    auto = dict(plant, robust_search='auto')
    assert validate('profile_server', auto) == []
    assert [search_of(auto), search_of(auto, ahead=True)] == ['fast', 'thorough']
    assert [search_of({}), search_of(dict(plant, robust_search='thorough'))] == [
        'fast', 'thorough']
    assert plan_goal(auto, 0.0, 9.226).shape.tuning == out['fast'][0]
