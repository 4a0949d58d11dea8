"""``analytic_ik``: the paper's analytic baseline, resolved-velocity IK with the true (DH)
kinematics (:mod:`fwgp_ros.ik.analytic`), as a drop-in for ``ik_optimizer``: same inputs,
``joint_command`` output, lockstep behaviour and holding (:mod:`fwgp_ros.nodes.ik_base`).
"""

from __future__ import annotations

from fwgp_ros import builders
from fwgp_ros.nodes.ik_base import FloatArray, IkNode
from fwgp_ros.ros.runner import run_node
from fwgp_ros.schemas.analytic_ik import PARAMS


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
