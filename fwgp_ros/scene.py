"""What a 3-D viewer shows of a run: the arm's skeleton, the ball on its string, and trails of
the desired and the measured point, as plain arrays in ``wam_base`` (``wam_markers`` turns them
into a ``visualization_msgs/MarkerArray``). Every input is checked: a viewer must not draw,
or crash on, a NaN or a point from another planet."""

from __future__ import annotations

from collections import deque

import numpy as np
from numpy.typing import NDArray

from fwgp_ros.kinematics.wam_dh import frame_origins, plausible_joints, plausible_point

FloatArray = NDArray[np.float64]


class Trail:
    """The last ``length`` points of a stream, oldest first."""

    def __init__(self, length: int) -> None:
        self.points: deque[FloatArray] = deque(maxlen=length)

    def add(self, point: FloatArray) -> bool:
        """Keep ``point`` if it is a plausible position; whether it was kept."""
        if not plausible_point(point):
            return False
        self.points.append(np.array(point, dtype=float))
        return True

    def array(self) -> FloatArray:
        return np.array(self.points).reshape(-1, 3)


class Scene:
    def __init__(self, trail_length: int) -> None:
        self.skeleton = np.zeros((0, 3))
        self.ball: FloatArray | None = None
        self.desired, self.measured = Trail(trail_length), Trail(trail_length)

    def set_joints(self, theta: FloatArray) -> bool:
        if not plausible_joints(theta):
            return False
        self.skeleton = frame_origins(theta)
        return True

    def set_ball(self, point: FloatArray) -> bool:
        if not plausible_point(point):
            return False
        self.ball = np.array(point, dtype=float)
        return True
