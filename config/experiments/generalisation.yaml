description: >
  Generalisation suite (docs/generalisation.md): FWGP from an untrained model on paths the
  defaults were not tuned on, covering the reachable workspace: the three planes, centres near
  and far from the base, left and right, high and low, sizes 0.1-0.5 m, periods 4-20 s, the
  eight, the circle and the star; every case with seeds 0..seeds-1 in both worlds. Each case's
  RMSE window is its own period.
params: ../figure_eight.yaml
duration: 240.0
rmse_at: [20.0, 240.0]
methods: [fwgp, lwpr]
worlds: [ideal, realistic]
# One LWPR run costs five to six FWGP runs (docs/generalisation.md): the baseline on seed 0.
seeds: {fwgp: 8, lwpr: 1}
cases:
  eight_yz_tuned: "{shape: figure_eight, center: [0.55, 0.0, 0.25], size: [0.4, 0.5], plane: yz, period: 10.0}"
  eight_xz_right: "{shape: figure_eight, center: [0.45, 0.25, 0.35], size: [0.3, 0.3], plane: xz, period: 8.0}"
  eight_xy_low_left: "{shape: figure_eight, center: [0.5, -0.2, 0.0], size: [0.3, 0.2], plane: xy, period: 12.0}"
  eight_zy_large: "{shape: figure_eight, center: [0.5, 0.0, 0.2], size: [0.5, 0.4], plane: zy, period: 16.0}"
  eight_xz_small_fast: "{shape: figure_eight, center: [0.6, -0.1, 0.35], size: [0.1, 0.1], plane: xz, period: 4.0}"
  circle_xy_high: "{shape: circle, center: [0.45, 0.0, 0.5], radius: 0.15, plane: xy, period: 6.0}"
  circle_yz_near: "{shape: circle, center: [0.35, 0.0, 0.2], radius: 0.1, plane: yz, period: 4.0}"
  circle_xz_far: "{shape: circle, center: [0.7, 0.0, 0.1], radius: 0.1, plane: xz, period: 10.0}"
  circle_zy_low_right: "{shape: circle, center: [0.5, 0.2, -0.1], radius: 0.12, plane: zy, period: 8.0}"
  star_yz_left: "{shape: star, center: [0.5, -0.25, 0.3], radius: 0.15, plane: yz, period: 20.0}"
  star_xy_wide: "{shape: star, center: [0.55, 0.1, 0.1], radius: 0.25, plane: xy, period: 15.0}"
  star_xz_high: "{shape: star, center: [0.4, 0.0, 0.55], radius: 0.12, plane: xz, period: 10.0}"
