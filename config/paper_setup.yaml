# The paper's experimental setup (Table II and Section VI): belt-driven stage, flexible beam at
# 15.87 Hz with damping ratio 0.015, Vmax 0.14 m/s, Amax 1.4 m/s^2, 3 ms sampling, settling band
# +-0.1 m/s^2.  Use with: <exe> --ros-args --params-file config/paper_setup.yaml
# Keys match the node in any namespace.  Doubles need a decimal point (ROS parameters are typed).
/**/profile_server:
  ros__parameters:
    vmax: 0.14
    amax: 1.4
    natural_frequency_hz: 15.87
    damping_ratio: 0.015
    profile: ascurve
    tuning: crater
    beta: 0.5
    gamma: 1.0
    chasm_beta: 0.75
    frequency_band: 0.1
    jerk_max: 0.0
    settling_tolerance: 0.1
    adapt_frequency: false
    adapt_max_step: 0.2
    adapt_max_uncertainty: 0.005
    rate_hz: 333.0
    joint_name: stage
    position_min: 0.0
    position_max: 0.5
    initial_position: 0.0

/**/servo_sim:
  ros__parameters:
    natural_frequency_hz: 15.87
    damping_ratio: 0.015
    tracking: ideal
    setpoint_timeout_s: 0.1
    joint_name: stage

/**/vibration_monitor:
  ros__parameters:
    tolerance: 0.1
    observation_window_s: 3.0
    settle_hold_s: 1.0
