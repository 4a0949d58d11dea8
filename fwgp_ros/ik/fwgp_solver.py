"""The FWGP IK's rule per period, ROS-free: one implementation for ``ik_optimizer`` and the
headless runner.

The model in force is, in real time, the newest to arrive; in lockstep and in the headless loop
the one in force at the state's stamp (:class:`~fwgp_ros.ik.delayed_model.DelayedModels`). The
desired point is moved by the target correction, then the model is inverted by the
rate-limited CG. A model that is not finite at the joints is dropped: the IK holds until the
next one comes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from fwgp_ros.ik.cg_inverse import ForwardModel, IKResult
from fwgp_ros.ik.delayed_model import DelayedModels
from fwgp_ros.ik.rate_limited import RateLimitedIK
from fwgp_ros.ik.target_correction import TargetCorrection
from fwgp_ros.ik.variance_penalty import inverted_model
from fwgp_ros.models.sogp import SparseOnlineGP

FloatArray = NDArray[np.float64]
Prepared = tuple[int, ForwardModel, int]  # basis size, what CG inverts, penalty residuals


def prepared(gp: SparseOnlineGP, beta: float) -> Prepared:
    """A model as the IK inverts it: an O(m³) snapshot, made once per model."""
    return (gp.size, *inverted_model(gp, beta))


class FwgpSolver:
    def __init__(self, ik: RateLimitedIK, correction: TargetCorrection,
                 model_delay: float) -> None:
        self.ik = ik
        self.correction = correction
        self.delayed: DelayedModels[Prepared] = DelayedModels(model_delay)
        self.in_force: Prepared | None = None
        self.failed = False  # the model in force was not finite: hold until the next

    def add_model(self, stamp: float, model: Prepared, by_stamp: bool) -> None:
        """A published model: queued to come in force at its stamp (``by_stamp``), or in
        force at once."""
        if by_stamp:
            self.delayed.add(stamp, model)
        else:
            self.use(model)

    def use(self, model: Prepared) -> None:
        self.in_force, self.failed = model, False

    def model_known(self, t: float) -> bool:
        return self.delayed.known(t)

    def take_model(self, t: float) -> None:
        """The model in force at the state stamped ``t``, by stamp."""
        taken = self.delayed.take(t)
        if taken is not None:
            self.use(taken)

    @property
    def basis_size(self) -> int:
        return 0 if self.in_force is None else self.in_force[0]

    def can_act(self) -> bool:
        return self.basis_size > 0 and not self.failed

    def solve(self, x_desired: FloatArray, q: FloatArray, share: float = 1.0) -> IKResult:
        """One rate-limited inversion over ``share`` periods (:meth:`RateLimitedIK.step`);
        ValueError (and the model dropped) if it is not finite at ``q``. The target is then
        :meth:`hold`."""
        assert self.in_force is not None
        if self.correction.enabled:
            x_desired = self.correction.corrected(x_desired)
        _, forward, penalties = self.in_force
        try:
            return self.ik.step(forward, x_desired, q, penalties, share)
        except ValueError:
            self.failed = True
            raise

    def hold(self, q: FloatArray) -> FloatArray:
        return self.ik.hold(q)
