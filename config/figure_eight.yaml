# Figure eight with the end-effector (paper Sec. III-A). One section per node; `/**/` lets the
# same file serve a pipeline started in any namespace.
/**/wam_sim:
  ros__parameters:
    mode: realtime
    model: end_effector
    tracked_point: end_effector
    rate_hz: 500.0
    command_timeout: 0.1
    measurement_noise_std: 0.0
    # Torque bounds of the WAM in the seed authors' lab (see README, "Torque limits").
    torque_limits: [150.0, 125.0, 40.0, 60.0, 5.0, 5.0, 2.0]
    hold_damping: [10.0, 10.0, 5.0, 5.0, 0.5, 0.5, 0.05]
    initial_positions: [0.0, 0.5, 0.0, 1.9, 0.0, 0.0, 0.0]
