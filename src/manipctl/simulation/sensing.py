"""Realistic sensing: encoders, measurement delay and per-joint estimators of qd and qdd.

A real drive measures the joint angle with an encoder (quantised, usually on the motor shaft), not the
velocity or the acceleration; those each joint estimates from its own angle samples (and the voltage it
applied). This module holds what is computed once, outside the simulation loop -- the encoder resolution
and the estimator's arrays -- and the one compiled per-sample update that the single run
(:mod:`manipctl.simulation.engine`) and the lane blocks (:mod:`manipctl.simulation.lanes`) both call,
:func:`manipctl.simulation.controllers.estimator_update` (it lives with the control laws, among the
hot-path sources whose edits recompile the loops).

Every estimator is a linear recursion per joint i on a state z_i of m <= 4 entries whose first three are
the estimates (q^, qd^, qdd^):

    z_i(k) = F_i z_i(k-1) + g_i y_i(k) + h_i u_i(k-1),        k >= 1,
    z_i(0) = (y_i(0), 0, 0[, 0])                               (the arm starts at rest)

with y_i(k) the joint's measured angle at t_k and u_i(k-1) the voltage its drive applied on
[t_{k-1}, t_k). The estimators differ only in (F_i, g_i, h_i) (docs/methods.md, "Sensing and estimators"):

``filtered-difference``
    backward differences of the measured angle through first-order low-passes of cutoff f_c:
    a = exp(-2 pi f_c T), v(k) = a v(k-1) + (1 - a)(y(k) - y(k-1)) / T, w(k) = a w(k-1) + (1 - a)(v(k) - v(k-1)) / T;
    z = (y, v, w), h = 0.
``kalman``
    the steady-state Kalman filter of the joint's nominal third-order subsystem (the design's A_i, b_i),
    discretised exactly with the zero-order hold, x(k+1) = A_d x(k) + b_d u(k) + g_d w(k), process noise
    w on the jerk (held over the sample, std ``jerk_std``), measurement noise R = res^2 / 12 + noise_q^2:
    F = (I - L c) A_d, g = L, h = (I - L c) b_d with L = P c' / (c P c' + R), P from
    :func:`scipy.linalg.solve_discrete_are`.
``kalman-disturbance``
    the same with a fourth state, a jerk disturbance d (random walk, increments of std ``jerk_std``) entering
    as the jerk does: x(k+1) = A_d x + b_d u + g_d d, d(k+1) = d(k) + w(k). The nominal subsystem leaves out
    gravity and the coupling; the disturbance state takes them up, so the estimates carry no steady bias.

With **current sensing** (``Scenario.current_sensing``) each drive also measures its armature current,
quantised to ``current_resolution`` (A), and a Kalman observer reads it as a second measurement,
``y2 = c x + beta + v2`` with ``c = (0, B_r / K_r, 1 / (b L_a))`` (the motor's torque balance
``J qdd + B_r qd + load = K_r i_a`` with the nominal J = K_r / (b L_a) of the subsystem's input gain) and a
current bias ``beta`` (the load, gravity and coupling, over K_r: a random walk of std ``bias_std`` per sample)
appended to the state; ``R2 = res_i^2 / 12``. Then g is (m, 2): ``z(k) = F z(k-1) + g [y(k), y2(k)] + h u(k-1)``
with ``F = (I - L C) A_d``, ``g = L``, ``h = (I - L C) b_d`` and ``L = P C' (C P C' + R)^-1``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from manipctl.errors import ScenarioFieldError

__all__ = [
    "DEFAULT_CURRENT_BIAS_STD",
    "DEFAULT_CURRENT_RESOLUTION",
    "DEFAULT_CUTOFF_HZ",
    "DEFAULT_ENCODER_COUNTS",
    "DEFAULT_OBSERVER",
    "DEFAULT_JERK_STD",
    "ENCODER_SIDES",
    "OBSERVERS",
    "SENSING",
    "EstimatorArrays",
    "discretise",
    "encoder_resolution",
    "estimator_arrays",
    "filtered_difference_arrays",
    "kalman_arrays",
    "kalman_gain",
    "current_measurement",
    "measurement_variance",
]

SENSING = ("ideal", "encoder")
ENCODER_SIDES = ("motor", "link")
#: Estimator names (``none``: the law reads the measured qd and qdd).
OBSERVERS = ("none", "filtered-difference", "kalman", "kalman-disturbance")
#: The observer of encoder sensing when the scenario names none.
DEFAULT_OBSERVER = "kalman-disturbance"
#: 2,000 lines x 4 (quadrature).
DEFAULT_ENCODER_COUNTS = 8000
#: The filtered-difference estimator's default cutoff, Hz.
DEFAULT_CUTOFF_HZ = 300.0
#: The Kalman observers' default process-noise std on the jerk (per sample), rad/s^3.
DEFAULT_JERK_STD = {"kalman": 1.0e4, "kalman-disturbance": 1.0e3}
#: Floor of the measurement variance (rad^2): an exact angle would make the Riccati equation singular.
MIN_MEASUREMENT_VARIANCE = 1e-18
#: The current sensor's default resolution, A: a 12-bit converter over +-10 A.
DEFAULT_CURRENT_RESOLUTION = 20.0 / 4096
#: The current-bias state's default random-walk std per sample, A. Measured on puma3 (documented local law + ff,
#: 10 kg, encoder, bumpless start, 1 ms): 1e-4 A gives an input of 12-19 V/s total variation but 0.07-0.15 mrad
#: errors (the bias lags the load); 3e-3 A keeps the errors of encoder-only sensing (0.020 / 0.098 / 0.061 mrad)
#: at 33-50 V/s (encoder only: 818-2,364 V/s); 1e-2 A doubles the variation for nothing.
DEFAULT_CURRENT_BIAS_STD = 3.0e-3
#: Floor of the current measurement's variance, A^2 (an exact current: ``current_resolution`` 0).
MIN_CURRENT_VARIANCE = 1e-18

def encoder_resolution(counts: int, side: str, gear_ratio: np.ndarray) -> np.ndarray:
    """The link-angle resolution of each joint's encoder, rad (N,).

    ``2 pi / (counts * gear_ratio_i)`` on the motor shaft (the motor turns gear_ratio_i times per link
    revolution), ``2 pi / counts`` on the link.
    """
    g = np.asarray(gear_ratio, dtype=float)
    if side == "motor":
        return 2.0 * np.pi / (float(counts) * g)
    return np.full(g.shape, 2.0 * np.pi / float(counts))


def measurement_variance(resolution: np.ndarray | None, noise_q: np.ndarray) -> np.ndarray:
    """R_i = res_i^2 / 12 + noise_q_i^2 (the uniform quantisation error plus the Gaussian noise), rad^2,
    floored at :data:`MIN_MEASUREMENT_VARIANCE`."""
    nq = np.asarray(noise_q, dtype=float)
    r = nq * nq
    if resolution is not None:
        res = np.asarray(resolution, dtype=float)
        r = res * res / 12.0 + r
    return np.maximum(r, MIN_MEASUREMENT_VARIANCE)


def discretise(A: np.ndarray, b: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation: ``A_d = e^{A T}``, ``b_d = int_0^T e^{A s} ds b``."""
    from scipy.linalg import expm

    A = np.asarray(A, dtype=float)
    m = A.shape[0]
    Mx = np.zeros((m + 1, m + 1))
    Mx[:m, :m] = A
    Mx[:m, m] = np.asarray(b, dtype=float).ravel()
    E = expm(Mx * T)
    return E[:m, :m], E[:m, m].copy()


def kalman_gain(Ad: np.ndarray, Qd: np.ndarray, R, C: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The steady-state Kalman gain of ``x(k+1) = Ad x + w`` (cov Qd), ``y = C x + v`` (cov diag(R)).

    ``C`` None: the angle alone, ``y = x_0`` (R a scalar variance). Returns ``(L, P)``: P the a-priori
    covariance from :func:`scipy.linalg.solve_discrete_are` (the filter DARE: A -> Ad', B -> C'),
    ``L = P C' (C P C' + R)^-1``: (m,) for one measurement, (m, p) for p.
    """
    from scipy.linalg import solve_discrete_are

    m = Ad.shape[0]
    one = C is None
    if one:
        C = np.zeros((1, m))
        C[0, 0] = 1.0
    Rm = np.diag(np.atleast_1d(np.asarray(R, dtype=float)))
    P = solve_discrete_are(Ad.T, C.T, Qd, Rm)
    P = 0.5 * (P + P.T)
    if one:  # the scalar formula the angle-only observers always had: their runs keep their bits
        return (P @ C.T).ravel() / ((C @ P @ C.T).item() + float(R)), P
    return np.linalg.solve(C @ P @ C.T + Rm, C @ P).T, P  # P C' S^-1 (S symmetric)


def current_measurement(b: float, B_r: float, K_r: float, L_a: float) -> np.ndarray:
    """The current sensor's row ``c = (0, B_r / K_r, 1 / (b L_a))`` over (q, qd, qdd), A per unit state: the
    torque balance ``J qdd + B_r qd = K_r i_a`` (less the load) with the nominal ``J = K_r / (b L_a)`` that the
    subsystem's input gain ``b = K_r / (J L_a)`` implies."""
    return np.array([0.0, B_r / K_r, 1.0 / (b * L_a)])


def kalman_arrays(A: np.ndarray, b: float, T: float, R: float, jerk_std: float, disturbance: bool,
                  current: tuple[np.ndarray, float, float] | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(F, g, h, L) of one joint's Kalman observer (see the module docstring); m = 3, or 4 with the
    jerk-disturbance state, one more with current sensing. ``current``: ``(c, R2, bias_std)`` (the sensor's
    row over (q, qd, qdd), its variance, A^2, and the bias state's random-walk std per sample, A): g and L
    are then (m, 2) (angle, current), else (m,)."""
    A = np.asarray(A, dtype=float)
    e3 = np.array([0.0, 0.0, 1.0])
    Ad, bd = discretise(A, b * e3, T)
    _, gd = discretise(A, e3, T)  # the jerk held over the sample enters as the input does
    if disturbance:
        Ad4 = np.zeros((4, 4))
        Ad4[:3, :3] = Ad
        Ad4[:3, 3] = gd
        Ad4[3, 3] = 1.0
        bd4 = np.append(bd, 0.0)
        Qd = np.zeros((4, 4))
        Qd[3, 3] = jerk_std ** 2
        Ad, bd = Ad4, bd4
    else:
        Qd = jerk_std ** 2 * np.outer(gd, gd)
    if current is None:
        m = Ad.shape[0]
        L, _ = kalman_gain(Ad, Qd, R)
        C = np.zeros((1, m))
        C[0, 0] = 1.0
        ImLC = np.eye(m) - np.outer(L, C[0])
        return ImLC @ Ad, L.copy(), ImLC @ bd, L
    c, R2, bias_std = current
    m = Ad.shape[0] + 1  # the current bias beta, a random walk
    Ada = np.zeros((m, m))
    Ada[:-1, :-1] = Ad
    Ada[-1, -1] = 1.0
    Qa = np.zeros((m, m))
    Qa[:-1, :-1] = Qd
    Qa[-1, -1] = bias_std ** 2
    C = np.zeros((2, m))
    C[0, 0] = 1.0
    C[1, :3] = c
    C[1, -1] = 1.0
    L, _ = kalman_gain(Ada, Qa, np.array([R, R2]), C)
    ImLC = np.eye(m) - L @ C
    return ImLC @ Ada, L.copy(), ImLC @ np.append(bd, 0.0), L


#: Joints' Kalman arrays kept by :func:`_kalman_memo` (a run of N joints uses N; a study's runs share a few).
KALMAN_MEMO_SIZE = 256


@functools.lru_cache(maxsize=KALMAN_MEMO_SIZE)
def _kalman_memo(A_bytes: bytes, b: float, T: float, R: float, jerk_std: float, disturbance: bool,
                 current: tuple[bytes, float, float] | None) -> tuple[np.ndarray, ...]:
    """:func:`kalman_arrays` memoised by value: the key is every number it reads (the nominal matrix as its
    bytes, the sensor row likewise). Runs of one design at one period with one sensor set-up (a payload sweep,
    a study's cases, repeated single runs) solve each joint's Riccati equation once. The arrays are read-only;
    :func:`estimator_arrays` stacks them into new ones."""
    A = np.frombuffer(A_bytes, dtype=np.float64).reshape(3, 3)
    cur = None if current is None else (np.frombuffer(current[0], dtype=np.float64), current[1], current[2])
    out = kalman_arrays(A, b, T, R, jerk_std, disturbance, cur)
    for a in out:
        a.setflags(write=False)
    return out


def filtered_difference_arrays(T: float, cutoff_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(F, g, h) of the filtered-difference estimator (m = 3; see the module docstring)."""
    a = math.exp(-2.0 * math.pi * cutoff_hz * T)
    c = (1.0 - a) / T
    # z = (y, v, w): v(k) = a v - c y(k-1) + c y(k); w(k) = a w + c (v(k) - v(k-1))
    F = np.array([[0.0, 0.0, 0.0],
                  [-c, a, 0.0],
                  [-c * c, c * (a - 1.0), a]])
    g = np.array([1.0, c, c * c])
    return F, g, np.zeros(3)


@dataclass(frozen=True, eq=False)
class EstimatorArrays:
    """The per-joint estimator of a run, as plain data: ``F`` (N, m, m), ``G`` (N, m, p) (the gains of the p
    measurements: the angle, and with current sensing the current), ``H`` (N, m) (``kind`` ``none``: m = 0),
    the Kalman gains ``L`` (N, m, p) (None otherwise), and ``Zu`` (N, m): the initial state per volt of a
    bumpless start's voltage offset u0 (``z(0) = (y, Zu[1:] u0)``; the disturbance observer starts at
    d = -b u0, the jerk the nominal model would see at rest; zeros otherwise), and ``Zi`` (N, m): the initial
    state per ampere of the first measured current (with current sensing 1 at the current bias, the last
    entry, whatever the start: the arm is at rest, its current is all load; zeros otherwise)."""

    kind: str
    F: np.ndarray
    G: np.ndarray
    H: np.ndarray
    L: np.ndarray | None = None
    params: dict | None = None
    Zu: np.ndarray | None = None
    Zi: np.ndarray | None = None

    def __post_init__(self):
        for nm in ("Zu", "Zi"):
            if getattr(self, nm) is None:
                object.__setattr__(self, nm, np.zeros(self.H.shape))

    @property
    def p(self) -> int:
        """Measurements per joint: 1 (the angle) or 2 (and the current)."""
        return int(self.G.shape[2])

    @property
    def active(self) -> bool:
        return self.kind != "none"

    @property
    def m(self) -> int:
        return int(self.F.shape[1])

    def to_dict(self) -> dict:
        d = {"kind": self.kind, "F": self.F.tolist(), "G": self.G.tolist(), "H": self.H.tolist()}
        if self.L is not None:
            d["L"] = self.L.tolist()
        if self.params:
            d.update(self.params)
        return d


def _nominal_subsystems(design, n: int) -> tuple[np.ndarray, np.ndarray]:
    subs = getattr(design, "subsystems", None)
    if not subs or len(subs) != n or not all(hasattr(s, "A_nominal") and hasattr(s, "b_nominal") for s in subs):
        raise ScenarioFieldError("observer", "a Kalman observer needs the design's nominal joint subsystems "
                                 "(A_nominal, b_nominal); this design has none: use observer 'filtered-difference'")
    A = np.stack([np.asarray(s.A_nominal, dtype=float) for s in subs])
    b = np.array([float(s.b_nominal) for s in subs])
    return A, b


def estimator_arrays(kind: str, n: int, T: float, design=None, R: np.ndarray | None = None,
                     cutoff_hz: float | None = None, jerk_std: float | None = None,
                     current: tuple[np.ndarray, np.ndarray, float] | None = None) -> EstimatorArrays:
    """The estimator arrays of ``n`` joints at control period ``T`` (computed once per run or batch).

    Parameters
    ----------
    kind : one of :data:`OBSERVERS`
    design : DesignLike
        Its ``subsystems[i].A_nominal`` (3, 3) and ``b_nominal`` (the Kalman observers' nominal model).
    R : (N,) rad^2
        Measurement variances (:func:`measurement_variance`).
    cutoff_hz, jerk_std
        The filtered-difference cutoff and the Kalman process noise (None: the defaults).
    current : None or (resolution (N,) A, motors (>= 5, N), bias_std A)
        Current sensing (Kalman observers only): the sensors' resolutions, the controller's motor table
        (:mod:`manipctl.dynamics.motor_table` rows, for B_r, K_r, R_a, L_a) and the bias state's std per sample.

    Raises
    ------
    ConfigError
        For a Kalman observer of a design without nominal subsystems, or current sensing without a Kalman
        observer.
    """
    from manipctl.dynamics.motor_table import MOT_BR, MOT_KR, MOT_LA

    if current is not None and kind not in ("kalman", "kalman-disturbance"):
        raise ScenarioFieldError("current_sensing", "the measured current is read by a Kalman observer "
                                 f"(kalman or kalman-disturbance), not by observer {kind!r}")
    if kind == "none":
        z = np.zeros((n, 0, 0))
        return EstimatorArrays(kind, z, np.zeros((n, 0, 1)), np.zeros((n, 0)))
    if kind == "filtered-difference":
        fc = DEFAULT_CUTOFF_HZ if cutoff_hz is None else float(cutoff_hz)
        F, g, h = filtered_difference_arrays(T, fc)
        return EstimatorArrays(kind, np.ascontiguousarray(np.tile(F, (n, 1, 1))), np.tile(g[:, None], (n, 1, 1)),
                               np.tile(h, (n, 1)), params={"cutoff_hz": fc})
    A, b = _nominal_subsystems(design, n)
    sj = DEFAULT_JERK_STD[kind] if jerk_std is None else float(jerk_std)
    params = {"jerk_std": sj, "measurement_variance": np.asarray(R).tolist()}
    cur = [None] * n
    if current is not None:
        res, mot, bias = current
        R2 = np.maximum(np.asarray(res, dtype=float) ** 2 / 12.0, MIN_CURRENT_VARIANCE)
        cur = [(current_measurement(b[i], mot[MOT_BR, i], mot[MOT_KR, i], mot[MOT_LA, i]), float(R2[i]), float(bias))
               for i in range(n)]
        params.update(current_resolution=np.asarray(res, dtype=float).tolist(), current_bias_std=float(bias))
    out = [_kalman_memo(np.ascontiguousarray(A[i], dtype=np.float64).tobytes(), float(b[i]), float(T), float(R[i]),
                        sj, kind == "kalman-disturbance",
                        None if cur[i] is None else (cur[i][0].tobytes(), cur[i][1], cur[i][2])) for i in range(n)]
    F, G, H, L = (np.ascontiguousarray(np.stack([o[j] for o in out])) for j in range(4))
    if G.ndim == 2:  # one measurement: (N, m) -> (N, m, 1)
        G, L = G[:, :, None].copy(), L[:, :, None].copy()
    Zu = np.zeros(H.shape)
    if kind == "kalman-disturbance":
        Zu[:, 3] = -b
    Zi = np.zeros(H.shape)
    if current is not None:
        Zi[:, -1] = 1.0
    return EstimatorArrays(kind, F, G, H, L, params=params, Zu=Zu, Zi=Zi)
