"""``ik_optimizer``: every period, inverts the learned forward model at the latest desired
point by CG warm-started at the current joints, and publishes ``joint_command``.

Before a model (or a desired point) exists it holds the posture it found. The target is
rate-limited to the joint speed limits, so a poor early model can ask for a bad posture but
never for a jump. Inputs, output, lockstep and holding: :mod:`fwgp_ros.nodes.ik_base`.

With ``target_correction_gain`` > 0 it also reads ``task_space/measured`` and aims at the
desired point as :class:`~fwgp_ros.ik.target_correction.TargetCorrection` corrects it; in
lockstep a state is then solved only once its measured point has come; the correction
learns from the points stamped up to the state being solved, as the headless runner does,
however early later ones arrive (a pipelined controller lets the simulator run a state ahead).
"""

from __future__ import annotations

from collections import deque

import numpy as np
from geometry_msgs.msg import PointStamped
from std_msgs.msg import Float64MultiArray

from fwgp_ros import builders
from fwgp_ros.ik.fwgp_solver import prepared
from fwgp_ros.kinematics.wam_dh import plausible_point
from fwgp_ros.nodes.ik_base import FloatArray, IkNode
from fwgp_ros.ros import qos
from fwgp_ros.ros.array_blocks import LayoutError
from fwgp_ros.ros.messages import from_stamp
from fwgp_ros.ros.model_msg import model_of, screened
from fwgp_ros.ros.runner import run_node
from fwgp_ros.schemas.ik_optimizer import PARAMS
from fwgp_ros.timing import restarted

MAX_MODEL_MEAN = 10.0  # m: a model predicting beyond it at its own basis points is garbage
MAX_PENDING_MEASURED = 100  # measured points waiting for their state to be solved
MODELS_KEPT = 3  # realtime: screened models after_tick tries, newest first


class IkOptimizerNode(IkNode):
    def __init__(self) -> None:
        super().__init__("ik_optimizer", PARAMS)
        p = self.p
        self.solver = builders.fwgp_solver(p, self.period, self.lower, self.upper)
        self.correction = self.solver.correction
        self.beta = p["variance_penalty"]
        self.model_received = -np.inf
        self.wait_for_models = True  # lockstep; off after a wait timed out, until a model comes
        self.evals: list[int] = []
        self.residual = float("nan")
        # realtime: the newest screened (state, stamp) of the period, prepared after the tick
        self.waiting_models: deque[tuple[dict[str, np.ndarray], float]] = deque(
            maxlen=MODELS_KEPT)
        self.counts.update(not_converged=0, bad_models=0, model_waits_expired=0,
                           models_superseded=0)
        self.subscribe(Float64MultiArray, "fwgp/model", self.on_model, qos.MODEL_SUB,
                       off_path=True)
        self.measured_stamp = -np.inf
        self.pending_measured: deque[tuple[float, FloatArray]] = deque(
            maxlen=MAX_PENDING_MEASURED)
        self.wait_for_measured = self.correction.enabled  # lockstep; off after a wait timed out
        if self.correction.enabled:
            self.counts.update(bad_points=0, measured_waits_expired=0)
            self.subscribe(PointStamped, "task_space/measured", self.on_measured,
                           qos.input_sub(self.lockstep))

    def on_parameter(self, name: str, value: float) -> None:
        """λ for the next solve; β for the next model (it is folded into the model then)."""
        if name == "regularization":
            self.solver.ik.solver.lam = float(value)
        else:
            self.beta = float(value)

    def on_measured(self, msg: PointStamped) -> None:
        x = np.array([msg.point.x, msg.point.y, msg.point.z])
        if not plausible_point(x):
            self.reject("bad_points", "task_space/measured", "NaN, Inf or out of reach")
            return
        stamp = from_stamp(msg.header.stamp)
        if self.from_the_future("task_space/measured", stamp):
            return
        if restarted(stamp, self.measured_stamp):
            self.stamps_restarted("task_space/measured", stamp, self.measured_stamp)
            self.measured_stamp = -np.inf
            self.pending_measured.clear()  # the old timeline's: never to be solved
        if stamp <= self.measured_stamp:
            return
        self.pending_measured.append((stamp, x))
        self.measured_stamp = stamp
        self.wait_for_measured = True
        self.maybe_trigger()

    def on_model(self, msg: Float64MultiArray) -> None:
        """Every model is screened on arrival (layout, size, finite values, stamp: O(m²), no
        factorisation), so junk never displaces a good model. Lockstep: each is prepared at
        once and used from its stamp on. Realtime: the newest ``MODELS_KEPT`` screened models
        of a period wait for the end of the tick (:meth:`after_tick`), which prepares the
        newest that is consistent (an O(m³) check and factorisation), so a flood costs at most
        that many preparations a period."""
        screened = self.screened(msg)
        if screened is None:
            return
        if self.lockstep:
            self.prepare(*screened)
            return
        if len(self.waiting_models) == MODELS_KEPT:
            self.counts["models_superseded"] += 1
        self.waiting_models.append(screened)

    def tick(self) -> None:
        while self.pending_measured and self.pending_measured[0][0] <= self.state_stamp:
            stamp, x = self.pending_measured.popleft()
            self.correction.measured(stamp, x, self.recent_desired.value_at(stamp))
        super().tick()

    def after_tick(self) -> None:
        """Realtime: the period's newest consistent model, prepared after the target is out
        (an O(m³) factorisation, 0.26 ms at 40 basis points: done before the solve, it held up
        every tenth target); it is in force from the next tick."""
        while self.waiting_models and not self.prepare(*self.waiting_models.pop()):
            pass  # newest first, until one is consistent
        self.counts["models_superseded"] += len(self.waiting_models)
        self.waiting_models.clear()

    def screened(self, msg: Float64MultiArray) -> tuple[dict[str, np.ndarray], float] | None:
        """(state arrays, stamp) of a message that may be a usable model, else None (counted
        and logged)."""
        try:
            state, stamp = screened(msg, 7, self.p["max_model_size"])
        except (LayoutError, MemoryError) as exc:
            self.reject("bad_models", "fwgp/model", f"{exc}; keeping the last good model")
            return None
        if self.from_the_future("fwgp/model", stamp):
            return None  # dropped before its O(m³) preparation
        return state, stamp

    def prepare(self, state: dict[str, np.ndarray], stamp: float) -> bool:
        """Build, check and factorise a screened model and put it in force; whether it was."""
        try:
            inverted = prepared(model_of(state, 7, 3, MAX_MODEL_MEAN), self.beta)
        except (LayoutError, MemoryError) as exc:
            self.reject("bad_models", "fwgp/model", f"{exc}; keeping the last good model")
            return False
        self.model_received = self.now()
        self.solver.add_model(stamp, inverted, by_stamp=self.lockstep)
        if self.lockstep:
            self.wait_for_models = True
            self.maybe_trigger()
        return True

    def inputs_ready(self) -> bool:
        return self.model_ready() and self.measured_ready()

    def model_ready(self) -> bool:
        return not self.wait_for_models or self.solver.model_known(self.state_stamp)

    def measured_ready(self) -> bool:
        return not self.wait_for_measured or self.measured_stamp >= self.state_stamp

    def on_wait_expired(self) -> None:
        if not self.measured_ready():
            self.counts["measured_waits_expired"] += 1
            self.wait_for_measured = False
            self.throttled("warning", f"no task_space/measured for t = {self.state_stamp:.3f} s "
                           "within lockstep_timeout: correcting from what comes, without "
                           "waiting", key="measured_waits_expired")
        if not self.model_ready():
            self.counts["model_waits_expired"] += 1
            self.wait_for_models = False
            self.get_logger().warning(
                f"no model for t = {self.state_stamp:.3f} s within lockstep_timeout: going on "
                "with the last one until the learner publishes again")

    def on_lockstep_step(self) -> None:
        self.solver.take_model(self.state_stamp)

    def can_act(self) -> bool:
        return self.solver.can_act()

    def hold(self, q: FloatArray) -> FloatArray:
        return self.solver.hold(q)

    def target_velocity(self) -> None:
        return None  # the controller's estimate: the model's own rate was worse (algorithms.md)

    def solve(self, x_desired: FloatArray, stamp: float, q: FloatArray) -> FloatArray:
        try:
            result = self.solver.solve(x_desired, q, self.period_share())
        except ValueError as exc:  # the model is not finite here: hold until a new one comes
            self.reject("bad_models", "fwgp/model", f"{exc}; holding until the next model")
            return self.solver.hold(q)
        self.evals.append(result.n_evals)
        self.counts["not_converged"] += int(not result.converged)
        self.residual = result.residual
        return self.solver.hold(q)

    def method_diagnostics(self) -> tuple[dict[str, float | int | str], list[str]]:
        evals = np.array(self.evals or [0])
        self.evals = []
        model_age = self.now() - self.model_received
        problems = ["no model yet: holding"] if self.solver.in_force is None else []
        figures: dict[str, float | int | str] = {
            "evals_p50": float(np.percentile(evals, 50)),
            "evals_max": int(evals.max()),
            "residual_m": self.residual,
            "basis_size": self.solver.basis_size,
            "model_age_s": model_age if np.isfinite(model_age) else -1.0,
            "excited_steps": self.solver.ik.excited_steps,
            **(self.correction.figures() if self.correction.enabled else {}),
        }
        return figures, problems


def main(args: list[str] | None = None) -> int:
    return run_node(IkOptimizerNode, "ik_optimizer", args)


if __name__ == "__main__":
    raise SystemExit(main())
