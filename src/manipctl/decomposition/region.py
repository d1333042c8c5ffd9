"""The operating region Omega x Xi over which the decomposition is bounded (methods §3.2)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from manipctl.description.robot import Robot
from manipctl.errors import ConfigError

__all__ = ["EXACT_CORNER_JOINTS", "SAMPLED_CORNERS", "OperatingRegion", "region_from_trajectory",
           "region_from_limits", "region_for_certificate", "CERTIFICATE_MARGINS"]

#: Up to this many joints every corner of the angle box is enumerated; beyond, SAMPLED_CORNERS are drawn.
EXACT_CORNER_JOINTS = 8
SAMPLED_CORNERS = 256


def _box(lo, hi, name: str) -> np.ndarray:
    box = np.stack([np.asarray(lo, float), np.asarray(hi, float)], axis=1)
    if not np.all(np.isfinite(box)):
        raise ConfigError(f"region.{name}: bounds must be finite (got {box.tolist()})")
    if np.any(box[:, 0] > box[:, 1]):
        raise ConfigError(f"region.{name}: lower bound above upper bound (got {box.tolist()})")
    box.setflags(write=False)
    return box


@dataclass(frozen=True)
class OperatingRegion:
    """Box of joint states times a payload interval.

    Attributes
    ----------
    q, qd, qdd : ndarray, shape (N, 2)
        Lower and upper ends per joint: rad, rad/s, rad/s^2.
    payload : tuple (lo, hi)
        Payload mass interval Xi, kg.
    origin : str
        How the box was made (for reports).
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    payload: tuple[float, float]
    origin: str = ""

    def __post_init__(self):
        object.__setattr__(self, "q", _box(self.q[:, 0], self.q[:, 1], "q"))
        object.__setattr__(self, "qd", _box(self.qd[:, 0], self.qd[:, 1], "qd"))
        object.__setattr__(self, "qdd", _box(self.qdd[:, 0], self.qdd[:, 1], "qdd"))
        lo, hi = (float(v) for v in self.payload)
        if not (np.isfinite(lo) and np.isfinite(hi)) or lo < 0 or lo > hi:
            raise ConfigError(f"region.payload: need 0 <= lo <= hi, finite (got {self.payload})")
        object.__setattr__(self, "payload", (lo, hi))

    @property
    def n(self) -> int:
        return self.q.shape[0]

    @property
    def lower(self) -> np.ndarray:
        """Lower corner of the (3N + 1)-dimensional box (q, qd, qdd, payload)."""
        return np.concatenate([self.q[:, 0], self.qd[:, 0], self.qdd[:, 0], [self.payload[0]]])

    @property
    def upper(self) -> np.ndarray:
        return np.concatenate([self.q[:, 1], self.qd[:, 1], self.qdd[:, 1], [self.payload[1]]])

    def sample(self, rng: np.random.Generator, count: int) -> np.ndarray:
        """Uniform samples of the box, shape (count, 3N + 1): columns q, qd, qdd, payload."""
        lo, hi = self.lower, self.upper
        return lo + (hi - lo) * rng.random((count, lo.size))

    def corners(self, rng: np.random.Generator) -> np.ndarray:
        """Corners of the angle box at both payload ends, with qd, qdd at random box vertices.

        All 2^N corners for N <= :data:`EXACT_CORNER_JOINTS` (8); beyond, :data:`SAMPLED_CORNERS` (256)
        corners drawn at random from ``rng`` (2^N would be exponential in the joints: 2^50 for a 50-joint
        file never finishes). The random points of the decomposition cover the box either way.
        """
        n = self.n
        if n <= EXACT_CORNER_JOINTS:
            selections = [np.array([(bits >> k) & 1 for k in range(n)]) for bits in range(2**n)]
        else:
            selections = list(rng.integers(0, 2, (SAMPLED_CORNERS, n)))
        rows = []
        for sel in selections:
            q = self.q[np.arange(n), sel]
            for m in self.payload:
                vd = self.qd[np.arange(n), rng.integers(0, 2, n)]
                va = self.qdd[np.arange(n), rng.integers(0, 2, n)]
                rows.append(np.concatenate([q, vd, va, [m]]))
        return np.array(rows)

    def describe(self) -> dict:
        return {"q": self.q.tolist(), "qd": self.qd.tolist(), "qdd": self.qdd.tolist(),
                "payload": list(self.payload), "origin": self.origin}

    @classmethod
    def from_describe(cls, d: dict) -> "OperatingRegion":
        """The region :meth:`describe` wrote (its floats are written exactly by ``tolist``)."""
        return cls(q=np.asarray(d["q"], float), qd=np.asarray(d["qd"], float), qdd=np.asarray(d["qdd"], float),
                   payload=tuple(d["payload"]), origin=d.get("origin", ""))


def region_from_trajectory(robot: Robot, trajectory, *, margin_q: float = 0.1, velocity_factor: float = 1.5,
                           acceleration_factor: float = 1.5, min_velocity: float = 0.05,
                           min_acceleration: float = 0.1, payload_range: tuple[float, float] | None = None,
                           n_eval: int = 2001) -> OperatingRegion:
    """Trajectory envelope +- ``margin_q`` in angle (clipped to the joint limits), and symmetric
    velocity / acceleration boxes of ``factor x`` the peak desired values (methods §3.2: 1.5-2x).

    ``trajectory`` is a :class:`manipctl.trajectory.Trajectory`; ``payload_range`` defaults to the robot's.
    """
    if margin_q < 0 or velocity_factor < 1 or acceleration_factor < 1:
        raise ConfigError("region: need margin_q >= 0 and velocity/acceleration factors >= 1 "
                          f"(got {margin_q}, {velocity_factor}, {acceleration_factor})")
    s, qlo, qhi = _envelope(robot, trajectory, margin_q, n_eval)
    vmax = np.maximum(velocity_factor * np.abs(s.qd).max(axis=0), min_velocity)
    amax = np.maximum(acceleration_factor * np.abs(s.qdd).max(axis=0), min_acceleration)
    return _symmetric_region(robot, qlo, qhi, vmax, amax, payload_range,
                             f"trajectory envelope +-{margin_q} rad, {velocity_factor}x peak qd, "
                             f"{acceleration_factor}x peak qdd")


def _envelope(robot: Robot, trajectory, margin_q: float, n_eval: int):
    """The desired motion sampled at ``n_eval`` points and its angle range +- ``margin_q`` (clipped to the
    joint limits): (sample, q_lo, q_hi)."""
    if trajectory.n != robot.n:
        raise ConfigError(f"region: trajectory has {trajectory.n} joints, robot {robot.name!r} has {robot.n}")
    s = trajectory.evaluate(np.linspace(0.0, trajectory.duration, n_eval))
    lim = robot.q_limits()
    qmin, qmax = s.q.min(axis=0), s.q.max(axis=0)
    tol = 1e-9 * np.maximum(1.0, np.abs(lim))
    out = np.flatnonzero((qmin < lim[:, 0] - tol[:, 0]) | (qmax > lim[:, 1] + tol[:, 1]))
    if out.size:  # the region would be clipped away from the motion: bounds that do not cover it
        i = int(out[0])
        raise ConfigError(f"trajectory: joint {robot.joint_names[i]!r} moves over [{qmin[i]:.4g}, {qmax[i]:.4g}] rad, "
                          f"outside its limits [{lim[i, 0]:.4g}, {lim[i, 1]:.4g}] rad")
    return s, np.maximum(s.q.min(axis=0) - margin_q, lim[:, 0]), np.minimum(s.q.max(axis=0) + margin_q, lim[:, 1])


def _symmetric_region(robot: Robot, qlo, qhi, vmax, amax, payload_range, origin: str) -> OperatingRegion:
    pr = robot.payload.mass_range if payload_range is None else payload_range
    return OperatingRegion(q=np.stack([qlo, qhi], 1), qd=np.stack([-vmax, vmax], 1),
                           qdd=np.stack([-amax, amax], 1), payload=tuple(pr), origin=origin)


#: Default error margins (q rad, qd rad/s, qdd rad/s^2) of :func:`region_for_certificate`: the region a
#: certificate is computed on must contain the desired motion plus every error the certificate allows;
#: the acceleration margin covers the start-up transient of a drive without gravity feed-forward.
CERTIFICATE_MARGINS = (0.1, 0.5, 10.0)


def region_for_certificate(robot: Robot, trajectory, *, margins: tuple[float, float, float] = CERTIFICATE_MARGINS,
                           payload_range: tuple[float, float] | None = None, n_eval: int = 2001) -> OperatingRegion:
    """The desired motion's envelope plus additive error margins: q in [min q_d - m_q, max q_d + m_q]
    (clipped to the joint limits), |qd| <= max |qd_d| + m_qd, |qdd| <= max |qdd_d| + m_qdd.

    A certificate holds only if its certified errors stay inside these margins (the region check)."""
    mq, mv, ma = (float(v) for v in margins)
    if not all(np.isfinite(v) and v > 0 for v in (mq, mv, ma)):
        raise ConfigError(f"region margins: need three finite values > 0 (got {margins})")
    s, qlo, qhi = _envelope(robot, trajectory, mq, n_eval)
    return _symmetric_region(robot, qlo, qhi, np.abs(s.qd).max(axis=0) + mv, np.abs(s.qdd).max(axis=0) + ma,
                             payload_range,
                             f"trajectory envelope + error margins {mq:g} rad, {mv:g} rad/s, {ma:g} rad/s^2")


def region_from_limits(robot: Robot, *, qdd_max: float | np.ndarray = 5.0,
                       payload_range: tuple[float, float] | None = None) -> OperatingRegion:
    """The whole joint-limit box, the velocity limits, and +- ``qdd_max`` rad/s^2."""
    n = robot.n
    amax = np.broadcast_to(np.asarray(qdd_max, float), (n,))
    pr = robot.payload.mass_range if payload_range is None else payload_range
    return OperatingRegion(q=robot.q_limits(), qd=robot.qd_limits(), qdd=np.stack([-amax, amax], 1),
                           payload=tuple(pr), origin="joint limits")
