description: >
  Experiment B, fast (paper Sec. III-B, Fig. 3): the same circle at 0.62 s per turn for 20
  minutes; the ball swings out and the end-effector moves on a circle of its own.
params: ../figure_eight.yaml
# The ball is a payload the controller does not know. The realistic world's disturbance
# observer would answer its pull on the flange; it does not help the slow circle (seeds 0-3,
# docs/ball.md), so the ball's arm goes without it.
# Its basis stays within the paper's 20-25 points (docs/ball.md, "The basis budget"), and it
# learns the mean of each sample and the one half a swing period (0.45 s) before it: no swing
# in it, and 65 % of the 1.6 Hz orbit the model must learn (docs/ball.md).
node_parameters:
  torque_controller: {disturbance_time_constant: 0.0}
  forward_model_learner: {max_basis_size: 25, sample_average: 0.9, sample_average_pair: true}
model: ball
tracked: ball
duration: 1200.0
commands:
  - [0.0, "{shape: circle, period: 0.62}"]
window: 6.2  # ten turns
rmse_at: [20.0, 240.0, 1200.0]
methods: [fwgp]
worlds: [ideal, realistic]
seed: 0
