"""Enclosures of model B's coefficient matrices over an operating region, box by box.

A certificate (``manipctl.design.lmi``) needs sets that contain model B's ``A(x)``, ``B(x)``,
``c(x)`` and ``H(q)^-1`` for every state ``x`` of the operating region and every payload of its
interval. An :class:`Enclosure` gives them as element-wise intervals on each sub-box of a partition
of the region (the union of the sub-boxes is the whole region box):

* ``method="interval"`` (:func:`manipctl.decomposition.interval.enclose`): interval arithmetic with
  outward rounding and branch and bound; every interval is a proof (``rigorous=True``);
* ``method="sampled"`` (:func:`sampled_enclosure`): the extremes of samples of each sub-box, inflated;
  an estimate, not a proof (``rigorous=False``).

Layout (model B, additive gravity form, subsystem-major state ``(q_1, qd_1, qdd_1, q_2, ...)``)::

    xdot = A(x) x + B(x) u + c(x)
    A (3N, 3N): rows 3i, 3i+1 are the integrator chain (exact, zero width); row 3i+2 holds
                (Psi_0)_ij, (Psi_1)_ij, (Psi_2)_ij at columns 3j, 3j+1, 3j+2
    B (3N, N):  row 3i+2 is row i of B_theta = H^-1 K_u; other rows zero
    c (3N,):    c[3i+2] = gamma_i = -(H^-1 R_L G)_i; other entries zero
    Hinv (N, N): H^-1 = (M(q, payload) + diag(J_r))^-1

A sub-box is ``z_lo <= z <= z_hi`` with ``z = (q (N), qd (N), qdd (N), payload)``, the layout of
:attr:`manipctl.decomposition.region.OperatingRegion.lower`.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field

import numpy as np

from manipctl.decomposition.region import OperatingRegion

__all__ = ["BoxEnclosure", "Enclosure", "sampled_enclosure", "split_box", "region_boxes"]


def _ro(a) -> np.ndarray:
    arr = np.array(a, dtype=float)
    arr.setflags(write=False)
    return arr


_FIELDS = ("z_lo", "z_hi", "A_lo", "A_hi", "B_lo", "B_hi", "c_lo", "c_hi", "Hinv_lo", "Hinv_hi")


@dataclass(frozen=True)
class BoxEnclosure:
    """Element-wise intervals of model B's matrices over one sub-box ``[z_lo, z_hi]`` of the region."""

    z_lo: np.ndarray  # (3N + 1,)
    z_hi: np.ndarray
    A_lo: np.ndarray  # (3N, 3N)
    A_hi: np.ndarray
    B_lo: np.ndarray  # (3N, N)
    B_hi: np.ndarray
    c_lo: np.ndarray  # (3N,)
    c_hi: np.ndarray
    Hinv_lo: np.ndarray  # (N, N)
    Hinv_hi: np.ndarray

    def __post_init__(self):
        for k in _FIELDS:
            object.__setattr__(self, k, _ro(getattr(self, k)))
        for lo, hi in zip(_FIELDS[0::2], _FIELDS[1::2]):
            a, b = getattr(self, lo), getattr(self, hi)
            if a.shape != b.shape or not np.all(a <= b):
                raise ValueError(f"BoxEnclosure: {lo} must be <= {hi} element-wise, same shape")

    @property
    def n(self) -> int:
        return self.Hinv_lo.shape[0]

    def contains(self, z: np.ndarray, A: np.ndarray, B: np.ndarray, c: np.ndarray, Hinv: np.ndarray,
                 slack: float = 0.0) -> bool:
        """True if the point ``z`` lies in the box and the matrices at it lie in the intervals."""
        ok = np.all(z >= self.z_lo) and np.all(z <= self.z_hi)
        for v, lo, hi in ((A, self.A_lo, self.A_hi), (B, self.B_lo, self.B_hi), (c, self.c_lo, self.c_hi),
                          (Hinv, self.Hinv_lo, self.Hinv_hi)):
            tol = slack * np.maximum(np.abs(lo), np.abs(hi))
            ok = ok and bool(np.all(v >= lo - tol) and np.all(v <= hi + tol))
        return bool(ok)

    def to_dict(self) -> dict:
        return {k: getattr(self, k).tolist() for k in _FIELDS}

    @classmethod
    def from_dict(cls, d: dict) -> "BoxEnclosure":
        return cls(**{k: np.asarray(d[k], dtype=float) for k in _FIELDS})


def hull(boxes) -> BoxEnclosure:
    """The interval hull of several box enclosures (a box enclosure of their union)."""
    boxes = list(boxes)
    kw = {}
    for lo, hi in zip(_FIELDS[0::2], _FIELDS[1::2]):
        kw[lo] = np.min([getattr(b, lo) for b in boxes], axis=0)
        kw[hi] = np.max([getattr(b, hi) for b in boxes], axis=0)
    return BoxEnclosure(**kw)


@dataclass(frozen=True)
class Enclosure:
    """Box enclosures of model B over a partition of ``region`` (see the module docstring).

    Attributes
    ----------
    region : OperatingRegion
    boxes : tuple of BoxEnclosure
        Their union is the region box.
    method : {'interval', 'sampled'}
    rigorous : bool
        True only when every interval is a proof (interval arithmetic, outward rounding).
    robot_name : str
    stats : dict
        How the enclosure was made (tolerance, boxes, widths, time), for reports.
    """

    region: OperatingRegion
    boxes: tuple[BoxEnclosure, ...]
    method: str
    rigorous: bool
    robot_name: str = ""
    stats: dict = field(default_factory=dict, compare=False)

    @property
    def n(self) -> int:
        return self.region.n

    @property
    def n_boxes(self) -> int:
        return len(self.boxes)

    def hull(self) -> BoxEnclosure:
        return hull(self.boxes)

    def to_dict(self) -> dict:
        return {"robot": self.robot_name, "method": self.method, "rigorous": self.rigorous,
                "region": self.region.describe(), "stats": self.stats,
                "boxes": [b.to_dict() for b in self.boxes]}

    @classmethod
    def from_dict(cls, d: dict) -> "Enclosure":
        return cls(region=OperatingRegion.from_describe(d["region"]),
                   boxes=tuple(BoxEnclosure.from_dict(b) for b in d["boxes"]), method=d["method"], rigorous=bool(d["rigorous"]), robot_name=d.get("robot", ""),
                   stats=dict(d.get("stats", {})))

    def content_hash(self) -> str:
        blob = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":")).encode()
        return hashlib.sha256(blob).hexdigest()


# -------------------------------------------------------------------------------------------------
def split_box(lo: np.ndarray, hi: np.ndarray, dim: int) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """Bisect the box ``[lo, hi]`` along ``dim``."""
    mid = 0.5 * (lo[dim] + hi[dim])
    hi1 = hi.copy()
    hi1[dim] = mid
    lo2 = lo.copy()
    lo2[dim] = mid
    return (lo.copy(), hi1), (lo2, hi.copy())


def region_boxes(region: OperatingRegion, splits: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """A uniform grid partition of the region box: ``splits[d]`` equal parts along dimension d."""
    lo, hi = region.lower, region.upper
    splits = np.asarray(splits, dtype=int)
    grids = [np.linspace(lo[d], hi[d], splits[d] + 1) for d in range(lo.size)]
    out = []
    for idx in np.ndindex(*splits):
        blo = np.array([grids[d][k] for d, k in enumerate(idx)])
        bhi = np.array([grids[d][k + 1] for d, k in enumerate(idx)])
        out.append((blo, bhi))
    return out


def _model_b_points(model, Z: np.ndarray):
    """A (S, 3N, 3N), B (S, 3N, N), c (S, 3N), Hinv (S, N, N) of model B at the points Z."""
    from manipctl.dynamics.modelb import coefficients_batch

    n = model.n
    A3, Bth, gam = coefficients_batch(model, Z)
    S = Z.shape[0]
    A = np.zeros((S, 3 * n, 3 * n))
    B = np.zeros((S, 3 * n, n))
    c = np.zeros((S, 3 * n))
    for i in range(n):
        A[:, 3 * i, 3 * i + 1] = 1.0
        A[:, 3 * i + 1, 3 * i + 2] = 1.0
        for k in range(3):
            A[:, 3 * i + 2, k::3] = A3[:, i, :, k]
        B[:, 3 * i + 2, :] = Bth[:, i, :]
    c[:, 2::3] = gam
    Hinv = Bth / np.asarray(model.motors.K_u)[None, None, :]
    return A, B, c, Hinv


def sampled_enclosure(model, region: OperatingRegion, *, splits=None, samples_per_box: int = 64,
                      inflation: float = 0.05, seed: int = 0) -> Enclosure:
    """An *estimate* of the enclosure: extremes over random points and corners of each sub-box,
    each interval widened by ``inflation`` of its width on both sides (``rigorous=False``).

    ``splits`` (3N + 1 ints, default: 4 parts along each angle that changes M, 1 elsewhere) gives the
    grid partition of the region.
    """
    n = model.n
    if splits is None:
        splits = np.ones(3 * n + 1, dtype=int)
        splits[:n] = [1 if (region.q[i, 1] - region.q[i, 0]) == 0 else 4 for i in range(n)]
        splits[0] = 1 if _base_joint_free(model) else splits[0]
    rng = np.random.default_rng(seed)
    boxes = []
    for lo, hi in region_boxes(region, splits):
        pts = lo + (hi - lo) * rng.random((samples_per_box, lo.size))
        corners = np.array([np.where(np.array([(b >> d) & 1 for d in range(lo.size)]) == 1, hi, lo)
                            for b in rng.integers(0, 2 ** min(lo.size, 30), size=2 * lo.size + 2)])
        Z = np.vstack([pts, corners, lo, hi, 0.5 * (lo + hi)])
        A, B, c, Hinv = _model_b_points(model, Z)
        vals = []
        for v in (A, B, c, Hinv):
            vlo, vhi = v.min(axis=0), v.max(axis=0)
            w = vhi - vlo
            vals += [vlo - inflation * w, vhi + inflation * w]
        boxes.append(BoxEnclosure(lo, hi, *vals))
    return Enclosure(region=region, boxes=tuple(boxes), method="sampled", rigorous=False,
                     robot_name=model.robot.name,
                     stats={"samples_per_box": samples_per_box, "inflation": inflation, "seed": seed,
                            "splits": np.asarray(splits).tolist()})


def _base_joint_free(model) -> bool:
    """True when the first joint is a revolute joint about the gravity axis (M, G independent of q_1)."""
    j = model.robot.joints[0]
    g = np.asarray(model.robot.gravity, float)
    return j.type == "revolute" and bool(np.allclose(g[:2], 0.0))
