"""
A user's session with the real ``ros2`` tools: launch, a goal, a stop, a late echo, Ctrl-C.

``ros2 launch`` the three nodes (slow moves, so the ``ros2`` commands, which take seconds to
start here, come during the move), ``ros2 topic pub`` a goal, ``ros2 service call`` the stop
during the move and again once idle, ``ros2 param set`` a value out of range, then ``ros2
topic echo --once --qos-durability transient_local --qos-reliability reliable
vibration_report`` started after the report was published still prints it.
"""

import time

import pytest
from ros2_tools import interrupt, stop_group, wait_for_text

pytestmark = pytest.mark.ros

PARAMS = """/**:
  ros__parameters:
    vmax: 0.02
"""


def param_set(ros2, env, name, value, timeout=60.0):
    """
    Run ``ros2 param set /profile_server NAME VALUE`` once the CLI sees the server.

    It looks the node up in the ros2 daemon's graph and says ``Node not found`` until that has
    it, which on a loaded machine can come after the server has answered a service call (one
    run beside a busy loop and the suite); each try is a whole CLI run, seconds here.
    """
    deadline = time.monotonic() + timeout
    while True:
        done = ros2.run(env, 'param', 'set', '/profile_server', name, value, timeout=90)
        if 'Node not found' not in done.stderr or time.monotonic() > deadline:
            return done


def test_goal_stop_and_late_echo_with_the_ros2_cli(ros2, ros_domain, tmp_path):
    params = tmp_path / 'slow.yaml'
    params.write_text(PARAMS)
    log = tmp_path / 'launch.log'
    proc = ros2.start(ros_domain.env, log, 'launch', 'ascurve_ros', 'ascurve.launch.xml',
                      'params_file:=%s' % params)
    env = ros_domain.env
    try:
        wait_for_text(log, ['streaming', '[vibration_monitor]: '], timeout=90)
        # As the README has it: -w 1 waits until the publisher has matched the server, and
        # --keep-alive 2 keeps it up while a busy server matches it back and takes the goal
        # (with the CLI's default 0.1 s the goal was lost once: the server had just stalled
        # for 0.36 s, and `ros2 topic pub` exited 0 before the server knew it).
        pub = ros2.run(env, 'topic', 'pub', '--once', '-w', '1', '--keep-alive', '2',
                       'move_goal', 'std_msgs/msg/Float64', '{data: 0.27}', timeout=90)
        assert pub.returncode == 0, pub.stdout + pub.stderr
        wait_for_text(log, ['move 1: 0 -> 0.27 m'], timeout=30)
        call = ros2.run(env, 'service', 'call', '/profile_server/stop', 'std_srvs/srv/Trigger',
                        timeout=90)
        assert call.returncode == 0, call.stdout + call.stderr
        assert 'success=True' in call.stdout, call.stdout
        assert 'move 1 stopped' in call.stdout and 'at rest at' in call.stdout, call.stdout
        text = wait_for_text(log, ['[vibration_monitor]: move 1 (stopped at'], timeout=60)
        idle = ros2.run(env, 'service', 'call', '/profile_server/stop', 'std_srvs/srv/Trigger',
                        timeout=90)
        assert 'success=False' in idle.stdout and 'idle at' in idle.stdout, idle.stdout
        # As the README has it: a refused set says why, and `ros2 param set` still exits 0.
        refused = param_set(ros2, env, 'vmax', '500.0')
        assert refused.returncode == 0, refused.stdout + refused.stderr
        assert ('Setting parameter failed: Parameter vmax out of range Min: 0.0001, Max: 100.0, '
                'value: 500.0') in refused.stderr, refused.stdout + refused.stderr
        typed = param_set(ros2, env, 'vmax', '1')
        assert typed.returncode == 0, typed.stdout + typed.stderr
        assert ("Setting parameter failed: Wrong parameter type, expected 'Type.DOUBLE' got "
                "'Type.INTEGER'") in typed.stderr, typed.stdout + typed.stderr
        # (With the type given, echo needs no publisher in its graph cache; transient-local
        # durability is what brings the report published before it started.)
        echo = ros2.run(env, 'topic', 'echo', '--once', '--qos-durability', 'transient_local',
                        '--qos-reliability', 'reliable',
                        'vibration_report', 'diagnostic_msgs/msg/DiagnosticStatus', timeout=90)
        assert echo.returncode == 0, echo.stdout + echo.stderr
        assert 'move 1 (stopped at' in echo.stdout, echo.stdout + text[-2000:]
        interrupt(proc)
        rc = proc.wait(timeout=60)
    finally:
        stop_group(proc)
        # The ros2 commands above started a ros2 daemon for this domain, as they would for a
        # user; it outlives them, so end it here rather than leave it running after the suite.
        ros2.run(env, 'daemon', 'stop', timeout=60)
    out = log.read_text()
    assert rc == 0 and 'Traceback' not in out, out
