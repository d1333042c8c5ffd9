"""The Corless-Leitmann deterministic control law: plain-numpy reference implementation.

For a subsystem ``x~dot = A_hat x~ + b (phi + e)`` with ``A_hat^T P + P A_hat = -Q`` and a
matched uncertainty ``|e| <= rho``, the nonlinear term is (methods §4.1, §4.3)::

    "cl81"        (Corless & Leitmann 1981, default):   mu = rho b^T P x~
    "leitmann81"  (Leitmann 1981, methods §12.4 variant):      mu =     b^T P x~

    phi = -rho mu/|mu|   if |mu| >  eps
          -rho mu/eps    if |mu| <= eps          ==  -rho sat(mu/eps)  ==  -rho mu / max(|mu|, eps)

**CL lemma.** With ``s = x~^T P b`` and any ``|e| <= rho``:

* cl81: ``s (phi + e) <= eps/4``. Outside the layer ``s phi = -rho|s|`` cancels ``s e <= rho|s|``.
  Inside, ``s (phi + e) <= -rho^2 s^2/eps + rho|s| = |mu| - |mu|^2/eps <= eps/4``, with equality
  at ``|mu| = eps/2``, ``e = rho sign(s)``.
* leitmann81: outside the layer the same cancellation; inside,
  ``s (phi + e) <= -rho s^2/eps + rho|s| = rho (|s| - s^2/eps) <= rho eps/4``, equality at
  ``|s| = eps/2``, ``e = rho sign(s)``. The residual in ``Vdot`` is therefore ``rho_bar eps/2``
  instead of ``eps/2`` (``rho_bar`` = sup of rho over the region), see :func:`effective_eps`.

The vector (centralized, methods §6) law replaces ``|.|`` by the Euclidean norm: with
``mu = rho B^T P x~`` (N-vector), ``p = -rho mu / max(||mu||, eps)``; for ``||e|| <= rho``,
``x~^T P B (p + e) <= eps/4`` by the same argument.

The simulator has compiled twins of these functions; these are the references they are
tested against. Shapes: a single state ``x`` is ``(n,)``; a batch is time-major ``(n_t, n)``,
and ``rho``, ``eps`` and ``e`` broadcast against the batch axis.
"""

from __future__ import annotations

from typing import Union

import numpy as np
from numpy.typing import ArrayLike

from manipctl.errors import ConfigError, DesignError

__all__ = [
    "VARIANTS",
    "sat",
    "cl_control",
    "cl_control_vector",
    "cl_lemma_value",
    "cl_lemma_value_vector",
    "cl_lemma_bound",
    "effective_eps",
]

#: A float for a single state, an (n_t,) array for a batch.
Scalar = Union[float, np.ndarray]

#: Switching-surface variants (methods §12.4).
VARIANTS: tuple[str, ...] = ("cl81", "leitmann81")


def sat(s: float | ArrayLike) -> float | np.ndarray:
    """Unit saturation ``sat(s) = s`` for ``|s| <= 1``, ``sign(s)`` otherwise (elementwise).

    Parameters
    ----------
    s : float or array_like

    Returns
    -------
    float or ndarray, same shape as ``s``
    """
    out = np.clip(np.asarray(s, dtype=float), -1.0, 1.0)
    return float(out) if out.ndim == 0 else out


def _check_variant(variant: str) -> None:
    if variant not in VARIANTS:
        raise ConfigError(f"unknown Corless-Leitmann variant {variant!r}; choose one of {VARIANTS}")


def _check_rho_eps(rho, eps) -> tuple[np.ndarray, np.ndarray]:
    rho = np.asarray(rho, dtype=float)
    eps = np.asarray(eps, dtype=float)
    if not np.all(np.isfinite(rho)) or np.any(rho < 0.0):
        raise DesignError(f"rho must be finite and >= 0, got {rho}")
    if not np.all(np.isfinite(eps)) or np.any(eps <= 0.0):
        raise DesignError(f"boundary layer eps must be finite and > 0, got {eps}")
    return rho, eps


def _surface(x, P, B) -> tuple[np.ndarray, bool]:
    """``s = B^T P x`` for x (n,) -> (m,) or x (n_t, n) -> (n_t, m)."""
    x = np.asarray(x, dtype=float)
    P = np.asarray(P, dtype=float)
    B = np.asarray(B, dtype=float)
    if B.ndim == 1:
        B = B.reshape(-1, 1)
    n = P.shape[0]
    if P.shape != (n, n) or B.shape[0] != n or x.shape[-1] != n or x.ndim not in (1, 2):
        raise DesignError(
            f"shape mismatch: x {x.shape}, P {P.shape}, B {B.shape} (want x (n,) or (n_t, n))"
        )
    PB = P @ B  # (n, m)
    return x @ PB, x.ndim == 1


def _out(a: np.ndarray, single: bool):
    return float(a) if (single and np.ndim(a) == 0) else a


def cl_control(x: ArrayLike, P: ArrayLike, b_vec: ArrayLike, rho: float | ArrayLike,
               eps: float | ArrayLike, variant: str = "cl81") -> tuple[Scalar, Scalar]:
    """Scalar Corless-Leitmann term of one subsystem.

    Parameters
    ----------
    x : array_like, shape (n,) or (n_t, n)
        Tracking error ``x~_i`` (n = 3), one state or a time-major batch.
    P : array_like, shape (n, n)
        Lyapunov matrix ``P_i`` of the closed loop.
    b_vec : array_like, shape (n,) or (n, 1)
        Nominal input vector ``B_i = [0, 0, b_i]``.
    rho : float or array_like, shape (n_t,)
        Uncertainty bound ``rho_i`` (V), >= 0.
    eps : float or array_like, shape (n_t,)
        Boundary layer ``eps_i`` (> 0; units of ``mu``).
    variant : {"cl81", "leitmann81"}
        ``mu = rho b^T P x`` (default) or ``mu = b^T P x``.

    Returns
    -------
    phi : float or ndarray, shape (n_t,)
        ``-rho sat(mu/eps)`` (V).
    mu : float or ndarray, shape (n_t,)
        Switching function.
    """
    _check_variant(variant)
    rho, eps = _check_rho_eps(rho, eps)
    s, single = _surface(x, P, b_vec)
    s = s[..., 0]
    mu = rho * s if variant == "cl81" else s * np.ones_like(rho)
    phi = -rho * mu / np.maximum(np.abs(mu), eps)
    return _out(phi, single), _out(mu, single)


def cl_control_vector(x: ArrayLike, P: ArrayLike, B: ArrayLike, rho: float | ArrayLike,
                      eps: float | ArrayLike,
                      variant: str = "cl81") -> tuple[np.ndarray, np.ndarray]:
    """Vector Corless-Leitmann term of the centralized law (methods §6).

    ``mu = rho B^T P x`` (cl81) or ``B^T P x`` (leitmann81);
    ``p = -rho mu/||mu||`` if ``||mu|| > eps`` else ``-rho mu/eps``.

    Parameters
    ----------
    x : array_like, shape (n,) or (n_t, n)
        Stacked tracking error (subsystem-major, n = 3N).
    P : array_like, shape (n, n)
    B : array_like, shape (n, m)
        Nominal input matrix (m = N).
    rho : float or array_like, shape (n_t,)
        >= 0 (V).
    eps : float or array_like, shape (n_t,)
        > 0, boundary layer of the overall system.
    variant : {"cl81", "leitmann81"}

    Returns
    -------
    p : ndarray, shape (m,) or (n_t, m)
    mu : ndarray, shape (m,) or (n_t, m)
    """
    _check_variant(variant)
    rho, eps = _check_rho_eps(rho, eps)
    s, _ = _surface(x, P, B)
    r = rho[..., None]
    mu = r * s if variant == "cl81" else s * np.ones_like(r)
    nrm = np.linalg.norm(mu, axis=-1, keepdims=True)
    p = -r * mu / np.maximum(nrm, eps[..., None])
    return p, mu


def cl_lemma_value(x: ArrayLike, P: ArrayLike, b_vec: ArrayLike, rho: float | ArrayLike,
                   eps: float | ArrayLike, e: float | ArrayLike,
                   variant: str = "cl81") -> Scalar:
    """Left side of the CL lemma, ``x^T P b (phi + e)``.

    Parameters
    ----------
    x, P, b_vec, rho, eps, variant
        As in :func:`cl_control`.
    e : float or array_like, shape (n_t,)
        Matched uncertainty (V); the lemma needs ``|e| <= rho``.

    Returns
    -------
    float or ndarray, shape (n_t,)
        At most :func:`cl_lemma_bound` when ``|e| <= rho``.
    """
    phi, _ = cl_control(x, P, b_vec, rho, eps, variant)
    s, single = _surface(x, P, b_vec)
    val = s[..., 0] * (np.asarray(phi) + np.asarray(e, dtype=float))
    return _out(val, single)


def cl_lemma_value_vector(x: ArrayLike, P: ArrayLike, B: ArrayLike, rho: float | ArrayLike,
                          eps: float | ArrayLike, e: ArrayLike,
                          variant: str = "cl81") -> Scalar:
    """``x^T P B (p + e)`` for the vector law.

    Parameters
    ----------
    x, P, B, rho, eps, variant
        As in :func:`cl_control_vector`.
    e : array_like, shape (m,) or (n_t, m)
        Matched uncertainty; the lemma needs ``||e|| <= rho``.

    Returns
    -------
    float or ndarray, shape (n_t,)
    """
    p, _ = cl_control_vector(x, P, B, rho, eps, variant)
    s, single = _surface(x, P, B)
    val = np.sum(s * (p + np.asarray(e, dtype=float)), axis=-1)
    return _out(val, single)


def cl_lemma_bound(rho: float | ArrayLike, eps: float | ArrayLike,
                   variant: str = "cl81") -> Scalar:
    """Upper bound of ``x^T P b (phi + e)`` over all x and all ``|e| <= rho``.

    Returns ``eps/4`` for "cl81" and ``rho eps/4`` for "leitmann81" (see the module
    docstring for the derivation). The same bound holds for the vector law.
    """
    _check_variant(variant)
    rho, eps = _check_rho_eps(rho, eps)
    out = eps / 4.0 if variant == "cl81" else rho * eps / 4.0
    return float(out) if np.ndim(out) == 0 else out


def effective_eps(eps: float | ArrayLike, variant: str = "cl81",
                  rho_sup: float | ArrayLike | None = None) -> np.ndarray:
    """Boundary layer to use in the ultimate-boundedness radii (methods §4.3 variant).

    The ``Vdot`` residual of subsystem i is ``beta_i eps_i/2`` for "cl81" and
    ``beta_i rho_bar_i eps_i/2`` for "leitmann81", so the radius formulas of
    :mod:`manipctl.design.certificate` take ``eps`` (cl81) or ``rho_sup * eps`` (leitmann81).

    Parameters
    ----------
    eps : float or array_like, shape (N,)
    variant : {"cl81", "leitmann81"}
    rho_sup : float or array_like, shape (N,), optional
        Supremum of ``rho_i`` over the operating region; required for "leitmann81".

    Returns
    -------
    ndarray, shape like ``eps``
    """
    _check_variant(variant)
    eps = np.asarray(eps, dtype=float)
    if variant == "cl81":
        _check_rho_eps(0.0, eps)
        return eps.copy()
    if rho_sup is None:
        raise DesignError("variant 'leitmann81' needs rho_sup (sup of rho over the region)")
    rho, eps = _check_rho_eps(rho_sup, eps)
    if not np.all(np.isfinite(rho)):
        raise DesignError("rho_sup must be finite")
    return rho * eps
