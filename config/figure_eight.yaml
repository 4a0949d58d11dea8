# Figure eight with the end-effector (paper Sec. III-A). One section per node; `/**/` lets the
# same file serve a pipeline started in any namespace.
/**/wam_sim:
  ros__parameters:
    mode: realtime
    model: end_effector
    tracked_point: end_effector
    rate_hz: 500.0
    command_timeout: 0.05
    measurement_noise_std: 0.0
    # Torque bounds of the WAM in the seed authors' lab (docs/robot.md, "Torque limits").
    torque_limits: [150.0, 125.0, 40.0, 60.0, 5.0, 5.0, 2.0]
    hold_damping: [30.0, 30.0, 10.0, 10.0, 1.0, 1.0, 0.05]
    hold_stiffness: [100.0, 100.0, 30.0, 30.0, 3.0, 3.0, 0.5]
    initial_positions: [0.0, 0.5, 0.0, 1.9, 0.0, 0.0, 0.0]
/**/trajectory_commander:
  ros__parameters:
    initial_command: "{shape: figure_eight}"
    center: [0.55, 0.0, 0.25]
    size: [0.4, 0.5]
    plane: yz
    period: 10.0
/**/forward_model_learner:
  ros__parameters:
    noise_var: 1.0e-4
    novelty_threshold: 1.0e-2
    max_basis_size: 40  # the ball's pipelines and experiments: 25 (docs/generalisation.md)
    removal_floor: 0.1  # beyond the paper: the basis follows the task (docs/ball.md)
    novelty_refine_after: 5000  # beyond the paper: docs/generalisation.md, "Refining"
/**/ik_optimizer:
  ros__parameters:
    regularization: 3.0e-4  # the paper: 1e-5; docs/generalisation.md, "The null space"
    max_evals: 10  # docs/experiments.md, "Seeds and budgets": fewer evaluations learn more robustly
    variance_penalty: 1.0e-4
    catch_up_speed: 0.1  # m/s (docs/ball.md: faster targets whirl the ball)
/**/torque_controller:
  ros__parameters:
    kp: [900.0, 900.0, 900.0, 900.0, 900.0, 900.0, 900.0]
    kd: [60.0, 60.0, 60.0, 60.0, 60.0, 60.0, 60.0]
    # The same bounds as wam_sim's: the controller must never ask for more than the arm gives.
    torque_limits: [150.0, 125.0, 40.0, 60.0, 5.0, 5.0, 2.0]
/**/mcap_recorder:
  ros__parameters:
    # `topics` unset: every topic of the namespace, plus /clock and /diagnostics.
    output: ""  # bag folder; "" = fwgp_bag_<date>-<time> in the working directory
    compression: zstd
    chunk_size: 65536  # bytes; a SIGKILL loses at most the chunk being filled (~60 ms here)
    queue_depth: 2500  # per topic: 500 Hz x (2 s of stall + 3 s until a late DDS repair)
    rate_hz: 100.0
# Baselines, drop-ins for ik_optimizer (bring up one IK node per pipeline).
/**/analytic_ik:
  ros__parameters:
    gain: 20.0  # K [1/s]: the IK loop's error halves every ~17 ms
    nullspace_gain: 0.5
    damping_threshold: 0.05
    max_damping: 0.05
/**/lwpr_ik:
  ros__parameters:
    # LWPR as in the seed paper: initial learning rate 250, initial forgetting factor 0.99.
    init_alpha: 250.0
    init_lambda: 0.99
    final_lambda: 0.99999
    tau_lambda: 0.999
    init_D_velocity: 0.5
    init_D_joints: 20.0
    max_reg: 3
    ridge: 3.0e-3
    gain: 10.0
    posture_gain: 0.5
    exploration_std: 0.1
    exploration_tau: 0.2
    seed: 0
