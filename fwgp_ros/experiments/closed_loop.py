"""Algorithm 1 of the paper in one process: observe, command, invert, control, step.

Each period runs the same core objects as the nodes, in the order a lockstep pipeline runs
them: the IK method observes the state's (θ, θ̇, x) sample, the commander gives x_d one period
ahead (the commander node's ``lookahead``), the method returns the joint target for it and its
velocity, the controller turns the target stream into a torque at the state's stamp
(``pipelined``: only the targets stamped up to it, so the one solved a period before), the
simulator steps. No middleware, no wall clock: a run depends only on its configuration and
seed.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwgp_ros.control.joint_tracker import JointTracker
from fwgp_ros.ik.base import IKMethod
from fwgp_ros.kinematics.wam_dh import JOINT_LOWER, JOINT_UPPER
from fwgp_ros.timing import as_stamped
from fwgp_ros.trajectories.commander import TrajectoryCommander
from fwgp_ros.vector_checks import all_finite, all_within, any_abs_above
from sim_bridge.measurement_noise import MeasurementNoise
from sim_bridge.wam import WamSim

FloatArray = NDArray[np.float64]
DIVERGED_PAST_LIMIT = 0.1  # rad past a joint limit: the method has lost the arm
DIVERGED_SPEED = 50.0  # rad/s, ten times the WAM's fastest joint: the physics blew up
_SPEED_BOUND = np.full(7, DIVERGED_SPEED)
_LOWEST, _HIGHEST = JOINT_LOWER - DIVERGED_PAST_LIMIT, JOINT_UPPER + DIVERGED_PAST_LIMIT
COLUMNS = {"t": 1, "desired": 3, "actual": 3, "end_effector": 3, "measured": 3, "q": 7,
           "qd": 7, "effort": 7, "target": 7, "torque": 7, "ik_seconds": 1}
RECORDED = ("t", "desired", "actual", "end_effector", "measured", "q", "qd", "effort", "target",
            "torque")  # the columns but the IK's timing, in the order run() fills them


@dataclass(frozen=True)
class World:
    """What the controller does not know about the robot it drives."""

    name: str
    measurement_noise_std: float = 0.0  # m, Gaussian, on the measured task-space point
    joint_damping: tuple[float, ...] = (0.0,) * 7  # N m s/rad, in the simulator only
    joint_friction: tuple[float, ...] = (0.0,) * 7  # N m (Coulomb), in the simulator only
    mass_scale: tuple[float, ...] = (1.0,) * 7  # of each link's mass and inertia, controller


@dataclass
class Trace:
    """What a run produced, one row per control period, plus the method's figures once per
    ``figures_period`` and the commander's description of each command it accepted;
    ``diverged`` says why a run was stopped early ('' if it was not)."""

    columns: dict[str, FloatArray]
    figures: list[tuple[float, dict[str, float]]] = field(default_factory=list)
    commands: list[tuple[float, dict[str, Any]]] = field(default_factory=list)  # as accepted
    diverged: str = ""
    wall_seconds: float = 0.0
    lookahead: float = 0.002  # s: row k's desired point is for t[k] + lookahead
    period: float = 0.002  # s between rows

    def __getattr__(self, name: str) -> FloatArray:
        try:
            return self.__dict__["columns"][name]
        except KeyError:
            raise AttributeError(name) from None


class ClosedLoop:
    def __init__(
        self,
        method: IKMethod,
        sim: WamSim,
        tracker: JointTracker,
        commander: TrajectoryCommander,
        tracked: str = "end_effector",
        measurement_noise_std: float = 0.0,
        seed: int = 0,
        lookahead: float = 0.002,
        pipelined: bool = False,
    ) -> None:
        self.method, self.sim, self.tracker = method, sim, tracker
        self.commander = commander
        self.tracked = tracked
        self.noise_std = measurement_noise_std
        self.noise = MeasurementNoise(seed)  # the simulator node's, with its noise_seed
        self.lookahead = lookahead
        self.pipelined = pipelined

    def tracked_point(self) -> FloatArray:
        return self.sim.ball_position() if self.tracked == "ball" else self.sim.tool_position()

    def run(
        self,
        duration: float,
        commands: list[tuple[float, str]] = (),  # type: ignore[assignment]
        figures_period: float = 1.0,
        progress: Callable[[float, Trace], None] | None = None,
    ) -> Trace:
        """Run ``duration`` s of sim time, applying each (sim time, command) when it is due;
        ``progress`` is called once per ``figures_period`` with the trace so far."""
        n = round(duration / self.sim.control_period)
        rows = {k: np.full((n, d), np.nan) for k, d in COLUMNS.items()}
        trace = Trace(rows, lookahead=self.lookahead, period=self.sim.control_period)
        recorded = [rows[k] for k in RECORDED]  # filled in this order each period
        ik_seconds = rows["ik_seconds"]
        pending = sorted(commands)
        next_figures = 0.0
        started = time.perf_counter()
        for k in range(n):
            t = as_stamped(self.sim.time)  # the state's stamp, as the nodes read it
            while pending and pending[0][0] <= t + 1e-9:
                trace.commands.append((t, self.commander.command(pending.pop(0)[1], t)))
            q, qd = self.sim.positions, self.sim.velocities
            actual = self.tracked_point()
            measured = actual
            if self.noise_std > 0:
                measured = actual + self.noise.of_state(self.sim.time, self.noise_std)
            self.method.observe(t, q, qd, measured)
            x_d = self.commander.position(t + self.lookahead)
            t_d = as_stamped(t + self.lookahead)  # the desired point's and the target's stamp
            tic = time.perf_counter()
            target = self.method.step(x_d, q, t_d)
            velocity = self.method.velocity()
            ik_seconds[k] = time.perf_counter() - tic
            # the guard on sim time, the controller node's clock in lockstep
            if not self.pipelined:
                self.tracker.add_target(t, q, t_d, target, velocity)
            tau, _ = self.tracker.torque(t, q, qd, hold=False)
            if self.pipelined:  # the first target is for the next state
                self.tracker.add_target(t, q, t_d, target, velocity)
            tool = actual if self.tracked == "end_effector" else self.sim.tool_position()
            for column, value in zip(recorded, (t, x_d, actual, tool, measured, q, qd,
                                                self.sim.applied_torque, target, tau)):
                column[k] = value
            if t >= next_figures - 1e-9:
                trace.figures.append((t, dict(self.method.figures())))
                next_figures += figures_period
                if progress is not None:
                    trace.wall_seconds = time.perf_counter() - started
                    progress(t, trace)
            trace.diverged = self._diverged(q, qd, target)
            if trace.diverged:
                trace.columns = {key: v[: k + 1] for key, v in rows.items()}
                break
            self.sim.step(tau)
        trace.wall_seconds = time.perf_counter() - started
        trace.columns = {key: (v[:, 0] if v.shape[1] == 1 else v)
                         for key, v in trace.columns.items()}
        return trace

    @staticmethod
    def _diverged(q: FloatArray, qd: FloatArray, target: FloatArray) -> str:
        """Why the run must stop, or ''; compiled tests first, as it runs every period."""
        if not (all_finite(q) and all_finite(qd) and all_finite(target)):
            return "NaN or Inf in the joints or the target"
        if any_abs_above(qd, _SPEED_BOUND):
            return f"a joint at {float(np.abs(qd).max()):.0f} rad/s"
        if not all_within(q, _LOWEST, _HIGHEST):
            past = float(np.maximum(JOINT_LOWER - q, q - JOINT_UPPER).max())
            return f"a joint {past:.2f} rad past its limit"
        return ""
