"""Enclosures of the tracking-error dynamics along the desired motion (the *tube* form).

The region form (:mod:`manipctl.decomposition.enclosure`) encloses the entries of model B's ``A(x)``,
``B(x)`` and ``c(x)`` over boxes of the whole region and bounds the disturbance ``A x_d + B uff + c - x_d'``
by interval arithmetic over each box. That loses the cancellation between gravity, the Coriolis terms and
the feed-forward: the bound is tens of times the true residual (docs/certificates.md §7). The tube form
keeps it. With ``f(x, u, m)`` the jerk rows of model B at payload ``m`` and the law
``u = uff_k + u_fb``, ``u_fb = -K_theta x~(t_k)``:

    x~' = [f(x, u) - f(x_d, u)] + [f(x_d, u) - f(x_d, uff_k)] + [f(x_d, uff_k) - x_d']
        =  J(xi, u) x~           +  B(x_d) u_fb               +  w(t, m)

(the chain rows are exact). The first term is the mean-value form, row by row, with ``J = d f / d x`` at a
point ``xi`` of the segment from ``x_d`` to ``x``; the second is exact because model B is affine in the
input; the third is the residual of the feed-forward at the desired state, which vanishes at the nominal
payload for the inverse-dynamics feed-forward (:mod:`manipctl.design.feedforward`). Over each time segment
of the move, :func:`tube_enclosure` gives intervals of ``J`` over the tube ``x_d(t) +- margins`` with
``u`` in ``uff_k +- u_feedback`` and ``m`` in the payload range, intervals of ``B(x_d(t), m)``, and a
bound of ``|w|``, in the same box format as the region form, so the same invariance LMIs apply
(:mod:`manipctl.design.lmi`).

The enclosures here are **sampled estimates** (extremes of samples, widened by 5 %; ``J`` by central
differences): ``rigorous`` is False and every output says so. An interval version needs enclosures of the
Jacobian of model B's right-hand side, which are not built.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field

import numpy as np

from manipctl.decomposition.enclosure import _ro
from manipctl.decomposition.region import OperatingRegion

__all__ = ["TubeEnclosure", "tube_enclosure", "TUBE_WIDEN"]

#: Sampled ranges are widened by this fraction of their width (an estimate, as in the region form).
TUBE_WIDEN = 0.05


@dataclass(frozen=True)
class TubeEnclosure:
    """Per time segment of the move: intervals of the error dynamics' matrices and the residual bound.

    Attributes
    ----------
    region : OperatingRegion
        The box that contains the tube (desired envelope + margins): the region check of the certificate
        uses it; the tube itself is ``x_d(t) +- margins``.
    margins : (3N,) array
        Tube half-widths per error component (q, qd, qdd of each joint).
    t_lo, t_hi : (S,) arrays
        Segment times, s.
    A_lo, A_hi : (S, 3N, 3N) arrays
        The error dynamics' state matrix: the exact integrator chain, and ``J`` on the jerk rows.
    B_lo, B_hi : (S, 3N, N) arrays
        ``B(x_d(t), m)`` on the jerk rows.
    w : (S, N) array
        ``max |f(x_d, uff_k, m) - qddd_d|`` per joint over the segment's times and the payload range.
    u_feedback : (N,) array
        The feedback voltage the Jacobian samples assume, V: a certificate on this tube must show
        ``|u_fb,j| <= u_feedback_j`` on its ellipsoid.
    """

    region: OperatingRegion
    margins: np.ndarray
    t_lo: np.ndarray
    t_hi: np.ndarray
    A_lo: np.ndarray
    A_hi: np.ndarray
    B_lo: np.ndarray
    B_hi: np.ndarray
    w: np.ndarray
    u_feedback: np.ndarray
    control_period: float
    robot_name: str = ""
    method: str = "sampled"
    rigorous: bool = False
    form: str = "tube"
    stats: dict = field(default_factory=dict, compare=False)

    @property
    def n(self) -> int:
        return self.region.n

    @property
    def n_boxes(self) -> int:
        return len(self.t_lo)

    def lmi_boxes(self) -> dict:
        """The segments in the box format of :func:`manipctl.design.lmi.coarse_boxes` (``z_lo``/``z_hi``:
        the tube's bounding box over the segment, payload last)."""
        return {"z_lo": np.array(self.stats["z_lo"], float), "z_hi": np.array(self.stats["z_hi"], float),
                "t_lo": np.array(self.t_lo), "t_hi": np.array(self.t_hi),
                "A_lo": np.array(self.A_lo), "A_hi": np.array(self.A_hi), "B_lo": np.array(self.B_lo),
                "B_hi": np.array(self.B_hi), "c_lo": np.zeros((self.n_boxes, 3 * self.n)),
                "c_hi": np.zeros((self.n_boxes, 3 * self.n))}

    def to_dict(self) -> dict:
        return {"form": self.form, "robot": self.robot_name, "method": self.method, "rigorous": self.rigorous,
                "region": self.region.describe(), "margins": self.margins.tolist(),
                "t_lo": self.t_lo.tolist(), "t_hi": self.t_hi.tolist(), "A_lo": self.A_lo.tolist(),
                "A_hi": self.A_hi.tolist(), "B_lo": self.B_lo.tolist(), "B_hi": self.B_hi.tolist(),
                "w": self.w.tolist(), "u_feedback": self.u_feedback.tolist(),
                "control_period": float(self.control_period), "stats": self.stats}

    @classmethod
    def from_dict(cls, d: dict) -> "TubeEnclosure":
        arrays = ("margins", "t_lo", "t_hi", "A_lo", "A_hi", "B_lo", "B_hi", "w", "u_feedback")
        return cls(region=OperatingRegion.from_describe(d["region"]), **{k: _ro(d[k]) for k in arrays},
                   control_period=float(d["control_period"]), robot_name=d.get("robot", ""),
                   method=d.get("method", "sampled"), rigorous=bool(d.get("rigorous", False)),
                   stats=dict(d.get("stats", {})))

    def content_hash(self) -> str:
        blob = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":")).encode()
        return hashlib.sha256(blob).hexdigest()


def _jerk(model, X: np.ndarray, U: np.ndarray, m: np.ndarray):
    """Jerk rows of model B at the states X (S, 3N) (model-B layout), inputs U (S, N), payloads m (S,):
    (f (S, N), B (S, N, N))."""
    from manipctl.dynamics.modelb import jerk_parts

    rest, B = jerk_parts(model, np.concatenate([X[:, 0::3], X[:, 1::3], X[:, 2::3], m[:, None]], axis=1))
    return rest + np.einsum("sij,sj->si", B, U), B


def state_matrices(jlo: np.ndarray, jhi: np.ndarray, blo: np.ndarray, bhi: np.ndarray):
    """``(A_lo, A_hi, B_lo, B_hi)`` of the error dynamics in model-B layout: the exact integrator chain, and the
    jerk rows' intervals ``jlo, jhi`` (N, 3N) and ``blo, bhi`` (N, N)."""
    n = jlo.shape[0]
    M = 3 * n
    A_lo, A_hi = np.zeros((M, M)), np.zeros((M, M))
    B_lo, B_hi = np.zeros((M, n)), np.zeros((M, n))
    for i in range(n):
        A_lo[3 * i, 3 * i + 1] = A_hi[3 * i, 3 * i + 1] = 1.0
        A_lo[3 * i + 1, 3 * i + 2] = A_hi[3 * i + 1, 3 * i + 2] = 1.0
    A_lo[2::3], A_hi[2::3] = jlo, jhi
    B_lo[2::3], B_hi[2::3] = blo, bhi
    return A_lo, A_hi, B_lo, B_hi


def _widen(lo: np.ndarray, hi: np.ndarray):
    d = TUBE_WIDEN * (hi - lo)
    return lo - d, hi + d


def tube_enclosure(model, design, trajectory, region: OperatingRegion, margins, *, control_period: float,
                   u_feedback, segments: int = 16, samples_per_segment: int = 96, payload_points: int = 9,
                   seed: int = 0) -> TubeEnclosure:
    """Sampled tube enclosure of ``design``'s error dynamics along ``trajectory`` (module docstring).

    Parameters
    ----------
    model : IntegratedModel
    design : ControllerDesign
        Its held feed-forward ``uff_k`` (at the control samples) enters the residual ``w`` and the Jacobian.
    trajectory : Trajectory
    region : OperatingRegion
        The certificate's region (desired envelope + ``margins``); its payload range is used.
    margins : (q, qd, qdd)
        Tube half-widths (rad, rad/s, rad/s^2), the same for every joint.
    control_period : float
        T, s (> 0): the grid of held feed-forward values.
    u_feedback : float or (N,)
        Feedback voltage range the Jacobian samples assume, V.
    """
    from manipctl.design.common import sup_times
    from manipctl.design.lmi import trajectory_grid

    n = model.n
    M = 3 * n
    rng = np.random.default_rng(seed)
    mq, mv, ma = (float(v) for v in margins)
    marg = np.tile([mq, mv, ma], n)
    ufb = np.broadcast_to(np.asarray(u_feedback, float), (n,)).copy()
    T = float(control_period)
    t_end = float(sup_times(trajectory)[-1])
    tk = np.arange(0.0, t_end + 0.5 * T, T)
    uff_k = np.asarray(design.schedules(tk, trajectory)["uff"], float)
    grid = trajectory_grid(trajectory, tk, uff_k, T)
    tt, xd, held = grid["t"], grid["xd"], grid["uff"]
    ev = trajectory.evaluate(tt)
    jd = ev.qddd
    plo, phi = (float(v) for v in region.payload)
    ms = np.linspace(plo, phi, payload_points)
    # residual and desired-state input matrix on the whole grid, every payload point
    W = np.zeros((len(tt), n))
    Bd_lo = np.full((len(tt), n, n), np.inf)
    Bd_hi = np.full((len(tt), n, n), -np.inf)
    for m in ms:
        f, B = _jerk(model, xd, held, np.full(len(tt), m))
        W = np.maximum(W, np.abs(f - jd))
        Bd_lo, Bd_hi = np.minimum(Bd_lo, B), np.maximum(Bd_hi, B)
    edges = np.linspace(0.0, tt[-1], segments + 1)
    seg = np.clip(np.searchsorted(edges, tt, side="right") - 1, 0, segments - 1)
    scale = np.maximum(np.abs(xd).max(axis=0), 1.0)
    out = {k: [] for k in ("t_lo", "t_hi", "A_lo", "A_hi", "B_lo", "B_hi", "w", "z_lo", "z_hi")}
    for s in range(segments):
        idx = np.flatnonzero(seg == s)
        if idx.size == 0:
            continue
        pick = rng.choice(idx, samples_per_segment)
        X = xd[pick] + marg * rng.uniform(-1.0, 1.0, (samples_per_segment, M))
        U = held[pick] + ufb * rng.uniform(-1.0, 1.0, (samples_per_segment, n))
        m = rng.uniform(plo, phi, samples_per_segment)
        m[: samples_per_segment // 4] = plo
        m[samples_per_segment // 4: samples_per_segment // 2] = phi
        J = np.empty((samples_per_segment, n, M))
        for c in range(M):
            h = 1e-6 * scale[c]
            e = np.zeros(M)
            e[c] = h
            fp, _ = _jerk(model, X + e, U, m)
            fm, _ = _jerk(model, X - e, U, m)
            J[:, :, c] = (fp - fm) / (2 * h)
        jlo, jhi = _widen(J.min(axis=0), J.max(axis=0))
        blo, bhi = _widen(Bd_lo[idx].min(axis=0), Bd_hi[idx].max(axis=0))
        A_lo, A_hi, B_lo, B_hi = state_matrices(jlo, jhi, blo, bhi)
        out["t_lo"].append(float(tt[idx].min()))
        out["t_hi"].append(float(tt[idx].max()))
        out["A_lo"].append(A_lo)
        out["A_hi"].append(A_hi)
        out["B_lo"].append(B_lo)
        out["B_hi"].append(B_hi)
        out["w"].append((1.0 + TUBE_WIDEN) * W[idx].max(axis=0))
        lo_x, hi_x = xd[idx].min(axis=0) - marg, xd[idx].max(axis=0) + marg
        out["z_lo"].append(np.concatenate([lo_x[0::3], lo_x[1::3], lo_x[2::3], [plo]]).tolist())
        out["z_hi"].append(np.concatenate([hi_x[0::3], hi_x[1::3], hi_x[2::3], [phi]]).tolist())
    stats = {"segments": len(out["t_lo"]), "samples_per_segment": samples_per_segment,
             "payload_points": payload_points, "seed": seed, "z_lo": out.pop("z_lo"), "z_hi": out.pop("z_hi"),
             "w_max": np.max(out["w"], axis=0).tolist(),
             "note": "sampled estimate: extremes of samples widened by 5 %, Jacobian by central differences"}
    return TubeEnclosure(region=region, margins=_ro(marg), **{k: _ro(v) for k, v in out.items()},
                         u_feedback=_ro(ufb), control_period=T, robot_name=model.robot.name, stats=stats)
