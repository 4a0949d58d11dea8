"""warm_up() loads every kernel a control period calls: else the first period of a node (or
of a timed headless run) would load it from the disk cache, or on a fresh machine compile it
for seconds, inside its deadline."""

from __future__ import annotations

import subprocess
import sys

PERIODS_AFTER_WARM_UP = """
from fwgp_ros.warm_up import warm_up
from fwgp_ros.experiments.experiment import build_loop, build_method, load_experiment
from fwgp_ros.jit import KERNELS
from fwgp_ros.share import experiments_dir

warm_up()
before = {kernel: set(kernel.overloads) for kernel in KERNELS}
exp = load_experiment(experiments_dir() / "figure_eight.yaml")
for world in exp.worlds:
    e = exp.in_world(world)
    for method in ("fwgp", "analytic"):
        build_loop(e, build_method(e, method), world).run(0.2, e.commands)
late = sorted(k.py_func.__qualname__ for k in KERNELS if set(k.overloads) - before.get(k, set()))
print("late:", ",".join(late))
"""


def test_no_kernel_is_first_loaded_by_a_control_period() -> None:
    out = subprocess.run([sys.executable, "-c", PERIODS_AFTER_WARM_UP], capture_output=True,
                         text=True, timeout=300, check=True).stdout
    assert out.strip().splitlines()[-1] == "late:", out
