description: >
  Experiment A's eight over 16 seeds, 30 s each, both worlds: how much early learning varies
  with the seed (docs/experiments.md, "Sixteen seeds, both worlds"). FWGP only.
params: ../figure_eight.yaml
duration: 30.0
rmse_at: [30.0]
methods: [fwgp]
worlds: [ideal, realistic]
seeds: 16
cases:
  eight: "{shape: figure_eight, center: [0.55, 0.0, 0.25], size: [0.4, 0.5], plane: yz, period: 10.0}"
