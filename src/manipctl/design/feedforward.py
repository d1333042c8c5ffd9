"""The inverse-dynamics feed-forward: the voltage the nominal full model needs to follow the desired motion.

The decentralized nominal feed-forward of the thesis, ``(qddd_d - abar_i . x_di) / bbar_i`` per joint, ignores
the coupling between the joints; on an arm whose link inertia is comparable to the reflected rotor inertia it
leaves a jerk residual at the desired state of hundreds to thousands of rad/s^3 (docs/certificates.md §7).
The inverse-dynamics feed-forward is the exact model-B inverse at a nominal payload ``m0``::

    uff(t) = B(x_d, m0)^-1 (qddd_d - A(x_d, m0) x_d - c(x_d, m0))

so that at ``m0`` the desired motion is a solution of the true model and the only residual left is the
payload mismatch. It is still an open-loop time function per joint (each drive receives its own schedule,
as with the joint feed-forward): the feedback stays decentralized. :class:`InverseDynamicsFeedforward` is
plain data (the robot's lossless form and ``m0``), so a design that uses it stays reloadable.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["InverseDynamicsFeedforward", "FEEDFORWARD_MODELS"]

#: ``DesignOptions.feedforward_model`` values: the thesis's per-joint nominal feed-forward, or the nominal
#: full model's inverse dynamics.
FEEDFORWARD_MODELS = ("joint", "inverse-dynamics")


@dataclass(frozen=True)
class InverseDynamicsFeedforward:
    """Model-B inverse dynamics of ``robot`` (its :meth:`~manipctl.description.Robot.to_dict`) at payload
    ``payload`` (kg): :meth:`evaluate` gives the feed-forward voltage (n_t, N) along a trajectory."""

    robot: dict
    payload: float
    _model: list = field(default_factory=list, repr=False, compare=False)

    @classmethod
    def for_model(cls, model, payload: float | None = None) -> "InverseDynamicsFeedforward":
        """The feed-forward of ``model``'s robot at ``payload`` (default: the middle of its payload range)."""
        robot = model.robot
        if payload is None:
            lo, hi = robot.payload.mass_range
            payload = 0.5 * (float(lo) + float(hi))
        return cls(robot=robot.to_dict(), payload=float(payload))

    def to_dict(self) -> dict:
        return {"robot": self.robot, "payload": float(self.payload)}

    @classmethod
    def from_dict(cls, data: dict) -> "InverseDynamicsFeedforward":
        return cls(robot=data["robot"], payload=float(data["payload"]))

    def model(self):
        if not self._model:
            from manipctl.description import Robot
            from manipctl.dynamics.integrated import build_model

            self._model.append(build_model(Robot.from_dict(self.robot)))
        return self._model[0]

    def evaluate(self, times, trajectory) -> np.ndarray:
        """uff at ``times`` (s) along ``trajectory``, (n_t, N), V."""
        from manipctl.dynamics.modelb import jerk_parts

        s = trajectory.evaluate(np.atleast_1d(np.asarray(times, float)))
        Z = np.concatenate([s.q, s.qd, s.qdd, np.full((s.q.shape[0], 1), self.payload)], axis=1)
        rest, B = jerk_parts(self.model(), Z)
        return np.linalg.solve(B, (s.qddd - rest)[..., None])[..., 0]
