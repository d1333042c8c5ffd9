"""The per-joint stage shared by every decentralized and hierarchical design.

For each joint i: the nominal pair (abar_i, bbar_i) of the chosen bounding mode, the gain K_i (pole
placement, LQR or PD), the Lyapunov pair (P_i, Q_i) in the scaled error coordinates xi = S x~ (methods §12.9),
and the norms the bounds need. All norms of row vectors acting on x~_i are taken in xi coordinates:
|w . x~| = |(w S^{-1}) . xi| <= ||w * sigma_inv|| ||xi||, sigma_inv = (1, omega_c, omega_c^2).

Notation of the lumped uncertainty (see :class:`manipctl.decomposition.SubsystemConstants`)::

    e_i = delta_i (u_i + w_i . x_i) + h_i . x_i + sum_j g_ij . x_j + sum_j beta_ij u_j + gamma_i/bbar_i - u_ff_i
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from manipctl import serialization as ser
from manipctl.decomposition.bounds import Decomposition, SubsystemConstants
from manipctl.design import linear as lin
from manipctl.design.lyapunov import solve_lyapunov
from manipctl.design.options import DesignOptions
from manipctl.design.types import SubsystemDesign, fields_from_data, fields_to_data
from manipctl.errors import ConfigError, DesignError

__all__ = ["JointStage", "DecentralizedSchedule", "joint_stage", "trajectory_terms", "block_rows"]


@dataclass(frozen=True)
class JointStage:
    """Everything per joint that the laws and certificates share (arrays over joints)."""

    constants: SubsystemConstants
    subsystems: tuple[SubsystemDesign, ...]
    K: np.ndarray  # (N, 3)
    P: np.ndarray  # (N, 3, 3) original units
    P_scaled: np.ndarray  # (N, 3, 3)
    S_diag: np.ndarray  # (N, 3) diag of S
    sigma_inv: np.ndarray  # (3,) diag of S^-1
    q: np.ndarray  # (N,) lambda_min(Q_i) in scaled coordinates
    beta: np.ndarray  # (N,)
    eps: np.ndarray  # (N,)
    PB: np.ndarray  # (N,) ||P_xi B_xi||
    kS: np.ndarray  # (N,) ||K_i S^-1||
    wkS: np.ndarray  # (N,) ||(w_i - K_i) S^-1||
    hS: np.ndarray  # (N,) ||h_i * sigma_inv||
    gS: np.ndarray  # (N, N) ||g_ij * sigma_inv||
    B_hat: np.ndarray  # (N, N) input coupling used in the design (0 when neglected)
    b_max: np.ndarray  # (N,)
    layer_gain: np.ndarray  # (N,) g_i (0: constant layer)

    def to_data(self) -> dict:
        """Lossless JSON data (:mod:`manipctl.serialization`); :meth:`from_data` rebuilds it bit for bit."""
        out = fields_to_data(self, skip=("constants", "subsystems"))
        out["constants"] = self.constants.to_data()
        out["subsystems"] = [s.to_data() for s in self.subsystems]
        return out

    @classmethod
    def from_data(cls, data: dict) -> "JointStage":
        """Rebuild from :meth:`to_data`."""
        return fields_from_data(cls, data, constants=SubsystemConstants.from_data(data["constants"]),
                                subsystems=tuple(SubsystemDesign.from_data(s) for s in data["subsystems"]))


def _gain(opts: DesignOptions, a_row: np.ndarray, b: float) -> tuple[np.ndarray, tuple[str, ...]]:
    warn = tuple(lin.pole_choice_warnings(a_row, b, opts.poles))
    if opts.controller == "pd":
        kp, kd = lin.pd_gains(a_row, b, opts.poles)
        return np.array([kp, kd, 0.0]), warn
    if opts.controller == "linear" and opts.linear_method == "lqr":
        A, B = lin.companion_matrices(a_row, b)
        qp, qv, qa, r = opts.lqr_weights
        K, _ = lin.lqr_gain(A, B, np.diag([qp, qv, qa]), np.array([[r]]))
        return np.asarray(K, float).ravel(), ()
    return lin.companion_gain(a_row, b, opts.poles), warn


def joint_stage(dec: Decomposition, opts: DesignOptions, layer_period: float | None = None) -> JointStage:
    """Build the per-joint stage of a design. ``layer_period`` is the sample period the sampling-aware
    boundary layer is shaped for (default: the options' ``layer_period_s``, else the control period)."""
    n = dec.n
    c = dec.constants(opts.bounds)
    b_min, b_max = np.asarray(dec.b.lo), np.asarray(dec.b.hi)
    if np.any(b_min <= 0):
        raise DesignError(f"b_min <= 0 for some joint ({b_min.tolist()}): the input gain is not sign-definite")
    if np.any(c.delta_bar >= 1):
        raise DesignError(f"delta_bar >= 1 ({c.delta_bar.tolist()}): the input-gain uncertainty is too large")
    w = 1.0 if opts.error_scaling is None else opts.error_scaling
    sig_inv = np.array([1.0, w, w * w])
    S = np.diag(1.0 / sig_inv)
    Sinv = np.diag(sig_inv)
    eps = np.array(opts.eps_for(n))
    qs = np.array(opts.q_for(n))
    beta = np.array(opts.beta_for(n))
    shape = np.ones(3) if opts.lyapunov_q is None else np.array(opts.lyapunov_q)
    T = (opts.layer_period_s or opts.control_period_s) if layer_period is None else layer_period
    subs, Ks, Ps, Pxs = [], [], [], []
    PB = np.zeros(n)
    kS = np.zeros(n)
    wkS = np.zeros(n)
    gains = np.zeros(n)
    A3s, Bs = dec.samples_A3, dec.samples_B
    for i in range(n):
        a_row, b = c.a_nominal[i], float(c.b_nominal[i])
        K, warn = _gain(opts, a_row, b)
        A, B = lin.companion_matrices(a_row, b)
        Acl = A - B @ K[None, :]
        poles = np.linalg.eigvals(Acl)
        if not np.all(poles.real < 0):
            raise DesignError(f"joint {i + 1}: the nominal closed loop is not Hurwitz "
                              f"(poles {np.round(poles, 3).tolist()})")
        Acl_x = S @ Acl @ Sinv
        Qx = qs[i] * np.diag(shape)
        sol = solve_lyapunov(Acl_x, Qx)
        Px = np.array(sol.P)
        P = S.T @ Px @ S
        Bx = S @ B
        PB[i] = np.linalg.norm(Px @ Bx)
        kS[i] = np.linalg.norm(K * sig_inv)
        wkS[i] = np.linalg.norm((c.w[i] - K) * sig_inv)
        if opts.boundary_layer == "sampled":
            gains[i] = 1.0 / (T * (P @ B)[2, 0] * b_max[i])
        # worst real part of the true decoupled closed loop over the sampled region
        worst = -np.inf
        if A3s is not None:
            rows = A3s[:, i, i, :]
            bi = Bs[:, i, i]
            for s_idx in np.linspace(0, len(rows) - 1, min(len(rows), 400)).astype(int):
                At = np.array([[0, 1, 0], [0, 0, 1], rows[s_idx]]) - np.array([[0], [0], [bi[s_idx]]]) @ K[None, :]
                worst = max(worst, float(np.linalg.eigvals(At).real.max()))
        subs.append(SubsystemDesign(
            index=i, name=dec.joint_names[i] if dec.joint_names else f"joint{i + 1}", A_nominal=A, b_nominal=b, b_min=float(b_min[i]),
            b_max=float(b_max[i]), K=K, closed_loop_poles=poles, P=P, P_scaled=Px, Q_scaled=Qx,
            lyapunov_residual=sol.residual, eps=float(eps[i]), q=float(qs[i] * shape.min()), beta=float(beta[i]),
            PB_norm=float(PB[i]), K_norm_scaled=float(kS[i]), rho1=0.0, layer_gain=float(gains[i]),
            worst_true_pole_real=worst, warnings=warn))
        Ks.append(K)
        Ps.append(P)
        Pxs.append(Px)
    hS = np.linalg.norm(c.h * sig_inv, axis=1)
    gS = np.linalg.norm(c.g * sig_inv, axis=2)
    B_hat = c.beta if opts.input_coupling == "bound" else np.zeros((n, n))
    return JointStage(constants=c, subsystems=tuple(subs), K=np.array(Ks), P=np.array(Ps), P_scaled=np.array(Pxs),
                      S_diag=np.tile(1.0 / sig_inv, (n, 1)), sigma_inv=sig_inv, q=qs * shape.min(), beta=beta,
                      eps=eps, PB=PB, kS=kS, wkS=wkS, hS=hS, gS=gS, B_hat=B_hat, b_max=b_max, layer_gain=gains)


def block_rows(blocks: np.ndarray) -> np.ndarray:
    """(N, 3) per-joint rows -> (N, 3N) block-diagonal row matrix."""
    n = blocks.shape[0]
    out = np.zeros((n, 3 * n))
    for i in range(n):
        out[i, 3 * i:3 * i + 3] = blocks[i]
    return out


def trajectory_terms(stage: JointStage, times: np.ndarray, trajectory, feedforward: bool,
                     inverse_ff=None) -> dict[str, np.ndarray]:
    """Known trajectory signals of the bounds, each (n_t, N).

    ``uff``: the nominal feed-forward (qddd_d - abar . x_d)/bbar; ``uff_applied``: the feed-forward applied,
    ``u_a`` (0 without ``feedforward``; ``uff`` itself, or the inverse-dynamics feed-forward ``inverse_ff``);
    ``c_self``: delta_bar |u_a + w . x_d| + h . |x_d| + gamma + |uff - u_a| (the last term is what the applied
    feed-forward leaves of the nominal subsystem's need: (1 - f)|uff| for the joint feed-forward);
    ``c_inter``: sum_j [g_ij . |x_dj| + B_hat_ij |u_a,j|];
    ``xd_norm``: per joint ||x_dj||-weighted interconnection term sum_j g_ij . |x_dj| (for W_H2's d).
    """
    c = stage.constants
    s = trajectory.evaluate(times)
    xd = np.stack([s.q, s.qd, s.qdd], axis=2)  # (n_t, N, 3)
    uff = (s.qddd - np.einsum("tik,ik->ti", xd, c.a_nominal)) / c.b_nominal
    if not feedforward:
        ua = np.zeros_like(uff)
    elif inverse_ff is not None:
        ua = inverse_ff.evaluate(times, trajectory)
    else:
        ua = uff
    axd = np.abs(xd)
    c_self = (c.delta_bar * np.abs(ua + np.einsum("tik,ik->ti", xd, c.w))
              + np.einsum("tik,ik->ti", axd, c.h) + c.gamma + np.abs(uff - ua))
    g_xd = np.einsum("tjk,ijk->ti", axd, c.g)
    c_inter = g_xd + np.abs(ua) @ stage.B_hat.T
    return {"uff": uff, "uff_applied": ua, "c_self": c_self, "c_inter": c_inter, "g_xd": g_xd}


# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DecentralizedSchedule:
    """The time-varying terms of a decentralized / hierarchical design: plain data (picklable, pure).

    :meth:`evaluate` with ``(times, trajectory)`` returns ``uff`` (applied feed-forward), ``r0`` (rho
    offsets of the per-sample law), ``r0c`` (coordinator rho offsets) and the bound terms, each (n_t, N).
    :meth:`to_dict` / :meth:`from_dict` are its lossless form, tagged ``kind: "decentralized"``
    (:func:`manipctl.design.types.schedule_from_data` dispatches on the tag).
    """

    KIND: ClassVar[str] = "decentralized"
    MODES: ClassVar[tuple[str, ...]] = ("linear", "local", "global", "hier1", "hier2")

    stage: JointStage
    feedforward: bool
    mode: str  # linear | local | global | hier1 | hier2
    Minv: np.ndarray
    inverse_ff: object = None  # InverseDynamicsFeedforward, or None: the joint feed-forward

    def to_dict(self) -> dict:
        """Lossless JSON data: ``kind``, ``mode``, ``feedforward``, ``Minv``, the joint stage and, when set,
        ``inverse_ff``."""
        out = {"kind": self.KIND, "mode": self.mode, "feedforward": bool(self.feedforward),
               "Minv": ser.encode(self.Minv), "stage": self.stage.to_data()}
        if self.inverse_ff is not None:
            out["inverse_ff"] = self.inverse_ff.to_dict()
        return out

    @classmethod
    def from_dict(cls, data: dict) -> "DecentralizedSchedule":
        """Rebuild from :meth:`to_dict` (ConfigError for another kind or an unknown mode)."""
        if data.get("kind") != cls.KIND or data.get("mode") not in cls.MODES:
            raise ConfigError(f"decentralized schedule: bad kind/mode {data.get('kind')!r}/{data.get('mode')!r}")
        iff = None
        if data.get("inverse_ff") is not None:
            from manipctl.design.feedforward import InverseDynamicsFeedforward

            iff = InverseDynamicsFeedforward.from_dict(data["inverse_ff"])
        return cls(stage=JointStage.from_data(data["stage"]), feedforward=bool(data["feedforward"]),
                   mode=data["mode"], Minv=ser.decode(data["Minv"]), inverse_ff=iff)

    def evaluate(self, times: np.ndarray, trajectory) -> dict[str, np.ndarray]:
        """The terms at ``times`` (s) along ``trajectory``."""
        tt = trajectory_terms(self.stage, np.atleast_1d(times), trajectory, self.feedforward, self.inverse_ff)
        c0 = tt["c_self"] + tt["c_inter"]
        zeros = np.zeros_like(c0)
        r0, r0c = zeros, zeros
        if self.mode in ("local", "global"):
            r0 = c0 @ self.Minv.T
        elif self.mode == "hier1":
            r0c = c0 @ self.Minv.T
        elif self.mode == "hier2":
            r0 = tt["c_self"] / (1.0 - self.stage.constants.delta_bar)
        return {"uff": tt["uff_applied"], "uff_nominal": tt["uff"], "r0": r0, "r0c": r0c, "c0": c0,
                "c_self": tt["c_self"], "c_inter": tt["c_inter"], "g_xd": tt["g_xd"]}


def sup_times(trajectory, n: int = 4001) -> np.ndarray:
    """Times over which suprema of the trajectory terms are taken: the move plus its hold."""
    return np.linspace(0.0, 1.5 * trajectory.duration + 0.5, n)


def layer_terms(opts: DesignOptions, beta: np.ndarray, G: np.ndarray, r0_sup: np.ndarray, eps: np.ndarray,
                gains: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """The boundary-layer part of V-dot as ``z^T Wq z + d^T z + c`` (z_i = ||xi_i||).

    With rho_i <= G_i . z + r0_i (r0_i the sup over time of the offset):

    * CL81, constant layer: sum beta_i eps_i / 2 (methods §4.3): Wq = 0, d = 0, c = sum beta_i eps_i / 2;
    * Leitmann 81, constant layer: sum beta_i rho_i eps_i / 2 (methods §4.3 variant): linear in z;
    * sampling-aware layer (eps_i = rho_i^2 / g_i, both variants): sum beta_i rho_i^2 / (2 g_i), a
      quadratic in z that reduces the test matrix: W_eff = W - Wq.
    """
    n = len(beta)
    G = np.asarray(G, float)
    if opts.boundary_layer == "sampled":
        w = beta / gains
        Wq = 0.5 * np.einsum("i,ij,ik->jk", w, G, G)
        d = np.einsum("i,i,ij->j", w, r0_sup, G)
        c = 0.5 * float(np.sum(w * r0_sup**2))
        return Wq, d, c
    if opts.surface == "leitmann81":
        return np.zeros((n, n)), 0.5 * np.einsum("i,i,ij->j", beta, eps, G), 0.5 * float(np.sum(beta * eps * r0_sup))
    return np.zeros((n, n)), np.zeros(n), 0.5 * float(np.sum(beta * eps))


def eps_effective(opts: DesignOptions, G: np.ndarray, r0_sup: np.ndarray, eps: np.ndarray, gains: np.ndarray,
                  eta: float) -> np.ndarray:
    """sup over the ball ||xi_j|| <= eta of each joint's boundary-layer width (for reports)."""
    if not np.isfinite(eta):
        eta = 0.0
    rho = np.asarray(G, float) @ np.full(len(r0_sup), eta) + r0_sup
    if opts.boundary_layer == "sampled":
        return rho**2 / gains
    if opts.surface == "leitmann81":
        return rho * eps
    return np.asarray(eps, float)


def general_radius(W: np.ndarray, d: np.ndarray, c: float, P_beta: np.ndarray):
    """Radius for ``V-dot <= -z^T W z + d^T z + c``: outside ||z|| > R = (||d|| + sqrt(||d||^2 + 4 lam c))/(2 lam)
    V-dot < 0 (lam = lambda_min(W) > 0); then kappa = lambda_max(P_beta) R^2 and eta = R sqrt(cond(P_beta))."""
    from manipctl.design.certificate import Radius, lam_min_sym

    lam = lam_min_sym(W)
    pl = np.linalg.eigvalsh(P_beta)
    if not lam > 0:
        return Radius(R=np.inf, kappa=np.inf, eta=np.inf, lam_min_W=lam, holds=False)
    nd = float(np.linalg.norm(d))
    R = (nd + np.sqrt(nd * nd + 4.0 * lam * max(c, 0.0))) / (2.0 * lam)
    kappa = pl[-1] * R * R
    return Radius(R=float(R), kappa=float(kappa), eta=float(np.sqrt(kappa / pl[0])), lam_min_W=lam, holds=True)
