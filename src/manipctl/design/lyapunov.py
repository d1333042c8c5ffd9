"""Continuous-time Lyapunov equations: the ONE owner of manipctl's sign convention.

Convention (used by every design in the package)::

    A^T P + P A = -Q,     Q = Q^T > 0,     A Hurwitz   =>   P = P^T > 0,

so that ``V(x) = x^T P x`` decreases along ``xdot = A x`` with ``Vdot = -x^T Q x``.
Nothing else in manipctl calls :func:`scipy.linalg.solve_continuous_lyapunov` directly.

Note that SciPy's solver uses the *other* convention, ``a X + X a^H = q``; here it is called
as ``solve_continuous_lyapunov(A.T, -Q)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike
import scipy.linalg

from manipctl.errors import DesignError

__all__ = [
    "LYAPUNOV_RTOL",
    "LyapunovSolution",
    "solve_lyapunov",
    "lyapunov_residual",
    "block_diag_weighted",
    "check_hurwitz",
    "check_spd",
]

#: Largest accepted relative residual ``||A^T P + P A + Q||_F / ||Q||_F`` of a solution.
LYAPUNOV_RTOL: float = 1e-8

#: Relative asymmetry ``||Q - Q^T||_F / ||Q||_F`` below which Q counts as symmetric
#: (round-off of a product such as ``S.T @ Q0 @ S``).
_SYM_RTOL: float = 1e-10

#: Iterative-refinement steps at most (each one re-solves the equation for the residual).
_MAX_REFINE: int = 3


@dataclass(frozen=True)
class LyapunovSolution:
    """Solution of ``A^T P + P A = -Q``.

    Attributes
    ----------
    P : ndarray, shape (n, n)
        Symmetric positive-definite solution (read-only).
    residual : float
        Relative Frobenius residual ``||A^T P + P A + Q||_F / ||Q||_F``.
    eig_min, eig_max : float
        Extreme eigenvalues of ``P``.
    """

    P: np.ndarray
    residual: float
    eig_min: float
    eig_max: float

    def __post_init__(self):
        P = np.array(self.P, dtype=float)
        P.setflags(write=False)
        object.__setattr__(self, "P", P)

    @property
    def condition(self) -> float:
        """``eig_max / eig_min`` of P (>= 1)."""
        return self.eig_max / self.eig_min


def _as_square(name: str, M, n: int | None = None) -> np.ndarray:
    M = np.asarray(M, dtype=float)
    if M.ndim != 2 or M.shape[0] != M.shape[1]:
        raise DesignError(f"{name} must be a square matrix, got shape {M.shape}")
    if n is not None and M.shape[0] != n:
        raise DesignError(f"{name} must have shape ({n}, {n}), got {M.shape}")
    if not np.all(np.isfinite(M)):
        raise DesignError(f"{name} has non-finite entries")
    return M


def check_hurwitz(A: ArrayLike, name: str = "A") -> np.ndarray:
    """Raise :class:`DesignError` unless every eigenvalue of ``A`` has a negative real part.

    Parameters
    ----------
    A : array_like, shape (n, n)
    name : str
        Name used in the message.

    Returns
    -------
    ndarray, shape (n,)
        The eigenvalues of ``A`` (complex).
    """
    A = _as_square(name, A)
    lam = np.linalg.eigvals(A)
    worst = float(np.max(lam.real))
    if not worst < 0.0:
        raise DesignError(
            f"{name} is not Hurwitz: max Re(eig) = {worst:.6g} >= 0 "
            f"(eigenvalues {np.array2string(lam, precision=4)})"
        )
    return lam


def check_spd(M: ArrayLike, name: str = "Q") -> np.ndarray:
    """Return the symmetric part of ``M``; raise unless ``M`` is symmetric positive definite.

    Parameters
    ----------
    M : array_like, shape (n, n)
    name : str
        Name used in the message.

    Returns
    -------
    ndarray, shape (n, n)
        ``(M + M^T)/2``.
    """
    M = _as_square(name, M)
    scale = np.linalg.norm(M)
    asym = np.linalg.norm(M - M.T)
    if scale == 0.0:
        raise DesignError(f"{name} is zero, it must be symmetric positive definite")
    if asym > _SYM_RTOL * scale:
        raise DesignError(
            f"{name} is not symmetric: ||{name} - {name}^T||_F / ||{name}||_F = {asym / scale:.3g}"
        )
    Ms = 0.5 * (M + M.T)
    lam_min = float(np.linalg.eigvalsh(Ms)[0])
    if not lam_min > 0.0:
        raise DesignError(f"{name} is not positive definite: lambda_min = {lam_min:.6g}")
    return Ms


def lyapunov_residual(A: ArrayLike, P: ArrayLike, Q: ArrayLike) -> float:
    """Relative residual of the Lyapunov equation in manipctl's convention.

    Parameters
    ----------
    A, P, Q : array_like, shape (n, n)

    Returns
    -------
    float
        ``||A^T P + P A + Q||_F / ||Q||_F``.
    """
    A = np.asarray(A, dtype=float)
    P = np.asarray(P, dtype=float)
    Q = np.asarray(Q, dtype=float)
    return float(np.linalg.norm(A.T @ P + P @ A + Q) / np.linalg.norm(Q))


def solve_lyapunov(A: ArrayLike, Q: ArrayLike) -> LyapunovSolution:
    """Solve ``A^T P + P A = -Q`` for a Hurwitz ``A`` and ``Q = Q^T > 0``.

    The Bartels-Stewart solution of SciPy is symmetrised and then improved by up to
    three steps of iterative refinement (re-solving for the residual), which matters for
    the badly scaled companion matrices of geared drives (last row ~ 1e5-1e9).

    Parameters
    ----------
    A : array_like, shape (n, n)
        Hurwitz matrix (e.g. the closed-loop ``A_i - B_i K_i``).
    Q : array_like, shape (n, n)
        Symmetric positive-definite weight.

    Returns
    -------
    LyapunovSolution

    Raises
    ------
    DesignError
        If ``A`` is not Hurwitz, ``Q`` is not symmetric positive definite, the shapes do
        not match, or the relative residual exceeds :data:`LYAPUNOV_RTOL`.
    """
    A = _as_square("A", A)
    n = A.shape[0]
    Qs = check_spd(_as_square("Q", Q, n), "Q")
    check_hurwitz(A, "A")

    P = scipy.linalg.solve_continuous_lyapunov(A.T, -Qs)
    P = 0.5 * (P + P.T)
    res = lyapunov_residual(A, P, Qs)
    for _ in range(_MAX_REFINE):
        if res <= 1e3 * np.finfo(float).eps:
            break
        R = A.T @ P + P @ A + Qs
        dP = scipy.linalg.solve_continuous_lyapunov(A.T, -R)
        P_new = P + 0.5 * (dP + dP.T)
        res_new = lyapunov_residual(A, P_new, Qs)
        if not res_new < res:
            break
        P, res = P_new, res_new

    if not np.all(np.isfinite(P)):
        raise DesignError("Lyapunov solution has non-finite entries")
    if res > LYAPUNOV_RTOL:
        raise DesignError(
            f"Lyapunov residual {res:.3g} exceeds {LYAPUNOV_RTOL:g} (A badly conditioned: "
            f"||A||_F = {np.linalg.norm(A):.3g}); scale the error coordinates"
        )
    lam = np.linalg.eigvalsh(P)
    if not lam[0] > 0.0:
        raise DesignError(
            f"Lyapunov solution is not positive definite (lambda_min(P) = {lam[0]:.3g}); "
            "A is too close to the stability boundary or too badly conditioned"
        )
    return LyapunovSolution(P=P, residual=res, eig_min=float(lam[0]), eig_max=float(lam[-1]))


def block_diag_weighted(P_list: Sequence[ArrayLike], beta: ArrayLike) -> np.ndarray:
    """Composite Lyapunov matrix ``P_beta = blockdiag(beta_1 P_1, ..., beta_N P_N)``.

    Subsystem-major ordering: block ``(i, i)`` of the result is ``beta_i P_i``.

    Parameters
    ----------
    P_list : sequence of N arrays, shape (n_i, n_i)
        Subsystem Lyapunov matrices.
    beta : array_like, shape (N,)
        Positive weights of the composite function ``V = sum_i beta_i x_i^T P_i x_i``.

    Returns
    -------
    ndarray, shape (sum n_i, sum n_i)
    """
    beta = np.asarray(beta, dtype=float).reshape(-1)
    P_list = [_as_square(f"P_list[{k}]", P) for k, P in enumerate(P_list)]
    if len(P_list) == 0:
        raise DesignError("P_list is empty")
    if beta.shape[0] != len(P_list):
        raise DesignError(f"beta has {beta.shape[0]} entries for {len(P_list)} blocks")
    if not np.all(np.isfinite(beta)) or not np.all(beta > 0.0):
        raise DesignError(f"beta must be finite and positive, got {beta}")
    return scipy.linalg.block_diag(*[b * P for b, P in zip(beta, P_list)])
