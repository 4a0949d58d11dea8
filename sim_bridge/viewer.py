"""MuJoCo's passive viewer on the running simulation, in its own thread at its own rate.

The loop hands over the joint positions under a lock (a copy of a few numbers); the viewer's
thread puts them into a shadow ``MjData``, computes its kinematics and draws it. So a slow
window never slows the control loop, and the viewer never reads data ``mj_step`` is writing.
Without a display GLFW cannot start; MuJoCo would then abort the whole process, so the display
is probed first through GLFW itself, which only returns false.
"""

from __future__ import annotations

import threading
import warnings

import mujoco
import numpy as np


def display_problem() -> str:
    """'' when a window can be opened, else why not."""
    import glfw

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # GLFW's own warning repeats what we say in one line
        if not glfw.init():
            return "no display (GLFW could not initialise: is DISPLAY set?)"
    return ""


class PassiveView:
    def __init__(self, model: mujoco.MjModel, rate_hz: float) -> None:
        import mujoco.viewer

        self.model = model
        self.shadow = mujoco.MjData(model)
        self.qpos = self.shadow.qpos.copy()
        self.lock = threading.Lock()
        self.period = 1.0 / rate_hz
        self.stopped = threading.Event()
        self.handle = mujoco.viewer.launch_passive(model, self.shadow)
        self.thread = threading.Thread(target=self._draw, name="mujoco_viewer", daemon=True)
        self.thread.start()

    def offer(self, qpos: np.ndarray) -> None:
        """The loop's side: the latest positions, drawn at the viewer's next frame."""
        with self.lock:
            self.qpos[:] = qpos

    def running(self) -> bool:
        return self.handle.is_running() and not self.stopped.is_set()

    def _draw(self) -> None:
        while not self.stopped.wait(self.period) and self.handle.is_running():
            with self.lock:
                self.shadow.qpos[:] = self.qpos
            with self.handle.lock():
                mujoco.mj_kinematics(self.model, self.shadow)
            self.handle.sync()

    def close(self) -> None:
        self.stopped.set()
        self.thread.join(timeout=1.0)
        self.handle.close()
