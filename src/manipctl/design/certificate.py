r"""Test matrices, M-matrix tools and ultimate-boundedness radii (methods §4.3, §5, §6, §7).

Notation (N subsystems, arrays indexed by subsystem; all N x N matrices are symmetric
unless said otherwise; ``z = [||x~_1||, ..., ||x~_N||]^T``):

* ``lam_min_Q[i]`` = lambda_min(Q_i); ``PB_norm[i]`` = ||P_i B_i|| (Euclidean norm of the
  3-vector ``P_i B_i``); ``beta[i] > 0`` weights of ``V = sum_i beta_i x~_i^T P_i x~_i``.
* ``zeta[i, j]`` (i != j) bounds the unmatched-by-rho part of the uncertainty of subsystem i
  per unit ``||x~_j||``: ``|e_i| <= rho_i + sum_{j != i} zeta_ij ||x~_j||``. Its diagonal must
  be zero (the same for ``g_hat`` and ``B_hat``).

With the CL lemma, ``Vdot <= -z^T W z + d^T z + 1/2 sum_i beta_i eps_i`` for the matrices
below; ``W > 0`` is the sufficient condition, and the radii follow from it.

**Local (methods §4.3).**
``(W_L)_ii = beta_i lam_min(Q_i)``,
``(W_L)_ij = -(beta_i ||P_iB_i|| zeta_ij + beta_j ||P_jB_j|| zeta_ji)``; with the comparison matrix
``C_ii = lam_min(Q_i)``, ``C_ij = -2 ||P_iB_i|| zeta_ij`` one has ``W_L = (D C + C^T D)/2``,
``D = diag(beta)``, and weights ``beta > 0`` with ``W_L > 0`` exist iff ``C`` is a nonsingular
M-matrix (:func:`m_matrix_weights` constructs them).

**Global (methods §5).** ``W_G = diag(beta_i lam_min(Q_i)) - S_G`` (``S_G = 0`` with full
compensation, methods §12.7).

**Hierarchical method 2 (methods §7.2).**
``(W_H2)_ii = beta_i lam_min(Q_i)``,
``(W_H2)_ij = -(beta_i ||P_iB_i|| dbar_i g_ij + beta_j ||P_jB_j|| dbar_j g_ji)``,
``d_i = 2 beta_i ||P_iB_i|| dbar_i sum_{j != i} g_ij sup_t ||x_dj(t)||``; with the scaled
coordinator (rho_U2i/(1 - dbar_i), methods §12.7 flag) the off-diagonals and ``d`` vanish.

**Radii.** If ``lambda := lam_min(W) > 0``, ``Vdot < 0`` for ``||x~|| > R`` with

* quadratic (d = 0): ``R = sqrt(sum_i beta_i eps_i / (2 lambda))``;
* with a linear term:
  ``R = [||d|| + sqrt(||d||^2 + 2 lambda sum_i beta_i (eps_i + eps_Ui))] / (2 lambda)``

(the positive root of ``lambda r^2 - ||d|| r - 1/2 sum beta (eps + eps_U)``). The smallest
Lyapunov ellipsoid ``E(kappa) = {x: x^T P_beta x <= kappa}`` containing the ball ``B(R)`` has
``kappa = lambda_max(P_beta) R^2`` and lies in the ball of radius
``eta = sqrt(kappa / lambda_min(P_beta)) = R sqrt(lambda_max(P_beta)/lambda_min(P_beta))``
(:func:`max_norm_on_ellipsoid` checks this numerically). Solutions are uniformly ultimately
bounded with respect to ``B(eta')`` for every ``eta' > eta``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
import scipy.linalg

from manipctl.errors import DesignError

__all__ = [
    "Radius",
    "coupling_matrix",
    "comparison_matrix_local",
    "test_matrix_local",
    "test_matrix_global",
    "test_matrix_h2",
    "d_vector_h2",
    "is_m_matrix",
    "spectral_radius",
    "m_matrix_weights",
    "solve_rho0",
    "lam_min_sym",
    "radius_quadratic",
    "radius_h2",
    "radius_h1",
    "radius_decoupled",
    "radius_centralized",
    "max_norm_on_ellipsoid",
]

_SYM_RTOL = 1e-10

#: Eigenvalues with real part below this fraction of ||C||_1 count as zero (M-matrix test).
_SINGULAR_RTOL = 1e-12


# --------------------------------------------------------------------------------------------
# input checks
# --------------------------------------------------------------------------------------------
def _vec(name: str, v, n: int | None = None, *, positive: bool = False,
         nonneg: bool = False) -> np.ndarray:
    v = np.asarray(v, dtype=float).reshape(-1)
    if n is not None and v.shape[0] != n:
        raise DesignError(f"{name} must have {n} entries, got {v.shape[0]}")
    if not np.all(np.isfinite(v)):
        raise DesignError(f"{name} must be finite, got {v}")
    if positive and not np.all(v > 0.0):
        raise DesignError(f"{name} must be > 0, got {v}")
    if nonneg and not np.all(v >= 0.0):
        raise DesignError(f"{name} must be >= 0, got {v}")
    return v


def _offdiag(name: str, M, n: int) -> np.ndarray:
    M = np.asarray(M, dtype=float)
    if M.shape != (n, n):
        raise DesignError(f"{name} must have shape ({n}, {n}), got {M.shape}")
    if not np.all(np.isfinite(M)):
        raise DesignError(f"{name} must be finite")
    if np.any(M < 0.0):
        raise DesignError(f"{name} must be elementwise >= 0 (it is a bound)")
    if np.any(np.diag(M) != 0.0):
        raise DesignError(f"{name} must have a zero diagonal (it bounds j != i terms), got "
                          f"diag {np.diag(M)}")
    return M


def _sym(name: str, W) -> np.ndarray:
    W = np.asarray(W, dtype=float)
    if W.ndim != 2 or W.shape[0] != W.shape[1]:
        raise DesignError(f"{name} must be square, got shape {W.shape}")
    if not np.all(np.isfinite(W)):
        raise DesignError(f"{name} must be finite")
    scale = max(np.linalg.norm(W), np.finfo(float).tiny)
    if np.linalg.norm(W - W.T) > _SYM_RTOL * scale:
        raise DesignError(f"{name} must be symmetric")
    return 0.5 * (W + W.T)


def lam_min_sym(W: ArrayLike) -> float:
    """Smallest eigenvalue of a symmetric matrix (raises if ``W`` is not symmetric)."""
    return float(np.linalg.eigvalsh(_sym("W", W))[0])


# --------------------------------------------------------------------------------------------
# test matrices
# --------------------------------------------------------------------------------------------
def coupling_matrix(beta: ArrayLike, PB_norm: ArrayLike, zeta: ArrayLike) -> np.ndarray:
    """Symmetric coupling part ``S`` of a test matrix ``W = diag(beta lam_min(Q)) - S``.

    ``S_ij = beta_i ||P_iB_i|| zeta_ij + beta_j ||P_jB_j|| zeta_ji`` (i != j), ``S_ii = 0``.

    Parameters
    ----------
    beta, PB_norm : array_like, shape (N,)
    zeta : array_like, shape (N, N)
        Nonnegative, zero diagonal.

    Returns
    -------
    ndarray, shape (N, N)
    """
    beta = _vec("beta", beta, positive=True)
    N = beta.size
    pb = _vec("PB_norm", PB_norm, N, nonneg=True)
    z = _offdiag("zeta", zeta, N)
    G = (beta * pb)[:, None] * z
    return G + G.T


def comparison_matrix_local(lam_min_Q: ArrayLike, PB_norm: ArrayLike,
                            zeta: ArrayLike) -> np.ndarray:
    """Comparison matrix of the local method (methods §4.3).

    ``C_ii = lam_min(Q_i)``, ``C_ij = -2 ||P_iB_i|| zeta_ij`` (i != j); not symmetric.
    ``W_L(beta) = (diag(beta) C + C^T diag(beta))/2``.

    Parameters
    ----------
    lam_min_Q, PB_norm : array_like, shape (N,)
    zeta : array_like, shape (N, N)
        Nonnegative, zero diagonal.

    Returns
    -------
    ndarray, shape (N, N)
        A Z-matrix.
    """
    lam = _vec("lam_min_Q", lam_min_Q, positive=True)
    N = lam.size
    pb = _vec("PB_norm", PB_norm, N, nonneg=True)
    z = _offdiag("zeta", zeta, N)
    return np.diag(lam) - 2.0 * pb[:, None] * z


def test_matrix_local(beta: ArrayLike, lam_min_Q: ArrayLike, PB_norm: ArrayLike,
                      zeta: ArrayLike) -> np.ndarray:
    """Test matrix ``W_L`` of the local decentralized controller (methods §4.3).

    ``(W_L)_ii = beta_i lam_min(Q_i)``,
    ``(W_L)_ij = -(beta_i ||P_iB_i|| zeta_ij + beta_j ||P_jB_j|| zeta_ji)``.

    Parameters
    ----------
    beta, lam_min_Q, PB_norm : array_like, shape (N,)
    zeta : array_like, shape (N, N)
        ``zeta_ij = g_hat_ij + beta_hat_ij (||K_j|| + rho_j1)`` (methods §4.2), zero diagonal.

    Returns
    -------
    ndarray, shape (N, N), symmetric
    """
    beta = _vec("beta", beta, positive=True)
    lam = _vec("lam_min_Q", lam_min_Q, beta.size, positive=True)
    return np.diag(beta * lam) - coupling_matrix(beta, PB_norm, zeta)


def test_matrix_global(beta: ArrayLike, lam_min_Q: ArrayLike,
                       S_G: ArrayLike | None = None) -> np.ndarray:
    """Test matrix ``W_G = diag(beta_i lam_min(Q_i)) - S_G`` of the global controller (methods §5).

    Parameters
    ----------
    beta, lam_min_Q : array_like, shape (N,)
    S_G : array_like, shape (N, N), optional
        Symmetric coupling of the uncompensated interconnections (e.g.
        ``coupling_matrix(beta, PB_norm, zeta_G)``); None (default, methods §12.7) means full
        compensation, ``S_G = 0``.

    Returns
    -------
    ndarray, shape (N, N)
    """
    beta = _vec("beta", beta, positive=True)
    lam = _vec("lam_min_Q", lam_min_Q, beta.size, positive=True)
    W = np.diag(beta * lam)
    if S_G is None:
        return W
    S = _sym("S_G", S_G)
    if S.shape != W.shape:
        raise DesignError(f"S_G must have shape {W.shape}, got {S.shape}")
    return W - S


def test_matrix_h2(beta: ArrayLike, lam_min_Q: ArrayLike, PB_norm: ArrayLike,
                   delta_bar: ArrayLike, g_hat: ArrayLike, scaled: bool = False) -> np.ndarray:
    """Test matrix ``W_H2`` of hierarchical method 2 (methods §7.2).

    ``(W_H2)_ii = beta_i lam_min(Q_i)``,
    ``(W_H2)_ij = -(beta_i ||P_iB_i|| dbar_i g_ij + beta_j ||P_jB_j|| dbar_j g_ji)``: the term
    ``delta_i u_U2i`` that neither level covers. With ``scaled=True`` (coordinator bound
    ``rho_U2i/(1 - dbar_i)``, methods §12.7) it is covered and ``W_H2`` is diagonal.

    Parameters
    ----------
    beta, lam_min_Q, PB_norm : array_like, shape (N,)
    delta_bar : array_like, shape (N,)
        ``dbar_i = s_i / b_i`` in [0, 1).
    g_hat : array_like, shape (N, N)
        ``g_hat_ij`` (methods §3.4), zero diagonal.
    scaled : bool

    Returns
    -------
    ndarray, shape (N, N)
    """
    beta = _vec("beta", beta, positive=True)
    N = beta.size
    lam = _vec("lam_min_Q", lam_min_Q, N, positive=True)
    db = _delta_bar(delta_bar, N)
    g = _offdiag("g_hat", g_hat, N)
    if scaled:
        return np.diag(beta * lam)
    return np.diag(beta * lam) - coupling_matrix(beta, PB_norm, db[:, None] * g)


def d_vector_h2(beta: ArrayLike, PB_norm: ArrayLike, delta_bar: ArrayLike, g_hat: ArrayLike,
                xd_sup: ArrayLike, scaled: bool = False) -> np.ndarray:
    """Linear term ``d`` of ``Vdot <= -z^T W_H2 z + d^T z + ...`` (methods §7.2).

    ``d_i = 2 beta_i ||P_iB_i|| dbar_i sum_{j != i} g_ij sup_t ||x_dj(t)||``; zero if ``scaled``.

    Parameters
    ----------
    beta, PB_norm, delta_bar : array_like, shape (N,)
    g_hat : array_like, shape (N, N)
        Zero diagonal.
    xd_sup : array_like, shape (N,)
        ``sup_t ||x_dj(t)||`` of the desired subsystem states.
    scaled : bool

    Returns
    -------
    ndarray, shape (N,), >= 0
    """
    beta = _vec("beta", beta, positive=True)
    N = beta.size
    pb = _vec("PB_norm", PB_norm, N, nonneg=True)
    db = _delta_bar(delta_bar, N)
    g = _offdiag("g_hat", g_hat, N)
    xs = _vec("xd_sup", xd_sup, N, nonneg=True)
    if scaled:
        return np.zeros(N)
    return 2.0 * beta * pb * db * (g @ xs)


def _delta_bar(delta_bar, N: int) -> np.ndarray:
    db = _vec("delta_bar", delta_bar, N, nonneg=True)
    if not np.all(db < 1.0):
        raise DesignError(f"delta_bar must be < 1 (b_min > 0), got {db}")
    return db


# The thesis's names (test matrices) start with "test_"; keep pytest from collecting them when a test module
# imports them by name.
for _f in (test_matrix_local, test_matrix_global, test_matrix_h2):
    _f.__test__ = False  # type: ignore[attr-defined]
del _f


# --------------------------------------------------------------------------------------------
# M-matrices and the implicit bounds
# --------------------------------------------------------------------------------------------
def spectral_radius(A: ArrayLike) -> float:
    """``max |eig(A)|``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    """
    A = np.asarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise DesignError(f"spectral_radius needs a square matrix, got shape {A.shape}")
    return float(np.max(np.abs(np.linalg.eigvals(A)))) if A.size else 0.0


def is_m_matrix(C: ArrayLike, tol: float = 0.0) -> bool:
    """Whether ``C`` is a nonsingular M-matrix.

    ``C`` must be a Z-matrix (off-diagonal entries <= ``tol``) whose eigenvalues all have
    positive real parts; equivalently (for a Z-matrix) ``C^{-1}`` exists and is elementwise
    >= 0. A singular M-matrix (an eigenvalue 0) returns False; so does a numerically singular
    one (smallest real part of an eigenvalue <= 1e-12 ||C||_1, i.e. within round-off of 0).

    Parameters
    ----------
    C : array_like, shape (n, n)
    tol : float
        Largest off-diagonal entry still counted as non-positive.

    Returns
    -------
    bool
    """
    C = np.asarray(C, dtype=float)
    if C.ndim != 2 or C.shape[0] != C.shape[1]:
        raise DesignError(f"is_m_matrix needs a square matrix, got shape {C.shape}")
    if not np.all(np.isfinite(C)):
        return False
    off = C - np.diag(np.diag(C))
    if np.any(off > tol):
        return False
    scale = max(np.linalg.norm(C, 1), np.finfo(float).tiny)
    return bool(np.min(np.linalg.eigvals(C).real) > _SINGULAR_RTOL * scale)


def m_matrix_weights(C: ArrayLike) -> np.ndarray | None:
    """Positive weights ``beta`` with ``diag(beta) C + C^T diag(beta) > 0``, or None.

    Such weights exist iff ``C`` is a nonsingular M-matrix. Construction: ``x = C^{-1} 1 > 0``
    and ``y = C^{-T} 1 > 0``; ``beta_i = y_i / x_i``. Then ``M = D C + C^T D`` is a symmetric
    Z-matrix with ``M x = D (C x) + C^T y > 0`` for ``x > 0``, hence a nonsingular M-matrix and
    positive definite. Normalised to ``sum(beta) = n``.

    Parameters
    ----------
    C : array_like, shape (n, n)

    Returns
    -------
    ndarray, shape (n,) or None
        None when ``C`` is not a nonsingular M-matrix.
    """
    C = np.asarray(C, dtype=float)
    if not is_m_matrix(C):
        return None
    one = np.ones(C.shape[0])
    x = np.linalg.solve(C, one)
    y = np.linalg.solve(C.T, one)
    if not (np.all(x > 0.0) and np.all(y > 0.0)):  # round-off on a nearly singular C
        return None
    beta = y / x
    return beta * (C.shape[0] / beta.sum())


def solve_rho0(delta_bar: ArrayLike, B_hat: ArrayLike, c0: ArrayLike) -> np.ndarray | None:
    """Solve the implicit uncertainty bound with input coupling (methods §4.2, §5).

    Solves ``(I - D^{-1} B_hat) rho = D^{-1} c``, i.e. ``(D - B_hat) rho = c``, with
    ``D = diag(1 - dbar)``, when the spectral radius of ``D^{-1} B_hat`` is < 1 (equivalently
    ``D - B_hat`` is a nonsingular M-matrix; then ``rho >= 0`` for ``c >= 0``). Used for
    ``rho_0`` (local, ``c = c^0``) and for ``rho_G`` (global, ``c = c~``, one row per instant).

    Parameters
    ----------
    delta_bar : array_like, shape (N,)
        In [0, 1).
    B_hat : array_like, shape (N, N)
        ``beta_hat_ij = b_hat_ij / b_i``, >= 0, zero diagonal.
    c0 : array_like, shape (N,) or (n_t, N)
        Right-hand side(s), time-major.

    Returns
    -------
    ndarray, shape like ``c0``, or None
        None when the spectral-radius condition fails.
    """
    db = _delta_bar(delta_bar, np.asarray(delta_bar).size)
    N = db.size
    Bh = _offdiag("B_hat", B_hat, N)
    c = np.asarray(c0, dtype=float)
    if c.shape[-1] != N or c.ndim not in (1, 2):
        raise DesignError(f"c0 must have shape ({N},) or (n_t, {N}), got {c.shape}")
    if not np.all(np.isfinite(c)):
        raise DesignError("c0 must be finite")
    Dm1 = 1.0 / (1.0 - db)
    if spectral_radius(Dm1[:, None] * Bh) >= 1.0:
        return None
    M = np.diag(1.0 - db) - Bh
    return np.linalg.solve(M, c.T).T


# --------------------------------------------------------------------------------------------
# radii
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Radius:
    """Ultimate-boundedness radius of a certificate.

    Attributes
    ----------
    R : float
        Radius of the ball outside which ``Vdot < 0`` (units of the error norm, e.g.
        scaled or original coordinates, whatever ``P_beta`` was computed in).
    kappa : float
        Level of the smallest Lyapunov ellipsoid ``{x: x^T P_beta x <= kappa}`` containing
        ``B(R)``.
    eta : float
        Radius of the ball containing that ellipsoid (the UUB radius).
    lam_min_W : float
        Smallest eigenvalue of the test matrix.
    holds : bool
        ``lam_min_W > 0``; otherwise ``R = kappa = eta = inf``.
    """

    R: float
    kappa: float
    eta: float
    lam_min_W: float
    holds: bool


def _pbeta_eigs(P_beta) -> tuple[float, float]:
    P = _sym("P_beta", P_beta)
    lam = np.linalg.eigvalsh(P)
    if not lam[0] > 0.0:
        raise DesignError(f"P_beta must be positive definite, lambda_min = {lam[0]:.3g}")
    return float(lam[0]), float(lam[-1])


def _radius_from_R(R: float, lam_w: float, P_beta) -> Radius:
    pmin, pmax = _pbeta_eigs(P_beta)
    if not lam_w > 0.0:
        return Radius(R=np.inf, kappa=np.inf, eta=np.inf, lam_min_W=lam_w, holds=False)
    kappa = pmax * R**2
    return Radius(R=R, kappa=kappa, eta=float(np.sqrt(kappa / pmin)), lam_min_W=lam_w,
                  holds=True)


def radius_quadratic(W: ArrayLike, beta: ArrayLike, eps: ArrayLike, P_beta: ArrayLike) -> Radius:
    """Radius for ``Vdot <= -z^T W z + 1/2 sum_i beta_i eps_i`` (methods §4.3, §5).

    ``R = sqrt(sum_i beta_i eps_i / (2 lam_min(W)))``, ``kappa = lam_max(P_beta) R^2``,
    ``eta = R sqrt(lam_max(P_beta)/lam_min(P_beta))``; ``holds = lam_min(W) > 0``, else
    ``R = kappa = eta = inf``.

    Parameters
    ----------
    W : array_like, shape (N, N)
        Symmetric test matrix (W_L, W_G, ...).
    beta, eps : array_like, shape (N,)
        Weights (> 0) and boundary layers (> 0; use
        :func:`manipctl.design.robust.effective_eps` for the leitmann81 variant).
    P_beta : array_like, shape (3N, 3N)
        ``blockdiag(beta_i P_i)``.

    Returns
    -------
    Radius
    """
    lam_w = lam_min_sym(W)
    N = np.asarray(W).shape[0]
    beta = _vec("beta", beta, N, positive=True)
    eps = _vec("eps", eps, N, positive=True)
    R = float(np.sqrt(np.sum(beta * eps) / (2.0 * lam_w))) if lam_w > 0.0 else np.inf
    return _radius_from_R(R, lam_w, P_beta)


def radius_h2(W: ArrayLike, d: ArrayLike, beta: ArrayLike, eps: ArrayLike, eps_U: ArrayLike,
              P_beta: ArrayLike) -> Radius:
    """Radius for ``Vdot <= -z^T W z + d^T z + 1/2 sum_i beta_i (eps_i + eps_Ui)`` (methods §7.2).

    ``R_H2 = [||d|| + sqrt(||d||^2 + 2 lam sum_i beta_i (eps_i + eps_Ui))] / (2 lam)``,
    ``lam = lam_min(W)``; ``kappa_H2 = lam_max(P_beta) R_H2^2``,
    ``eta_H2 = R_H2 sqrt(lam_max(P_beta)/lam_min(P_beta))``.

    Parameters
    ----------
    W : array_like, shape (N, N)
        ``W_H2``.
    d : array_like, shape (N,)
        >= 0, from :func:`d_vector_h2`.
    beta, eps, eps_U : array_like, shape (N,)
        Weights, lower-level and coordinator boundary layers (all > 0).
    P_beta : array_like, shape (3N, 3N)

    Returns
    -------
    Radius
    """
    lam = lam_min_sym(W)
    N = np.asarray(W).shape[0]
    d = _vec("d", d, N, nonneg=True)
    beta = _vec("beta", beta, N, positive=True)
    eps = _vec("eps", eps, N, positive=True)
    eps_U = _vec("eps_U", eps_U, N, positive=True)
    if lam > 0.0:
        nd = float(np.linalg.norm(d))
        R = (nd + np.sqrt(nd**2 + 2.0 * lam * np.sum(beta * (eps + eps_U)))) / (2.0 * lam)
    else:
        R = np.inf
    return _radius_from_R(float(R), lam, P_beta)


def radius_h1(beta: ArrayLike, lam_min_Q: ArrayLike, eps: ArrayLike, P_beta: ArrayLike) -> Radius:
    """Radius of hierarchical method 1 in continuous time (methods §7.1).

    ``W = diag(beta_i lam_min(Q_i))``, so
    ``eta_H1 = sqrt(lam_max(P_beta)/lam_min(P_beta))``
    ``* sqrt(sum beta_i eps_i / (2 min_i beta_i lam_min(Q_i)))``.

    Parameters
    ----------
    beta, lam_min_Q, eps : array_like, shape (N,)
    P_beta : array_like, shape (3N, 3N)

    Returns
    -------
    Radius
    """
    return radius_quadratic(test_matrix_global(beta, lam_min_Q), beta, eps, P_beta)


def radius_decoupled(P_i: ArrayLike, lam_min_Q_i: float, eps_i: float) -> Radius:
    """Radius of one decoupled subsystem under its local law (methods §7.2, ``eta_H2i``).

    ``eta_H2i = sqrt(lam_max(P_i)/lam_min(P_i)) sqrt(eps_i / (2 lam_min(Q_i)))``.

    Parameters
    ----------
    P_i : array_like, shape (3, 3)
    lam_min_Q_i, eps_i : float
        > 0.

    Returns
    -------
    Radius
    """
    lam = float(_vec("lam_min_Q_i", lam_min_Q_i, 1, positive=True)[0])
    return radius_quadratic(np.array([[lam]]), [1.0], [eps_i], P_i)


def radius_centralized(P: ArrayLike, lam_min_Q: float, eps: float) -> Radius:
    """Radius of the centralized law (methods §6).

    ``eta_C = sqrt(lam_max(P)/lam_min(P)) sqrt(eps / (2 lam_min(Q)))``.

    Parameters
    ----------
    P : array_like, shape (3N, 3N)
    lam_min_Q, eps : float
        > 0.

    Returns
    -------
    Radius
    """
    return radius_decoupled(P, lam_min_Q, eps)


def max_norm_on_ellipsoid(P: ArrayLike, kappa: float, n_starts: int = 8, seed: int = 0) -> float:
    """``max ||x||`` subject to ``x^T P x <= kappa``, by direct constrained optimisation.

    An independent check of the closed form ``sqrt(kappa / lambda_min(P))`` (methods §11, the test list).
    No eigen-decomposition is used. With the Cholesky factor ``P = L L^T`` the feasible set is
    ``x = sqrt(kappa) L^{-T} y``, ``||y||^2 <= 1`` (this whitening keeps the constraint well
    conditioned: Lyapunov matrices of geared drives have condition numbers of 1e7-1e9, on which
    SLSQP in the original coordinates fails). SLSQP maximises ``||x||^2`` under the inequality
    constraint ``1 - ||y||^2 >= 0`` from ``n_starts`` seeded random points on the boundary; the
    best feasible point (projected onto the ball if SLSQP ends a round-off outside) is returned.

    Parameters
    ----------
    P : array_like, shape (n, n)
        Symmetric positive definite.
    kappa : float
        > 0.
    n_starts : int
        Number of random starts (>= 1).
    seed : int
        Seed of ``np.random.default_rng``.

    Returns
    -------
    float
        The largest ``||x||`` found (a lower bound of the true maximum, equal to it to
        round-off when the optimiser converges).
    """
    from scipy.optimize import minimize  # here: importing the design package needs no scipy.optimize

    P = _sym("P", P)
    kappa = float(kappa)
    if not (np.isfinite(kappa) and kappa > 0.0):
        raise DesignError(f"kappa must be finite and > 0, got {kappa}")
    try:
        Lc = np.linalg.cholesky(P)
    except np.linalg.LinAlgError as exc:
        raise DesignError("P must be positive definite") from exc
    n = P.shape[0]
    sk = np.sqrt(kappa)

    def to_x(y):
        return sk * scipy.linalg.solve_triangular(Lc, y, lower=True, trans="T")

    cons = {"type": "ineq", "fun": lambda y: 1.0 - y @ y, "jac": lambda y: -2.0 * y}
    rng = np.random.default_rng(seed)
    best = 0.0
    for _ in range(max(int(n_starts), 1)):
        y0 = rng.standard_normal(n)
        y0 /= np.linalg.norm(y0)
        x0 = to_x(y0)
        s0 = float(x0 @ x0)

        def f(y, s0=s0):
            x = to_x(y)
            return -(x @ x) / s0

        def df(y, s0=s0):
            # d/dy ||sk L^{-T} y||^2 = 2 sk L^{-1} x
            return -2.0 * sk * scipy.linalg.solve_triangular(Lc, to_x(y), lower=True) / s0

        res = minimize(f, y0, jac=df, constraints=[cons], method="SLSQP",
                       options={"maxiter": 1000, "ftol": 1e-16})
        y = np.asarray(res.x, dtype=float)
        ny = float(np.linalg.norm(y))
        if ny > 1.0:
            y = y / ny
        best = max(best, float(np.linalg.norm(to_x(y))))
    return best
