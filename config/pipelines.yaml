# Named pipelines for `fwgp_bringup NAME`: which executables run, with which parameter file
# (relative to this folder). Every node is its own OS process (with `fwgp_bringup --composed`
# the simulator, commander, IK and controller share one: fwgp_loop). `nice` lowers the scheduling
# priority of the nodes the simulator never waits for (learner, recorder; the commander only
# feeds the IK, a period ahead), so that on two cores the simulator, IK and controller get a
# core when they need one (bench/bench_pipeline.py --compare nice).
figure_eight:
  params: figure_eight.yaml
  nodes: [wam_sim, forward_model_learner, ik_optimizer, torque_controller, trajectory_commander,
          mcap_recorder]
  nice: {forward_model_learner: 10, mcap_recorder: 10}
# Experiment B: the same nodes with the ball on the string as the tracked point.
ball_slow:
  params: figure_eight.yaml
  nodes: [wam_sim, forward_model_learner, ik_optimizer, torque_controller, trajectory_commander,
          mcap_recorder]
  nice: {forward_model_learner: 10, mcap_recorder: 10}
  parameters:
    wam_sim: {model: ball, tracked_point: ball}
    trajectory_commander: {initial_command: "{shape: circle, period: 24.0}"}
    # the paper's 20-25 bases; the mean of each swing period (0.9 s) learnt (docs/ball.md)
    forward_model_learner: {max_basis_size: 25, sample_average: 0.9}
ball_fast:
  params: figure_eight.yaml
  nodes: [wam_sim, forward_model_learner, ik_optimizer, torque_controller, trajectory_commander,
          mcap_recorder]
  nice: {forward_model_learner: 10, mcap_recorder: 10}
  parameters:
    wam_sim: {model: ball, tracked_point: ball}
    trajectory_commander: {initial_command: "{shape: circle, period: 0.62}"}
    # the paper's 20-25 bases; the mean of each sample and the one half a swing period before
    forward_model_learner: {max_basis_size: 25, sample_average: 0.9, sample_average_pair: true}
sim_only:
  params: figure_eight.yaml
  nodes: [wam_sim]
