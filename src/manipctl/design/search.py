"""Automatic search over the free design parameters for a certificate (issue: 'a robot on which it holds').

The sufficient conditions are only sufficient: the weights beta_i, the weights Q_i, the poles and the
error scaling omega_c are free, and some choices certify what others do not. :func:`search_certificate`
tries a grid of (omega_c, poles); for each, the local comparison matrix C tells whether weights beta exist
that make W_L positive definite (exactly when C is an M-matrix, methods §4.3) and, if so, uses the Perron
construction of :func:`manipctl.design.certificate.m_matrix_weights`; non-uniform Q_i = q_i I are tried by
a coordinate search on a log grid. Among the candidates whose certificate holds it keeps the one with the
smallest eta; if none holds, the one with the largest normalised margin lambda_min(W)/max_i W_ii.
Everything it tried is reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from manipctl.decomposition.bounds import Decomposition
from manipctl.design.api import design
from manipctl.design.certificate import comparison_matrix_local, m_matrix_weights
from manipctl.design.options import DesignOptions
from manipctl.design.types import ControllerDesign
from manipctl.errors import DesignError

__all__ = ["SearchResult", "search_certificate", "DEFAULT_POLE_SETS", "DEFAULT_SCALINGS"]

DEFAULT_SCALINGS = (None, 10.0, 20.0, 50.0, 100.0, 200.0)
DEFAULT_POLE_SETS = ((-20.0, -150.0, -250.0), (-15.0, -150.0, -250.0), (-30.0, -150.0, -250.0),
                     (-20.0, -100.0, -300.0), (-25.0, -200.0, -300.0))
_Q_GRID = (0.25, 0.5, 1.0, 2.0, 4.0)


@dataclass(frozen=True)
class SearchResult:
    """What the search found: the best design, whether its certificate holds, and every candidate tried."""

    best: ControllerDesign
    holds: bool
    tried: tuple[dict, ...]

    def to_dict(self) -> dict:
        c = self.best.certificate
        return {"holds": self.holds, "best_options": self.best.options.to_dict(),
                "best_test_matrix_min_eig": c.test_matrix_min_eig, "best_eta": c.eta,
                "n_tried": len(self.tried), "tried": list(self.tried)}


def _margin(d: ControllerDesign) -> float:
    c = d.certificate
    if c.test_matrix is None:
        return -np.inf
    W = np.asarray(c.test_matrix)
    lam = c.effective_min_eig if c.effective_min_eig is not None else c.test_matrix_min_eig
    return float(lam / np.max(np.diag(W)))


def _key(d: ControllerDesign) -> tuple:
    c = d.certificate
    return (1, -c.eta) if c.holds else (0, _margin(d))


def _record(d: ControllerDesign, how: str) -> dict:
    c, o = d.certificate, d.options
    return {"how": how, "error_scaling": o.error_scaling, "poles": list(o.poles), "beta": list(o.beta_for(d.n)),
            "q_scale": list(o.q_for(d.n)), "test_matrix_min_eig": c.test_matrix_min_eig,
            "normalised_margin": _margin(d), "holds": c.holds, "eta": c.eta}


def search_certificate(dec: Decomposition, base: DesignOptions, trajectory, *, scalings=DEFAULT_SCALINGS,
                       pole_sets=DEFAULT_POLE_SETS, q_search: bool = True) -> SearchResult:
    """Search (omega_c, poles, beta, Q_i) for a design of ``base.controller`` whose certificate holds.

    Parameters
    ----------
    dec : Decomposition
    base : DesignOptions
        Every other option (controller, bounds, eps, boundary layer, ...) is kept.
    trajectory : Trajectory
    scalings, pole_sets : sequences
        The grid of error scalings (None = unscaled) and pole sets.
    q_search : bool
        Also run a coordinate search over per-joint Q_i = q_i I on the best grid point.
    """
    if base.controller in ("linear", "pd", "matched-linear"):
        raise DesignError("search: the linear baselines have no certificate to search for")
    n = dec.n
    tried: list[dict] = []
    best: ControllerDesign | None = None

    def consider(opts: DesignOptions, how: str) -> ControllerDesign | None:
        nonlocal best
        try:
            d = design(dec, opts, trajectory)
        except DesignError as exc:
            tried.append({"how": how, "error_scaling": opts.error_scaling, "poles": list(opts.poles),
                          "error": str(exc)})
            return None
        tried.append(_record(d, how))
        if best is None or _key(d) > _key(best):
            best = d
        return d

    for w in scalings:
        for poles in pole_sets:
            opts = base.with_changes(error_scaling=w, poles=tuple(poles), beta=None)
            d = consider(opts, "grid")
            if d is None or base.controller != "local" or d.certificate.holds:
                continue
            sub = d.subsystems
            zeta = np.array(d.extra["zeta"])
            C = comparison_matrix_local([s.q for s in sub], [s.PB_norm for s in sub], zeta)
            beta = m_matrix_weights(C)
            if beta is not None:
                consider(opts.with_changes(beta=tuple(float(b) for b in beta)), "grid + M-matrix weights beta")
    if q_search and best is not None:
        q = list(best.options.q_for(n))
        improved = True
        while improved:
            improved = False
            for i in range(n):
                for val in _Q_GRID:
                    if val == q[i]:
                        continue
                    trial = list(q)
                    trial[i] = val
                    before = best
                    consider(best.options.with_changes(q_scale=tuple(trial)), f"coordinate search on q_{i + 1}")
                    if best is not before:
                        q = trial
                        improved = True
    if best is None:
        raise DesignError("search: no candidate design could be built")
    return SearchResult(best=best, holds=bool(best.certificate.holds), tried=tuple(tried))
