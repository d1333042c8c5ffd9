"""The CENTRALIZED Corless-Leitmann tracking controller used for comparison (methods §6).

On the whole 3N-dimensional model B with a nominal (Abar, Bbar) that includes the interconnections::

    u = f n(t) - K x~ + p,   n(t) = Bbar_q^-1 (qddd_d - Abar_q x_d)          (Bbar_q: the jerk rows of Bbar)
    K = Bbar_q^-1 (Abar_q + C),   C = blockdiag of the target companion rows  ->  Abar - Bbar K decoupled
    mu = rho Bbar^T P x~ (N-vector),  p = -rho mu/||mu|| (outside the layer), -rho mu/eps (inside)
    rho = [(a_xi + kappa ||K S^-1||) ||xi|| + a ||x_d|| + g + (f kappa + 1 - f) ||n(t)||] / (1 - kappa)
    kappa = max ||Bbar_q^-1 B_q(z) - I|| < 1,  a = max ||Bbar_q^-1 dA_q(z)||,  g = max ||Bbar_q^-1 gamma(z)||

The maxima are taken over the decomposition's samples of Omega x Xi and inflated by the decomposition's
inflation factor. The nominal Bbar_q is the element midpoint (methods §6) or, by default, the minimax matrix
that minimises kappa (a convex problem in X = Bbar_q^-1, solved by Nelder-Mead on a subsample).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from manipctl.decomposition.bounds import Decomposition
from manipctl.design.common import general_radius, joint_stage, sup_times
from manipctl.design.decentralized import _base_kwargs
from manipctl.design.linear import companion_poly
from manipctl.design.lyapunov import solve_lyapunov
from manipctl.design.options import DesignOptions
from manipctl.design.runtime import CENTRAL
from manipctl.design.types import Certificate, ControllerDesign, fields_from_data, fields_to_data
from manipctl.errors import ConfigError, DesignError

__all__ = ["design_centralized", "minimax_input_matrix", "CentralSchedule"]


def _kappa(X: np.ndarray, Bs: np.ndarray) -> float:
    n = X.shape[0]
    return float(np.linalg.norm(np.einsum("ij,sjk->sik", X, Bs) - np.eye(n), ord=2, axis=(1, 2)).max())


def minimax_input_matrix(Bs: np.ndarray, seed: int = 0, subsample: int = 400) -> np.ndarray:
    """Bbar_q minimising max_s ||Bbar_q^-1 B_s - I||_2 over the samples ``Bs`` (S, N, N)."""
    from scipy.optimize import minimize  # here: running a saved design needs no scipy.optimize

    n = Bs.shape[1]
    rng = np.random.default_rng(seed)
    sub = Bs[rng.choice(len(Bs), size=min(subsample, len(Bs)), replace=False)]
    X0 = np.linalg.inv(0.5 * (Bs.min(axis=0) + Bs.max(axis=0)))
    scale = np.abs(X0).max()
    res = minimize(lambda v: _kappa(v.reshape(n, n) * scale, sub), X0.ravel() / scale, method="Nelder-Mead",
                   options={"maxiter": 2500, "xatol": 1e-7, "fatol": 1e-7})
    X = res.x.reshape(n, n) * scale
    if _kappa(X, Bs) > _kappa(X0, Bs):
        X = X0
    return np.linalg.inv(X)


@dataclass(frozen=True)
class CentralSchedule:
    """Time-varying terms of the centralized law: plain data (picklable, pure).

    :meth:`to_dict` / :meth:`from_dict` are its lossless form, tagged ``kind: "central"``
    (:func:`manipctl.design.types.schedule_from_data` dispatches on the tag).
    """

    KIND: ClassVar[str] = "central"

    Binv: np.ndarray  # (N, N)
    A_theta: np.ndarray  # (N, 3N)
    a_orig: float
    g_c: float
    kappa: float
    feedforward: bool

    def to_dict(self) -> dict:
        """Lossless JSON data: ``kind`` plus every field (:mod:`manipctl.serialization`)."""
        return {"kind": self.KIND, **fields_to_data(self)}

    @classmethod
    def from_dict(cls, data: dict) -> "CentralSchedule":
        """Rebuild from :meth:`to_dict` (ConfigError for another kind)."""
        if data.get("kind") != cls.KIND:
            raise ConfigError(f"central schedule: bad kind {data.get('kind')!r}")
        return fields_from_data(cls, data)

    def evaluate(self, times, trajectory) -> dict[str, np.ndarray]:
        """The terms at ``times`` (s) along ``trajectory``."""
        s = trajectory.evaluate(np.atleast_1d(times))
        n = s.q.shape[1]
        xd = np.stack([s.q, s.qd, s.qdd], axis=2).reshape(len(s.t), 3 * n)
        nvec = (s.qddd - xd @ self.A_theta.T) @ self.Binv.T
        f = 1.0 if self.feedforward else 0.0
        nn = np.linalg.norm(nvec, axis=1)
        rho0 = (self.a_orig * np.linalg.norm(xd, axis=1) + self.g_c + (f * self.kappa + 1 - f) * nn) / (1 - self.kappa)
        r0 = np.zeros((len(s.t), n))
        r0[:, 0] = rho0
        return {"uff": f * nvec, "uff_nominal": nvec, "r0": r0, "r0c": np.zeros_like(r0)}


def design_centralized(dec: Decomposition, opts: DesignOptions, trajectory) -> ControllerDesign:
    """The centralized comparison controller (methods §6) with its kappa < 1 condition and radius eta_C."""
    if dec.samples_B is None:
        raise DesignError("centralized design needs the decomposition's samples (decompose(...) keeps them)")
    stage = joint_stage(dec, opts)
    n = dec.n
    infl = 1.0 + 2.0 * dec.inflation
    # nominal jerk rows: element midpoints of every coefficient (self and interconnection)
    A_theta = np.zeros((n, 3 * n))
    for i in range(n):
        for j in range(n):
            A_theta[i, 3 * j:3 * j + 3] = dec.a.mid[i] if i == j else dec.a_inter.mid[i, j]
    Bs = np.asarray(dec.samples_B)
    B_mid = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            B_mid[i, j] = dec.b.mid[i] if i == j else dec.b_inter.mid[i, j]
    kappa_mid = _kappa(np.linalg.inv(B_mid), Bs) * infl
    B_nom = minimax_input_matrix(Bs, seed=dec.seed) if opts.central_nominal == "minimax" else B_mid
    Binv = np.linalg.inv(B_nom)
    kappa = _kappa(Binv, Bs) * infl
    notes = [f"input-gain uncertainty kappa = {kappa:.4g} with the {opts.central_nominal} nominal "
             f"(element-midpoint nominal: kappa = {kappa_mid:.4g})"]
    ok = kappa < 1.0
    if not ok:
        notes.append("kappa >= 1: no valid rho exists (methods §6); the law is run with kappa clipped to 0.99")
    kap = min(kappa, 0.99)
    # closed loop: decoupled companion rows with the target poles
    c1, c2, c3 = companion_poly(opts.poles)
    C = np.zeros((n, 3 * n))
    for i in range(n):
        C[i, 3 * i:3 * i + 3] = (c3, c2, c1)
    K = Binv @ (A_theta + C)
    sig_inv = stage.sigma_inv
    S_full_inv = np.diag(np.tile(sig_inv, n))
    A3, gam = np.asarray(dec.samples_A3), np.asarray(dec.samples_gamma)
    dA = A3.reshape(len(A3), n, 3 * n) - A_theta[None]
    BdA = np.einsum("ij,sjk->sik", Binv, dA)
    a_orig = float(np.linalg.norm(BdA, ord=2, axis=(1, 2)).max()) * infl
    a_xi = float(np.linalg.norm(BdA @ S_full_inv, ord=2, axis=(1, 2)).max()) * infl
    g_c = float(np.linalg.norm(gam @ Binv.T, axis=1).max()) * infl
    kS = float(np.linalg.norm(K @ S_full_inv, ord=2))
    rho1 = (a_xi + kap * kS) / (1.0 - kap)
    # Lyapunov pair of the (decoupled) closed loop in scaled coordinates
    qs = np.array(opts.q_for(n))
    P_blocks = stage.P  # the closed loop per joint is the same companion matrix as the decentralized one
    P_full = np.zeros((3 * n, 3 * n))
    P_xi = np.zeros((3 * n, 3 * n))
    for i in range(n):
        P_full[3 * i:3 * i + 3, 3 * i:3 * i + 3] = P_blocks[i]
        P_xi[3 * i:3 * i + 3, 3 * i:3 * i + 3] = stage.P_scaled[i]
    # the scaled closed loop is block-diagonal, so the block Lyapunov solutions are the full one
    Acl = np.zeros((3 * n, 3 * n))
    for i in range(n):
        Acl[3 * i:3 * i + 3, 3 * i:3 * i + 3] = [[0, 1, 0], [0, 0, 1], [-c3, -c2, -c1]]
    S_full = np.diag(1.0 / np.tile(sig_inv, n))
    sol = solve_lyapunov(S_full @ Acl @ S_full_inv, np.kron(np.diag(qs), np.eye(3)))
    P_xi = np.array(sol.P)
    P_full = S_full.T @ P_xi @ S_full
    B_full = np.zeros((3 * n, n))
    B_full[2::3] = B_nom
    S_rows = B_full.T @ P_full  # mu / rho = Bbar^T P x~
    eps = float(min(opts.eps_for(n)))
    T = opts.control_period_s
    gain = 0.0
    if opts.boundary_layer == "sampled":
        P33 = np.array([P_full[3 * i + 2, 3 * i + 2] for i in range(n)])
        gain = 1.0 / (T * float(np.linalg.norm(B_nom.T @ np.diag(P33) @ B_nom, 2)) * (1.0 + kap))
    sched = CentralSchedule(Binv=Binv, A_theta=A_theta, a_orig=a_orig, g_c=g_c, kappa=kap,
                            feedforward=opts.feedforward)
    r0_sup = float(sched.evaluate(sup_times(trajectory), trajectory)["r0"][:, 0].max())
    lam_q = float(qs.min())
    # V-dot <= -lam_q z^2 + (layer terms), z = ||xi||, rho = rho1 z + r0
    if opts.boundary_layer == "sampled":
        Wq, d, c_ = 0.5 * rho1**2 / gain, rho1 * r0_sup / gain, 0.5 * r0_sup**2 / gain
    elif opts.surface == "leitmann81":
        Wq, d, c_ = 0.0, 0.5 * eps * rho1, 0.5 * eps * r0_sup
    else:
        Wq, d, c_ = 0.0, 0.0, 0.5 * eps
    r = general_radius(np.array([[lam_q - Wq]]), np.array([d]), c_, P_xi)
    if lam_q - Wq <= 0:
        notes.append(f"the boundary layer grows with the error faster than lambda_min(Q) can absorb "
                     f"(lambda_min(Q) - layer = {lam_q - Wq:.4g}): no finite ball")
    rho_eta = rho1 * (r.eta if np.isfinite(r.eta) else 0.0) + r0_sup
    eps_e = np.array([rho_eta**2 / gain if opts.boundary_layer == "sampled" else
                      (rho_eta * eps if opts.surface == "leitmann81" else eps)])
    holds = bool(ok and r.holds)
    certif = Certificate(name=None, test_matrix=None, test_matrix_min_eig=None, holds=holds,
                         eta=r.eta if holds else float("inf"),
                         eta_original=float(r.eta * sig_inv.max()) if holds else float("inf"), R=r.R, kappa=r.kappa,
                         eps_effective=eps_e, effective_min_eig=float(lam_q - Wq), input_gain_kappa=kappa,
                         notes=tuple(notes))
    G = np.zeros((n, n))
    G[0, 0] = rho1
    kw = _base_kwargs(dec, opts, stage, trajectory)
    kw.update(K_full=K, S_rows=S_rows, eps=np.full(n, eps), layer_gain=np.full(n, gain))
    return ControllerDesign(**kw, subsystems=stage.subsystems, certificate=certif, kind=CENTRAL, G=G, Gc=None,
                            Gx=None, Bu=None, eps_c=None, layer_gain_c=None, schedule=sched,
                            extra={"central": {"B_nominal": B_nom.tolist(), "A_theta_nominal": A_theta.tolist(),
                                               "kappa": kappa, "kappa_midpoint": kappa_mid, "rho1": rho1,
                                               "a_bound": a_orig, "gamma_bound": g_c}})
