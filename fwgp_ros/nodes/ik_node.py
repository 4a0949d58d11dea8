"""``ik_optimizer``: every period, inverts the learned forward model at the latest desired
point by CG warm-started at the current joints, and publishes ``joint_command``.

Before a model (or a desired point) exists it holds the posture it found. The target is
rate-limited to the joint speed limits, so a poor early model can ask for a bad posture but
never for a jump.
"""

from __future__ import annotations

import time

import numpy as np
from geometry_msgs.msg import PointStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from fwgp_ros.ik.cg_inverse import CGInverse, ForwardModel
from fwgp_ros.ik.rate_limited import RateLimitedIK
from fwgp_ros.ik.variance_penalty import VariancePenalized
from fwgp_ros.kinematics.wam_dh import (
    JOINT_LOWER,
    JOINT_NAMES,
    JOINT_UPPER,
    MAX_JOINT_SPEED,
    THETA_REST,
)
from fwgp_ros.models.sogp import SparseOnlineGP
from fwgp_ros.ros import qos
from fwgp_ros.ros.array_blocks import LayoutError
from fwgp_ros.ros.messages import JointStateDecoder, from_stamp, joint_state, to_stamp
from fwgp_ros.ros.model_msg import msg_to_model
from fwgp_ros.ros.params import (
    Param,
    ParameterError,
    all_finite,
    all_positive,
    declare,
    length,
    non_negative,
    positive,
)
from fwgp_ros.ros.periodic import PeriodicNode
from fwgp_ros.ros.runner import run_node

PARAMS = (
    Param("regularization", 1e-5, "λ of the rest-posture term", (non_negative,)),
    Param("variance_penalty", 1e-3, "β of the GP-variance term (0: the paper's F exactly)",
          (non_negative,)),
    Param("theta_rest", THETA_REST.tolist(), "rest posture [rad]", (length(7), all_finite)),
    Param("max_evals", 20, "evaluation budget of one inversion", (positive,)),
    Param("tolerance", 5e-5, "residual [m] at which an inversion stops", (positive,)),
    Param("limit_margin", 0.02, "distance [rad] kept from every joint limit", (non_negative,)),
    Param("max_joint_speed", MAX_JOINT_SPEED.tolist(), "rate limit [rad/s] of the published target",
          (length(7), all_positive)),
    Param("restart_residual", 0.01, "m: a stuck inversion this far off restarts perturbed",
          (non_negative,)),
    Param("restart_sigma", 0.05, "std [rad] of the perturbed restart (0: never restart)",
          (non_negative,)),
    Param("seed", 0, "seed of the restart perturbations", (non_negative,)),
    Param("trust_radius", 0.2, "rad: each solution stays this close to the current joints",
          (positive,)),
    Param("desired_timeout", 0.5, "s without task_space/desired before holding the target",
          (positive,)),
    Param("lockstep_timeout", 0.02, "lockstep: wall s to wait for the desired point of a state",
          (positive,)),
)


class IkOptimizerNode(PeriodicNode):
    def __init__(self) -> None:
        super().__init__("ik_optimizer")
        p = declare(self, PARAMS)
        self.p = p
        self.trigger_timeout = p["lockstep_timeout"]
        margin = p["limit_margin"]
        if np.any(JOINT_LOWER + margin >= JOINT_UPPER - margin):
            raise ParameterError(f"parameter 'limit_margin' = {margin}: leaves no joint range")
        rest = np.array(p["theta_rest"])
        if np.any(rest < JOINT_LOWER + margin) or np.any(rest > JOINT_UPPER - margin):
            raise ParameterError("parameter 'theta_rest': outside the joint limits less the margin")
        solver = CGInverse(lam=p["regularization"], theta_rest=p["theta_rest"],
                           lower=JOINT_LOWER + margin, upper=JOINT_UPPER - margin,
                           max_evals=p["max_evals"], tol=p["tolerance"])
        self.ik = RateLimitedIK(solver, np.array(p["max_joint_speed"]) * self.period,
                                p["restart_residual"], p["restart_sigma"], p["seed"],
                                p["trust_radius"])
        self.decoder = JointStateDecoder(JOINT_NAMES)
        self.model: SparseOnlineGP | None = None
        self.beta = p["variance_penalty"]
        self.penalties = int(self.beta > 0)
        self.forward: ForwardModel | None = None
        self.model_received = -np.inf
        self.q: np.ndarray | None = None
        self.state_stamp = -np.inf
        self.desired: np.ndarray | None = None
        self.desired_stamp = -np.inf
        self.desired_received = -np.inf
        self.solved_stamp = -np.inf
        self.used_desired = -np.inf
        self.solve_times: list[float] = []
        self.evals: list[int] = []
        self.residual = float("nan")
        self.counts = {"solves": 0, "not_converged": 0, "bad_models": 0, "bad_desired": 0,
                       "bad_states": 0, "hold_ticks": 0}
        self.pub = self.create_publisher(JointState, "joint_command", qos.COMMAND)
        self.subscribe(JointState, "joint_states", self.on_state,
                                 qos.input_sub(self.lockstep))
        self.subscribe(PointStamped, "task_space/desired", self.on_desired,
                                 qos.input_sub(self.lockstep))
        self.subscribe(Float64MultiArray, "fwgp/model", self.on_model, qos.LATCHED)

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def on_state(self, msg: JointState) -> None:
        try:
            q = self.decoder.decode(msg, "position")
        except ValueError as exc:
            self.counts["bad_states"] += 1
            self.get_logger().error(f"ignored joint_states: {exc}", throttle_duration_sec=1.0)
            return
        stamp = from_stamp(msg.header.stamp)
        if stamp <= self.state_stamp:
            return
        self.q, self.state_stamp = q, stamp
        if self.ready():
            self.trigger()

    def on_desired(self, msg: PointStamped) -> None:
        x = np.array([msg.point.x, msg.point.y, msg.point.z])
        if not np.all(np.isfinite(x)):
            self.counts["bad_desired"] += 1
            self.get_logger().error("ignored task_space/desired with NaN or Inf",
                                    throttle_duration_sec=1.0)
            return
        stamp = from_stamp(msg.header.stamp)
        if stamp <= self.desired_stamp:
            return
        self.desired, self.desired_stamp = x, stamp
        self.desired_received = self.now()
        if self.ready():
            self.trigger()

    def ready(self) -> bool:
        """Lockstep: a state not solved from yet, and a desired point not used yet, for then
        or later (with the commander's lookahead: the next period)."""
        return (self.state_stamp > self.solved_stamp and self.desired_stamp > self.used_desired
                and self.desired_stamp >= self.state_stamp)

    def on_model(self, msg: Float64MultiArray) -> None:
        try:
            self.model = msg_to_model(msg, 7, 3)
            self.forward = (VariancePenalized(self.model, self.beta) if self.penalties
                            else self.model.mean_and_jacobian)
        except (LayoutError, MemoryError) as exc:
            self.counts["bad_models"] += 1
            self.get_logger().error(f"ignored fwgp/model: {exc}; keeping the last good model",
                                    throttle_duration_sec=1.0)
            return
        self.model_received = self.now()

    def tick(self) -> None:
        if self.q is None:
            return
        if self.lockstep and self.solved_stamp == self.state_stamp:
            return
        stale = self.now() - self.desired_received > self.p["desired_timeout"]
        if self.forward is None or self.model is None or self.model.size == 0 \
                or self.desired is None or stale:
            self.counts["hold_ticks"] += 1
            target = self.ik.hold(self.q)
            stamp = max(self.state_stamp, self.desired_stamp)
        else:
            started = time.perf_counter()
            result = self.ik.step(self.forward, self.desired, self.q, self.penalties)
            self.solve_times.append(time.perf_counter() - started)
            self.evals.append(result.n_evals)
            self.counts["solves"] += 1
            self.counts["not_converged"] += int(not result.converged)
            self.residual = result.residual
            target = self.ik.hold(self.q)
            stamp = self.desired_stamp
        self.pub.publish(joint_state(to_stamp(stamp), JOINT_NAMES, target))
        self.solved_stamp, self.used_desired = self.state_stamp, self.desired_stamp

    def node_diagnostics(
        self, loop: dict[str, float]
    ) -> tuple[dict[str, float | int | str], list[str]]:
        times = np.array(self.solve_times or [0.0]) * 1e3
        evals = np.array(self.evals or [0])
        self.solve_times, self.evals = [], []
        model_age = self.now() - self.model_received
        problems = []
        if self.model is None:
            problems.append("no model yet: holding")
        if self.now() - self.desired_received > self.p["desired_timeout"]:
            problems.append("no recent task_space/desired: holding")
        figures: dict[str, float | int | str] = {
            "solve_p50_ms": float(np.percentile(times, 50)),
            "solve_p99_ms": float(np.percentile(times, 99)),
            "evals_p50": float(np.percentile(evals, 50)),
            "evals_max": int(evals.max()),
            "residual_m": self.residual,
            "basis_size": 0 if self.model is None else self.model.size,
            "model_age_s": model_age if np.isfinite(model_age) else -1.0,
            "restarts": self.ik.restarts,
            **self.counts,
        }
        return figures, problems


def main(args: list[str] | None = None) -> int:
    return run_node(IkOptimizerNode, "ik_optimizer", args)


if __name__ == "__main__":
    raise SystemExit(main())
