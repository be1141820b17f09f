"""The ``--ros-args`` a test or benchmark starts a node with (launching.processes.ros_args)."""

from ascurve_ros.launching.processes import ros_args


def test_string_lists_are_quoted_so_yaml_keeps_them_strings():
    # -p values are YAML: a bare y would be the boolean true, and the list mixed types.
    assert ros_args({'joint_names': ['x', 'y']}) == ['--ros-args', '-p',
                                                     "joint_names:=['x', 'y']"]
    assert ros_args({'a': [1.0, 2.0], 'flag': True}) == ['--ros-args', '-p', 'a:=[1.0, 2.0]',
                                                         '-p', 'flag:=true']
