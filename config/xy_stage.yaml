# An XY stage (issue 14): two joints, x and y, each carrying its own beam (X at 15.87 Hz, Y at
# 12.5 Hz, damping ratio 0.015), both at the paper's 0.14 m/s, 1.4 m/s^2 and a 28 m/s^3 jerk
# limit.  Goals go to joint_goal (sensor_msgs/JointState, names + positions); every move is a
# synchronized straight line whose shape is tuned against both beams (tuning dual: C2 on one
# beam, C1 on the other).  Use with:
#   ros2 launch ascurve_ros ascurve.launch.xml setup:=xy_stage
#   <exe> --ros-args --params-file config/xy_stage.yaml
# Per-joint settings are <joint>.<setting> (nested here); a setting left out takes the
# node-wide value (vmax, amax, jerk_max, position_min, position_max, natural_frequency_hz, ...).
/**/profile_server:
  ros__parameters:
    joint_name: stage
    joint_names: ['x', 'y']  # quoted: YAML reads a bare y as the boolean true
    profile: ascurve
    tuning: dual
    frequency_band: 0.0
    settling_tolerance: 0.1
    rate_hz: 333.0
    x:
      max_velocity: 0.14
      max_acceleration: 1.4
      max_jerk: 28.0
      min_position: 0.0
      max_position: 0.5
      natural_frequency_hz: 15.87
      damping_ratio: 0.015
    "y":
      max_velocity: 0.14
      max_acceleration: 1.4
      max_jerk: 28.0
      min_position: 0.0
      max_position: 0.3
      natural_frequency_hz: 12.5
      damping_ratio: 0.015

/**/servo_sim:
  ros__parameters:
    joint_names: ['x', 'y']  # quoted: YAML reads a bare y as the boolean true
    tracking: ideal
    setpoint_timeout_s: 0.1
    x:
      natural_frequency_hz: 15.87
      damping_ratio: 0.015
    "y":
      natural_frequency_hz: 12.5
      damping_ratio: 0.015

/**/vibration_monitor:
  ros__parameters:
    tolerance: 0.1
    observation_window_s: 3.0
    settle_hold_s: 1.0
