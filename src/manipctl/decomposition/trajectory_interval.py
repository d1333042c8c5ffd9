"""Proven enclosures of a desired trajectory and its derivatives over time intervals (arb balls).

A rest-to-rest segment ``k`` of a :class:`~manipctl.trajectory.Trajectory` is
``q(t) = p_k + delta_k f(s)``, ``s = (t - t_k) / tau_k``, so its i-th derivative is
``delta_k f^(i)(s) / tau_k^i`` (i = 1..4). :func:`enclose` evaluates these in python-flint ``arb`` arithmetic
over a time interval that lies in one piece (a segment, or the hold after the end): each returned ball
contains the exact value at every time of the interval, for the trajectory whose data are its floats. The
shape functions are the exact ones of :mod:`manipctl.trajectory`: the cycloid
``s - sin(2 pi s) / (2 pi)`` and the quintic and septic polynomials (their derivatives are taken exactly
from the integer coefficients). Spline profiles are not covered.
"""

from __future__ import annotations

import numpy as np

from manipctl.decomposition.interval import _arb_interval, _flint
from manipctl.errors import ConfigError

__all__ = ["pieces", "enclose", "COVERED_PROFILES"]

#: Profiles whose enclosures exist.
COVERED_PROFILES = ("cycloidal", "quintic", "septic")

_POLY = {  # f(s) coefficients, lowest power first
    "quintic": (0, 0, 0, 10, -15, 6),
    "septic": (0, 0, 0, 0, 35, -84, 70, -20),
}


def _check(traj) -> None:
    if traj.profile not in COVERED_PROFILES:
        raise ConfigError(f"trajectory profile {traj.profile!r}: interval enclosures exist for "
                          f"{', '.join(COVERED_PROFILES)} only")


def pieces(traj, a: float, b: float) -> list[tuple[float, float]]:
    """``[a, b]`` split at the trajectory's knots that lie strictly inside it."""
    _check(traj)
    cuts = [float(k) for k in traj.knots if a < k < b]
    edges = [a, *cuts, b]
    return list(zip(edges[:-1], edges[1:]))


def _shape(profile: str, s, order: int):
    """``f^(order)(s)`` for an arb ball s."""
    arb = _flint().arb
    if profile == "cycloidal":
        two_pi = 2 * arb.pi()
        a = two_pi * s
        if order == 0:
            return s - a.sin() / two_pi
        if order == 1:
            return 1 - a.cos()
        # f'' = 2 pi sin a, f''' = (2 pi)^2 cos a, f'''' = -(2 pi)^3 sin a
        return two_pi ** (order - 1) * (a.sin(), a.cos(), -a.sin())[order - 2]
    coef = [int(c) for c in _POLY[profile]]
    for _ in range(order):
        coef = [k * c for k, c in enumerate(coef)][1:]
    out = arb(0)
    for c in reversed(coef):  # Horner
        out = out * s + c
    return out


def enclose(traj, a: float, b: float) -> np.ndarray:
    """Balls of ``q^(i)_j(t)`` for ``t in [a, b]`` (one piece: no knot strictly inside), i = 0..4.

    Returns an object array (5, N) of arb balls (i = 0 angle, 1 velocity, ... 4 the jerk's derivative).
    At a knot the right-hand piece is used (the sampled controller's convention)."""
    _check(traj)
    arb = _flint().arb
    n = traj.n
    out = np.empty((5, n), dtype=object)
    knots = traj.knots
    k = int(np.searchsorted(knots, a, side="right") - 1)
    if k < 0:
        if b > 0:
            raise ValueError("trajectory enclosure: the interval straddles t = 0")
        k_hold, point = None, traj.points[0]
    elif k >= traj.n_segments:
        k_hold, point = None, traj.points[-1]
    else:
        if b > knots[k + 1]:
            raise ValueError(f"trajectory enclosure: [{a}, {b}] straddles the knot {knots[k + 1]}")
        k_hold, point = k, None
    if k_hold is None:
        for j in range(n):
            out[0, j] = arb(float(point[j]))
            for i in range(1, 5):
                out[i, j] = arb(0)
        return out
    tau = arb(float(traj.durations[k]))
    s = (_arb_interval(arb, a, b) - arb(float(knots[k]))) / tau
    s = s.intersection(_arb_interval(arb, 0.0, 1.0))  # the float code clips s to [0, 1]
    f = [_shape(traj.profile, s, i) for i in range(5)]
    for j in range(n):
        d = arb(float(traj.deltas[k, j]))
        out[0, j] = arb(float(traj.points[k, j])) + d * f[0]
        for i in range(1, 5):
            out[i, j] = d * f[i] / tau ** i
    return out
