"""Decentralized Lyapunov certificates by semidefinite programming, covering the digital controller.

:func:`certify_lmi` searches an *invariant ellipsoid* ``E = {x~ : x~^T P x~ <= 1}`` of the tracking error
x~ = x - x_d (model-B coordinates q, qd, qdd per joint) with a block-diagonal ``P = diag(P_1..P_N)`` (each
joint's Lyapunov function uses only its own error: a decentralized vector Lyapunov function) or a full
``P``, such that for every model-B matrix in an enclosure of the operating region, every sector gain of the
robust term and every admissible disturbance,

    dV/dt <= -alpha (V - 1),        V = x~^T P x~,

so that E is invariant (an error that starts in E never leaves it) and every error outside it decays into
it at rate alpha. The derivation, and what is proven and what is assumed, is in docs/certificates.md;
in short:

* **Plant.** ``x~' = A(x) x~ + B(x) u + w'`` with ``w' = A(x) x_d + c(x) - x_d'`` plus the held
  feed-forward ``B(x) uff(t_k)``: only the jerk rows 3i+2 are uncertain. Per sub-box of the enclosure,
  ``A = A0 + sum dA_rc e_r e_c^T``, ``B = B0 + sum dB_rj e_r e_j^T`` with |dA_rc| <= R_rc, |dB_rj| <= R_rj:
  a structured norm-bounded set handled by the S-procedure with one multiplier per uncertain entry
  (Boyd, El Ghaoui, Feron & Balakrishnan 1994, sections 5.1 and 6.1.3).
* **Law.** u_k = uff_k - K_theta x~(t_k) (+ v_k), with K_theta = K + Theta G_s S, Theta in [0, 1]^N: the
  sampling-aware boundary layer makes the robust term phi_i = -theta_i g_i s_i exactly (sector form of the
  Corless-Leitmann term; theta = 1 inside the layer); the linear law has Theta = 0. The LMI holds at each
  vertex of Theta and the quadratic form is affine in Theta, so it holds on the whole cube
  (``sector='cube'``). ``sector='layer'`` takes the single vertex Theta = I and proves instead that the
  ellipsoid lies inside every joint's boundary layer, |S_i x~| <= rho_min,i / g_i with rho_min,i the
  smallest r0_i(t_k) of the move (rho_i >= r0_i): in E the robust term *is* -g_i s_i, so the law is the
  linear high-gain law K + G_s S there and E is invariant for it.
* **Digital controller.** u is held on [t_k, t_k + T): u_k = uff_k - K_theta x~(t) + delta(t) with the hold
  error ``delta = K_theta (x~(t) - x~(t_k))``, |delta_j| <= T sup |K_theta,j x~'| over E. delta enters as
  a bounded disturbance B delta; its bound is computed from the ellipsoid it helps to define, so the
  certificate is a fixed point: the bound assumed in the LMI must be at least the bound the solution
  implies (checked). The Method 2 coordinator's correction is bounded by its own rho_U (any period).
* **Disturbance.** |w_i| <= what_i per sub-box (interval arithmetic over the box, paired with the times at
  which the desired trajectory is within the region's margin of the box); the S-procedure with weights
  lambda_i, sum lambda_i <= 1, gives the invariance.

The SDP (CVXPY with Clarabel; SCS if Clarabel fails to run) only *finds* P and the multipliers; :mod:`manipctl.design.
lmi_check` then re-verifies everything without a solver and ``holds`` is its verdict.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field, fields

import numpy as np

from manipctl.design.runtime import CENTRAL, HIER1, HIER2, ROBUST
from manipctl.design.sdp_pool import solve_all
from manipctl.serialization import plain

__all__ = ["LmiCertificate", "certify_lmi", "check_lmi_certificate", "OMEGA", "LMI_MARGIN", "SECTOR_FORMS",
           "OBJECTIVES", "layer_halfwidth"]

#: Time scaling of the SDP (tau = omega t; the error is scaled by the region margins): keeps its entries O(1).
OMEGA = 100.0
#: The LMIs are solved with this margin (L <= -LMI_MARGIN I in scaled units); the checker requires half of it.
LMI_MARGIN = 1e-6
#: Relative slack added to interval sums computed in floating point (round-off of the disturbance bounds).
FLOAT_SLACK = 1e-12
#: How the robust term's sector gain theta in [0, 1]^N is covered: every vertex of the cube, or theta = 1 on
#: an ellipsoid proven to lie inside the boundary layer.
SECTOR_FORMS = ("cube", "layer")
#: What the SDP minimises among the invariant ellipsoids: ``worst``, the largest normalised squared extent
#: (of every error component and, with sector 'layer', of every joint's layer use: how far the ellipsoid is
#: from leaving what it must stay in); ``eta``, the sum of the normalised squared angle radii (the certified
#: tracking radii), with the worst normalised squared extent held below :data:`EXTENT_CAP` by an exact penalty.
OBJECTIVES = ("worst", "eta")
#: Weight of the exact penalty on a worst normalised squared extent above :data:`EXTENT_CAP` (``eta``).
EXTENT_PENALTY = 1e3
#: The ``eta`` objective keeps every normalised squared extent below this (a 1 % margin on the extents).
EXTENT_CAP = 0.98
#: Largest SDP attempted, in entries of its LMI matrices (sum of d (d + 1) / 2). CVXPY + Clarabel take about
#: 30 kB per entry (measured: puma3's 16-segment tube, 32k entries, 0.9 GB per worker; a six-joint region
#: certificate, about 335k entries by this count, over 10 GB before it was killed for memory), so this is about
#: 12 GB; beyond it the certificate says so.
MAX_SDP_ENTRIES = 400_000
#: Bytes per LMI entry assumed when deciding how many SDPs to solve at once (:func:`solve_all`).
BYTES_PER_ENTRY = 30_000
#: The controllers' floor of the sampling-aware layer's eps (simulation/controllers.py ``_TINY``).
_LAYER_TINY = 1e-12



def _unjson(v):
    if isinstance(v, str) and v in ("inf", "-inf", "nan"):
        return float(v)
    if isinstance(v, list):
        return [_unjson(x) for x in v]
    if isinstance(v, dict):
        return {k: _unjson(x) for k, x in v.items()}
    return v


_ARRAYS = ("eta", "eta_velocity", "eta_acceleration", "u_bound", "voltage_limit", "P", "K_full", "S_rows",
           "sector_gain", "theta_vertices", "delta_hat", "v_hat", "w_prime", "w_hat", "mu", "lam", "margin_q",
           "uff_k", "uff_max", "coord_Gx", "coord_Bu", "coord_const", "initial_error", "R", "r0_k",
           "layer_halfwidth", "s_extent", "rho_gain")


@dataclass(frozen=True)
class LmiCertificate:
    """An invariant-ellipsoid certificate of one design on one enclosure (an answer, never an error).

    Attributes
    ----------
    controller : str
    structure : {'block', 'full'}
    holds : bool
        The solver-free check's verdict (every inequality, the fixed point of the hold-error bound, the
        radii, the certified ball inside the region, the voltage bound within the drives' limits).
    decay_rate : float
        alpha, 1/s: V - 1 decays at least like exp(-alpha t) outside the ellipsoid.
    control_period : float
        T, s (0.0: the continuous-time certificate, no hold).
    eta, eta_velocity, eta_acceleration : ndarray (N,)
        |q~_i| <= eta_i (rad), |qd~_i| (rad/s), |qdd~_i| (rad/s^2) for every t, once in the ellipsoid.
    u_bound : ndarray (N,)
        |u_i| <= u_bound_i (V) in the ellipsoid.
    P : ndarray (3N, 3N)
        The ellipsoid, original units (block-diagonal for ``structure='block'``).
    mu, lam : ndarray (n_boxes, n_vertices, n_unc) and (n_boxes, n_vertices, N)
        S-procedure multipliers (scaled units); the LMIs are rebuilt from them by the checker.
    delta_hat, v_hat : ndarray (N,)
        Bounds of the hold error and of the coordinator term assumed in the LMIs (V); the hold error is 0
        for ``hold='functional'`` (the held feedback is in the LMIs themselves).
    hold : {'small-gain', 'functional'}
        How the zero-order hold is covered (docs/certificates.md §4): the hold error as a bounded input
        (fixed point), or the input-delay Lyapunov-Krasovskii functional with the matrix ``R``.
    R : ndarray (3N, 3N) or None
        The functional's weight (original units; block-diagonal for ``structure='block'``).
    sector : {'cube', 'layer'}
        How the robust term's sector gain is covered (module docstring); 'cube' for the linear law.
    rho_gain, r0_k, layer_halfwidth, s_extent : ndarray or None
        ``sector='layer'`` only: the robust bound's gain matrix G (N, N; rho = r0 + G ||xi||, it must be
        >= 0), its state-independent part at the grid's samples (n_t, N),
        the layer's half-width on s that it guarantees, min_k r0_k / g (N,), and the largest |S_i x~| on
        the ellipsoid (N,), which must not exceed it.
    w_prime, w_hat : ndarray (n_boxes, N)
        Disturbance bounds per box: without and with B (delta + v) (rad/s^3).
    failure : str
        "" when it holds; otherwise which inequality fails and by how much.
    objective : {'worst', 'eta'}
        What the SDP minimised (:data:`OBJECTIVES`; the checker does not depend on it).
    """

    controller: str
    kind: int
    structure: str
    holds: bool
    decay_rate: float
    control_period: float
    omega: float
    eta: np.ndarray
    eta_velocity: np.ndarray
    eta_acceleration: np.ndarray
    u_bound: np.ndarray
    voltage_limit: np.ndarray
    u_within_limit: bool
    region_contains_ball: bool
    reach_time_s: float | None
    P: np.ndarray
    K_full: np.ndarray
    S_rows: np.ndarray
    sector_gain: np.ndarray
    theta_vertices: np.ndarray
    delta_hat: np.ndarray
    v_hat: np.ndarray
    w_prime: np.ndarray
    w_hat: np.ndarray
    mu: np.ndarray
    lam: np.ndarray
    margin_q: np.ndarray
    uff_k: np.ndarray
    uff_max: np.ndarray
    coord_Gx: np.ndarray
    coord_Bu: np.ndarray
    coord_const: np.ndarray
    lmi_boxes: dict = field(repr=False)
    trajectory: dict = field(repr=False)
    grid_dt: float = 0.0
    max_lmi_boxes: int = 16
    initial_error: np.ndarray | None = None
    min_margin: float = math.nan
    iterations: int = 0
    failure: str = ""
    bounds_method: str = ""
    bounds_rigorous: bool = False
    enclosure_hash: str = ""
    solver: str = ""
    time_s: float = 0.0
    notes: tuple = ()
    hold: str = "small-gain"
    R: np.ndarray | None = None
    sector: str = "cube"
    rho_gain: np.ndarray | None = None
    r0_k: np.ndarray | None = None
    layer_halfwidth: np.ndarray | None = None
    s_extent: np.ndarray | None = None
    objective: str = "worst"

    def __post_init__(self):
        for k in _ARRAYS:
            v = getattr(self, k)
            if v is not None:
                a = np.array(v, dtype=float)
                a.setflags(write=False)
                object.__setattr__(self, k, a)
        object.__setattr__(self, "notes", tuple(self.notes))

    @property
    def n(self) -> int:
        return int(self.eta.shape[0])

    @property
    def contraction(self) -> float:
        """exp(-alpha T): the decay per control period (nan for the continuous-time certificate)."""
        return math.exp(-self.decay_rate * self.control_period) if self.control_period > 0 else math.nan

    def to_dict(self) -> dict:
        """JSON-serialisable form (non-finite floats as the strings 'inf', '-inf', 'nan')."""
        return plain({f.name: getattr(self, f.name) for f in fields(self)}, nonfinite="string")

    @classmethod
    def from_dict(cls, d: dict) -> "LmiCertificate":
        d = _unjson(dict(d))
        kw = {f.name: d[f.name] for f in fields(cls) if f.name in d}
        kw["notes"] = tuple(kw.get("notes", ()))
        return cls(**kw)


def check_lmi_certificate(cert: dict, enclosure) -> tuple[bool, list[str], float]:
    """Re-verify a saved certificate without an SDP solver (see :mod:`manipctl.design.lmi_check`)."""
    from manipctl.design.lmi_check import check_lmi_certificate as check

    return check(cert, enclosure)


# -------------------------------------------------------------------------------------------------
# pieces shared with the checker (pure numpy)
# -------------------------------------------------------------------------------------------------
def scaling(margins: np.ndarray) -> np.ndarray:
    """The diagonal of S, xi = S x~: each error component divided by its region margin (3N,), so that the
    SDP's extents are O(1) and "inside the region" reads xi_c^2 <= 1 (a margin of 0 is floored at 1e-9)."""
    return 1.0 / np.maximum(np.asarray(margins, float), 1e-9)


def theta_vertices(n: int, robust: bool, sector: str = "cube") -> np.ndarray:
    """Vertices of the sector cube [0, 1]^N (robust laws), the single vertex 1 (robust laws inside their
    layer, ``sector='layer'``) or the single vertex 0 (linear law)."""
    if not robust:
        return np.zeros((1, n))
    if sector == "layer":
        return np.ones((1, n))
    return np.array(list(itertools.product((0.0, 1.0), repeat=n)))


def layer_halfwidth(r0_k: np.ndarray, gain: np.ndarray) -> np.ndarray:
    """The half-width on s_i of the boundary layer at every sample: rho_i >= r0_i (the state-dependent part
    G ||xi|| is >= 0), and the sampling-aware layer is |s_i| <= rho_i / g_i (both variants), so
    |s_i| <= min_k r0_i(t_k) / g_i keeps the term at -g_i s_i (N,; 0 where r0 reaches 0)."""
    r0 = np.asarray(r0_k, float)
    g = np.asarray(gain, float)
    return np.maximum(r0.min(axis=0), 0.0) / g


def layer_floor(r0_k: np.ndarray, gain: np.ndarray) -> np.ndarray:
    """The smallest layer width eps_i the law computes over the move, for either variant (rho^2/g for cl81,
    rho/g for leitmann81): it must stay above the controllers' floor, or the term is not -g s (N,)."""
    r0 = np.maximum(np.asarray(r0_k, float).min(axis=0), 0.0)
    g = np.asarray(gain, float)
    return np.minimum(r0 * r0 / g, r0 / g)


def layer_check(Pinv: np.ndarray, S_rows: np.ndarray, halfwidth: np.ndarray) -> tuple[bool, str, np.ndarray]:
    """The ellipsoid x~^T P x~ <= 1 inside every joint's layer: max |S_i x~| = sqrt(S_i P^-1 S_i^T)
    (``Pinv``: the symmetrised P^-1 of :func:`ellipsoid_bounds`)."""
    ext = np.sqrt(np.maximum(np.einsum("im,mn,in->i", S_rows, Pinv, S_rows), 0.0))
    for i in range(len(ext)):
        if not ext[i] <= halfwidth[i]:
            return False, (f"joint {i + 1}: the certified set reaches |s| = {ext[i]:.4g}, outside the boundary "
                           f"layer |s| <= min rho / g = {halfwidth[i]:.4g} (sector 'layer' covers the law "
                           f"inside its layer only; sector 'cube' covers it everywhere)"), ext
    return True, "", ext


def gain_vertices(K: np.ndarray, S_rows: np.ndarray, gain: np.ndarray, thetas: np.ndarray) -> np.ndarray:
    """K_theta = K + diag(theta * g) S for every vertex, (n_v, N, 3N)."""
    return np.array([K + (th * gain)[:, None] * S_rows for th in thetas])


def coarse_boxes(enclosure, max_boxes: int) -> dict:
    """At most ``max_boxes`` boxes covering the region: a grid over the dimensions the enclosure splits;
    each cell gets the interval hull of every enclosure box that meets it (sound: a point of the cell lies
    in one of them). Returns plain arrays: z_lo, z_hi (nb, 3N+1), A_lo, A_hi, B_lo, B_hi, c_lo, c_hi."""
    boxes = list(enclosure.boxes)
    reg = enclosure.region
    lo, hi = reg.lower, reg.upper
    d = lo.size
    if len(boxes) <= max_boxes:
        cells = [(b.z_lo.copy(), b.z_hi.copy()) for b in boxes]
    else:
        edges = []
        for k in range(d):
            pts = sorted({float(v) for b in boxes for v in (b.z_lo[k], b.z_hi[k])})
            edges.append(pts)
        split_dims = [k for k in range(d) if len(edges[k]) > 2]
        # largest equal number of parts per split dimension with the product <= max_boxes
        parts = {k: 1 for k in split_dims}
        while True:
            grown = False
            for k in sorted(split_dims, key=lambda k: -(hi[k] - lo[k]) / max(parts[k], 1)):
                trial = dict(parts)
                trial[k] *= 2
                if np.prod(list(trial.values())) <= max_boxes and trial[k] <= len(edges[k]) - 1:
                    parts = trial
                    grown = True
                    break
            if not grown:
                break
        grids = [np.linspace(lo[k], hi[k], parts.get(k, 1) + 1) for k in range(d)]
        cells = []
        for idx in itertools.product(*[range(len(g) - 1) for g in grids]):
            cells.append((np.array([grids[k][i] for k, i in enumerate(idx)]),
                          np.array([grids[k][i + 1] for k, i in enumerate(idx)])))
    out = {k: [] for k in ("z_lo", "z_hi", "A_lo", "A_hi", "B_lo", "B_hi", "c_lo", "c_hi")}
    for clo, chi in cells:
        meet = [b for b in boxes if np.all(b.z_lo <= chi) and np.all(b.z_hi >= clo)]
        out["z_lo"].append(clo)
        out["z_hi"].append(chi)
        for name in ("A", "B", "c"):
            out[f"{name}_lo"].append(np.min([getattr(b, f"{name}_lo") for b in meet], axis=0))
            out[f"{name}_hi"].append(np.max([getattr(b, f"{name}_hi") for b in meet], axis=0))
    return {k: np.array(v) for k, v in out.items()}


def pairing(lmi_boxes: dict, xd: np.ndarray, margin_q: np.ndarray, n: int) -> np.ndarray:
    """(n_boxes, n_t) bool: box b can hold the state at time t_k (its angle box meets q_d(t_k) +- margin)."""
    qd = xd[:, 0::3]  # (n_t, N) desired angles
    zlo, zhi = lmi_boxes["z_lo"][:, :n], lmi_boxes["z_hi"][:, :n]
    return np.all((zlo[:, None, :] <= qd[None] + margin_q) & (zhi[:, None, :] >= qd[None] - margin_q), axis=2)


def disturbance_bounds(lmi_boxes: dict, traj_grid: dict, pair: np.ndarray) -> np.ndarray:
    """max |w'_i| per box over the paired times, (n_boxes, N), with w' = A x_d + B uff + c - x_d' on the jerk
    rows: interval arithmetic with x_d in [xd_lo, xd_hi], x_d' in [dot_lo, dot_hi] and the held uff (a point)
    at each grid time, every sum widened by FLOAT_SLACK of the magnitudes summed."""
    xlo, xhi = traj_grid["xd_lo"], traj_grid["xd_hi"]
    dlo, dhi = traj_grid["dot_lo"], traj_grid["dot_hi"]
    uff = traj_grid["uff"]
    n = uff.shape[1]
    rows = np.arange(n) * 3 + 2
    out = np.zeros((len(lmi_boxes["z_lo"]), n))
    for b in range(out.shape[0]):
        sel = pair[b]
        if not np.any(sel):
            continue
        Alo, Ahi = lmi_boxes["A_lo"][b][rows][None], lmi_boxes["A_hi"][b][rows][None]  # (1, N, 3N)
        Blo, Bhi = lmi_boxes["B_lo"][b][rows][None], lmi_boxes["B_hi"][b][rows][None]  # (1, N, N)
        clo, chi = lmi_boxes["c_lo"][b][rows], lmi_boxes["c_hi"][b][rows]
        X1, X2 = xlo[sel][:, None, :], xhi[sel][:, None, :]
        U = uff[sel][:, None, :]
        prods = np.stack([Alo * X1, Alo * X2, Ahi * X1, Ahi * X2])
        a_lo, a_hi = prods.min(axis=0).sum(axis=2), prods.max(axis=0).sum(axis=2)
        bp = np.stack([Blo * U, Bhi * U])
        b_lo, b_hi = bp.min(axis=0).sum(axis=2), bp.max(axis=0).sum(axis=2)
        lo = a_lo + b_lo + clo - dhi[sel][:, rows]
        hi = a_hi + b_hi + chi - dlo[sel][:, rows]
        mag = np.abs(prods).max(axis=0).sum(axis=2) + np.abs(bp).max(axis=0).sum(axis=2) + np.abs(clo) \
            + np.abs(chi) + np.maximum(np.abs(dlo[sel][:, rows]), np.abs(dhi[sel][:, rows]))
        slack = FLOAT_SLACK * mag
        out[b] = np.max(np.maximum(np.abs(lo - slack), np.abs(hi + slack)), axis=0)
    return out


def trajectory_grid(traj, tk: np.ndarray, uff_k: np.ndarray, dt: float, sub: int = 4) -> dict:
    """The desired state over each control period as intervals on a sub-grid (see docs/certificates.md).

    At each of ``sub + 1`` points per period, x_d lies within +- (its largest rate) * dt / (2 sub) of the
    point's value and x_d' (its jerk row in particular) within its value (right and left limits) +- the
    largest change of the jerk between grid points: a finite-difference bound (the one assumption about
    the desired trajectory). ``uff`` is the feed-forward held from the period's start."""
    n = uff_k.shape[1]
    M = 3 * n
    tt = (tk[:, None] + dt * np.arange(sub + 1)[None, :] / sub).reshape(-1)
    ev = traj.evaluate(tt)
    ev_l = traj.evaluate(tt - 1e-9 * dt)
    xd = np.stack([ev.q, ev.qd, ev.qdd], axis=2).reshape(len(tt), M)
    dot = np.stack([ev.qd, ev.qdd, ev.qddd], axis=2).reshape(len(tt), M)
    dot_l = np.stack([ev_l.qd, ev_l.qdd, ev_l.qddd], axis=2).reshape(len(tt), M)
    slack_x = np.abs(dot).max(axis=0) * dt / (2 * sub)
    ddot = np.abs(np.diff(dot, axis=0)).max(axis=0) if len(tt) > 1 else np.zeros(M)
    return {"t": tt, "xd_lo": xd - slack_x, "xd_hi": xd + slack_x, "xd": xd,
            "dot_lo": np.minimum(dot, dot_l) - ddot, "dot_hi": np.maximum(dot, dot_l) + ddot,
            "uff": np.repeat(uff_k, sub + 1, axis=0)}


def lmi_matrix(P_s, A0, B0, RA, RB, Kv, what, alpha_s, mu, lam, n):
    """The matrix of the invariance LMI of one box and vertex in scaled units (must be <= -margin I).

    ``A0, B0`` (3N, 3N), (3N, N) nominal scaled matrices; ``RA`` (N, 3N), ``RB`` (N, N) radii of the jerk
    rows; ``Kv`` (N, 3N) scaled gain; ``what`` (N,) disturbance bounds; ``mu`` per uncertain entry in the
    order of :func:`uncertain_entries`; ``lam`` (N,).
    """
    M = 3 * n
    rows, psis, radii = uncertain_entries(RA, RB, Kv, n)
    Ac = A0 - B0 @ Kv
    E = np.zeros((M, len(rows)))
    E[rows, np.arange(len(rows))] = 1.0
    Ew = np.zeros((M, n))
    Ew[np.arange(n) * 3 + 2, np.arange(n)] = 1.0
    Psi = np.array(psis).reshape(len(rows), M)
    top = P_s @ Ac + Ac.T @ P_s + alpha_s * P_s + Psi.T @ np.diag(mu * radii**2) @ Psi
    L = np.block([[top, P_s @ E, P_s @ Ew],
                  [E.T @ P_s, -np.diag(mu), np.zeros((len(rows), n))],
                  [Ew.T @ P_s, np.zeros((n, len(rows))), -alpha_s * np.diag(lam / what**2)]])
    return 0.5 * (L + L.T)


def sampled_entries(RA, RB, Kv, n):
    """(rows, Psi (m, 6N), radii) of the uncertain entries acting on (x~(t), zeta), zeta = x~(t) - x~(t_k):
    A's entries on x~_c(t), B's on the held feedback voltage -K_theta,j x~(t_k) = -K_theta,j (x~ - zeta)."""
    M = 3 * n
    rows, psis, radii = [], [], []
    for i in range(n):
        r = 3 * i + 2
        for c in range(M):
            if RA[i, c] > 0:
                e = np.zeros(2 * M)
                e[c] = 1.0
                rows.append(r)
                psis.append(e)
                radii.append(RA[i, c])
        for j in range(n):
            nk = float(np.linalg.norm(Kv[j]))
            if RB[i, j] > 0 and nk > 0:
                rows.append(r)
                psis.append(np.concatenate([-Kv[j], Kv[j]]) / nk)
                radii.append(RB[i, j] * nk)
    return np.array(rows, int), np.array(psis).reshape(len(rows), 2 * M), np.array(radii, float)


def sampled_parts(A0, B0, Kv, rows, n):
    """The held loop x~' = F [x~; zeta; p; w] and the selectors of the stacked vector (numpy)."""
    M = 3 * n
    m = len(rows)
    E = np.zeros((M, m))
    E[rows, np.arange(m)] = 1.0
    Ew = np.zeros((M, n))
    Ew[np.arange(n) * 3 + 2, np.arange(n)] = 1.0
    F = np.hstack([A0 - B0 @ Kv, B0 @ Kv, E, Ew])
    D = 2 * M + m + n
    eye = np.eye(D)
    return F, eye[:M], eye[M:2 * M], eye[2 * M:2 * M + m], eye[2 * M + m:]


def sampled_lmi_matrix(P_s, R_s, A0, B0, RA, RB, Kv, what, alpha_s, mu, lam, n, Ts):
    """The LMI of the input-delay functional (docs/certificates.md §4) of one box and vertex, scaled units:
    with V = x~^T P x~ + (T - tau) int_{t_k}^t x~'^T R x~' ds,

        [[Theta, Ts F^T R], [Ts R F, -Ts R]] <= -margin I,
        Theta = sym(Ix^T P F) + alpha Ix^T P Ix - (1 - alpha Ts)/Ts Iz^T R Iz
                + PsiD^T diag(mu r^2) PsiD - Ip^T diag(mu) Ip - alpha Iw^T diag(lam / what^2) Iw."""
    rows, Psi, radii = sampled_entries(RA, RB, Kv, n)
    F, Ix, Iz, Ip, Iw = sampled_parts(A0, B0, Kv, rows, n)
    PsiD = Psi @ np.vstack([Ix, Iz])
    Th = (Ix.T @ P_s @ F + F.T @ P_s @ Ix + alpha_s * Ix.T @ P_s @ Ix - ((1 - alpha_s * Ts) / Ts) * Iz.T @ R_s @ Iz
          + PsiD.T @ np.diag(mu * radii**2) @ PsiD - Ip.T @ np.diag(mu) @ Ip
          - alpha_s * Iw.T @ np.diag(lam / what**2) @ Iw)
    L = np.block([[Th, Ts * F.T @ R_s], [Ts * R_s @ F, -Ts * R_s]])
    return 0.5 * (L + L.T)


def uncertain_entries(RA, RB, Kv, n):
    """(rows, psi vectors, radii) of the uncertain entries: A's jerk-row entries act on x~_c, B's on the
    feedback voltage -K_theta,j x~ (every entry with a positive radius): :func:`sampled_entries` without the
    held part."""
    rows, Psi, radii = sampled_entries(RA, RB, Kv, n)
    return rows, list(Psi[:, :3 * n]), radii


def box_matrices(lmi_boxes: dict, b: int, n: int):
    """Nominal matrices and jerk-row radii of box b, original units: A0 (3N,3N), B0 (3N,N), RA (N,3N),
    RB (N,N); the radius covers the interval around the floating-point midpoint (widened by 1e-12)."""
    rows = np.arange(n) * 3 + 2
    Alo, Ahi = lmi_boxes["A_lo"][b], lmi_boxes["A_hi"][b]
    Blo, Bhi = lmi_boxes["B_lo"][b], lmi_boxes["B_hi"][b]
    A0 = 0.5 * (Alo + Ahi)
    B0 = 0.5 * (Blo + Bhi)
    RA = np.maximum(Ahi - A0, A0 - Alo)[rows] * (1 + 1e-12)
    RB = np.maximum(Bhi - B0, B0 - Blo)[rows] * (1 + 1e-12)
    return A0, B0, RA, RB


def scaled_box(lmi_boxes: dict, b: int, s: np.ndarray, omega: float, n: int):
    """Nominal scaled matrices and radii of box b: A0 (3N,3N), B0 (3N,N), RA (N,3N), RB (N,N)."""
    rows = np.arange(n) * 3 + 2
    A0, B0, RA, RB = box_matrices(lmi_boxes, b, n)
    A0s = (s[:, None] * A0 / s[None, :]) / omega
    B0s = s[:, None] * B0 / omega
    RAs = s[rows][:, None] * RA / s[None, :] / omega
    RBs = s[rows][:, None] * RB / omega
    return A0s, B0s, RAs, RBs


def ellipsoid_bounds(P: np.ndarray, Kv: np.ndarray, lmi_boxes: dict, what: np.ndarray, T: float, n: int,
                     uff_max: np.ndarray, v_hat: np.ndarray) -> dict:
    """What the ellipsoid x~^T P x~ <= 1 implies (original units): the extents eps (3N,), the hold error
    bound delta (N,), the voltage bound (N,)."""
    M = 3 * n
    Pinv = np.linalg.inv(P)
    Pinv = 0.5 * (Pinv + Pinv.T)
    eps = np.sqrt(np.maximum(np.diag(Pinv), 0.0))

    def support(a):
        return float(np.sqrt(max(a @ Pinv @ a, 0.0)))

    rows = np.arange(n) * 3 + 2
    delta = np.zeros(n)
    ubound = np.zeros(n)
    ufb_max = np.zeros(n)
    for Kt in Kv:
        ufb = np.array([support(Kt[j]) for j in range(n)])
        ubound = np.maximum(ubound, uff_max + ufb + v_hat)
        ufb_max = np.maximum(ufb_max, ufb)
        # bound of the jerk error of every joint, over every box
        J = np.zeros(n)
        for b in range(len(lmi_boxes["z_lo"])):
            A0, B0, RA, RB = box_matrices(lmi_boxes, b, n)
            Ac = (A0 - B0 @ Kt)[rows]
            for l in range(n):
                J[l] = max(J[l], support(Ac[l]) + RA[l] @ eps + RB[l] @ ufb + what[b, l])
        for j in range(n):
            k = Kt[j]
            a = np.zeros(M)  # the chain part of K_theta,j x~': k_q qd~ + k_qd qdd~ per joint
            a[1::3] = k[0::3]
            a[2::3] = k[1::3]
            delta[j] = max(delta[j], T * (support(a) + np.abs(k[2::3]) @ J))
    return {"eps": eps, "delta": delta, "u_bound": ubound, "u_feedback": ufb_max + v_hat, "Pinv": Pinv}


def region_margins(region, grid: dict) -> np.ndarray:
    """How far the error may go in each component (3N,) before x_d(t) + x~ leaves the region box: the
    distance from the desired range (with its inter-sample slack) to the box, per q, qd, qdd of each joint."""
    lo = np.stack([region.q[:, 0], region.qd[:, 0], region.qdd[:, 0]], axis=1).reshape(-1)
    hi = np.stack([region.q[:, 1], region.qd[:, 1], region.qdd[:, 1]], axis=1).reshape(-1)
    m = np.minimum(grid["xd_lo"].min(axis=0) - lo, hi - grid["xd_hi"].max(axis=0))
    return np.maximum(m, 0.0)


def region_check(region, xd_all: np.ndarray, eps: np.ndarray, n: int) -> tuple[bool, str]:
    """x_d(t) +- eps inside the region box for every t of the grid (q, qd, qdd of every joint)."""
    boxes = (region.q, region.qd, region.qdd)
    for comp, box in enumerate(boxes):
        name = ("q", "qd", "qdd")[comp]
        vals = xd_all[:, comp::3]
        e = eps[comp::3]
        lo_need, hi_need = vals.min(axis=0) - e, vals.max(axis=0) + e
        for i in range(n):
            if not (lo_need[i] >= box[i, 0] and hi_need[i] <= box[i, 1]):
                return False, (f"{name}_{i + 1}: desired range +- certified extent = [{lo_need[i]:.4g}, "
                               f"{hi_need[i]:.4g}] leaves the region [{box[i, 0]:.4g}, {box[i, 1]:.4g}]")
    return True, ""


def lmi_data(enclosure, grid: dict, max_boxes: int, n: int) -> tuple[dict, np.ndarray, np.ndarray]:
    """The SDP's boxes, the error margins (3N,) and the disturbance bound per box (n_boxes, N) of either
    enclosure form (the certificate and its checker both call this).

    Region form: the enclosure's boxes merged into at most ``max_boxes`` cells; a cell that no desired state
    comes within the angle margin of never holds the state (once the certified extents are within the
    margins, which the region check requires) and is left out. Tube form (design/tube.py): the segments
    of the move, with the residual the enclosure computed."""
    if getattr(enclosure, "form", "region") == "tube":
        return enclosure.lmi_boxes(), np.asarray(enclosure.margins, float), np.asarray(enclosure.w, float)
    margins = region_margins(enclosure.region, grid)
    boxes = coarse_boxes(enclosure, max_boxes)
    pair = pairing(boxes, grid["xd"], margins[0::3], n)
    keep = np.any(pair, axis=1)
    boxes = {k: v[keep] for k, v in boxes.items()}
    return boxes, margins, disturbance_bounds(boxes, grid, pair[keep])


def self_consistency(enclosure, grid: dict, eps: np.ndarray, u_feedback: np.ndarray, n: int) -> tuple[bool, str]:
    """The certified set inside what the enclosure assumed: the region (region form) or the tube and its
    feedback-voltage range (tube form)."""
    if getattr(enclosure, "form", "region") == "tube":
        return tube_check(enclosure, eps, u_feedback, n)
    return region_check(enclosure.region, np.concatenate([grid["xd_lo"], grid["xd_hi"]]), eps, n)


def tube_check(tube, eps: np.ndarray, u_feedback: np.ndarray, n: int) -> tuple[bool, str]:
    """The tube form's self-consistency: the certified extents within the tube's half-widths (so the state
    stays in the tube the Jacobian was enclosed on) and the feedback voltage |-K_theta x~(t_k)| within the
    range the Jacobian samples assumed."""
    marg = np.asarray(tube.margins, float)
    for c in range(3 * n):
        if not eps[c] <= marg[c]:
            name = ("q", "qd", "qdd")[c % 3]
            return False, (f"{name}_{c // 3 + 1}: certified extent {eps[c]:.4g} exceeds the tube's half-width "
                           f"{marg[c]:.4g}")
    ub = np.asarray(tube.u_feedback, float)
    if ub.size == 0:  # the interval tube (design/tube_interval.py) keeps the feedback voltage out of J
        if getattr(tube, "method", "") == "interval":
            return True, ""
        return False, "the sampled tube states no feedback-voltage range (its Jacobian samples assume one)"
    for j in range(n):
        if not u_feedback[j] <= ub[j]:
            return False, (f"joint {j + 1}: certified feedback voltage {u_feedback[j]:.4g} V exceeds the "
                           f"{ub[j]:.4g} V the tube's Jacobian assumed")
    return True, ""


# -------------------------------------------------------------------------------------------------
def _solve(prob, solvers):
    import cvxpy as cp

    last = "no solver"
    for name in solvers:
        opts = {"max_iters": 20000, "eps": 1e-7} if name == "SCS" else {}
        try:
            prob.solve(solver=name, verbose=False, **opts)
        except (cp.error.SolverError, ValueError, ArithmeticError) as exc:  # noqa: PERF203
            if _solver_ran(exc, name):
                # the solver ran and ended in its own error status (Clarabel: numerical trouble or no progress):
                # that is its answer, as below. SCS after it was measured to take 39 s on a puma3-hd sampled
                # region certificate (Clarabel: 0.5 s) to end "optimal_inaccurate", which is not taken either
                return None, f"{name}: solver error (it ran and did not converge)"
            last = f"{name}: {exc}"
            continue
        if prob.status in PROPOSAL_STATUSES:
            # a proposal, optimal or at reduced accuracy: the solver-free check of certify_lmi decides whether
            # it is a certificate (its LMIs with a margin, the fixed point, the radii), so an inaccurate
            # solution that passes is as good as an optimal one, and one that does not is rejected there
            return name, prob.status
        # any status is the solver's answer: the next solver is a fallback for a solver that failed to run
        # (raised), not a second opinion; after Clarabel's "optimal_inaccurate" SCS (first order) was measured
        # to take 178 s on puma3's sampled tube to end "optimal_inaccurate" too (Clarabel: 12 s)
        return None, f"{name}: {prob.status}"
    return None, last


#: Solver statuses whose solution is taken as a proposal (then verified without the solver).
PROPOSAL_STATUSES = ("optimal", "optimal_inaccurate")


def _solver_ran(exc: Exception, name: str) -> bool:
    """Whether ``exc`` is CVXPY's report that solver ``name`` ran and returned an error status (as opposed to
    a solver that is missing or could not take the problem, for which the next solver is the fallback)."""
    import cvxpy as cp

    return isinstance(exc, cp.error.SolverError) and str(exc).startswith(f"Solver '{name}' failed.")


def default_rates(tube: bool) -> tuple[float, ...]:
    """The candidate decay rates (1/s) tried unless given: 10 and 5 for the tube form (its slow-decay
    ellipsoids: 40 and 20 1/s are infeasible on puma3, docs/certificates.md §8), else 40, 20 and 10."""
    return (10.0, 5.0) if tube else (40.0, 20.0, 10.0)


def sdp_entries(data: dict, Ts: float) -> tuple[int, int, int]:
    """``(LMIs, largest LMI dimension, matrix entries)`` of the SDP :func:`_sdp` builds from ``data`` (its
    size before it is built: what the solver's memory grows with)."""
    n, M = data["n"], 3 * data["n"]
    count = dmax = total = 0
    for A0, B0, RA, RB in data["boxes"]:
        for Kv in data["Kv_s"]:
            m = len((sampled_entries if Ts > 0 else uncertain_entries)(RA, RB, Kv, n)[0])
            d = 3 * M + m + n if Ts > 0 else M + m + n
            count, dmax, total = count + 1, max(dmax, d), total + d * (d + 1) // 2
    return count, dmax, total


def _sym_var(structure: str, n: int):
    import cvxpy as cp

    if structure == "block":
        blocks = [cp.Variable((3, 3), symmetric=True) for _ in range(n)]
        Z = np.zeros((3, 3))
        return cp.bmat([[blocks[i] if i == j else Z for j in range(n)] for i in range(n)])
    return cp.Variable((3 * n, 3 * n), symmetric=True)


def _sdp(data, alpha_s, what_s, structure, solvers, Ts: float = 0.0):
    """Solve the invariance LMIs at scaled decay alpha_s; returns (P_s, mu, lam, solver, value, R_s), or the
    solver's status (a str such as "CLARABEL: infeasible") where there is no solution to propose. ``Ts`` > 0
    (the scaled control period): the input-delay functional's LMIs with R (same structure as P); 0: the
    continuous-time (or small-gain hold) LMIs."""
    import cvxpy as cp

    n, M = data["n"], 3 * data["n"]
    P = _sym_var(structure, n)
    cons = [P >> LMI_MARGIN * np.eye(M)]
    R = None
    if Ts > 0:
        R = _sym_var(structure, n)
        cons.append(R >> LMI_MARGIN * np.eye(M))
    mus, lams = [], []
    Ew = np.zeros((M, n))
    Ew[np.arange(n) * 3 + 2, np.arange(n)] = 1.0
    for b, (A0, B0, RA, RB) in enumerate(data["boxes"]):
        mus.append([])
        lams.append([])
        for Kv in data["Kv_s"]:
            if Ts > 0:
                rows, Psi, radii = sampled_entries(RA, RB, Kv, n)
                m = len(rows)
                mu = cp.Variable(m, nonneg=True)
                lam = cp.Variable(n, nonneg=True)
                F, Ix, Iz, Ip, Iw = sampled_parts(A0, B0, Kv, rows, n)
                PsiD = Psi @ np.vstack([Ix, Iz])
                Th = (Ix.T @ P @ F + F.T @ P @ Ix + alpha_s * Ix.T @ P @ Ix
                      - ((1 - alpha_s * Ts) / Ts) * Iz.T @ R @ Iz
                      + PsiD.T @ cp.diag(cp.multiply(mu, radii**2)) @ PsiD - Ip.T @ cp.diag(mu) @ Ip
                      - alpha_s * Iw.T @ cp.diag(cp.multiply(lam, 1.0 / what_s[b]**2)) @ Iw)
                L = cp.bmat([[Th, Ts * F.T @ R], [Ts * R @ F, -Ts * R]])
                cons += [0.5 * (L + L.T) << -LMI_MARGIN * np.eye(L.shape[0]), cp.sum(lam) <= 1.0]
                mus[-1].append(mu)
                lams[-1].append(lam)
                continue
            rows, psis, radii = uncertain_entries(RA, RB, Kv, n)
            m = len(rows)
            mu = cp.Variable(m, nonneg=True)
            lam = cp.Variable(n, nonneg=True)
            E = np.zeros((M, m))
            E[rows, np.arange(m)] = 1.0
            Psi = np.array(psis).reshape(m, M)
            Ac = A0 - B0 @ Kv
            top = P @ Ac + Ac.T @ P + alpha_s * P + Psi.T @ cp.diag(cp.multiply(mu, radii**2)) @ Psi
            L = cp.bmat([[top, P @ E, P @ Ew],
                         [E.T @ P, -cp.diag(mu), np.zeros((m, n))],
                         [Ew.T @ P, np.zeros((n, m)), -alpha_s * cp.diag(cp.multiply(lam, 1.0 / what_s[b]**2))]])
            cons += [0.5 * (L + L.T) << -LMI_MARGIN * np.eye(M + m + n), cp.sum(lam) <= 1.0]
            mus[-1].append(mu)
            lams[-1].append(lam)
    # t_c >= e_c^T P^-1 e_c (Schur complement): the squared extent of component c in scaled units
    t = cp.Variable(M)
    for c in range(M):
        e = np.zeros((M, 1))
        e[c, 0] = 1.0
        cons.append(cp.bmat([[cp.reshape(t[c], (1, 1), order="C"), e.T], [e, P]]) >> 0)
    # the error is scaled by the region margins: the worst normalised extent (<= 1: inside the region)
    worst = cp.max(t)
    layer = data.get("layer")
    if layer is not None:  # sector 'layer': (S_i x~ / halfwidth_i)^2 on E, <= 1 inside the layer, in the same max
        tl = cp.Variable(n)
        for i in range(n):
            a = np.asarray(layer[i], float).reshape(M, 1)
            cons.append(cp.bmat([[cp.reshape(tl[i], (1, 1), order="C"), a.T], [a, P]]) >> 0)
        worst = cp.maximum(worst, cp.max(tl))
    if data.get("objective", "worst") == "eta":  # the angle radii, with every extent kept inside (exact penalty)
        goal = cp.sum(t[0::3]) + EXTENT_PENALTY * cp.pos(worst - EXTENT_CAP)
    else:
        goal = worst
    prob = cp.Problem(cp.Minimize(goal), cons)
    name, status = _solve(prob, solvers)
    if name is None:
        return status  # why there is no solution: the solver's status ("CLARABEL: infeasible", ...)
    if P.value is None or not np.all(np.isfinite(P.value)):
        return f"{name}: {status} without a finite P"
    Pv = np.array(P.value, float)
    Pv = 0.5 * (Pv + Pv.T)
    Rv = None
    if R is not None:
        Rv = np.array(R.value, float)
        Rv = 0.5 * (Rv + Rv.T)
    if structure == "block":
        mask = np.kron(np.eye(n), np.ones((3, 3)))
        Pv = Pv * mask
        Rv = None if Rv is None else Rv * mask
    mu_v = np.array([[np.maximum(np.asarray(m.value, float), 0.0) for m in row] for row in mus], dtype=object)
    lam_v = np.array([[np.maximum(np.asarray(l.value, float), 0.0) for l in row] for row in lams])
    return Pv, mu_v, lam_v, f"{name} ({status})", float(prob.value), Rv


def certify_lmi(model, design, enclosure, *, structure: str = "block", control_period: float | None = None,
                trajectory=None, initial_error=None, omega: float = OMEGA, max_lmi_boxes: int = 16,
                rates=None, max_iterations: int = 4, solvers=("CLARABEL", "SCS"),
                hold: str = "functional", sector: str = "cube", pool=None,
                objective: str = "worst") -> LmiCertificate:
    """Search an invariant-ellipsoid certificate of ``design`` over ``enclosure`` and verify it.

    Parameters
    ----------
    model : IntegratedModel
        The robot's model (for its voltage limits).
    design : ControllerDesign
        Kinds linear (linear, pd), robust (local, global) and hier2; hier1 and centralized give
        ``holds=False`` with the reason.
    enclosure : Enclosure
        Enclosures of model B over the region (sampled estimate or interval proof).
    structure : {'block', 'full'}
    control_period : float, optional
        T, s (default: the design's); 0 gives the continuous-time certificate (no hold error).
    trajectory : Trajectory, optional
        Default: the design's.
    initial_error : (3N,) array, optional
        x~(0) (model-B layout); ``reach_time_s`` is 0 when it lies in the ellipsoid (the default zero
        error does), else None (the hold-error bound is certified inside the ellipsoid only).
    omega : float
        Error and time scaling of the SDP.
    max_lmi_boxes : int
        The enclosure's boxes are merged into at most this many (interval hulls) for the SDP.
    rates : sequence of float, optional
        Candidate decay rates alpha, 1/s (default 40, 20, 10; the tube form 10, 5); the smallest ellipsoid is kept.
    max_iterations : int
        Fixed-point iterations of the hold-error and coordinator bounds.
    hold : {'functional', 'small-gain'}
        How the zero-order hold is covered when T > 0: the input-delay Lyapunov-Krasovskii functional
        (default; the held feedback is in the LMIs) or the hold error as a bounded input (a fixed point).
    sector : {'cube', 'layer'}
        Robust laws: every vertex of the sector cube (default), or theta = 1 with the proof that the
        ellipsoid lies inside every joint's boundary layer (module docstring). Ignored for the linear law.
    objective : {'worst', 'eta'}
        What the SDP minimises (:data:`OBJECTIVES`): the worst normalised extent (default), or the certified
        angle radii with every extent kept inside.
    pool : concurrent.futures.Executor, optional
        Solve the candidate rates' SDPs side by side on this process pool (:mod:`manipctl.design.sdp_pool`;
        the same results as solving them here one after the other).

    Returns
    -------
    LmiCertificate
    """
    from manipctl.design.common import sup_times
    from manipctl.design.lmi_check import check_lmi_certificate as verify

    t0 = time.perf_counter()
    if structure not in ("block", "full"):
        raise ValueError(f"structure must be 'block' or 'full' (got {structure!r})")
    if hold not in ("functional", "small-gain"):
        raise ValueError(f"hold must be 'functional' or 'small-gain' (got {hold!r})")
    if sector not in SECTOR_FORMS:
        raise ValueError(f"sector must be one of {SECTOR_FORMS} (got {sector!r})")
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {OBJECTIVES} (got {objective!r})")
    n = enclosure.n
    M = 3 * n
    T = float(design.options.control_period_s if control_period is None else control_period)
    traj = design.trajectory if trajectory is None else trajectory
    kind = int(design.kind)
    notes = []
    unsupported = ""
    if kind in (HIER1, CENTRAL):
        unsupported = (f"{design.controller}: not covered by the LMI certificate (its upper level is not "
                       "a sector-bounded per-joint term)")
    robust = kind in (ROBUST, HIER2)
    K = np.asarray(design.K_full, float)
    S_rows = np.asarray(design.S_rows, float)
    lg = np.asarray(design.layer_gain, float)
    if robust and not np.all(lg > 0):
        unsupported = unsupported or (f"{design.controller}: a constant boundary layer has an unbounded gain "
                                      "rho^2/eps inside the layer (rho grows with the error); use the "
                                      "sampling-aware layer (boundary_layer='sampled')")
    gain = lg if robust else np.zeros(n)
    sector = sector if robust else "cube"
    thetas = theta_vertices(n, robust, sector)
    Kv = gain_vertices(K, S_rows, gain, thetas)
    # time grid: control samples over the move and its hold, each with its held feed-forward
    dt = T if T > 0 else float(design.options.control_period_s)
    t_end = float(sup_times(traj)[-1])
    tk = np.arange(0.0, t_end + 0.5 * dt, dt)
    sched = design.schedules(tk, traj)
    uff_k = np.asarray(sched["uff"], float)
    r0_k = halfwidth = rho_G = None
    if sector == "layer" and not unsupported:
        r0_k = np.asarray(sched["r0"], float)
        halfwidth = layer_halfwidth(r0_k, gain)
        Gm = rho_G = np.asarray(design.G, float)
        floor = layer_floor(r0_k, gain)
        if np.any(Gm < 0):
            unsupported = (f"{design.controller}: sector 'layer' needs rho >= r0 (a nonnegative gain matrix G); "
                           f"G has the entry {Gm.min():.4g}")
        elif not np.all(floor >= _LAYER_TINY):
            i = int(np.argmin(floor))
            unsupported = (f"{design.controller}: sector 'layer': the boundary layer of joint {i + 1} closes "
                           f"(min r0 = {r0_k[:, i].min():.4g}: the robust term is not -g s near zero error)")
        else:
            notes.append("sector 'layer': the ellipsoid lies inside every joint's boundary layer, where the "
                         "robust term is the linear -g_i s_i (theta = 1)")
    grid = trajectory_grid(traj, tk, uff_k, dt)
    tube = getattr(enclosure, "form", "region") == "tube"
    if tube and T > 0 and not math.isclose(float(enclosure.control_period), T, rel_tol=1e-12):
        raise ValueError(f"tube enclosure: computed for T = {enclosure.control_period} s, certifying T = {T} s")
    lmi_boxes, margins, w_prime = lmi_data(enclosure, grid, max_lmi_boxes, n)
    margin_q = margins[0::3]
    nb = len(lmi_boxes["z_lo"])
    uff_max = np.abs(uff_k).max(axis=0)
    rows = np.arange(n) * 3 + 2
    Babs = np.maximum(np.abs(lmi_boxes["B_lo"]), np.abs(lmi_boxes["B_hi"]))[:, rows, :]  # (nb, N, N)
    # hier2 coordinator: |v_i| <= sum_m Gx |x_m| + sum_j Bu |u_prev_j| + r0c
    Gx = np.zeros((n, M)) if design.Gx is None or kind != HIER2 else np.asarray(design.Gx, float)
    Bu = np.zeros((n, n)) if design.Bu is None or kind != HIER2 else np.asarray(design.Bu, float)
    coord_const = np.zeros(n)
    if kind == HIER2:
        r0c = np.asarray(sched["r0c"], float)
        xabs = np.maximum(np.abs(grid["xd_lo"]), np.abs(grid["xd_hi"]))[::5]
        coord_const = np.max(xabs @ Gx.T + np.abs(r0c), axis=0)
        notes.append("hier2: the coordinator's correction |u_U,i| <= rho_U,i enters as a bounded input "
                     "(valid for any coordinator period)")
    s = scaling(margins)
    data = {"n": n, "boxes": [scaled_box(lmi_boxes, b, s, omega, n) for b in range(nb)],
            "Kv_s": [Kt / s[None, :] for Kt in Kv]}
    data["objective"] = objective
    if halfwidth is not None:  # S_i x~ = (S_i / s) xi in the SDP's scaled error xi, per unit of half-width
        data["layer"] = (S_rows / s[None, :]) / halfwidth[:, None]
    vl = np.asarray(model.motors.voltage_limit, float) if hasattr(model, "motors") else np.full(n, np.inf)
    vl = np.where(np.isfinite(vl), vl, np.inf)
    failure = unsupported
    functional = hold == "functional" and T > 0
    hold_label = "none" if T <= 0 else hold
    if functional:
        notes.append("the zero-order hold is covered by an input-delay Lyapunov-Krasovskii functional "
                     "(Fridman 2010; Jensen's inequality)")
    best = None
    solver_used = ""
    delta_hat = np.zeros(n)
    v_hat = coord_const.copy()
    iterations = 0
    if rates is None:
        rates = default_rates(tube)
    if not failure and nb == 0:  # every cell left out by the pairing: nothing to certify the motion on
        failure = ("no box of the region comes within the angle margin of the desired motion (does the motion "
                   "stay inside the region?)")
    if not failure:
        count, dmax, entries = sdp_entries(data, T * omega if functional else 0.0)
        if entries > MAX_SDP_ENTRIES:
            failure = (f"the SDP is too large to solve here: {count} LMIs ({nb} boxes x {len(Kv)} sector vertices) "
                       f"of dimension up to {dmax}, {entries:,} matrix entries (about "
                       f"{entries * BYTES_PER_ENTRY / 1e9:.0f} GB for the solver; the limit is {MAX_SDP_ENTRIES:,}); "
                       "fewer boxes or sector vertices (--sector layer) make it smaller")
    if not failure:
        for it in range(max_iterations):
            iterations = it + 1
            w_hat = w_prime + np.einsum("bij,j->bi", Babs, delta_hat + v_hat)
            what_s = w_hat * s[rows][None, :] / omega
            what_s = np.maximum(what_s, 1e-9)
            found = None
            tried = [a for a in rates if not (functional and a * T >= 1.0)]  # the functional needs alpha T < 1
            tasks = [(data, a / omega, what_s, structure, solvers, T * omega if functional else 0.0) for a in tried]
            results = solve_all(_sdp, tasks, pool, task_bytes=entries * BYTES_PER_ENTRY)
            for alpha, res in zip(tried, results):  # every rate; keep the best objective
                if isinstance(res, tuple) and (found is None or res[4] < found[1][4]):
                    found = (alpha, res)
            if found is None:
                # the solver's own words per rate: "infeasible" is a proof of infeasibility, a solver error or
                # an inaccurate solution is only "no certificate found"
                why = "; ".join(f"{a:g} 1/s: {r}" for a, r in zip(tried, results))
                failure = (f"the invariance LMIs have no solution at any decay rate tried ({why or 'none tried'}) "
                           f"with the hold-error bound {np.round(delta_hat, 4).tolist()} V and the "
                           f"coordinator bound {np.round(v_hat, 4).tolist()} V")
                break
            alpha, (Ps, mu, lam, solver_used, _, Rs) = found
            P = s[:, None] * Ps * s[None, :]
            P = 0.5 * (P + P.T)
            R_orig = None if Rs is None else 0.5 * ((s[:, None] * Rs * s[None, :]) + (s[:, None] * Rs * s[None, :]).T)
            eb = ellipsoid_bounds(P, Kv, lmi_boxes, w_hat, 0.0 if functional else T, n, uff_max, v_hat)
            new_delta = eb["delta"]
            new_v = coord_const + Gx @ eb["eps"] + Bu @ eb["u_bound"] if kind == HIER2 else np.zeros(n)
            best = (alpha, Ps, P, mu, lam, w_hat, delta_hat.copy(), v_hat.copy(), eb, R_orig)
            if np.all(new_delta <= delta_hat * (1 + 1e-9)) and np.all(new_v <= v_hat * (1 + 1e-9) + 1e-300):
                failure = ""
                break
            delta_hat = np.maximum(delta_hat, 1.25 * new_delta)
            v_hat = np.maximum(v_hat, 1.25 * new_v) if kind == HIER2 else v_hat
            failure = (f"the hold-error / coordinator bounds did not reach a fixed point in {max_iterations} "
                       f"iterations (last: delta {np.round(new_delta, 4).tolist()} V assumed "
                       f"{np.round(best[6], 4).tolist()} V)")
    if best is None:
        nan = np.full(n, np.nan)
        cert = LmiCertificate(
            controller=design.controller, kind=kind, structure=structure, holds=False, decay_rate=math.nan,
            control_period=T, omega=omega, eta=nan, eta_velocity=nan, eta_acceleration=nan, u_bound=nan,
            voltage_limit=vl, u_within_limit=False, region_contains_ball=False, reach_time_s=None,
            P=np.full((M, M), np.nan), K_full=K, S_rows=S_rows, sector_gain=gain, theta_vertices=thetas,
            delta_hat=delta_hat, v_hat=v_hat, w_prime=w_prime, w_hat=w_prime, mu=np.zeros((nb, len(thetas), 0)),
            lam=np.zeros((nb, len(thetas), n)), margin_q=margin_q, uff_k=uff_k,
            uff_max=uff_max, trajectory=traj.to_dict(), grid_dt=dt, max_lmi_boxes=max_lmi_boxes, coord_Gx=Gx, coord_Bu=Bu, coord_const=coord_const, lmi_boxes=_boxes_json(lmi_boxes),
            initial_error=initial_error, iterations=iterations, failure=failure or "no certificate found",
            bounds_method=enclosure.method, bounds_rigorous=bool(enclosure.rigorous),
            enclosure_hash=enclosure.content_hash(), solver=solver_used, time_s=time.perf_counter() - t0,
            notes=tuple(notes), hold=hold_label, sector=sector, rho_gain=rho_G, r0_k=r0_k, layer_halfwidth=halfwidth,
            objective=objective)
        return cert
    alpha, Ps, P, mu, lam, w_hat, d_assumed, v_assumed, eb, R_orig = best
    eps = eb["eps"]
    inside, why = self_consistency(enclosure, grid, eps, eb["u_feedback"], n)
    in_layer, why_layer, s_ext = (True, "", None) if sector != "layer" else layer_check(eb["Pinv"], S_rows, halfwidth)
    u_ok = bool(np.all(eb["u_bound"] <= vl))
    reach = 0.0
    if initial_error is not None:
        x0 = np.asarray(initial_error, float)
        reach = 0.0 if float(x0 @ P @ x0) <= 1.0 else None
    mu_arr = _pad(mu)
    cert = LmiCertificate(
        controller=design.controller, kind=kind, structure=structure, holds=False, decay_rate=float(alpha),
        control_period=T, omega=omega, eta=eps[0::3], eta_velocity=eps[1::3], eta_acceleration=eps[2::3],
        u_bound=eb["u_bound"], voltage_limit=vl, u_within_limit=u_ok, region_contains_ball=inside,
        reach_time_s=reach, P=P, K_full=K, S_rows=S_rows, sector_gain=gain, theta_vertices=thetas,
        delta_hat=d_assumed, v_hat=v_assumed, w_prime=w_prime, w_hat=w_hat, mu=mu_arr, lam=lam, margin_q=margin_q,
        uff_k=uff_k, uff_max=uff_max, coord_Gx=Gx, coord_Bu=Bu, coord_const=coord_const,
        lmi_boxes=_boxes_json(lmi_boxes), trajectory=traj.to_dict(), grid_dt=dt, max_lmi_boxes=max_lmi_boxes, initial_error=initial_error, iterations=iterations,
        failure=failure, bounds_method=enclosure.method, bounds_rigorous=bool(enclosure.rigorous),
        enclosure_hash=enclosure.content_hash(), solver=solver_used, time_s=0.0, notes=tuple(notes),
        hold=hold_label, R=R_orig, sector=sector, rho_gain=rho_G, r0_k=r0_k, layer_halfwidth=halfwidth, s_extent=s_ext,
        objective=objective)
    ok, problems, margin = verify(cert.to_dict(), enclosure)
    if not failure:
        if not inside:
            failure = f"certified ball leaves the region: {why}"
        elif not in_layer:
            failure = why_layer
        elif not u_ok:
            k = int(np.argmax(eb["u_bound"] - vl))
            failure = (f"voltage bound {eb['u_bound'][k]:.4g} V of joint {k + 1} exceeds the drive's limit "
                       f"{vl[k]:.4g} V (saturation would be active inside the certified set)")
        elif not ok:
            failure = "solver-free check: " + "; ".join(problems[:3])
    from dataclasses import replace

    return replace(cert, holds=bool(ok and not failure), failure=failure, min_margin=float(margin),
                   time_s=time.perf_counter() - t0)


def _pad(mu) -> np.ndarray:
    """Multipliers per box and vertex as one array (entries padded with zeros: the counts may differ)."""
    nb = len(mu)
    nv = len(mu[0])
    m = max(len(x) for row in mu for x in row)
    out = np.zeros((nb, nv, m))
    for b in range(nb):
        for v in range(nv):
            out[b, v, :len(mu[b][v])] = mu[b][v]
    return out


def _boxes_json(lmi_boxes: dict) -> dict:
    return {k: np.asarray(v).tolist() for k, v in lmi_boxes.items()}
