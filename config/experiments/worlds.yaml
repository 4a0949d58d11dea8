# The two worlds every experiment runs in (docs/experiments.md, "Two worlds").
# ideal: the simulator is exactly the controller's model, and the measurement is exact.
ideal: {}
# realistic: closer to the seed's real WAM. What the controller's model does not know:
realistic:
  measurement_noise_std: 0.001  # m: Gaussian, on task_space/measured (the issue's default)
  # Cable-drive losses, ~1-3 % of each joint's torque limit at 1 rad/s; not in the model.
  joint_damping: [1.5, 1.5, 0.5, 0.5, 0.1, 0.1, 0.02]  # N m s/rad
  joint_friction: [1.5, 1.5, 0.6, 0.6, 0.1, 0.1, 0.03]  # N m, Coulomb
  # Link masses and inertias off by +-10 %, alternating, in the controller's model.
  mass_scale: [1.1, 0.9, 1.1, 0.9, 1.1, 0.9, 1.1]
  # What a user of that robot sets differently: LWPR learns from the measured point's finite
  # differences, whose 1 mm noise at 500 Hz is 0.7 m/s of velocity noise (more than the
  # path's speed); unfiltered it never learns (233 mm after 4 min), so it low-passes them.
  # The drive losses and mass errors make computed torque lag (the analytic baseline 2.4 mm
  # on the eight); a user of such an arm adds the controller's disturbance observer.
  node_parameters:
    lwpr_ik: {velocity_filter_tau: 0.05}
    torque_controller: {disturbance_time_constant: 0.05}
