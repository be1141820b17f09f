"""The parameter table: defaults are the paper's setup, validation names the bad value."""

import re

from ascurve_ros import params
import pytest


def test_defaults_are_the_paper_setup():
    ps = params.defaults('profile_server')
    assert (ps['vmax'], ps['amax'], ps['natural_frequency_hz'], ps['damping_ratio']) == (
        0.14, 1.4, 15.87, 0.015)
    assert ps['rate_hz'] == 333.0 and ps['tuning'] == 'crater' and ps['profile'] == 'ascurve'
    assert params.defaults('servo_sim')['natural_frequency_hz'] == 15.87
    assert params.defaults('vibration_monitor')['tolerance'] == 0.1


@pytest.mark.parametrize('node', sorted(params.PARAMETERS))
def test_every_default_passes_its_own_checks(node):
    assert params.validate(node, params.defaults(node)) == []
    for p in params.specs(node):
        assert p.kind in params.TYPES
        assert p.description.strip()
        if p.bounds is not None:
            assert p.bounds[0] < p.bounds[1]


@pytest.mark.parametrize('node,name,value,match', [
    ('profile_server', 'vmax', -1.0, r'vmax must be in \[0.0001, 100\], got -1.0'),
    ('profile_server', 'vmax', float('nan'), 'vmax must be finite'),
    ('profile_server', 'vmax', 'fast', 'vmax must be a double'),
    ('profile_server', 'beta', 1.5, r'beta must be in \[0, 1\], got 1.5'),
    ('profile_server', 'tuning', 'best', 'tuning must be one of crater, chasm, manual'),
    ('profile_server', 'profile', 'sine', 'profile must be one of ascurve, scurve, trapezoid'),
    ('profile_server', 'position_min', 0.6, 'position_min must be < position_max'),
    ('profile_server', 'position_max', -0.1, 'position_min must be < position_max'),
    ('servo_sim', 'tracking', 'magic', 'tracking must be one of ideal, servo'),
    ('vibration_monitor', 'settle_hold_s', 10.0, 'settle_hold_s must be <= observation_window'),
    ('vibration_monitor', 'tolerance', 0.0, 'tolerance must be in'),
])
def test_bad_values_are_named(node, name, value, match):
    values = dict(params.defaults(node), **{name: value})
    errors = params.validate(node, values, changed=[name])
    assert errors, 'accepted %s=%r' % (name, value)
    assert any(re.search(match, e) for e in errors), errors


def test_unknown_parameter_and_node():
    assert params.validate('servo_sim', {'nope': 1.0}) == ["servo_sim has no parameter 'nope'"]
    with pytest.raises(ValueError, match="unknown node 'x'"):
        params.specs('x')


def test_parameter_tables_list_every_parameter_once():
    text = params.parameter_tables()
    for node, table in params.PARAMETERS.items():
        assert '#### `%s`' % node in text
        section = params.parameter_tables(node)
        rows = [line for line in section.splitlines() if line.startswith('| `')]
        per_joint = [r for r in rows if r.startswith('| `<joint>.')]
        rows = [r for r in rows if r not in per_joint]
        assert [r.split('`')[1] for r in rows] == [p.name for p in table]
        assert [r.split('`')[1] for r in per_joint] == [
            '<joint>.' + p.name for p, _ in params.JOINT_PARAMETERS.get(node, [])]
    assert '| `rate_hz` | double | 333 | [1, 10000] |' in text
    assert 'Read-only.' in params.parameter_tables('profile_server')


def test_descriptor_carries_range_and_read_only():
    from ascurve_ros.nodes import runtime
    p = {q.name: q for q in params.specs('profile_server')}
    d = runtime.descriptor(p['rate_hz'])
    assert d.read_only and d.floating_point_range[0].from_value == 1.0
    assert runtime.descriptor(p['tuning']).additional_constraints.startswith('one of: crater')


@pytest.mark.parametrize('changes,want', [
    ({}, (0.5, 1.26, 'crater')),
    ({'tuning': 'chasm'}, (0.75, 1.26, 'chasm')),
    ({'tuning': 'chasm', 'chasm_beta': 0.6}, (0.6, 1.26, 'chasm')),
    ({'tuning': 'manual', 'beta': 0.3, 'gamma': 1.7}, (0.3, 1.7, 'manual')),
    ({'profile': 'scurve', 'beta': 0.4}, (0.4, 1.0, 'none')),
    ({'profile': 'trapezoid'}, (0.0, 1.0, 'none')),
])
def test_server_shape_from_parameters(changes, want):
    from ascurve_ros.core.planning import shape_for
    shape = shape_for(dict(params.defaults('profile_server'), **changes), 0.27)
    assert (shape.beta, round(shape.gamma, 2), shape.label) == want


def test_server_robust_tuning_uses_the_move_and_band():
    from ascurve_ros.core.planning import shape_for
    from ascurve_ros.core.tuning import MoveContext, tune
    values = dict(params.defaults('profile_server'), tuning='robust', frequency_band=0.05)
    shape = shape_for(values, -0.27)
    want = tune('robust', 15.87, 0.14, 1.4, context=MoveContext(
        distance=0.27, band=0.05, damping_ratio=0.015, jmax=None, tol=0.1))
    assert shape.label == 'robust' and (shape.beta, shape.gamma) == (want.beta, want.gamma)


def test_names_given_for_the_node_itself_are_those_judged(tmp_path):
    # A shared section (one file given to all nodes by ros2 launch) holds other nodes'
    # settings and is not judged; the node's own section and -p are.
    from ascurve_ros.nodes.runtime import named_for
    shared = tmp_path / 'shared.yaml'
    shared.write_text('/**:\n  ros__parameters:\n    vmax: 0.02\n'
                      '/**/servo_sim:\n  ros__parameters:\n    trackin: servo\n'
                      '/**/profile_server:\n  ros__parameters:\n    x:\n'
                      '      max_velocty: 0.1\n')
    args = ['exe', '--ros-args', '--params-file', str(shared), '-p', 'vmx:=1.0',
            '-p', 'servo_sim:damping:=0.1', '-p', 'profile_server:amx:=2.0', '-r', 'a:=b']
    assert named_for('profile_server', args) == {'x.max_velocty', 'vmx', 'amx'}
    assert named_for('servo_sim', args) == {'trackin', 'vmx', 'damping'}
    assert named_for('profile_server', ['exe', '-p', 'vmx:=1.0']) == set()  # not ROS args
