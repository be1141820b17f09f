# The paper's 10 % modelling error: an extra mass lowers the beam's true natural frequency to
# 14.28 Hz while the profile server still tunes to the 15.87 Hz model.  Otherwise as
# paper_setup.yaml.  Use with: <exe> --ros-args --params-file config/paper_setup_fn_error.yaml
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
    natural_frequency_hz: 14.28
    damping_ratio: 0.015
    tracking: ideal
    setpoint_timeout_s: 0.1
    joint_name: stage

/**/vibration_monitor:
  ros__parameters:
    tolerance: 0.1
    observation_window_s: 3.0
    settle_hold_s: 1.0
