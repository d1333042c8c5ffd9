"""Independent-joint linear, and the decentralized LOCAL and GLOBAL deterministic designs (methods §4, §5, §9.1).

With the notation of :mod:`manipctl.design.common` (all norms in the scaled error coordinates xi):

local (methods §4.2, §4.3)::

    rho_i = rho_i1 ||xi_i|| + rho_i0(t),  rho_i1 = (delta_bar_i ||(w_i - K_i) S^-1|| + ||h_i S^-1||)/(1 - delta_bar_i)
    (D_delta - B_hat) rho_0(t) = c_self(t) + c_inter(t)                         (M-matrix system)
    zeta_ij = ||g_ij S^-1|| + B_hat_ij (||K_j S^-1|| + rho_j1)
    W_L = diag(beta_i lambda_min(Q_i)) - [beta_i ||P_i B_i|| zeta_ij + beta_j ||P_j B_j|| zeta_ji]

global (methods §5): the interconnection terms are moved into rho, which then solves
``(D_delta - B_hat) rho_G = Z ||xi|| + c0(t)`` with Z_ii = (1 - delta_bar_i) rho_i1,
Z_ij = ||g_ij S^-1|| + B_hat_ij ||K_j S^-1||; so W_G = diag(beta_i lambda_min(Q_i)) (S_G = 0).
"""

from __future__ import annotations

import numpy as np

from manipctl.decomposition.bounds import Decomposition
from manipctl.design import certificate as cert
from manipctl.design import linear as lin
from manipctl.design.common import (DecentralizedSchedule, JointStage, block_rows, eps_effective,
                                    general_radius, joint_stage, layer_terms, sup_times)
from manipctl.design.lyapunov import block_diag_weighted
from manipctl.design.options import DesignOptions
from manipctl.design.runtime import LINEAR, ROBUST
from manipctl.design.types import Certificate, ControllerDesign

__all__ = ["design_linear", "design_matched_linear", "design_local", "design_global", "rho_system"]


def rho_system(stage: JointStage) -> tuple[np.ndarray, bool, float, list[str]]:
    """Minv = (D_delta - B_hat)^-1 of the rho linear system, whether it is well posed, its spectral radius."""
    db = stage.constants.delta_bar
    Bh = stage.B_hat
    rad = cert.spectral_radius(Bh / (1.0 - db)[:, None]) if np.any(Bh) else 0.0
    notes = []
    if rad < 1.0:
        return np.linalg.inv(np.diag(1.0 - db) - Bh), True, rad, notes
    notes.append(f"the rho M-matrix test fails (spectral radius of D_delta^-1 B_hat = {rad:.3g} >= 1): the input "
                 "coupling cannot be bounded; fell back to B_hat = 0 in rho (methods §11), which is not sound")
    return np.diag(1.0 / (1.0 - db)), False, rad, notes


def _rho1(stage: JointStage) -> np.ndarray:
    db = stage.constants.delta_bar
    return (db * stage.wkS + stage.hS) / (1.0 - db)


def _s_rows(stage: JointStage) -> np.ndarray:
    return block_rows(stage.constants.b_nominal[:, None] * stage.P[:, 2, :])


def _with_rho1(stage: JointStage, rho1: np.ndarray):
    from dataclasses import replace

    return tuple(replace(s, rho1=float(r)) for s, r in zip(stage.subsystems, rho1))


def _p_beta(stage: JointStage) -> np.ndarray:
    return block_diag_weighted(list(stage.P_scaled), stage.beta)


def _base_kwargs(dec: Decomposition, opts: DesignOptions, stage: JointStage, trajectory) -> dict:
    return dict(controller=opts.controller, options=opts, robot_name=dec.robot_name,
                joint_names=tuple(dec.joint_names) or tuple(f"joint{i + 1}" for i in range(dec.n)),
                bounds_mode=opts.bounds, K_full=block_rows(stage.K), S_rows=_s_rows(stage), sigma=stage.S_diag,
                eps=stage.eps, layer_gain=stage.layer_gain, trajectory=trajectory,
                decomposition_summary={"b_min": dec.b.lo.tolist(), "b_max": dec.b.hi.tolist(),
                                       "delta_bar": stage.constants.delta_bar.tolist(),
                                       "h_hat_scaled": stage.hS.tolist(), "g_hat_scaled": stage.gS.tolist(),
                                       "beta_hat": stage.constants.beta.tolist(),
                                       "gamma_hat": stage.constants.gamma.tolist(),
                                       "region": dec.region.describe()})


def _radius(opts: DesignOptions, stage: JointStage, W: np.ndarray, G: np.ndarray, r0_sup: np.ndarray,
            extra_d: np.ndarray | None = None, extra_terms=(), gains: np.ndarray | None = None):
    """Radius of ``V-dot <= -z^T W z + (layer terms) [+ extra_d^T z]``: (Radius, lambda_min(W_eff), eps_eff, notes).

    ``extra_terms`` are further (G, r0_sup, eps, gains) boundary-layer sources (e.g. a coordinator).
    """
    gains = stage.layer_gain if gains is None else gains
    Wq, d, c = layer_terms(opts, stage.beta, G, r0_sup, stage.eps, gains)
    for (G2, r2, e2, g2) in extra_terms:
        Wq2, d2, c2 = layer_terms(opts, stage.beta, G2, r2, e2, g2)
        Wq, d, c = Wq + Wq2, d + d2, c + c2
    if extra_d is not None:
        d = d + extra_d
    W_eff = W - Wq
    lam_eff = cert.lam_min_sym(W_eff)
    r = general_radius(W_eff, d, c, _p_beta(stage))
    notes = []
    if cert.lam_min_sym(W) > 0 and lam_eff <= 0:
        notes.append(f"the boundary layer grows with the error faster than the test matrix can absorb: "
                     f"lambda_min(W - W_layer) = {lam_eff:.4g} <= 0, no finite ball")
    return r, lam_eff, eps_effective(opts, G, r0_sup, stage.eps, gains, r.eta), notes


def _eta_original(stage: JointStage, eta: float | None) -> float | None:
    if eta is None or not np.isfinite(eta):
        return eta
    return float(eta * stage.sigma_inv.max())


def design_linear(dec: Decomposition, opts: DesignOptions, trajectory, inverse_ff=None) -> ControllerDesign:
    """Independent-joint linear (or PD) state feedback on the nominal decoupled subsystems (methods §9.1)."""
    stage = joint_stage(dec, opts)
    n = dec.n
    worst = max(s.worst_true_pole_real for s in stage.subsystems)
    notes = ("the independent-joint linear law has no robust certificate (no test matrix)",
             f"worst real part of the true decoupled closed-loop poles over the sampled region: {worst:.4g} 1/s")
    c = Certificate(name=None, test_matrix=None, test_matrix_min_eig=None, holds=None, eta=None, eta_original=None,
                    R=None, kappa=None, eps_effective=None, notes=notes)
    sched = DecentralizedSchedule(stage=stage, feedforward=opts.feedforward, inverse_ff=inverse_ff, mode="linear", Minv=np.eye(n))
    return ControllerDesign(**_base_kwargs(dec, opts, stage, trajectory), subsystems=stage.subsystems,
                            certificate=c, kind=LINEAR, G=np.zeros((n, n)), Gc=None, Gx=None, Bu=None, eps_c=None,
                            layer_gain_c=None, schedule=sched)


def design_matched_linear(dec: Decomposition, opts: DesignOptions, trajectory, inverse_ff=None) -> ControllerDesign:
    """The local law's linearisation inside its boundary layer, as a linear law (the matched-gain baseline).

    With the sampling-aware boundary layer (``boundary_layer='sampled'``, layer gain g_i), the robust term
    inside the layer is phi_i = -rho_i mu_i / eps_i = -g_i s_i whatever rho_i is (cl81: mu = rho s,
    eps = rho^2 / g; leitmann81: mu = s, eps = rho / g), and s_i = S_i xt_i. So inside the layer the local
    (and the global) law is the linear law ``u_i = uff_i - (K_i + g_i S_i) xt_i``: this design, with the
    same K_i, S_i, g_i and the same feed-forward option. A robust law whose runs stay inside the layer does
    what this linear law does; comparing the two says what the robust term adds.

    Raises
    ------
    DesignError
        Without the sampling-aware layer (a constant eps gives the gain rho_i^2 / eps_i, which varies with
        rho: no single linear law matches it).
    """
    from manipctl.errors import DesignError

    if opts.boundary_layer != "sampled":
        raise DesignError("matched-linear: needs --boundary-layer sampled (with a constant eps the gain inside the "
                          "layer, rho^2/eps, varies with rho and no single linear law matches it)")
    stage = joint_stage(dec, opts.with_changes(controller="local"))
    n = dec.n
    g = np.asarray(stage.layer_gain, float)
    K = block_rows(stage.K) + g[:, None] * _s_rows(stage)  # the local law's K_full + g_i S_i
    Kb = np.array([K[i, 3 * i:3 * i + 3] for i in range(n)])
    poles = [np.sort_complex(lin.closed_loop_poles(sub.A_nominal, sub.b_nominal, k)).tolist()
             for sub, k in zip(stage.subsystems, Kb)]
    from dataclasses import replace

    subs = tuple(replace(sub, K=k, closed_loop_poles=np.asarray(ps)) for sub, k, ps in zip(stage.subsystems, Kb, poles))
    notes = ("matched-gain linear baseline of the local law (its linearisation inside the sampling-aware "
             "boundary layer): u_i = uff_i - (K_i + g_i S_i) xt_i; no robust certificate (the P_i shown are the "
             "local law's, for its K_i)",
             "nominal closed-loop poles of K_i + g_i S_i per joint: "
             + "; ".join(", ".join(f"{complex(p).real:.4g}{complex(p).imag:+.4g}j" for p in ps) for ps in poles))
    c = Certificate(name=None, test_matrix=None, test_matrix_min_eig=None, holds=None, eta=None, eta_original=None,
                    R=None, kappa=None, eps_effective=None, notes=notes)
    sched = DecentralizedSchedule(stage=stage, feedforward=opts.feedforward, inverse_ff=inverse_ff, mode="linear", Minv=np.eye(n))
    kw = _base_kwargs(dec, opts, stage, trajectory)
    kw["K_full"] = K
    return ControllerDesign(**kw, subsystems=subs, certificate=c, kind=LINEAR, G=np.zeros((n, n)),
                            Gc=None, Gx=None, Bu=None, eps_c=None, layer_gain_c=None, schedule=sched,
                            extra={"matched_gain": Kb.tolist(), "layer_gain": g.tolist(), "matched_to": "local",
                                   "nominal_poles": [[[complex(p).real, complex(p).imag] for p in ps] for ps in poles]})


def local_test_matrix(stage: JointStage) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(W_L, the comparison matrix C, zeta) of the local design (methods §4.3)."""
    rho1 = _rho1(stage)
    zeta = stage.gS + stage.B_hat * (stage.kS + rho1)[None, :]
    np.fill_diagonal(zeta, 0.0)
    W = cert.test_matrix_local(stage.beta, stage.q, stage.PB, zeta)
    C = cert.comparison_matrix_local(stage.q, stage.PB, zeta)
    return W, C, zeta


def design_local(dec: Decomposition, opts: DesignOptions, trajectory, inverse_ff=None) -> ControllerDesign:
    """The decentralized LOCAL Corless-Leitmann tracking controller with its W_L certificate (methods §4)."""
    stage = joint_stage(dec, opts)
    rho1 = _rho1(stage)
    Minv, rho_ok, rad, notes = rho_system(stage)
    W, C, zeta = local_test_matrix(stage)
    lam = cert.lam_min_sym(W)
    sched = DecentralizedSchedule(stage=stage, feedforward=opts.feedforward, inverse_ff=inverse_ff, mode="local", Minv=Minv)
    r0_sup = sched.evaluate(sup_times(trajectory), trajectory)["r0"].max(axis=0)
    r, lam_eff, eps_e, lnotes = _radius(opts, stage, W, np.diag(rho1), r0_sup)
    notes = list(notes) + lnotes
    m_ok = cert.is_m_matrix(C)
    if lam <= 0:
        notes.append(f"sufficient condition NOT met: lambda_min(W_L) = {lam:.4g} < 0"
                     + ("; weights beta exist that would make W_L > 0 (C is an M-matrix)" if m_ok else
                        "; no weights beta can fix it (the comparison matrix is not an M-matrix)"))
    holds = bool(lam > 0 and rho_ok and r.holds)
    c = Certificate(name="W_L", test_matrix=W, test_matrix_min_eig=lam, holds=holds,
                    eta=r.eta if holds else float("inf"), eta_original=_eta_original(stage, r.eta if holds else np.inf),
                    R=r.R, kappa=r.kappa, eps_effective=eps_e, effective_min_eig=lam_eff, comparison_m_matrix=m_ok, rho_system_ok=rho_ok,
                    spectral_radius=rad, notes=tuple(notes))
    return ControllerDesign(**_base_kwargs(dec, opts, stage, trajectory), subsystems=_with_rho1(stage, rho1),
                            certificate=c, kind=ROBUST, G=np.diag(rho1), Gc=None, Gx=None, Bu=None, eps_c=None,
                            layer_gain_c=None, schedule=sched, extra={"zeta": zeta.tolist()})


def global_rho_matrix(stage: JointStage, Minv: np.ndarray) -> np.ndarray:
    """G = Minv Z of rho_G = G ||xi|| + Minv c0(t) (methods §5)."""
    rho1 = _rho1(stage)
    Z = stage.gS + stage.B_hat * stage.kS[None, :]
    np.fill_diagonal(Z, (1.0 - stage.constants.delta_bar) * rho1)
    return Minv @ Z


def design_global(dec: Decomposition, opts: DesignOptions, trajectory, inverse_ff=None) -> ControllerDesign:
    """The decentralized GLOBAL controller (uses neighbours' error norms in rho; methods §5)."""
    stage = joint_stage(dec, opts)
    rho1 = _rho1(stage)
    Minv, rho_ok, rad, notes = rho_system(stage)
    G = global_rho_matrix(stage, Minv)
    W = cert.test_matrix_global(stage.beta, stage.q)
    lam = cert.lam_min_sym(W)
    sched = DecentralizedSchedule(stage=stage, feedforward=opts.feedforward, inverse_ff=inverse_ff, mode="global", Minv=Minv)
    r0_sup = sched.evaluate(sup_times(trajectory), trajectory)["r0"].max(axis=0)
    r, lam_eff, eps_e, lnotes = _radius(opts, stage, W, G, r0_sup)
    notes = list(notes) + lnotes
    holds = bool(lam > 0 and rho_ok and r.holds)
    c = Certificate(name="W_G", test_matrix=W, test_matrix_min_eig=lam, holds=holds,
                    eta=r.eta if holds else float("inf"), eta_original=_eta_original(stage, r.eta if holds else np.inf),
                    R=r.R, kappa=r.kappa, eps_effective=eps_e, effective_min_eig=lam_eff, rho_system_ok=rho_ok,
                    spectral_radius=rad, notes=tuple(notes))
    return ControllerDesign(**_base_kwargs(dec, opts, stage, trajectory), subsystems=_with_rho1(stage, rho1),
                            certificate=c, kind=ROBUST, G=G, Gc=None, Gx=None, Bu=None, eps_c=None,
                            layer_gain_c=None, schedule=sched)
