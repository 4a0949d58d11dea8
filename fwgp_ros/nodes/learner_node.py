"""``forward_model_learner``: learns x = g(θ) online with the sparse online GP from every
``joint_states`` / ``task_space/measured`` pair (matched by stamp) and publishes the model on
``fwgp/model``.

Services (std_srvs/Trigger): ``~/save_model`` and ``~/load_model`` (path: ``model_file``),
``~/reset`` (forget everything). A model that fails to load leaves the current one in force.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
from geometry_msgs.msg import PointStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from fwgp_ros import builders
from fwgp_ros.kinematics.wam_dh import JOINT_NAMES, POINT_REACH, plausible_joints, plausible_point
from fwgp_ros.models.model_io import (
    ModelFileError,
    differing_hyperparameters,
    load_model,
    save_model,
)
from fwgp_ros.models.online_learner import Learnt
from fwgp_ros.pairing import StampPairer
from fwgp_ros.parameters import ParameterError
from fwgp_ros.ros import qos
from fwgp_ros.ros.messages import JointStateDecoder, from_stamp, stamp_key
from fwgp_ros.ros.model_msg import model_to_msg
from fwgp_ros.ros.params import declare
from fwgp_ros.ros.periodic import PeriodicNode
from fwgp_ros.ros.runner import run_node
from fwgp_ros.schemas.forward_model_learner import PARAMS
from fwgp_ros.timing import stamp_seconds

# Every sample matters to the learner: reliable, with room for a 100 ms stall at 500 Hz.
SAMPLES = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)


class ForwardModelLearnerNode(PeriodicNode):
    def __init__(self) -> None:
        super().__init__("forward_model_learner")
        p = declare(self, PARAMS, self.on_parameter)
        self.p = p
        try:
            gp = builders.sparse_gp(p)
        except ValueError as exc:
            raise ParameterError(str(exc)) from exc
        if p["initial_model"]:
            try:
                gp = load_model(p["initial_model"], 7, 3, p["max_basis_size"])
            except ModelFileError as exc:
                raise ParameterError(f"parameter 'initial_model': {exc}") from exc
            self.get_logger().info(f"starting from {p['initial_model']} ({gp.size} bases)")
        self.learner = builders.online_learner(p, gp)
        if p["initial_model"]:
            self.warn_if_differing()
        self.model_file = Path(p["model_file"])
        if p["autosave_period"] > 0 and not self.model_file.resolve().parent.is_dir():
            raise ParameterError(f"parameter 'model_file': no folder {self.model_file.parent} "
                                 "to autosave into")
        self.decoder = JointStateDecoder(JOINT_NAMES)
        self.pairer = StampPairer(p["pair_buffer"])
        self.pending: list[tuple[float, np.ndarray, np.ndarray]] = []
        self.saved_at = time.monotonic()
        self.update_times: list[float] = []
        self.counts = {"bad_states": 0, "bad_points": 0, "failed_saves": 0}
        self.pub = self.create_publisher(Float64MultiArray, "fwgp/model",
                                         qos.model_qos(self.lockstep))
        self.subscribe(JointState, "joint_states", self.on_state, SAMPLES)
        self.subscribe(PointStamped, "task_space/measured", self.on_point, SAMPLES)
        self.create_service(Trigger, "~/save_model", self.on_save)
        self.create_service(Trigger, "~/load_model", self.on_load)
        self.create_service(Trigger, "~/reset", self.on_reset)
        self.publish_model()

    def on_parameter(self, name: str, value: object) -> None:
        """``model_file`` set live: the next save or load uses it."""
        if name == "model_file":
            self.model_file = Path(str(value))
            if not self.model_file.resolve().parent.is_dir():
                self.get_logger().warning(f"model_file: no folder {self.model_file.parent}: "
                                          "saves fail until it exists")

    def on_state(self, msg: JointState) -> None:
        try:
            theta = self.decoder.decode(msg, "position")
            if not plausible_joints(theta):
                raise ValueError(f"joints outside their limits: {np.round(theta, 3).tolist()}")
        except ValueError as exc:
            self.reject("bad_states", "joint_states", exc)
            return
        if not self.from_the_future("joint_states", from_stamp(msg.header.stamp)):
            self.keep(self.pairer.add_joints(stamp_key(msg), theta))

    def on_point(self, msg: PointStamped) -> None:
        x = np.array([msg.point.x, msg.point.y, msg.point.z])
        if not plausible_point(x):
            self.reject("bad_points", "task_space/measured",
                        f"{x.tolist()} is not a point within {POINT_REACH} m of wam_base")
            return
        if not self.from_the_future("task_space/measured", from_stamp(msg.header.stamp)):
            self.keep(self.pairer.add_point(stamp_key(msg), x))

    def keep(self, pair: tuple[Any, ...] | None) -> None:
        if pair is not None:
            (sec, nanosec), theta, x = pair
            self.input_stamp = stamp_seconds(sec, nanosec)
            self.pending.append((self.input_stamp, theta, x))
            self.trigger()

    def tick(self) -> None:
        for stamp, theta, x in self.pending:
            started, updates = time.perf_counter(), self.learner.updates
            learnt = self.learner.learn(stamp, theta, x)
            if learnt is Learnt.REJECTED:
                self.throttled("error", f"update rejected: {self.learner.last_error}",
                               key="rejected_updates")
            elif learnt is Learnt.REFUSED:
                self.throttled("warning", "samples refused as outliers against the model "
                               f"({self.learner.gate.refused} so far)", period=5.0,
                               key="outliers")
            else:
                if self.learner.updates > updates:  # not a sample that only entered the mean
                    self.update_times.append(time.perf_counter() - started)
                if learnt is Learnt.SNAPSHOT_DUE:
                    self.publish_model()
        self.pending.clear()
        period = self.p["autosave_period"]
        if period > 0 and time.monotonic() - self.saved_at >= period:
            try:
                self.save()
            except (OSError, ModelFileError) as exc:
                self.saved_at = time.monotonic()  # retry after another period, not every tick
                self.counts["failed_saves"] += 1
                self.throttled("error", f"autosave to {self.model_file} failed: {exc}",
                               period=10.0, key="failed_saves")

    def publish_model(self) -> None:
        self.pub.publish(model_to_msg(self.learner.gp, self.learner.sample_stamp))

    def save(self) -> str:
        gp = self.learner.gp
        save_model(gp, self.model_file)
        self.saved_at = time.monotonic()
        return f"saved {gp.size} bases, {gp.n_seen} samples to {self.model_file}"

    def on_save(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        try:
            res.message = self.save()
            res.success = True
        except (OSError, ModelFileError) as exc:
            res.success, res.message = False, f"cannot save {self.model_file}: {exc}"
        self.throttled("info", res.message, key="save_model")  # anyone may call it, at any rate
        return res

    def on_load(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        try:
            self.learner.gp = load_model(self.model_file, 7, 3, self.p["max_basis_size"])
        except ModelFileError as exc:
            res.success, res.message = False, f"kept the current model: {exc}"
            self.throttled("error", res.message, key="load_model")
            return res
        self.learner.average.restart()  # the samples taken so far belong to the model replaced
        self.publish_model()
        self.warn_if_differing()
        res.success, res.message = (
            True, f"loaded {self.learner.gp.size} bases from {self.model_file}")
        self.throttled("info", res.message, key="load_model")
        return res

    def warn_if_differing(self) -> None:
        """A loaded model learns with the hyper-parameters its arrays were computed with: say
        where they are not the node's (a user tuning them would otherwise see no effect)."""
        differing = differing_hyperparameters(self.learner.gp, builders.sparse_gp(self.p))
        if differing:
            self.throttled("warning", "the loaded model learns with its own file's values, not "
                           f"this node's parameters: {', '.join(differing)} (file (parameter))",
                           key="differing_hyperparameters")

    def on_reset(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        self.learner.gp = builders.sparse_gp(self.p)
        self.learner.average.restart()
        self.publish_model()
        res.success, res.message = True, "model reset to untrained"
        self.throttled("info", res.message, key="reset")
        return res

    def node_diagnostics(
        self, loop: dict[str, float]
    ) -> tuple[dict[str, float | int | str], list[str]]:
        times = np.array(self.update_times or [0.0]) * 1e6
        self.update_times = []
        gp, gate = self.learner.gp, self.learner.gate
        figures: dict[str, float | int | str] = {
            "basis_size": gp.size, "basis_added": gp.n_added, "samples_seen": gp.n_seen,
            "updates": self.learner.updates, "rejected_updates": self.learner.rejected,
            "update_p50_us": float(np.percentile(times, 50)),
            "update_p99_us": float(np.percentile(times, 99)),
            **self.counts, **{f"pairs_dropped_{k}": v for k, v in self.pairer.dropped.items()},
            "stamp_restarts": self.pairer.restarts, "outliers_refused": gate.refused,
            "outlier_gate_reopened": gate.reopened,
            "mean_restarts": self.learner.average.restarts,
        }
        problems = [] if gp.n_seen else ["no samples yet"]
        return figures, problems


def main(args: list[str] | None = None) -> int:
    return run_node(ForwardModelLearnerNode, "forward_model_learner", args)


if __name__ == "__main__":
    raise SystemExit(main())
