"""
Starting and stopping the node executables: parameter files, bad start-up values, signals.

- ``--params-file`` with each file in ``config/`` sets every value it lists (read back over the
  ``get_parameters`` service; both files at once, in two namespaces of one domain).
- A node started with an invalid value (range, type, cross-check) or an unreadable parameter
  file prints one ``error:`` line saying why and exits non-zero.
- SIGTERM ends a node cleanly: exit code 0 and no traceback.
- The README's ros2_control wiring (``-p joint_name:=<joint>`` after the paper's file, the
  trajectory remapped to the controller) names that joint in what the server sends.
"""

from pathlib import Path
import signal

from ascurve_ros import params
import pytest
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory
import yaml

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = sorted((ROOT / 'config').glob('*.yaml'))
NODES = ('profile_server', 'servo_sim', 'vibration_monitor')


def file_values(path, node):
    data = yaml.safe_load(path.read_text())
    out = {}
    for key, value in data['/**/%s' % node]['ros__parameters'].items():
        if isinstance(value, dict):  # a joint's <joint>.<setting> values
            out.update({'%s.%s' % (key, k): v for k, v in value.items()})
        else:
            out[key] = value
    return out


@pytest.mark.ros
def test_params_files_set_every_value_they_list(launch, probe):
    assert [c.name for c in CONFIGS] == ['paper_setup.yaml', 'paper_setup_fn_error.yaml',
                                         'xy_stage.yaml']
    for i, cfg in enumerate(CONFIGS):
        for node in NODES:
            launch(node, params_file=cfg, extra=['-r', '__ns:=/cfg%d' % i])
    for i, cfg in enumerate(CONFIGS):
        for node in NODES:
            want = file_values(cfg, node)
            values = dict(params.defaults(node), **want)
            known = params.specs(node) + params.joint_specs(node, values)
            assert set(want) <= {p.name for p in known}, (cfg.name, node)
            got = probe.get_parameters('/cfg%d/%s' % (i, node), list(want), timeout=20)
            assert got == want, (cfg.name, node)
    assert file_values(CONFIGS[1], 'servo_sim')['natural_frequency_hz'] == 14.28
    assert file_values(CONFIGS[1], 'profile_server')['natural_frequency_hz'] == 15.87
    assert file_values(CONFIGS[2], 'servo_sim')['joint_names'] == ['x', 'y']
    assert file_values(CONFIGS[2], 'servo_sim')['y.natural_frequency_hz'] == 12.5


@pytest.mark.ros
@pytest.mark.parametrize('node,text,why', [
    # Out of the descriptor's range and of the wrong type: said as every later set is.
    ('profile_server', 'vmax: -1.0', 'cannot start: vmax must be in [0.0001, 100], got -1.0'),
    ('profile_server', 'vmax: 1', 'cannot start: vmax must be a double, got 1 (write 1.0)'),
    ('profile_server', 'queue_size: 0', 'cannot start: queue_size must be in [1, 10000], got 0'),
    ('profile_server', 'position_min: 0.7', 'position_min must be < position_max'),
    ('servo_sim', 'tracking: magic', 'tracking must be one of ideal, servo'),
    ('vibration_monitor', 'settle_hold_s: 9.0', 'settle_hold_s must be <= observation_window'),
])
def test_invalid_start_values_exit_with_one_line(launch, tmp_path, node, text, why):
    cfg = tmp_path / 'bad.yaml'
    cfg.write_text('/**/%s:\n  ros__parameters:\n    %s\n' % (node, text))
    proc = launch(node, params_file=cfg)
    code = proc.proc.wait(timeout=20)
    out = proc.log()
    assert code == 2, out
    lines = [ln for ln in out.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith('error: ')]
    assert len(errors) == 1 and why in errors[0], out
    assert 'Traceback' not in out


@pytest.mark.ros
@pytest.mark.parametrize('text', ['just text\n', 'vmax: 0.2\n', 'profile_server:\n  vmax: 0.2\n'])
def test_yaml_that_is_not_a_parameter_file_is_refused(launch, tmp_path, text):
    # rcl would skip such a file and start on the defaults, silently.
    cfg = tmp_path / 'notparams.yaml'
    cfg.write_text(text)
    proc = launch('profile_server', params_file=cfg)
    assert proc.proc.wait(timeout=20) == 2
    out = proc.log()
    errors = [ln for ln in out.splitlines() if ln.startswith('error: ')]
    assert len(errors) == 1 and 'is not a ROS 2 parameter file' in errors[0], out
    assert 'Traceback' not in out


@pytest.mark.ros
def test_missing_params_file_exits_non_zero(launch, tmp_path):
    proc = launch('servo_sim', params_file=tmp_path / 'missing.yaml')
    assert proc.proc.wait(timeout=20) != 0
    out = proc.log()
    assert 'error: cannot start' in out and 'Traceback' not in out, out


@pytest.mark.ros
def test_joint_name_alone_renames_the_joint(launch, probe):
    launch('profile_server', params_file=ROOT / 'config' / 'paper_setup.yaml',
           params={'joint_name': 'axis1', 'start_position_timeout_s': 0.0},
           remaps={'joint_trajectory': '/axis_controller/joint_trajectory'})
    trajectory = probe.subscribe(JointTrajectory, '/axis_controller/joint_trajectory')
    setpoint = probe.subscribe(JointTrajectory, 'setpoint')
    goal = probe.publisher(Float64, 'move_goal')
    probe.wait_for_subscribers(goal, timeout=20)
    probe.wait_for_publishers(trajectory, timeout=20)
    # Setpoints arriving show the server has taken this probe's readers.
    setpoint.wait_for_count(1, timeout=20)
    assert probe.get_parameters('profile_server', ['joint_name', 'joint_names'],
                                timeout=20) == {'joint_name': 'axis1', 'joint_names': ['axis1']}
    goal.publish(Float64(data=0.01))
    msg = trajectory.wait_for(lambda m: len(m.points) > 1, 20, 'the move on joint_trajectory')
    assert list(msg.joint_names) == ['axis1']
    assert msg.points[-1].positions[0] == pytest.approx(0.01)
    assert list(setpoint.messages[-1].joint_names) == ['axis1']


@pytest.mark.ros
def test_sigterm_is_a_clean_exit(launch, probe):
    proc = launch('servo_sim')
    probe.wait_for_node('servo_sim', timeout=20)
    proc.proc.send_signal(signal.SIGTERM)
    assert proc.proc.wait(timeout=10) == 0, proc.log()
    assert 'Traceback' not in proc.log()
