description: >
  Experiment B, fast (paper Sec. III-B, Fig. 3): the same circle at 0.62 s per turn for 20
  minutes; the ball swings out and the end-effector moves on a circle of its own.
params: ../figure_eight.yaml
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
