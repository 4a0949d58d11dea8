description: >
  Experiment B, slow, over seeds (docs/ball.md): the ball on its 20 cm string tracks the
  horizontal circle of 0.2 m radius, 24 s per turn, for 4 minutes, seeds 0-7, both worlds.
params: ../figure_eight.yaml
# The ball is a payload the controller does not know. The realistic world's disturbance
# observer would answer its pull on the flange; it does not help the slow circle (seeds 0-3,
# docs/ball.md), so the ball's arm goes without it.
# Its basis stays within the paper's 20-25 points (docs/ball.md, "The basis budget"), and
# it learns the mean of each 0.9 s, the ball's swing period: a model that learns the swing
# makes the arm feed it (docs/ball.md, "What kept the ball swinging").
node_parameters:
  torque_controller: {disturbance_time_constant: 0.0}
  forward_model_learner: {max_basis_size: 25, sample_average: 0.9}
model: ball
tracked: ball
duration: 240.0
rmse_at: [24.0, 240.0]
methods: [fwgp]
worlds: [ideal, realistic]
seeds: 8
cases:
  circle_slow: "{shape: circle, period: 24.0}"
