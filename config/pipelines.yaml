# Named pipelines for `fwgp_bringup NAME`: which executables run, with which parameter file
# (relative to this folder). Every node is its own OS process.
figure_eight:
  params: figure_eight.yaml
  nodes: [wam_sim, forward_model_learner, ik_optimizer, torque_controller, trajectory_commander,
          mcap_recorder]
sim_only:
  params: figure_eight.yaml
  nodes: [wam_sim]
