"""``wam_sim``: the MuJoCo WAM behind the same topics a real arm driver would offer.

Each control period it applies the latest valid effort command (or, when commands are older
than ``command_timeout``, the hold: gravity compensation, damping and a spring to the posture
where it began), steps the physics and publishes the state. ``realtime`` steps on the wall
clock; ``lockstep`` waits for the torque computed from the state it just published and
publishes ``/clock``.
"""

from __future__ import annotations

import time

import numpy as np
from geometry_msgs.msg import PointStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from fwgp_ros.kinematics.wam_dh import JOINT_LOWER, JOINT_NAMES, JOINT_UPPER
from fwgp_ros.parameters import ParameterError
from fwgp_ros.ros import qos
from fwgp_ros.ros.messages import joint_state, point_stamped, to_stamp
from fwgp_ros.ros.params import declare
from fwgp_ros.ros.periodic import PeriodicNode
from fwgp_ros.ros.runner import run_node
from fwgp_ros.schemas.wam_sim import PARAMS
from sim_bridge.measurement_noise import MeasurementNoise
from sim_bridge.viewer import PassiveView, display_problem
from sim_bridge.wam import WamSim


class WamSimNode(PeriodicNode):
    def __init__(self) -> None:
        super().__init__("wam_sim")
        p = declare(self, PARAMS, self.on_parameter)
        self.lockstep = p["mode"] == "lockstep"  # the sim itself keeps the clock: no sim time
        self.trigger_timeout = p["lockstep_timeout"]
        if p["tracked_point"] == "ball" and p["model"] != "ball":
            raise ParameterError("parameter 'tracked_point' = 'ball' needs model = 'ball'")
        q0 = np.array(p["initial_positions"])
        if np.any(q0 < JOINT_LOWER) or np.any(q0 > JOINT_UPPER):
            raise ParameterError("parameter 'initial_positions': outside the joint limits")
        self.p = p
        self.q0 = q0
        try:
            self.sim = WamSim(p["model"], self.period, np.array(p["torque_limits"]),
                              np.array(p["joint_damping"]), np.array(p["joint_friction"]),
                              p["string_damping"])
        except ValueError as exc:
            raise ParameterError(f"parameter 'rate_hz': {exc}") from exc
        self.sim_time_at_diag = 0.0
        self.speed_limited_reported = 0
        self.sim.reset(q0)
        self.hold_damping = np.array(p["hold_damping"])
        self.hold_stiffness = np.array(p["hold_stiffness"])
        self.hold_posture: np.ndarray | None = None
        self.noise = MeasurementNoise(p["noise_seed"])

        self.command = np.zeros(7)
        self.command_time = -np.inf  # sim time of the last valid command
        self.loop_closed = False  # lockstep: time starts with the first command
        self.counts = {"commands_rejected": 0, "commands_clamped": 0, "hold_periods": 0}
        self.wall_offset = 0.0  # time.time() − time.monotonic(): realtime stamps are the slots
        self.clock_due = -np.inf  # lockstep: sim time of the next /clock

        self.pub_joints = self.advertise(JointState, "joint_states", qos.STREAM_PUB)
        self.pub_measured = self.advertise(PointStamped, "task_space/measured", qos.STREAM_PUB)
        self.pub_ee = self.advertise(PointStamped, "task_space/end_effector", qos.STREAM_PUB)
        self.pub_ball = (self.advertise(PointStamped, "task_space/ball", qos.STREAM_PUB)
                         if self.sim.has_ball else None)
        self.pub_clock = (self.create_publisher(Clock, "/clock", qos.STREAM_PUB)
                          if self.lockstep else None)
        self.subscribe(Float64MultiArray, "effort_controller/commands", self.on_command,
                       qos.COMMAND)
        self.create_service(Trigger, "~/reset", self.on_reset)
        self.view: PassiveView | None = None
        if p["viewer"]:
            problem = display_problem()
            if problem:
                self.get_logger().warning(f"viewer: {problem}; running without it")
            else:
                self.view = PassiveView(self.sim.model, p["viewer_rate_hz"])
        self.get_logger().info(
            f"{p['mode']} {p['model']} model at {1 / self.period:g} Hz, "
            f"tracking {p['tracked_point']}, "
            f"torque limits {np.round(self.sim.torque_limits, 2).tolist()} N m"
        )

    def on_parameter(self, name: str, value: object) -> None:
        """The hold's gains for its next tick (the noise is read from ``self.p`` every tick)."""
        if name in ("hold_damping", "hold_stiffness"):
            setattr(self, name, np.array(value, dtype=float))

    def on_command(self, msg: Float64MultiArray) -> None:
        tau = np.asarray(msg.data, dtype=float)
        if tau.shape != (7,) or not np.all(np.isfinite(tau)):
            self.counts["commands_rejected"] += 1
            problem = (f"{tau.size} values, expected 7" if tau.shape != (7,)
                       else "NaN or Inf values")
            self.throttled("error", f"rejected effort command: {problem}; keeping the last "
                           "valid command", key="commands_rejected")
            return
        limits = self.sim.torque_limits
        if np.any(np.abs(tau) > limits):
            self.counts["commands_clamped"] += 1
            self.throttled("warning", "effort command above the torque limits: clamped")
            tau = np.clip(tau, -limits, limits)
        self.command = tau
        self.command_time = self.sim.time
        self.input_stamp = self.now()
        self.loop_closed = True
        self.trigger_timeout = self.p["lockstep_timeout"]
        self.trigger()

    def on_reset(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        now = self.sim.time
        self.sim.reset(self.q0)
        self.sim.data.time = now  # stamps must never run backwards
        self.command_time = -np.inf
        self.hold_posture = None  # hold where the reset put the arm
        response.success = True
        response.message = f"reset to {self.q0.tolist()}"
        self.throttled("info", response.message, key="reset")  # anyone may call it, at any rate
        return response

    def torque(self) -> np.ndarray:
        if self.sim.time - self.command_time > self.p["command_timeout"]:
            self.counts["hold_periods"] += 1
            if self.hold_posture is None:
                self.hold_posture = self.sim.positions
            return self.sim.hold_torque(self.hold_damping, self.hold_stiffness,
                                        self.hold_posture)
        self.hold_posture = None
        return self.command

    def publish_state(self) -> None:
        if self.view is not None:
            self.show(self.view)
        stamp = to_stamp(self.sim.time if self.lockstep else self.wall_offset + self.slot)
        self.pub_joints.publish(joint_state(stamp, JOINT_NAMES, self.sim.positions,
                                            self.sim.velocities, self.sim.applied_torque))
        frame = self.p["frame_id"]
        tool = self.sim.tool_position()
        self.pub_ee.publish(point_stamped(stamp, frame, tool))
        ball = self.sim.ball_position() if self.pub_ball is not None else None
        if self.pub_ball is not None:
            self.pub_ball.publish(point_stamped(stamp, frame, ball))
        measured = ball if self.p["tracked_point"] == "ball" else tool
        noise = self.p["measurement_noise_std"]
        if noise > 0:
            measured = measured + self.noise.of_state(self.sim.time, noise)
        self.pub_measured.publish(point_stamped(stamp, frame, measured))
        if self.pub_clock is not None and self.sim.time >= self.clock_due - 1e-9:
            self.pub_clock.publish(Clock(clock=stamp))
            self.clock_due = self.sim.time + self.p["clock_period"]

    def on_start(self) -> None:
        if not self.lockstep:
            self.wall_offset = time.time() - time.monotonic()
        self.sim_time_at_diag = self.sim.time
        if self.lockstep:
            self.publish_state()

    def on_trigger_timeout(self) -> None:
        if self.loop_closed and self.trigger_timeout != self.period:
            self.get_logger().warning("lockstep: no effort command within lockstep_timeout; "
                                      "stepping every period (wall) until one comes")
            self.trigger_timeout = self.period  # a dead controller must not stall the world

    def show(self, view: PassiveView) -> None:
        if view.running():
            view.offer(self.sim.data.qpos)
            return
        self.get_logger().info("viewer: window closed; the simulation goes on")
        view.close()
        self.view = None

    def destroy_node(self) -> None:
        if self.view is not None:
            self.view.close()
        super().destroy_node()

    def tick(self) -> None:
        """Realtime: publish the state of now, then step to the next deadline (as a robot
        samples, then actuates). Lockstep: the command for the last state is in (or timed out):
        step, publish; but no time passes before the first command, so a run does not depend
        on how long its nodes took to start."""
        self.read()
        self.write()

    def read(self) -> None:
        """Realtime: publish the state of now. Lockstep: nothing, the state went out with its
        step. A composed loop runs its controllers between :meth:`read` and :meth:`write`, as
        ros2_control's controller manager does, so the step applies the torque computed from
        the state just read."""
        if not self.lockstep:
            self.publish_state()

    def write(self) -> None:
        """Step with the latest command (or the hold); lockstep: then publish the new state,
        or before the first command the initial state again."""
        if self.lockstep and not self.loop_closed:
            self.throttled("info", "lockstep: waiting for the first effort command before time "
                           "starts; publishing the initial state again", period=5.0)
            self.publish_state()  # for the nodes that joined after it was first sent
            return
        self.sim.step(self.torque())
        if self.lockstep:
            self.publish_state()

    def node_diagnostics(
        self, loop: dict[str, float]
    ) -> tuple[dict[str, float | int | str], list[str]]:
        age = self.sim.time - self.command_time
        rtf = (self.sim.time - self.sim_time_at_diag) / loop["window_s"]
        self.sim_time_at_diag = self.sim.time
        figures: dict[str, float | int | str] = {
            "real_time_factor": rtf, "command_age_s": age if np.isfinite(age) else -1.0,
            "sim_time_s": self.sim.time, "speed_limited_periods": self.sim.speed_limited_steps,
            "speed_capped_steps": self.sim.speed_capped_steps, **self.counts,
        }
        problems = []
        if not np.isfinite(age) or age > self.p["command_timeout"]:
            problems.append("no recent effort command: holding")
        limited = self.sim.speed_limited_steps + self.sim.speed_capped_steps
        if limited > self.speed_limited_reported:
            problems.append("the drives limited a joint's speed (torques beyond the envelope)")
        self.speed_limited_reported = limited
        return figures, problems


def main(args: list[str] | None = None) -> int:
    return run_node(WamSimNode, "wam_sim", args)


if __name__ == "__main__":
    raise SystemExit(main())
