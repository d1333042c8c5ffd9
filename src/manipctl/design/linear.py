"""Linear gains of the nominal subsystems: pole placement, LQR, PD, and the error scaling.

Subsystem i (model B, methods §3.1) is third order in companion form::

    A_i = [[0, 1, 0], [0, 0, 1], [a1, a2, a3]],      B_i = [0, 0, b]^T,

with ``a_row = (a1, a2, a3)`` the nominal third row (``a1 = 0`` in the additive-gravity form)
and ``b > 0`` the nominal input gain (rad / (V s^3)). Linear feedback is ``u = -K x~`` with
``x~ = x - x_d`` the tracking error, so the closed loop is ``A_hat = A - B K``.

All functions are pure; invalid input raises :class:`manipctl.errors.DesignError`.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike
import scipy.linalg

from manipctl.design.lyapunov import check_spd
from manipctl.design.options import DEFAULT_POLES
from manipctl.errors import DesignError

__all__ = ["closed_loop_poles", 
    "DEFAULT_POLES",
    "companion_poly",
    "companion_matrices",
    "companion_gain",
    "closed_loop_matrix",
    "place_gain",
    "lqr_gain",
    "pd_gains",
    "closed_loop_poles_pd",
    "pole_choice_warnings",
    "pole_distance",
    "error_scaling",
    "scaled_weight",
]


#: Imaginary parts below this fraction of a pole's magnitude count as zero, and two poles
#: this close (relative) count as each other's conjugate.
_CONJ_RTOL: float = 1e-9

#: Relative accuracy required of a general pole placement (checked after the fact).
_PLACE_RTOL: float = 1e-6


# --------------------------------------------------------------------------------------------
# polynomials and companion matrices
# --------------------------------------------------------------------------------------------
def _as_poles(poles) -> np.ndarray:
    p = np.atleast_1d(np.asarray(poles, dtype=complex))
    if p.ndim != 1 or p.size == 0:
        raise DesignError(f"poles must be a non-empty 1-D sequence, got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise DesignError(f"poles must be finite, got {p}")
    return p


def _check_conjugate_closed(p: np.ndarray) -> None:
    """Raise unless the complex poles of ``p`` come in conjugate pairs (with multiplicity)."""
    scale = np.maximum(np.abs(p), 1.0)
    cplx = np.abs(p.imag) > _CONJ_RTOL * scale
    upper = list(p[cplx & (p.imag > 0)])
    lower = list(p[cplx & (p.imag < 0)])
    if len(upper) != len(lower):
        raise DesignError(f"complex poles must come in conjugate pairs, got {p}")
    for z in upper:
        d = [abs(np.conj(z) - w) for w in lower]
        k = int(np.argmin(d))
        if d[k] > _CONJ_RTOL * max(abs(z), 1.0):
            raise DesignError(f"pole {z} has no conjugate partner in {p}")
        lower.pop(k)


def companion_poly(poles: Sequence[complex]) -> tuple[float, ...]:
    """Coefficients of the monic polynomial with the given roots.

    ``prod_k (s - p_k) = s^n + c1 s^(n-1) + ... + cn``; for the third-order subsystems
    ``n = 3`` and the result is ``(c1, c2, c3)``.

    Parameters
    ----------
    poles : sequence of n complex
        Real poles and/or complex-conjugate pairs (1/s).

    Returns
    -------
    tuple of n float
        ``(c1, ..., cn)``.

    Raises
    ------
    DesignError
        If the poles are not finite or a complex pole has no conjugate partner.
    """
    p = _as_poles(poles)
    _check_conjugate_closed(p)
    c = np.poly(p)
    return tuple(float(v) for v in np.real(c[1:]))


def _as_row(a_row, b) -> tuple[np.ndarray, float]:
    a = np.asarray(a_row, dtype=float).reshape(-1)
    if a.shape != (3,):
        raise DesignError(f"a_row must have 3 entries (a1, a2, a3), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise DesignError(f"a_row must be finite, got {a}")
    b = float(b)
    if not np.isfinite(b) or not b > 0.0:
        raise DesignError(f"input gain b must be finite and > 0, got {b}")
    return a, b


def closed_loop_poles(A_nominal: ArrayLike, b: float, k: ArrayLike) -> np.ndarray:
    """Poles of the nominal companion subsystem ``(A_nominal, [0, 0, b])`` under ``u = -k x``."""
    return np.linalg.eigvals(np.asarray(A_nominal, float) - np.array([[0.0], [0.0], [float(b)]])
                             @ np.asarray(k, float)[None, :])


def companion_matrices(a_row: ArrayLike, b: float) -> tuple[np.ndarray, np.ndarray]:
    """Nominal companion-form subsystem matrices.

    Parameters
    ----------
    a_row : array_like, shape (3,)
        ``(a1, a2, a3)``: third row of ``A_i``.
    b : float
        Input gain, > 0.

    Returns
    -------
    A : ndarray, shape (3, 3)
        ``[[0, 1, 0], [0, 0, 1], [a1, a2, a3]]``.
    B : ndarray, shape (3, 1)
        ``[[0], [0], [b]]``.
    """
    a, b = _as_row(a_row, b)
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], list(a)])
    B = np.array([[0.0], [0.0], [b]])
    return A, B


def companion_gain(a_row: ArrayLike, b: float, poles: Sequence[complex] = DEFAULT_POLES,
                   *, require_stable: bool = True) -> np.ndarray:
    """State-feedback gain that places the poles of a companion subsystem (methods §4.1).

    With target polynomial ``s^3 + c1 s^2 + c2 s + c3``::

        K = [c3 + a1, c2 + a2, c1 + a3] / b,

    so that ``A - B K`` is the companion matrix of the target polynomial.

    Parameters
    ----------
    a_row : array_like, shape (3,)
        ``(a1, a2, a3)`` of the nominal ``A_i`` (1/s^3, 1/s^2, 1/s).
    b : float
        Nominal input gain, > 0 (rad / (V s^3)).
    poles : sequence of 3 complex
        Target closed-loop poles (1/s), real or conjugate pairs.
    require_stable : bool
        If True (default) every target pole must have a negative real part.

    Returns
    -------
    ndarray, shape (3,)
        ``K_i`` (V/rad, V s/rad, V s^2/rad); the law is ``u = -K_i x~_i``.

    Raises
    ------
    DesignError
        If ``b <= 0`` or not finite, there are not exactly 3 poles, a complex pole lacks its
        conjugate, or (``require_stable``) a pole is not in the open left half-plane.
    """
    a, b = _as_row(a_row, b)
    p = _as_poles(poles)
    if p.size != 3:
        raise DesignError(f"a third-order subsystem needs 3 poles, got {p.size}")
    if require_stable and not np.all(p.real < 0.0):
        raise DesignError(f"target poles must have negative real parts, got {p}")
    c1, c2, c3 = companion_poly(p)
    return np.array([c3 + a[0], c2 + a[1], c1 + a[2]]) / b


def closed_loop_matrix(a_row: ArrayLike, b: float, K: ArrayLike) -> np.ndarray:
    """``A_hat = A - B K`` for a companion subsystem.

    Parameters
    ----------
    a_row : array_like, shape (3,)
    b : float
    K : array_like, shape (3,)

    Returns
    -------
    ndarray, shape (3, 3)
    """
    A, B = companion_matrices(a_row, b)
    K = np.asarray(K, dtype=float).reshape(1, 3)
    return A - B @ K


# --------------------------------------------------------------------------------------------
# general (multi-input) designs for the centralized controller
# --------------------------------------------------------------------------------------------
def _as_AB(A, B) -> tuple[np.ndarray, np.ndarray]:
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise DesignError(f"A must be square, got shape {A.shape}")
    if B.ndim == 1:
        B = B.reshape(-1, 1)
    if B.ndim != 2 or B.shape[0] != A.shape[0]:
        raise DesignError(f"B must have shape ({A.shape[0]}, m), got {B.shape}")
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        raise DesignError("A and B must be finite")
    return A, B


def pole_distance(computed: ArrayLike, target: ArrayLike) -> float:
    """Largest relative distance between two pole sets after optimal one-to-one matching.

    Parameters
    ----------
    computed, target : array_like, shape (n,)
        Complex poles.

    Returns
    -------
    float
        ``max_k |computed_pi(k) - target_k| / max(|target_k|, 1)`` for the matching ``pi``
        that minimises the sum of distances.
    """
    c = np.asarray(computed, dtype=complex).reshape(-1)
    t = np.asarray(target, dtype=complex).reshape(-1)
    if c.shape != t.shape:
        raise DesignError(f"pole sets differ in size: {c.size} vs {t.size}")
    D = np.abs(c[:, None] - t[None, :]) / np.maximum(np.abs(t)[None, :], 1.0)
    from scipy.optimize import linear_sum_assignment  # here: importing a design needs no scipy.optimize

    r, k = linear_sum_assignment(D)
    return float(D[r, k].max())


def place_gain(A: ArrayLike, B: ArrayLike, poles: Sequence[complex]) -> np.ndarray:
    """General pole placement ``eig(A - B K) = poles`` (scipy.signal.place_poles).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m) or (n,)
    poles : sequence of n complex
        Conjugate-closed; a pole may be repeated at most ``rank(B)`` times.

    Returns
    -------
    ndarray, shape (m, n)
        K, for the law ``u = -K x``.

    Raises
    ------
    DesignError
        If the placement is impossible (uncontrollable pair, multiplicity too high) or the
        achieved poles are off by more than 1e-6 relative.
    """
    A, B = _as_AB(A, B)
    p = _as_poles(poles)
    if p.size != A.shape[0]:
        raise DesignError(f"need {A.shape[0]} poles, got {p.size}")
    _check_conjugate_closed(p)
    try:
        import scipy.signal  # imported here: ~0.3 s that a simulation never needs

        res = scipy.signal.place_poles(A, B, p)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise DesignError(f"pole placement failed: {exc}") from exc
    K = np.asarray(res.gain_matrix, dtype=float).reshape(B.shape[1], A.shape[0])
    err = pole_distance(np.linalg.eigvals(A - B @ K), p)
    if err > _PLACE_RTOL:
        raise DesignError(
            f"pole placement missed its poles by {err:.3g} (relative); is (A, B) controllable?"
        )
    return K


def _check_stabilisable(A: np.ndarray, B: np.ndarray) -> None:
    """PBH test: rank [A - lambda I, B] = n for every eigenvalue with Re(lambda) >= 0."""
    n = A.shape[0]
    scale = max(np.linalg.norm(A, 2), np.linalg.norm(B, 2), 1.0)
    for lam in np.linalg.eigvals(A):
        if lam.real < -1e-12 * scale:
            continue
        M = np.hstack([A - lam * np.eye(n), B])
        sv = np.linalg.svd(M, compute_uv=False)
        if sv[-1] <= 1e-10 * scale:
            raise DesignError(
                f"(A, B) is not stabilisable: mode lambda = {lam:.6g} is unstable and "
                "uncontrollable"
            )


def lqr_gain(A: ArrayLike, B: ArrayLike, Q: ArrayLike,
             R: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Infinite-horizon LQR gain via the continuous algebraic Riccati equation.

    Minimises ``int (x^T Q x + u^T R u) dt`` for ``xdot = A x + B u``; solves
    ``A^T P + P A - P B R^{-1} B^T P + Q = 0`` and returns ``K = R^{-1} B^T P``.
    The closed loop ``A - B K`` then satisfies
    ``(A - BK)^T P + P (A - BK) = -(Q + K^T R K)`` (the package's Lyapunov convention).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m) or (n,)
    Q : array_like, shape (n, n)
        Symmetric positive semi-definite state weight.
    R : array_like, shape (m, m) or scalar
        Symmetric positive-definite input weight.

    Returns
    -------
    K : ndarray, shape (m, n)
    P : ndarray, shape (n, n)
        Stabilising Riccati solution (symmetric).

    Raises
    ------
    DesignError
        If (A, B) is not stabilisable, the weights are invalid, or the Riccati solution does
        not stabilise the loop (e.g. (Q, A) not detectable).
    """
    A, B = _as_AB(A, B)
    n, m = B.shape
    Q = np.asarray(Q, dtype=float)
    R = np.atleast_2d(np.asarray(R, dtype=float))
    if Q.shape != (n, n) or R.shape != (m, m):
        raise DesignError(f"Q must be ({n}, {n}) and R ({m}, {m}); got {Q.shape}, {R.shape}")
    if not (np.allclose(Q, Q.T, rtol=1e-10, atol=0) and np.allclose(R, R.T, rtol=1e-10, atol=0)):
        raise DesignError("Q and R must be symmetric")
    if np.linalg.eigvalsh(0.5 * (Q + Q.T))[0] < -1e-12 * max(np.linalg.norm(Q), 1e-300):
        raise DesignError("Q must be positive semi-definite")
    if not np.linalg.eigvalsh(0.5 * (R + R.T))[0] > 0.0:
        raise DesignError("R must be positive definite")
    _check_stabilisable(A, B)
    try:
        P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise DesignError(f"Riccati equation has no stabilising solution: {exc}") from exc
    P = 0.5 * (P + P.T)
    K = np.linalg.solve(R, B.T @ P)
    worst = float(np.max(np.linalg.eigvals(A - B @ K).real))
    if not worst < 0.0:
        raise DesignError(
            f"LQR closed loop is not Hurwitz (max Re eig = {worst:.3g}); is (Q, A) detectable?"
        )
    return K, P


# --------------------------------------------------------------------------------------------
# classical PD voltage servo (optional baseline, methods §9.1, §12.13)
# --------------------------------------------------------------------------------------------
def pd_gains(a_row: ArrayLike, b: float,
             poles: Sequence[complex] = DEFAULT_POLES) -> tuple[float, float]:
    """PD gains of the voltage servo ``u = -(kp e + kd e_dot)`` on the nominal subsystem.

    With ``e = theta - theta_d`` (so ``kp, kd > 0`` is the usual servo sign), the closed loop of
    the companion subsystem has the characteristic polynomial::

        s^3 - a3 s^2 + (b kd - a2) s + (b kp - a1).

    PD has only two gains, so only ``c2`` and ``c3`` of the target polynomial
    ``s^3 + c1 s^2 + c2 s + c3`` can be matched: ``kp = (c3 + a1)/b``, ``kd = (c2 + a2)/b``
    (the first two entries of :func:`companion_gain`). The ``s^2`` coefficient stays the
    plant's ``-a3``, so **the resulting poles differ from** ``poles`` unless ``c1 = -a3``;
    use :func:`closed_loop_poles_pd` for the poles actually obtained.

    Parameters
    ----------
    a_row : array_like, shape (3,)
    b : float
        > 0.
    poles : sequence of 3 complex
        Target poles whose ``c2, c3`` are matched.

    Returns
    -------
    kp : float
        V/rad.
    kd : float
        V s/rad.
    """
    a, b = _as_row(a_row, b)
    p = _as_poles(poles)
    if p.size != 3:
        raise DesignError(f"a third-order subsystem needs 3 poles, got {p.size}")
    _, c2, c3 = companion_poly(p)
    return float((c3 + a[0]) / b), float((c2 + a[1]) / b)


def closed_loop_poles_pd(a_row: ArrayLike, b: float, kp: float, kd: float) -> np.ndarray:
    """Closed-loop poles of the nominal subsystem under ``u = -(kp e + kd e_dot)``.

    Parameters
    ----------
    a_row : array_like, shape (3,)
    b, kp, kd : float

    Returns
    -------
    ndarray, shape (3,), complex
        Roots of ``s^3 - a3 s^2 + (b kd - a2) s + (b kp - a1)``, sorted by real part.
    """
    a, b = _as_row(a_row, b)
    r = np.roots([1.0, -a[2], b * kd - a[1], b * kp - a[0]]).astype(complex)
    return r[np.lexsort((r.imag, r.real))]


def pole_choice_warnings(a_row: ArrayLike, b: float,
                         poles: Sequence[complex] = DEFAULT_POLES) -> list[str]:
    """Human-readable warnings about a pole choice for a companion subsystem (methods §4.1).

    The rule of methods §4.1: do not place slow poles that cancel the large natural
    electromechanical damping of a geared DC drive (``a3 ~ -335 1/s``, ``a2 ~ -1e4 1/s^2``
    for the PUMA). Such poles need negative velocity and/or acceleration gains, which
    destabilise the true plant at the parameter extremes. Keep two poles near the natural
    ones and put the dominant pole at -15 to -30 1/s.

    Warnings are issued for

    * a target pole that is not in the open left half-plane;
    * each negative gain entry ``K_k < 0`` of :func:`companion_gain`; ``K_3 < 0`` means
      ``c1 < -a3`` (the target pole sum is smaller than the natural damping), ``K_2 < 0``
      means ``c2 < -a2``, ``K_1 < 0`` means ``c3 < -a1``.

    Parameters
    ----------
    a_row : array_like, shape (3,)
    b : float
        > 0.
    poles : sequence of 3 complex

    Returns
    -------
    list of str
        Empty when the choice is fine.
    """
    a, b = _as_row(a_row, b)
    p = _as_poles(poles)
    out: list[str] = []
    if np.any(p.real >= 0.0):
        out.append(f"target poles {np.array2string(p, precision=4)} are not all in the open "
                   "left half-plane")
    K = companion_gain(a, b, p, require_stable=False)
    c1, c2, c3 = companion_poly(p)
    natural = np.roots([1.0, -a[2], -a[1], -a[0]])
    nat = np.array2string(natural[np.argsort(natural.real)], precision=4)
    names = ("position", "velocity", "acceleration")
    coef = (("c3", c3, -a[0], "-a1"), ("c2", c2, -a[1], "-a2"), ("c1", c1, -a[2], "-a3"))
    for k in range(3):
        if K[k] < 0.0:
            cn, cv, nv, nn = coef[k]
            out.append(
                f"negative {names[k]} gain K[{k}] = {K[k]:.4g}: target {cn} = {cv:.4g} < "
                f"{nn} = {nv:.4g}, the poles cancel the natural electromechanical damping "
                f"(open-loop poles {nat}); keep two poles near the natural ones and put the "
                "dominant pole at -15 to -30 1/s"
            )
    return out


# --------------------------------------------------------------------------------------------
# error scaling (methods §12.9)
# --------------------------------------------------------------------------------------------
def error_scaling(omega_c: float) -> np.ndarray:
    """Scaling of the tracking error ``xi = S x~`` (methods §12.9).

    ``S = diag(1, 1/omega_c, 1/omega_c^2)`` makes position (rad), velocity/omega_c and
    acceleration/omega_c^2 commensurate.

    Parameters
    ----------
    omega_c : float
        Crossover-like frequency, rad/s, > 0 (methods §12.9: 20; the prototype of methods §13.3: 100).

    Returns
    -------
    ndarray, shape (3, 3)
    """
    w = float(omega_c)
    if not np.isfinite(w) or not w > 0.0:
        raise DesignError(f"omega_c must be finite and > 0, got {omega_c}")
    return np.diag([1.0, 1.0 / w, 1.0 / w**2])


def scaled_weight(q: float | ArrayLike, omega_c: float) -> np.ndarray:
    """Lyapunov weight in original units equivalent to a weight in scaled coordinates.

    If ``xi = S x~`` and the scaled design uses ``Q_xi`` (``= q I_3`` for a scalar ``q``), then
    solving ``A^T P + P A = -Q`` with ``Q = S^T Q_xi S`` gives ``P = S^T P_xi S``, where
    ``P_xi`` solves the equation for ``S A S^{-1}`` and ``Q_xi``. For scalar ``q`` this is
    ``q S^T S = q diag(1, omega_c^-2, omega_c^-4)``.

    Parameters
    ----------
    q : float or array_like, shape (3, 3)
        Scalar weight (> 0) or symmetric positive-definite weight in scaled coordinates.
    omega_c : float
        rad/s, > 0.

    Returns
    -------
    ndarray, shape (3, 3)
    """
    S = error_scaling(omega_c)
    q_arr = np.asarray(q, dtype=float)
    if q_arr.ndim == 0:
        if not np.isfinite(q_arr) or not q_arr > 0.0:
            raise DesignError(f"q must be finite and > 0, got {q}")
        return float(q_arr) * (S.T @ S)
    if q_arr.shape != (3, 3):
        raise DesignError(f"q must be a scalar or a (3, 3) matrix, got shape {q_arr.shape}")
    Qx = check_spd(q_arr, "q")
    return S.T @ Qx @ S
