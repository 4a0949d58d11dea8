"""``analytic_ik``: the paper's analytic baseline, resolved-velocity IK with the true (DH)
kinematics (:mod:`fwgp_ros.ik.analytic`), as a drop-in for ``ik_optimizer``: same inputs,
``joint_command`` output, lockstep behaviour and holding (:mod:`fwgp_ros.nodes.ik_base`).
"""

from __future__ import annotations

from fwgp_ros import builders
from fwgp_ros.nodes.ik_base import SHARED_PARAMS, FloatArray, IkNode
from fwgp_ros.ros.params import Param, non_negative, positive
from fwgp_ros.ros.runner import run_node

PARAMS = (
    Param("gain", 20.0, "K [1/s] of the task-space error feedback", (non_negative,)),
    Param("nullspace_gain", 0.5, "k₀ [1/s] of the null-space pull to theta_rest",
          (non_negative,)),
    Param("damping_threshold", 0.05, "ε [m/rad]: damp when σ_min(J) falls below it",
          (positive,)),
    Param("max_damping", 0.05, "ρ_max [m/rad] of the damped least squares at σ_min = 0",
          (non_negative,)),
    Param("max_gap", 0.1, "s between desired points beyond which ẋ_d restarts from 0",
          (positive,)),
    *SHARED_PARAMS,
)


class AnalyticIkNode(IkNode):
    def __init__(self) -> None:
        super().__init__("analytic_ik", PARAMS)
        p = self.p
        self.ik = builders.analytic_ik(p, self.lower, self.upper)

    def hold(self, q: FloatArray) -> FloatArray:
        return self.ik.hold(q)

    def target_velocity(self) -> FloatArray:
        return self.ik.velocity()

    def solve(self, x_desired: FloatArray, stamp: float, q: FloatArray) -> FloatArray:
        return self.ik.step(x_desired, q, stamp)

    def method_diagnostics(self) -> tuple[dict[str, float | int | str], list[str]]:
        return dict(self.ik.figures()), []


def main(args: list[str] | None = None) -> int:
    return run_node(AnalyticIkNode, "analytic_ik", args)


if __name__ == "__main__":
    raise SystemExit(main())
