description: >
  Experiment A (paper Sec. III-A, Fig. 2): the figure eight from an untrained model, then a
  switch to the five-pointed star a little off the eight's centre, followed for a minute.
params: ../figure_eight.yaml  # the nodes' parameter file: the same values as the pipeline
duration: 300.0
commands:
  - [0.0, "{shape: figure_eight}"]
  - [240.0, "{shape: star, center: [0.5, 0.1, 0.3]}"]
switch: 240.0
window: 10.0  # one cycle of the eight
rmse_at: [20.0, 240.0]  # the cycles ending at 20 s and at 4 min
methods: [fwgp, lwpr, analytic]
worlds: [ideal, realistic]
seed: 0
