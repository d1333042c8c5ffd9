"""Desired joint trajectories with closed-form derivatives up to jerk (methods §8).

Every trajectory here is a frozen :class:`Trajectory`. Its :meth:`Trajectory.evaluate` returns a
:class:`TrajectorySample` holding the desired position ``q``, velocity ``qd``, acceleration ``qdd``
and jerk ``qddd``, each of shape ``(n_t, N)`` (time-major, never squeezed). All derivatives come
from closed-form expressions; nothing is differentiated numerically.

Profiles
--------
A rest-to-rest move of joint ``i`` from ``q0_i`` by ``delta_i`` in time ``tau`` is
``q_i(t) = q0_i + delta_i f(s)`` with ``s = t / tau`` and the shape function ``f``:

================  ===============================  =======================================
profile           f(s)                             jerk at the ends
================  ===============================  =======================================
``cycloidal``     s - sin(2 pi s) / (2 pi)         4 pi^2 delta / tau^3 at 0+ and tau-
``quintic``       10 s^3 - 15 s^4 + 6 s^5          60 delta / tau^3 at 0+ and tau-
``septic``        35 s^4 - 84 s^5 + 70 s^6 - 20 s^7  0 at both ends (jerk is continuous)
================  ===============================  =======================================

``cycloidal`` is the default (methods §8, reconstructed); ``quintic`` is its named alternative;
``septic`` adds zero jerk at both ends. Position, velocity and acceleration are continuous for all
three. Before ``t = 0`` the start is held and after the end the final point is held, with all
derivatives zero.

Multi-segment moves (:func:`via_points`) chain one rest-to-rest move per segment: the arm comes to
rest (zero velocity and acceleration) at every via point. This is simple and its continuity is
obvious: q, qd and qdd are continuous everywhere. Two smooth alternatives pass through the via
points *without* stopping: ``quintic_spline`` (degree-5 interpolating spline, continuous up to the
4th derivative, at rest at both ends: qd = qdd = 0) and ``septic_spline`` (degree 7, continuous up
to the 6th derivative, qd = qdd = qddd = 0 at both ends), both built with
:func:`scipy.interpolate.make_interp_spline` and differentiated exactly as B-splines.

Conventions
-----------
* Time in s, joint quantities in rad, rad/s, rad/s^2, rad/s^3.
* Where the jerk jumps (a segment boundary), :meth:`Trajectory.evaluate` returns the **right
  limit**: the value a sampled-data controller that samples at ``t_k`` and holds on
  ``[t_k, t_k + dt)`` should see (design.md, sampled-data timing). So at ``t = 0`` a cycloidal
  move's jerk is ``4 pi^2 delta / tau^3`` and at ``t = tau`` it is 0 (the hold).
* A time within ``64`` units in the last place of a segment boundary (relative to
  ``max(1, duration)``) is taken to be *on* the boundary, so that grids ``t_k = k dt`` that miss a
  boundary by rounding still get the boundary's value.
"""

from __future__ import annotations

import functools
import math
import numbers
import pickle
import threading
import warnings
import weakref
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from manipctl.errors import ConfigError

if TYPE_CHECKING:  # scipy.interpolate is imported by the spline profiles, which use it
    from scipy.interpolate import BSpline

__all__ = [
    "PROFILES",
    "REST_TO_REST_PROFILES",
    "SPLINE_PROFILES",
    "Trajectory",
    "TrajectorySample",
    "TrajectoryWarning",
    "check_jerk",
    "cycloidal",
    "default_trajectory",
    "from_config",
    "quintic",
    "robot_default_trajectory",
    "run_trajectory",
    "sample_grid",
    "septic",
    "thesis_move",
    "via_points",
]

REST_TO_REST_PROFILES: tuple[str, ...] = ("cycloidal", "quintic", "septic")
SPLINE_PROFILES: tuple[str, ...] = ("quintic_spline", "septic_spline")
PROFILES: tuple[str, ...] = REST_TO_REST_PROFILES + SPLINE_PROFILES

_TWO_PI = 2.0 * math.pi

# max over s in [0, 1] of |f'(s)|, |f''(s)|, |f'''(s)| for each rest-to-rest shape function.
# cycloidal: f' = 2 sin^2(pi s), f'' = 2 pi sin(2 pi s), f''' = 4 pi^2 cos(2 pi s).
# quintic:   f' = 30 s^2 (1-s)^2 (max at 1/2), f'' = 60 s(1-s)(1-2s) (max at (3-sqrt3)/6),
#            f''' = 60 (1 - 6 s(1-s)) (max at s = 0, 1).
# septic:    f' = 140 s^3 (1-s)^3 (max at 1/2), f'' = 420 s^2 (1-s)^2 (1-2s) (max at (5-sqrt5)/10),
#            f''' = 840 w (1 - 5 w), w = s(1-s) in [0, 1/4] (max |.| = 52.5 at s = 1/2).
_PEAK_FACTORS: dict[str, tuple[float, float, float]] = {
    "cycloidal": (2.0, _TWO_PI, _TWO_PI**2),
    "quintic": (15.0 / 8.0, 10.0 / math.sqrt(3.0), 60.0),
    "septic": (35.0 / 16.0, 84.0 * math.sqrt(5.0) / 25.0, 52.5),
}

# f'''(0) and f'''(1) of each shape function (the jerk just after the start / before the end).
_END_JERK: dict[str, tuple[float, float]] = {
    "cycloidal": (_TWO_PI**2, _TWO_PI**2),
    "quintic": (60.0, 60.0),
    "septic": (0.0, 0.0),
}

# A jerk jump smaller than this fraction of the largest end-jerk magnitude is rounding, not a jump.
_JUMP_RTOL = 1e-9
# Times this many ulps (of max(1, duration)) from a segment boundary count as on the boundary.
_SNAP_ULPS = 64.0

#: ``format`` tag of :meth:`Trajectory.to_dict`.
TRAJECTORY_FORMAT = "manipctl.Trajectory/1"

_CONFIG_KEYS = frozenset({"profile", "q0", "delta", "tau", "points", "durations"})

# The default move (methods §8, a manipctl choice for the PUMA set): q0 = 0, delta = (1.0, 0.8, -0.8) rad,
# tau = 2 s.
_THESIS_DELTA = (1.0, 0.8, -0.8)
_THESIS_TAU = 2.0


#: Memo of :meth:`Trajectory.describe` (a frozen trajectory describes itself once): pickled descriptions.
_DESCRIBE_MEMO: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_DESCRIBE_LOCK = threading.Lock()


class TrajectoryWarning(UserWarning):
    """A trajectory is valid but unsuitable for how it will be used (e.g. a jerk step)."""


# --------------------------------------------------------------------------------------------
# validation helpers (one-line ConfigError messages naming the field)
# --------------------------------------------------------------------------------------------


def _short(value: Any, limit: int = 60) -> str:
    text = repr(value).replace("\n", " ")
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _fail(name: str, problem: str, value: Any = None, show_value: bool = True) -> ConfigError:
    tail = f", got {_short(value)}" if show_value else ""
    return ConfigError(f"trajectory field '{name}': {problem}{tail}")


def _is_real_number(x: Any) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_))


def _scalar(value: Any, name: str, *, positive: bool) -> float:
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if not _is_real_number(value):
        raise _fail(name, "must be a real number", value)
    x = float(value)
    if not math.isfinite(x):
        raise _fail(name, "must be finite", value)
    if positive and not x > 0.0:
        raise _fail(name, "must be > 0", value)
    return x


def _vector(value: Any, name: str, n: int | None = None) -> np.ndarray:
    if isinstance(value, np.ndarray):
        if value.ndim != 1:
            raise _fail(name, f"must be a 1-D array of joint values, got shape {value.shape}",
                        show_value=False)
        items = list(value.tolist())
    elif isinstance(value, Sequence) and not isinstance(value, (str, bytes)):
        items = list(value)
    else:
        raise _fail(name, "must be a list of joint values (rad)", value)
    if len(items) == 0:
        raise _fail(name, "must have at least one joint", value)
    if n is not None and len(items) != n:
        raise _fail(name, f"must have {n} entries (one per joint), has {len(items)}", value)
    for j, x in enumerate(items):
        if not _is_real_number(x):
            raise _fail(f"{name}[{j}]", "must be a real number", x)
        if not math.isfinite(float(x)):
            raise _fail(f"{name}[{j}]", "must be finite", x)
    return np.array(items, dtype=np.float64)


def _matrix(value: Any, name: str) -> np.ndarray:
    if isinstance(value, np.ndarray):
        if value.ndim != 2:
            raise _fail(name, f"must be a 2-D array (n_points, n_joints), got shape {value.shape}",
                        show_value=False)
        rows = list(value)
    elif isinstance(value, Sequence) and not isinstance(value, (str, bytes)):
        rows = list(value)
    else:
        raise _fail(name, "must be a list of joint-space points", value)
    if len(rows) < 2:
        raise _fail(name, f"needs at least 2 points (start and end), has {len(rows)}",
                    show_value=False)
    first = _vector(rows[0], f"{name}[0]")
    out = [first]
    for k in range(1, len(rows)):
        out.append(_vector(rows[k], f"{name}[{k}]", n=first.size))
    return np.array(out, dtype=np.float64)


def _durations(value: Any, name: str, k: int) -> np.ndarray:
    d = _vector(value, name, n=k)
    for j, x in enumerate(d):
        if not x > 0.0:
            raise _fail(f"{name}[{j}]", "must be > 0 (s)", float(x))
    return d


def _profile(value: Any, allowed: Sequence[str] = PROFILES) -> str:
    if not isinstance(value, str) or value not in allowed:
        raise _fail("profile", f"must be one of {', '.join(allowed)}", value)
    return value


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=np.float64)
    a.setflags(write=False)
    return a


# --------------------------------------------------------------------------------------------
# shape functions
# --------------------------------------------------------------------------------------------


def _shape(profile: str, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Shape function f and its first three derivatives in s, for s in [0, 1].

    Parameters
    ----------
    profile : {"cycloidal", "quintic", "septic"}
    s : ndarray, shape (n,)
        Normalised time t / tau, already clipped to [0, 1].

    Returns
    -------
    f, df, d2f, d3f : ndarray, shape (n,)
    """
    if profile == "cycloidal":
        a = _TWO_PI * s
        sin_a = np.sin(a)
        f0 = s - sin_a / _TWO_PI
        f1 = 2.0 * np.sin(math.pi * s) ** 2  # = 1 - cos(2 pi s), without cancellation near 0
        f2 = _TWO_PI * sin_a
        f3 = _TWO_PI**2 * np.cos(a)
    elif profile == "quintic":
        w = s * (1.0 - s)
        f0 = s**3 * (10.0 + s * (-15.0 + 6.0 * s))
        f1 = 30.0 * w * w
        f2 = 60.0 * w * (1.0 - 2.0 * s)
        f3 = 60.0 * (1.0 - 6.0 * w)
    elif profile == "septic":
        w = s * (1.0 - s)
        f0 = s**4 * (35.0 + s * (-84.0 + s * (70.0 - 20.0 * s)))
        f1 = 140.0 * w**3
        f2 = 420.0 * w * w * (1.0 - 2.0 * s)
        f3 = 840.0 * w * (1.0 - 5.0 * w)
    else:  # pragma: no cover - guarded by validation
        raise ValueError(profile)
    return f0, f1, f2, f3


# --------------------------------------------------------------------------------------------
# data
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class TrajectorySample:
    """Desired joint trajectory sampled at the times ``t``.

    Attributes
    ----------
    t : ndarray, shape (n_t,)
        Times, s.
    q, qd, qdd, qddd : ndarray, shape (n_t, N)
        Desired position (rad), velocity (rad/s), acceleration (rad/s^2) and jerk (rad/s^3).
        Read-only, time-major, never squeezed (a scalar ``t`` gives ``n_t = 1``).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    qddd: np.ndarray

    def __post_init__(self):
        for name in ("t", "q", "qd", "qdd", "qddd"):
            object.__setattr__(self, name, _readonly(getattr(self, name)))

    @property
    def n(self) -> int:
        """Number of joints N."""
        return self.q.shape[1]

    @property
    def x(self) -> np.ndarray:
        """Desired subsystem states, shape (n_t, 3N), subsystem-major.

        Row k is ``[q_1, qd_1, qdd_1, q_2, qd_2, qdd_2, ...]`` at ``t[k]``: the model-B state
        layout of methods §0.3.
        """
        x = np.stack([self.q, self.qd, self.qdd], axis=2).reshape(self.q.shape[0], -1)
        x.setflags(write=False)
        return x


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A desired joint-space trajectory: rest-to-rest segments or a smooth spline.

    Build one with :func:`cycloidal`, :func:`quintic`, :func:`septic`, :func:`via_points`,
    :func:`thesis_move` or :func:`from_config`; the fields are validated but the constructors give
    the friendlier messages.

    Attributes
    ----------
    profile : str
        One of :data:`PROFILES`.
    points : ndarray, shape (K+1, N)
        Joint-space points the trajectory passes through at ``knots``, rad.
    durations : ndarray, shape (K,)
        Segment durations, s (all > 0).
    deltas : ndarray, shape (K, N)
        Segment displacements, rad; ``points[k+1] - points[k]`` unless given exactly (a
        point-to-point move keeps the user's ``delta`` bit for bit).
    form : {"point_to_point", "via_points"}
        How the trajectory was specified (decides the keys of :meth:`to_config`).
    knots : ndarray, shape (K+1,)
        Segment boundary times ``[0, cumsum(durations)]``, s (derived).
    """

    profile: str
    points: np.ndarray
    durations: np.ndarray
    deltas: np.ndarray | None = None
    form: str = "via_points"
    knots: np.ndarray = field(init=False, repr=False)
    _splines: tuple[BSpline, ...] | None = field(init=False, repr=False, default=None)

    def __post_init__(self):
        profile = _profile(self.profile)
        if self.form not in ("point_to_point", "via_points"):
            raise _fail("form", "must be 'point_to_point' or 'via_points'", self.form)
        points = _matrix(self.points, "points")
        k = points.shape[0] - 1
        durations = _durations(self.durations, "durations", k)
        if self.deltas is None:
            deltas = np.diff(points, axis=0)
        else:
            deltas = np.asarray(self.deltas, dtype=np.float64)
            if deltas.shape != (k, points.shape[1]) or not np.all(np.isfinite(deltas)):
                raise _fail("deltas", f"must be a finite array of shape {(k, points.shape[1])}",
                            show_value=False)
        if profile in SPLINE_PROFILES and self.form != "via_points":
            raise _fail("profile", "a spline profile needs the 'points' and 'durations' form",
                        profile)
        knots = np.concatenate([[0.0], np.cumsum(durations)])
        object.__setattr__(self, "points", _readonly(points))
        object.__setattr__(self, "durations", _readonly(durations))
        object.__setattr__(self, "deltas", _readonly(deltas))
        object.__setattr__(self, "knots", _readonly(knots))
        if profile in SPLINE_PROFILES:
            degree = 5 if profile == "quintic_spline" else 7
            zeros = np.zeros(points.shape[1])
            ends = [(order, zeros) for order in range(1, (degree + 1) // 2)]
            from scipy.interpolate import BSpline, make_interp_spline

            spline = make_interp_spline(knots, points, k=degree, bc_type=(ends, ends))
            c = spline.c.copy()
            c.setflags(write=False)
            base = BSpline(spline.t, c, degree, extrapolate=False)
            object.__setattr__(self, "_splines",
                               (base, base.derivative(1), base.derivative(2), base.derivative(3)))

    # ---- basic properties ---------------------------------------------------------------

    @property
    def n(self) -> int:
        """Number of joints N."""
        return self.points.shape[1]

    @property
    def n_segments(self) -> int:
        """Number of segments K."""
        return self.durations.size

    @property
    def duration(self) -> float:
        """Time at which the final point is reached, s."""
        return float(self.knots[-1])

    @property
    def q_start(self) -> np.ndarray:
        """Position held before t = 0, shape (N,), rad."""
        return self.points[0]

    @property
    def q_end(self) -> np.ndarray:
        """Position held after :attr:`duration`, shape (N,), rad."""
        return self.points[-1]

    # ---- evaluation ---------------------------------------------------------------------

    def _segment_index(self, t: np.ndarray) -> np.ndarray:
        snap = _SNAP_ULPS * np.finfo(np.float64).eps * max(1.0, self.duration)
        return np.searchsorted(self.knots, t + snap, side="right") - 1

    def _evaluate_array(self, t: np.ndarray) -> np.ndarray:
        """q, qd, qdd, qddd at t (1-D float64) as one array of shape (n_t, 4, N)."""
        n_t, n, k = t.shape[0], self.n, self.n_segments
        idx = self._segment_index(t)
        before = idx < 0
        after = idx >= k
        out = np.empty((n_t, 4, n), dtype=np.float64)
        if self._splines is None:
            seg = np.clip(idx, 0, k - 1)
            tau = self.durations[seg]
            s = np.clip((t - self.knots[seg]) / tau, 0.0, 1.0)
            f0, f1, f2, f3 = _shape(self.profile, s)
            d = self.deltas[seg]
            out[:, 0, :] = self.points[seg] + d * f0[:, None]
            inv_tau = (1.0 / tau)[:, None]
            out[:, 1, :] = d * (f1[:, None] * inv_tau)
            out[:, 2, :] = d * (f2[:, None] * inv_tau**2)
            out[:, 3, :] = d * (f3[:, None] * inv_tau**3)
        else:
            tt = np.clip(t, 0.0, self.duration)
            for order, spl in enumerate(self._splines):
                out[:, order, :] = spl(tt)
        if np.any(before):
            out[before, 0, :] = self.points[0]
            out[before, 1:, :] = 0.0
        if np.any(after):
            out[after, 0, :] = self.points[-1]
            out[after, 1:, :] = 0.0
        return out

    def evaluate(self, t: float | Sequence[float] | np.ndarray) -> TrajectorySample:
        """Desired q, qd, qdd, qddd at the times ``t``.

        Parameters
        ----------
        t : float or array_like, shape (n_t,)
            Times, s. Any real values; before 0 the start is held and after :attr:`duration` the
            end, with zero derivatives.

        Returns
        -------
        TrajectorySample
            Arrays of shape (n_t, N); a scalar ``t`` gives n_t = 1. At a jerk jump the right limit
            is returned (see the module docstring).

        Raises
        ------
        ConfigError
            If ``t`` is not a scalar or 1-D array of finite real numbers.
        """
        tt = _times(t)
        out = self._evaluate_array(tt)
        return TrajectorySample(t=tt, q=out[:, 0, :], qd=out[:, 1, :], qdd=out[:, 2, :],
                                qddd=out[:, 3, :])

    # ---- jerk continuity ----------------------------------------------------------------

    def _jerk_jumps(self) -> tuple[np.ndarray, float]:
        """Jerk jump (right minus left limit) at each knot, shape (K+1, N), and the largest
        one-sided jerk magnitude at any knot (the scale for :data:`_JUMP_RTOL`)."""
        k, n = self.n_segments, self.n
        left = np.zeros((k + 1, n))
        right = np.zeros((k + 1, n))
        if self._splines is None:
            j0, j1 = _END_JERK[self.profile]
            inv_tau3 = (1.0 / self.durations**3)[:, None]
            right[:-1] = j0 * self.deltas * inv_tau3
            left[1:] = j1 * self.deltas * inv_tau3
        elif self.profile == "quintic_spline":
            jerk = self._splines[3]
            right[0] = jerk(0.0)
            left[-1] = jerk(self.duration)
        # septic_spline: qddd = 0 at both ends is imposed by construction; inside it is C^6.
        scale = float(max(np.max(np.abs(left)), np.max(np.abs(right))))
        return right - left, scale

    def jerk_discontinuities(self) -> list[float]:
        """Times (s) at which the desired jerk jumps, in increasing order.

        A jump is counted when some joint's jerk changes by more than ``1e-9`` times the largest
        end-of-segment jerk magnitude. Cycloidal and quintic moves jump at their start and end
        (and at via points, unless adjacent segments happen to meet with equal jerk); septic moves
        and the septic spline never jump; the quintic spline jumps at its start and end.
        """
        jumps, scale = self._jerk_jumps()
        if scale == 0.0:
            return []
        big = np.max(np.abs(jumps), axis=1) > _JUMP_RTOL * scale
        return [float(x) for x in self.knots[big]]

    @property
    def jerk_continuous(self) -> bool:
        """True when the desired jerk has no jump anywhere (including at 0 and the end)."""
        return not self.jerk_discontinuities()

    # ---- envelope -----------------------------------------------------------------------

    def envelope(self) -> dict[str, np.ndarray]:
        """Exact per-joint range of the desired trajectory over all time.

        Returns
        -------
        dict
            ``q_min``, ``q_max`` (rad), ``qd_abs_max`` (rad/s), ``qdd_abs_max`` (rad/s^2),
            ``qddd_abs_max`` (rad/s^3), each shape (N,). For rest-to-rest segments these are the
            closed-form peaks of the shape functions (the position is monotone in each segment);
            for splines the extrema are found at the knots and at the real roots of the next
            derivative of each polynomial piece.
        """
        if self._splines is None:
            c1, c2, c3 = _PEAK_FACTORS[self.profile]
            a = np.abs(self.deltas)
            tau = self.durations[:, None]
            return {
                "q_min": np.min(self.points, axis=0),
                "q_max": np.max(self.points, axis=0),
                "qd_abs_max": np.max(c1 * a / tau, axis=0),
                "qdd_abs_max": np.max(c2 * a / tau**2, axis=0),
                "qddd_abs_max": np.max(c3 * a / tau**3, axis=0),
            }
        from scipy.interpolate import BSpline, PPoly

        base = self._splines[0]
        out = {key: np.empty(self.n) for key in
               ("q_min", "q_max", "qd_abs_max", "qdd_abs_max", "qddd_abs_max")}
        for i in range(self.n):
            pp = PPoly.from_spline(BSpline(base.t, np.array(base.c[:, i]), base.k))
            for order in range(4):
                g = pp.derivative(order) if order else pp
                roots = g.derivative(1).roots(discontinuity=False, extrapolate=False)
                cand = np.concatenate([self.knots, roots[np.isfinite(roots)]])
                cand = cand[(cand >= 0.0) & (cand <= self.duration)]
                vals = g(cand)
                if order == 0:
                    out["q_min"][i], out["q_max"][i] = np.min(vals), np.max(vals)
                else:
                    key = ("qd_abs_max", "qdd_abs_max", "qddd_abs_max")[order - 1]
                    out[key][i] = np.max(np.abs(vals))
        return out

    # ---- description --------------------------------------------------------------------

    def to_config(self) -> dict[str, Any]:
        """The minimal config dict that :func:`from_config` turns back into this trajectory."""
        if self.form == "point_to_point":
            return {
                "profile": self.profile,
                "q0": self.points[0].tolist(),
                "delta": self.deltas[0].tolist(),
                "tau": float(self.durations[0]),
            }
        return {
            "profile": self.profile,
            "points": self.points.tolist(),
            "durations": self.durations.tolist(),
        }

    def to_dict(self) -> dict[str, Any]:
        """Lossless JSON data (:mod:`manipctl.serialization`): profile, form, points, durations, deltas.

        :meth:`from_dict` rebuilds a trajectory whose arrays (and so every evaluation) are the same bits;
        :meth:`describe` is the readable description of run manifests, :meth:`to_config` the study-file form.
        """
        from manipctl import serialization as ser

        return {"format": TRAJECTORY_FORMAT, "profile": self.profile, "form": self.form,
                "points": ser.encode(self.points), "durations": ser.encode(self.durations),
                "deltas": ser.encode(self.deltas)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "Trajectory":
        """Rebuild a trajectory from :meth:`to_dict`.

        Raises
        ------
        ConfigError
            If ``data`` is not trajectory data of this format, or its values are invalid.
        """
        from manipctl import serialization as ser

        if not isinstance(data, Mapping) or data.get("format") != TRAJECTORY_FORMAT:
            got = data.get("format") if isinstance(data, Mapping) else type(data).__name__
            raise ConfigError(f"trajectory data: format must be {TRAJECTORY_FORMAT!r} (got {got!r})")
        try:
            return cls(profile=data["profile"], points=ser.decode(data["points"]),
                       durations=ser.decode(data["durations"]), deltas=ser.decode(data["deltas"]),
                       form=data["form"])
        except KeyError as exc:
            raise ConfigError(f"trajectory data: missing field {exc.args[0]!r}") from None

    def content_hash(self) -> str:
        """SHA-256 (hex) of the canonical JSON of :meth:`to_dict`."""
        from manipctl import serialization as ser

        return ser.content_hash(self.to_dict())

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description for run manifests.

        The keys of :meth:`to_config` (``profile`` and either ``q0``, ``delta``, ``tau`` or
        ``points``, ``durations``) plus ``n``, ``duration``, ``n_segments``,
        ``jerk_continuous``, ``jerk_discontinuities`` and ``envelope`` (lists of floats). Every call
        returns a new dict; the description of a (frozen) trajectory is computed once.
        """
        if type(self) is not Trajectory:
            return self._describe()
        with _DESCRIBE_LOCK:
            blob = _DESCRIBE_MEMO.get(self)
        if blob is None:
            d = self._describe()
            blob = pickle.dumps(d, protocol=pickle.HIGHEST_PROTOCOL)
            with _DESCRIBE_LOCK:
                _DESCRIBE_MEMO[self] = blob
            return d
        return pickle.loads(blob)

    def _describe(self) -> dict[str, Any]:
        d = self.to_config()
        d.update(
            n=self.n,
            duration=self.duration,
            n_segments=self.n_segments,
            jerk_continuous=self.jerk_continuous,
            jerk_discontinuities=self.jerk_discontinuities(),
            envelope={key: val.tolist() for key, val in self.envelope().items()},
        )
        return d


def _times(t: Any) -> np.ndarray:
    try:
        tt = np.array(t, dtype=np.float64, ndmin=1)
    except (TypeError, ValueError):
        raise ConfigError(f"trajectory time t: must be real numbers, got {_short(t)}") from None
    if tt.ndim != 1:
        raise ConfigError(f"trajectory time t: must be a scalar or 1-D array, got shape {tt.shape}")
    if not np.all(np.isfinite(tt)):
        raise ConfigError("trajectory time t: must be finite")
    return tt


# --------------------------------------------------------------------------------------------
# constructors
# --------------------------------------------------------------------------------------------


def _point_to_point(profile: str, q0: Any, delta: Any, tau: Any) -> Trajectory:
    q0v = _vector(q0, "q0")
    dv = _vector(delta, "delta", n=q0v.size)
    tv = _scalar(tau, "tau", positive=True)
    end = q0v + dv
    if not np.all(np.isfinite(end)):
        raise _fail("delta", "q0 + delta overflows", show_value=False)
    return Trajectory(profile=profile, points=np.stack([q0v, end]), durations=np.array([tv]),
                      deltas=dv[None, :], form="point_to_point")


def cycloidal(q0: Any, delta: Any, tau: float) -> Trajectory:
    """Cycloidal rest-to-rest move (methods §8), the default profile.

    ``q = q0 + delta (s - sin(2 pi s)/(2 pi))``, ``s = t/tau``; peaks: ``qd = 2 delta/tau`` at
    ``tau/2``, ``qdd = 2 pi delta/tau^2`` at ``tau/4``, ``|qddd| = 4 pi^2 delta/tau^3`` at ``0+``
    and ``tau-`` (the jerk steps from 0 there).

    Parameters
    ----------
    q0 : array_like, shape (N,)
        Start position, rad.
    delta : array_like, shape (N,)
        Displacement, rad (any sign).
    tau : float
        Move time, s, > 0.

    Raises
    ------
    ConfigError
        Naming ``q0``, ``delta`` or ``tau`` if a value is missing, non-finite, of the wrong
        length, or (for ``tau``) not positive.
    """
    return _point_to_point("cycloidal", q0, delta, tau)


def quintic(q0: Any, delta: Any, tau: float) -> Trajectory:
    """Quintic rest-to-rest move ``q0 + delta (10 s^3 - 15 s^4 + 6 s^5)``, ``s = t/tau``.

    Zero velocity and acceleration at both ends; jerk ``60 delta/tau^3`` at ``0+`` and ``tau-``.
    Parameters and errors as :func:`cycloidal`.
    """
    return _point_to_point("quintic", q0, delta, tau)


def septic(q0: Any, delta: Any, tau: float) -> Trajectory:
    """Septic rest-to-rest move ``q0 + delta (35 s^4 - 84 s^5 + 70 s^6 - 20 s^7)``.

    Zero velocity, acceleration and jerk at both ends, so the jerk is continuous everywhere.
    Parameters and errors as :func:`cycloidal`.
    """
    return _point_to_point("septic", q0, delta, tau)


def via_points(points: Any, durations: Any, profile: str = "cycloidal") -> Trajectory:
    """Multi-segment move through joint-space via points.

    Parameters
    ----------
    points : array_like, shape (K+1, N)
        Via points, rad; the trajectory is at ``points[k]`` at time ``sum(durations[:k])``.
    durations : array_like, shape (K,)
        Segment durations, s, each > 0.
    profile : str
        ``"cycloidal"``, ``"quintic"`` or ``"septic"``: one rest-to-rest move of that profile per
        segment (the arm stops at every via point; q, qd, qdd are continuous).
        ``"quintic_spline"``: degree-5 interpolating spline through all points, continuous up to
        the 4th derivative, with qd = qdd = 0 at the first and last point (velocity at interior
        via points is nonzero in general; the jerk steps at the start and end).
        ``"septic_spline"``: degree 7, continuous up to the 6th derivative, qd = qdd = qddd = 0
        at both ends (jerk continuous everywhere).
        Interpolating splines can overshoot between via points (the envelope reports it).

    Raises
    ------
    ConfigError
        Naming ``points``, ``durations`` or ``profile``.
    """
    prof = _profile(profile)
    pts = _matrix(points, "points")
    durs = _durations(durations, "durations", pts.shape[0] - 1)
    return Trajectory(profile=prof, points=pts, durations=durs, form="via_points")


def thesis_move(n: int = 3, profile: str = "cycloidal") -> Trajectory:
    """The default move (methods §8, a manipctl choice): q0 = 0, delta = (1.0, 0.8, -0.8) rad, tau = 2 s.

    Peaks: qd = 1 rad/s (joint 1), qdd = pi/2 = 1.5708 rad/s^2 (joint 1). The studies simulate to
    t_f = 3 s (1 s of hold).

    Parameters
    ----------
    n : int
        Number of joints; methods §8 defines the move for n = 3 only.
    profile : {"cycloidal", "quintic", "septic"}
        The default is cycloidal; quintic is its named alternative.

    Raises
    ------
    ConfigError
        If ``n != 3`` or ``profile`` is not a rest-to-rest profile.

    Notes
    -----
    The trajectory is frozen, so the same arguments give the same object.
    """
    if type(n) is int and type(profile) is str:
        return _thesis_move(n, profile)  # frozen: one object per (n, profile)
    return _thesis_move.__wrapped__(n, profile)


#: The default move of an arm with other than three joints: every joint turns by DEFAULT_STROKE rad in
#: DEFAULT_DURATION s (cycloidal), keeping DEFAULT_CLEARANCE rad (the regions' angle margin) from its limits.
DEFAULT_STROKE = 0.5
DEFAULT_DURATION = 2.0
DEFAULT_CLEARANCE = 0.1


def default_trajectory(n: int, q_limits=None):
    """The thesis move (methods §8) for 3 joints; otherwise a 2 s cycloidal move of 0.5 rad on every joint.

    Each joint starts at 0, or, where ``q_limits`` (N, 2) leave no room for the move from 0 with 0.1 rad to
    spare on both sides (panda's joint 4 turns in [-3.07, -0.07] rad), at the middle of its range less half
    the stroke (rounded to 0.01 rad). Without ``q_limits`` every joint starts at 0.

    Raises
    ------
    ConfigError
        If a joint's range is narrower than the move and its clearance.
    """
    if n == 3:
        return thesis_move(n)
    start = np.zeros(n)
    if q_limits is not None:
        lim = np.asarray(q_limits, float).reshape(n, 2)
        lo, hi = lim[:, 0] + DEFAULT_CLEARANCE, lim[:, 1] - DEFAULT_CLEARANCE
        for i in range(n):
            if hi[i] - lo[i] < DEFAULT_STROKE:
                raise ConfigError(f"default move: joint {i + 1}'s range [{lim[i, 0]:.4g}, {lim[i, 1]:.4g}] rad is "
                                  f"narrower than the {DEFAULT_STROKE:g} rad move with {DEFAULT_CLEARANCE:g} rad to "
                                  "spare on both sides; give the trajectory")
            if not (lo[i] <= 0.0 and DEFAULT_STROKE <= hi[i]):
                start[i] = min(max(round(0.5 * (lo[i] + hi[i]) - 0.5 * DEFAULT_STROKE, 2), lo[i]),
                               hi[i] - DEFAULT_STROKE)
    return cycloidal(start, np.full(n, DEFAULT_STROKE), DEFAULT_DURATION)


def robot_default_trajectory(robot):
    """:func:`default_trajectory` of ``robot`` (its joint count and angle limits)."""
    return default_trajectory(robot.n, robot.q_limits())


def run_trajectory(robot, design=None, trajectory: Trajectory | None = None) -> Trajectory:
    """The desired motion of a run: ``trajectory`` if given, else the one ``design`` was made for (its
    ``trajectory``, if it has one), else the robot's default move (:func:`robot_default_trajectory`: the
    thesis move on three joints)."""
    if trajectory is not None:
        return trajectory
    own = getattr(design, "trajectory", None)
    if isinstance(own, Trajectory):
        return own
    return robot_default_trajectory(robot)


@functools.lru_cache(maxsize=8)
def _thesis_move(n, profile) -> Trajectory:
    if not isinstance(n, numbers.Integral) or isinstance(n, bool) or n != len(_THESIS_DELTA):
        raise _fail("n", "the default move (docs/methods.md §8) is defined for n = 3 joints", n)
    prof = _profile(profile, REST_TO_REST_PROFILES)
    return _point_to_point(prof, [0.0] * n, list(_THESIS_DELTA), _THESIS_TAU)


def from_config(config: Mapping[str, Any]) -> Trajectory:
    """Build a trajectory from a study-file mapping.

    Two forms::

        {profile: cycloidal, q0: [0, 0, 0], delta: [1.0, 0.8, -0.8], tau: 2.0}
        {profile: septic, points: [[0, 0, 0], [0.5, 0.4, -0.4], [1.0, 0.8, -0.8]],
         durations: [1.0, 1.5]}

    ``profile`` is optional (default ``cycloidal``); spline profiles need the second form.

    Raises
    ------
    ConfigError
        One line naming the field: unknown key, missing key, mixed forms, unknown profile,
        non-finite or wrongly sized values, ``tau`` or a duration <= 0.
    """
    if not isinstance(config, Mapping):
        raise ConfigError(f"trajectory: config must be a mapping, got {_short(config)}")
    for key in config:
        if key not in _CONFIG_KEYS:
            raise _fail(str(key), "unknown key (allowed: "
                        + ", ".join(sorted(_CONFIG_KEYS)) + ")", show_value=False)
    profile = _profile(config.get("profile", "cycloidal"))
    p2p = [key for key in ("q0", "delta", "tau") if key in config]
    via = [key for key in ("points", "durations") if key in config]
    if p2p and via:
        raise _fail(via[0], f"cannot be combined with '{p2p[0]}' (give either q0, delta, tau "
                    "or points, durations)", show_value=False)
    if via or profile in SPLINE_PROFILES:
        for key in ("points", "durations"):
            if key not in config:
                raise _fail(key, f"missing (required for the points form / profile '{profile}')",
                            show_value=False)
        return via_points(config["points"], config["durations"], profile)
    for key in ("q0", "delta", "tau"):
        if key not in config:
            raise _fail(key, "missing (give q0, delta, tau or points, durations)",
                        show_value=False)
    return _point_to_point(profile, config["q0"], config["delta"], config["tau"])


# --------------------------------------------------------------------------------------------
# checks and grids
# --------------------------------------------------------------------------------------------


def check_jerk(traj: Trajectory, needs_jerk: bool, *, warn: bool = True,
               stacklevel: int = 2) -> list[str]:
    """Messages (and warnings) for a jerk discontinuity that the controller would see.

    The third-order controllers of methods §4-§7 use the desired jerk (the trajectory term of
    c_i(t) and the centralized n(t)); a jump in it steps their feed-forward.

    Parameters
    ----------
    traj : Trajectory
    needs_jerk : bool
        Whether the controller reads ``qddd``.
    warn : bool
        Also emit each message as a :class:`TrajectoryWarning` via :func:`warnings.warn`.
    stacklevel : int
        Passed to :func:`warnings.warn` (2 points at the caller of ``check_jerk``).

    Returns
    -------
    list of str
        One line per problem; empty when the jerk is continuous or not needed.
    """
    if not needs_jerk:
        return []
    times = traj.jerk_discontinuities()
    if not times:
        return []
    jumps, _ = traj._jerk_jumps()
    biggest = float(np.max(np.abs(jumps)))
    shown = ", ".join(f"{x:.6g}" for x in times)
    msg = (f"trajectory profile '{traj.profile}' has a discontinuous desired jerk at t = {shown} s "
           f"(largest step {biggest:.4g} rad/s^3) and the controller uses the jerk; its "
           "feed-forward will step there (use profile 'septic' or 'septic_spline' for a "
           "jerk-continuous move)")
    if warn:
        warnings.warn(msg, TrajectoryWarning, stacklevel=stacklevel)
    return [msg]


def sample_grid(traj: Trajectory, dt: float, n_ticks: int) -> np.ndarray:
    """The trajectory on the simulator's tick grid ``t_k = k dt``, k = 0 .. n_ticks-1.

    Parameters
    ----------
    traj : Trajectory
    dt : float
        Base step, s, > 0.
    n_ticks : int
        Number of ticks, >= 1.

    Returns
    -------
    ndarray, shape (n_ticks, 4, N), float64, C-contiguous
        ``out[k, 0] = q(t_k)``, ``out[k, 1] = qd``, ``out[k, 2] = qdd``, ``out[k, 3] = qddd``, with
        ``t_k = k * dt`` computed as ``np.arange(n_ticks) * dt``; identical to
        :meth:`Trajectory.evaluate` on that grid.
    """
    step = _scalar(dt, "dt", positive=True)
    if not isinstance(n_ticks, numbers.Integral) or isinstance(n_ticks, bool) or n_ticks < 1:
        raise _fail("n_ticks", "must be an integer >= 1", n_ticks)
    t = np.arange(int(n_ticks), dtype=np.float64) * step
    return traj._evaluate_array(t)
