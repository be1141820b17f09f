"""
``ros2 launch ascurve_ros ascurve.launch.xml`` with the real launch, then Ctrl-C.

Ctrl-C in a terminal sends SIGINT to launch and to the three nodes at once, and launch then
forwards a second SIGINT to each node while it is shutting down; every node must still end
cleanly (exit 0, no traceback), which launch reports as ``process has finished cleanly``.
"""

import pytest
from ros2_tools import interrupt, stop_group, wait_for_text

pytestmark = pytest.mark.ros

NODES = ('profile_server', 'servo_sim', 'vibration_monitor')


def test_ctrl_c_in_the_launch_terminal_ends_every_node_cleanly(ros2, ros_domain, tmp_path):
    log = tmp_path / 'launch.log'
    proc = ros2.start(ros_domain.env, log, 'launch', 'ascurve_ros', 'ascurve.launch.xml')
    try:
        # Each node logs a line when it is up; the server its stream once it knows where the
        # stage is.
        wait_for_text(log, ['[%s]: ' % n for n in NODES] + ['streaming'], timeout=90)
        interrupt(proc)
        rc = proc.wait(timeout=60)
    finally:
        stop_group(proc)
    text = log.read_text()
    assert rc == 0, text
    assert 'Traceback' not in text, text
    assert 'process has died' not in text, text
    assert text.count('process has finished cleanly') == len(NODES), text


def test_the_setup_argument_selects_the_xy_stage(ros2, ros_domain, tmp_path):
    log = tmp_path / 'launch.log'
    proc = ros2.start(ros_domain.env, log, 'launch', 'ascurve_ros', 'ascurve.launch.xml',
                      'setup:=xy_stage')
    try:
        # config/xy_stage.yaml: two joints in the server and in the servo.
        wait_for_text(log, ['streaming x,y setpoints', 'simulating x,y from',
                            '[vibration_monitor]: '], timeout=90)
        interrupt(proc)
        rc = proc.wait(timeout=60)
    finally:
        stop_group(proc)
    text = log.read_text()
    assert rc == 0, text
    assert 'Traceback' not in text, text
    assert text.count('process has finished cleanly') == len(NODES), text
