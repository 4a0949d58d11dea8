"""The parameters of ``forward_model_learner``, ROS-free so that the headless runner and the
docs read them without rclpy."""

from __future__ import annotations

from fwgp_ros.models.sample_average import MAX_WINDOW
from fwgp_ros.models.sogp import REFINEMENTS_MAX
from fwgp_ros.parameters import (
    BUILT,
    LEARNT,
    ONCE,
    TIMING,
    Param,
    all_positive,
    between,
    non_negative,
    npz_path,
    positive,
)

PARAMS = (
    Param("kernel_amplitude", 1.0, "C of the SE kernel [m^2]", (positive,), fixed=LEARNT),
    Param("kernel_width", [0.7], "w of the SE kernel [rad^2]: one value, or one per joint (ARD)",
          (all_positive,), fixed=LEARNT),
    Param("noise_var", 1e-4, "observation noise variance σ² [m^2]", (positive,), fixed=LEARNT),
    Param("novelty_threshold", 1e-2, "ε_tol: a point joins the basis when γ > ε_tol",
          (non_negative,), fixed=LEARNT),
    Param("max_basis_size", 40, "largest basis; beyond it the lowest-scoring point goes (the "
          "ik_optimizer's max_model_size must be at least this)",
          (positive,), fixed=LEARNT),
    Param("removal_floor", 0.1, "κ: each basis point's removal score is weighted by "
          "κ + k(θ, θ_i)/k(θ, θ), so points far from the input θ go first (docs/algorithms.md); "
          "a larger κ approaches Csató–Opper's plain score", (positive,), fixed=LEARNT),
    Param("novelty_refine_after", 5000, "samples in a row without a new basis point, while "
          f"the basis has room, after which ε_tol halves (at most {REFINEMENTS_MAX} times; "
          "docs/algorithms.md); 0: never, as in the paper", (non_negative,), fixed=LEARNT),
    Param("sample_average", 0.0, "s: learn the mean of (θ, x) over this much sample time "
          "instead of each sample (0: each, as the paper); a swinging payload's swing period "
          "averages its swing away (docs/ball.md)", (between(0.0, MAX_WINDOW),), fixed=LEARNT),
    Param("sample_average_pair", False, "average only each sample and the one half "
          "sample_average before it: still no motion of period sample_average, and more of "
          "faster motion kept (the fast ball circle, docs/ball.md)", fixed=LEARNT),
    Param("model_publish_period", 0.02, "s of sample time between fwgp/model messages "
          "(0: after every update)", (non_negative,), fixed=TIMING),
    Param("initial_model", "", "model file to start from ('' = untrained)", fixed=ONCE),
    Param("model_file", "fwgp_model.npz", "path of ~/save_model and ~/load_model; a "
          "file already there is replaced only if it is a model file", (npz_path,), live=True),
    Param("autosave_period", 0.0, "s between saves to model_file (0: off)", (non_negative,),
          fixed=TIMING),
    Param("outlier_chi2", 400.0, "refuse a sample whose squared residual exceeds this times "
          "the model's predictive variance (0: learn every sample)", (non_negative,), fixed=LEARNT),
    Param("outlier_persist", 250, "samples refused in a row, their residuals a steady shift, "
          "after which the next as many are tested against the shifted model (a real change "
          "of the world)", (positive,), fixed=LEARNT),
    Param("pair_buffer", 50, "unmatched samples kept per stream while waiting for a partner",
          (positive,), fixed=BUILT),
)
