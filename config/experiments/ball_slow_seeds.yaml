description: >
  Experiment B, slow, over seeds (docs/ball.md): the ball on its 20 cm string tracks the
  horizontal circle of 0.2 m radius, 24 s per turn, for 4 minutes, seeds 0-3, both worlds.
params: ../figure_eight.yaml
model: ball
tracked: ball
duration: 240.0
rmse_at: [24.0, 240.0]
methods: [fwgp]
worlds: [ideal, realistic]
seeds: 4
cases:
  circle_slow: "{shape: circle, period: 24.0}"
