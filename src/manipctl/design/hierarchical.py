"""Two-level hierarchical control, Methods 1 and 2 (methods §7), with the coordinator at its own period.

Method 1: lower level u = -K_i x~_i (+ u_ff); the coordinator samples the global state every T_c and
sends phi_U1 = -rho_U1 sat(rho_U1 s_i / eps_i) with rho_U1 = rho_G(x~(t_k), t_k) (the global bound of
methods §5), held on [t_k, t_k + T_c). Continuous-time (T_c -> 0) radius eta_H1; no test matrix.

Method 2: lower level = the local law with the *local* uncertainty only (rho_I2); the coordinator
compensates the interconnections with rho_U2,i = sum_j [g_ij . |x_j(t_k)| + B_hat_ij |u_j(t_k^-)|].
Neither level covers delta_i u_U2,i; bounding it gives the test matrix W_H2 and the vector d (methods §7.2).
With the input coupling included, rho_U2 <= v, (I - B_hat) v = (gS + B_hat diag(k)) ||xi|| + d'(t),
k_j = ||K_j S^-1|| + rho_j1, so W_H2 uses Gamma = (I - B_hat)^-1 (gS + B_hat diag(k)) in place of g_hat.
"""

from __future__ import annotations

import numpy as np

from manipctl.decomposition.bounds import Decomposition
from manipctl.design import certificate as cert
from manipctl.design.common import DecentralizedSchedule, joint_stage, sup_times
from manipctl.design.decentralized import (_base_kwargs, _eta_original, _radius, _rho1, _with_rho1,
                                           global_rho_matrix, rho_system)
from manipctl.design.options import DesignOptions
from manipctl.design.runtime import HIER1, HIER2
from manipctl.design.types import Certificate, ControllerDesign

__all__ = ["design_hier1", "design_hier2"]


def _coordinator_gains(stage, opts: DesignOptions) -> np.ndarray:
    """Sampling-aware layer gains for the coordinator's period (0 for a constant layer)."""
    if opts.boundary_layer != "sampled":
        return np.zeros(stage.q.size)
    Tc = opts.coordinator_period
    return np.array([1.0 / (Tc * (P @ np.array([0.0, 0.0, b]))[2] * bm)
                     for P, b, bm in zip(stage.P, stage.constants.b_nominal, stage.b_max)])


def design_hier1(dec: Decomposition, opts: DesignOptions, trajectory, inverse_ff=None) -> ControllerDesign:
    """Hierarchical Method 1 (methods §7.1)."""
    stage = joint_stage(dec, opts)
    n = dec.n
    rho1 = _rho1(stage)
    Minv, rho_ok, rad, notes = rho_system(stage)
    Gc = global_rho_matrix(stage, Minv)
    gains_c = _coordinator_gains(stage, opts)
    sched = DecentralizedSchedule(stage=stage, feedforward=opts.feedforward, inverse_ff=inverse_ff, mode="hier1", Minv=Minv)
    r0c_sup = sched.evaluate(sup_times(trajectory), trajectory)["r0c"].max(axis=0)
    W = cert.test_matrix_global(stage.beta, stage.q)
    r, lam_eff, eps_e, lnotes = _radius(opts, stage, W, Gc, r0c_sup, gains=gains_c)
    notes = list(notes) + lnotes
    notes.append(f"continuous-time certificate (T_c -> 0); the coordinator period T_c = "
                 f"{opts.coordinator_period} s is not covered by it (methods §7.1)")
    holds = bool(rho_ok and r.holds)
    c = Certificate(name="diag(beta_i lambda_min(Q_i))", test_matrix=W, test_matrix_min_eig=cert.lam_min_sym(W),
                    holds=holds, eta=r.eta if holds else float("inf"),
                    eta_original=_eta_original(stage, r.eta if holds else np.inf), R=r.R, kappa=r.kappa,
                    eps_effective=eps_e, effective_min_eig=lam_eff, rho_system_ok=rho_ok, spectral_radius=rad,
                    notes=tuple(notes))
    return ControllerDesign(**_base_kwargs(dec, opts, stage, trajectory), subsystems=_with_rho1(stage, rho1),
                            certificate=c, kind=HIER1, G=np.zeros((n, n)), Gc=Gc, Gx=None, Bu=None,
                            eps_c=stage.eps, layer_gain_c=gains_c, schedule=sched)


def design_hier2(dec: Decomposition, opts: DesignOptions, trajectory, inverse_ff=None) -> ControllerDesign:
    """Hierarchical Method 2 (methods §7.2) with the W_H2 certificate."""
    stage = joint_stage(dec, opts)
    n = dec.n
    c_ = stage.constants
    db = c_.delta_bar
    rho1 = _rho1(stage)
    gains_c = _coordinator_gains(stage, opts)
    # coordinator weights on the absolute measured states and the last controls
    Gx = np.zeros((n, 3 * n))
    for i in range(n):
        for j in range(n):
            if i != j:
                Gx[i, 3 * j:3 * j + 3] = c_.g[i, j]
    Bu = stage.B_hat.copy()
    scale = 1.0 / (1.0 - db) if opts.coordinator_scaled else np.ones(n)
    Gx *= scale[:, None]
    Bu *= scale[:, None]
    sched = DecentralizedSchedule(stage=stage, feedforward=opts.feedforward, inverse_ff=inverse_ff, mode="hier2", Minv=np.eye(n))
    sch = sched.evaluate(sup_times(trajectory), trajectory)
    notes = []
    Bh = stage.B_hat
    radB = cert.spectral_radius(Bh) if np.any(Bh) else 0.0
    rho_ok = radB < 1.0
    if not rho_ok:
        notes.append(f"the coordinator's input-coupling loop is not contractive (spectral radius of B_hat = "
                     f"{radB:.3g} >= 1): no bound on rho_U2")
    k = stage.kS + rho1
    m_sup = np.abs(sch["uff"]) + sch["c_self"] / (1.0 - db)
    IBinv = np.linalg.inv(np.eye(n) - Bh) if rho_ok else np.eye(n)
    Gamma = IBinv @ (stage.gS + Bh * k[None, :])
    dprime = (sch["g_xd"] + m_sup @ Bh.T) @ IBinv.T  # (n_t, N)
    dprime_sup = dprime.max(axis=0)
    base = stage.beta * stage.q
    if opts.coordinator_scaled:
        W = np.diag(base)
        d = np.zeros(n)
    else:
        Cm = 2.0 * (stage.beta * stage.PB * db)[:, None] * Gamma
        W = np.diag(base) - 0.5 * (Cm + Cm.T)
        d = 2.0 * stage.beta * stage.PB * db * dprime_sup
    lam = cert.lam_min_sym(W)
    rI_sup = sch["r0"].max(axis=0)
    upper = (scale[:, None] * Gamma, scale * dprime_sup, stage.eps, gains_c)
    r, lam_eff, eps_e, lnotes = _radius(opts, stage, W, np.diag(rho1), rI_sup, extra_d=d, extra_terms=(upper,))
    notes += lnotes
    if lam <= 0:
        notes.append(f"sufficient condition NOT met: lambda_min(W_H2) = {lam:.4g} < 0")
    notes.append("continuous-time certificate; the coordinator period is not covered by it (methods §13.6)")
    eta_sub = np.array([cert.radius_decoupled(stage.P_scaled[i], stage.q[i], max(float(eps_e[i]), 1e-300)).eta for i in range(n)])
    holds = bool(lam > 0 and rho_ok and r.holds)
    c = Certificate(name="W_H2", test_matrix=W, test_matrix_min_eig=lam, holds=holds,
                    eta=r.eta if holds else float("inf"), eta_original=_eta_original(stage, r.eta if holds else np.inf),
                    R=r.R, kappa=r.kappa, eps_effective=eps_e, effective_min_eig=lam_eff, rho_system_ok=rho_ok,
                    spectral_radius=radB,
                    eta_subsystems=eta_sub, d_vector=d, notes=tuple(notes))
    return ControllerDesign(**_base_kwargs(dec, opts, stage, trajectory), subsystems=_with_rho1(stage, rho1),
                            certificate=c, kind=HIER2, G=np.diag(rho1), Gc=None, Gx=Gx, Bu=Bu, eps_c=stage.eps,
                            layer_gain_c=gains_c, schedule=sched, extra={"Gamma": Gamma.tolist()})
