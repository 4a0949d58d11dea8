"""warm_up() loads every kernel a control period calls: else the first period of a node (or
of a timed headless run) would load it from the disk cache, or on a fresh machine compile it
for seconds, inside its deadline."""

from __future__ import annotations

import subprocess
import sys

import pytest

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
    for method in ("fwgp", "analytic", "lwpr"):
        build_loop(e, build_method(e, method), world).run(0.2, e.commands)
late = sorted(k.py_func.__qualname__ for k in KERNELS if set(k.overloads) - before.get(k, set()))
print("late:", ",".join(late))
"""

# What a node process builds, and nothing else (so no other builder has warmed up for it).
BUILT_BY_A_NODE = {
    "forward_model_learner": "builders.sparse_gp(p('forward_model_learner'))",
    "ik_optimizer": "builders.fwgp_solver(p('ik_optimizer'), 0.002, JOINT_LOWER, JOINT_UPPER)",
    "analytic_ik": "builders.analytic_ik(p('analytic_ik'), JOINT_LOWER, JOINT_UPPER)",
    "lwpr_ik": "builders.lwpr_ik(p('lwpr_ik'), JOINT_LOWER, JOINT_UPPER)",
    "torque_controller": "builders.joint_tracker(p('torque_controller'), 0.002)",
}
BUILD_ALONE = """
from fwgp_ros import builders
from fwgp_ros.kinematics.wam_dh import JOINT_LOWER, JOINT_UPPER
from fwgp_ros.parameters import resolve
from fwgp_ros.schemas import params_of
from fwgp_ros.schemas.loop import LOOP_PARAMS
from fwgp_ros.warm_up import warm_up

def p(name):
    return resolve((*LOOP_PARAMS, *params_of(name)), {{}}, name)

{build}
print("warmed up:", warm_up.cache_info().currsize == 1)
"""


def _last_line(script: str) -> str:
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=300, check=True).stdout
    return out.strip().splitlines()[-1]


def test_no_kernel_is_first_loaded_by_a_control_period() -> None:
    assert _last_line(PERIODS_AFTER_WARM_UP) == "late:"


@pytest.mark.parametrize("node", sorted(BUILT_BY_A_NODE))
def test_every_node_s_core_warms_up_when_it_is_built(node: str) -> None:
    assert _last_line(BUILD_ALONE.format(build=BUILT_BY_A_NODE[node])) == "warmed up: True"
