"""Decomposition of model B into N uncertain third-order subsystems, and their bounds (methods §3).

Subsystem i (0-based), model B in the additive-gravity form::

    qddd_i = a_i . x_i + sum_{j != i} a_ij . x_j + b_i u_i + sum_{j != i} b_ij u_j + gamma_i

with ``a_i[k] = (Psi_k)_ii``, ``a_ij[k] = (Psi_k)_ij`` (k = 0, 1, 2 for q, qd, qdd), ``b_i = (B_theta)_ii``,
``b_ij = (B_theta)_ij``, ``gamma_i`` the gravity term.

How the bounds are obtained (documented in docs/decomposition.md): every coefficient is evaluated at
dense samples of the operating region Omega x Xi (uniform random points, all corners of the angle box
at both payload ends, and the desired trajectory at both payload ends); each extreme is then refined by
a bounded local optimisation (L-BFGS-B over the normalised box) started from the best sample, and the
interval is finally inflated by ``inflation`` (default 5 %) of its width on each side. This is sound in
practice, not a proof: the tests check containment at fresh random points of the region.

Two bounding modes (methods §12.5):

* ``element`` (faithful default): each coefficient bounded on its own; nominal = midpoint.
* ``ratio`` (the affine-in-b form of methods §13.3): the ratios to b_i are bounded (a_i/b_i, a_ij/b_i,
  b_ij/b_i, gamma_i/b_i) and row 3 is regrouped as ``b_i (u_i + rbar_i . x_i) + ...`` with rbar the ratio
  midpoint. The nominal pair (abar_i, bbar_i) stays the element midpoint (so K_i is the same as in
  element mode: a nominal abar_i = bbar_i rbar_i would move the acceleration gain and destabilise the
  true subsystems, the "pure ratio form" of methods §13.3). The self uncertainty becomes
  ``delta_i (u_i + rbar_i . x_i) + H_i . x_i`` with the *correlated* residual
  ``H_i = (a_i - abar_i - (b_i - bbar_i) rbar_i) / bbar_i``, bounded by sampling; it is small on a
  geared arm because a_i ~ b_i rbar_i, and ``u_i + rbar_i . x_i`` is small because the voltage mostly
  balances back-emf. The interconnection terms are the same in both modes.
"""

from __future__ import annotations

import contextlib
import ctypes
import importlib
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from manipctl import serialization as ser
from manipctl.decomposition.region import OperatingRegion
from manipctl.dynamics.integrated import IntegratedModel
from manipctl.dynamics.modelb import coefficients_batch
from manipctl.errors import ConfigError, DesignError
from manipctl._jit.threads import for_each

__all__ = ["Interval", "Decomposition", "SubsystemConstants", "decompose", "coefficients_at",
           "BOUNDS_MODES"]

BOUNDS_MODES = ("element", "ratio")
#: ``format`` tag of :meth:`Decomposition.to_data`.
DECOMPOSITION_FORMAT = "manipctl.Decomposition/1"


def _ro(a) -> np.ndarray:
    arr = np.array(a, dtype=float)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class Interval:
    """Element-wise interval [lo, hi] of an array of coefficients."""

    lo: np.ndarray
    hi: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "lo", _ro(self.lo))
        object.__setattr__(self, "hi", _ro(self.hi))

    @property
    def mid(self) -> np.ndarray:
        return 0.5 * (self.lo + self.hi)

    @property
    def half(self) -> np.ndarray:
        """Half-width (r, s of methods §3.2)."""
        return 0.5 * (self.hi - self.lo)

    @property
    def abs_max(self) -> np.ndarray:
        return np.maximum(np.abs(self.lo), np.abs(self.hi))

    def contains(self, values: np.ndarray) -> np.ndarray:
        """Boolean array: lo <= values <= hi (values broadcast against the interval)."""
        return (values >= self.lo) & (values <= self.hi)

    def to_dict(self) -> dict:
        """Summary for reports: ``min`` / ``max`` as nested lists (see :meth:`to_data` for the lossless form)."""
        return {"min": self.lo.tolist(), "max": self.hi.tolist()}

    def to_data(self) -> dict:
        """Lossless JSON data (:mod:`manipctl.serialization`): ``lo`` and ``hi``."""
        return {"lo": ser.encode(self.lo), "hi": ser.encode(self.hi)}

    @classmethod
    def from_data(cls, data: dict) -> "Interval":
        """Rebuild from :meth:`to_data`."""
        return cls(ser.decode(data["lo"]), ser.decode(data["hi"]))


@dataclass(frozen=True)
class SubsystemConstants:
    """Normalised bounding constants of every subsystem for one bounding mode (methods §3.3-§3.4).

    The lumped uncertainty of subsystem i, relative to the nominal pair (abar_i, bbar_i), is::

        e_i = delta_i (u_i + w_i . x_i) + h_i . x_i + sum_j g_ij . x_j + sum_j beta_ij u_j
              + gamma_i / bbar_i - u_ff_i,        u_ff_i = (qddd_di - abar_i . x_di) / bbar_i

    with |delta_i| <= delta_bar_i, |h_i[k]| <= h[i, k], |g_ij[k]| <= g[i, j, k], |beta_ij| <= beta[i, j],
    |gamma_i / bbar_i| <= gamma[i]. ``w_i`` is 0 in element mode and rbar_i in ratio mode.

    Attributes
    ----------
    mode : str
    a_nominal : (N, 3)   nominal row abar_i
    b_nominal : (N,)     bbar_i
    delta_bar : (N,)     < 1
    w : (N, 3)
    h : (N, 3)           component bounds of the self uncertainty
    g : (N, N, 3)        component bounds of the interconnections (zero diagonal)
    beta : (N, N)        input-coupling bounds (zero diagonal)
    gamma : (N,)         gravity bound divided by bbar_i
    """

    mode: str
    a_nominal: np.ndarray
    b_nominal: np.ndarray
    delta_bar: np.ndarray
    w: np.ndarray
    h: np.ndarray
    g: np.ndarray
    beta: np.ndarray
    gamma: np.ndarray

    def __post_init__(self):
        for name in ("a_nominal", "b_nominal", "delta_bar", "w", "h", "g", "beta", "gamma"):
            object.__setattr__(self, name, _ro(getattr(self, name)))

    @property
    def n(self) -> int:
        return self.b_nominal.size

    def to_data(self) -> dict:
        """Lossless JSON data (:mod:`manipctl.serialization`): ``mode`` and every array."""
        return {f.name: ser.encode(getattr(self, f.name)) for f in fields(self)}

    @classmethod
    def from_data(cls, data: dict) -> "SubsystemConstants":
        """Rebuild from :meth:`to_data`."""
        return cls(**{f.name: ser.decode(data[f.name]) for f in fields(cls)})

    @property
    def A_nominal(self) -> np.ndarray:
        """Nominal companion matrices, (N, 3, 3)."""
        A = np.zeros((self.n, 3, 3))
        A[:, 0, 1] = A[:, 1, 2] = 1.0
        A[:, 2, :] = self.a_nominal
        return A

    @property
    def h_hat(self) -> np.ndarray:
        """hhat_i = ||h_i|| of methods §3.4 (Euclidean norm of the component bounds), (N,)."""
        return np.linalg.norm(self.h, axis=1)

    @property
    def g_hat(self) -> np.ndarray:
        """ghat_ij = ||g_ij|| of methods §3.4, (N, N)."""
        return np.linalg.norm(self.g, axis=2)


@dataclass(frozen=True)
class Decomposition:
    """Bounds of every subsystem coefficient over Omega x Xi (frozen). See the module docstring.

    Attributes (intervals; arrays indexed [i], [i, k], [i, j] or [i, j, k], 0-based)
    ----------
    a : Interval (N, 3)            a^i_3k
    a_inter : Interval (N, N, 3)   a^ij_3k (zero diagonal)
    b : Interval (N,)              b^i (all > 0)
    b_inter : Interval (N, N)      b^ij (zero diagonal)
    gamma : Interval (N,)          gamma_i
    ratio_a : Interval (N, 3)      a^i_3k / b^i
    ratio_b : Interval (N, N)      b^ij / b^i
    ratio_gamma : Interval (N,)    gamma_i / b^i
    h_ratio : Interval (N, 3)      (a^i_3k - abar_ik - (b^i - bbar_i) rbar_ik) / bbar_i, rbar = ratio_a.mid
    matching_residual : float      max |rows 1-2 of model B minus the integrator chain| (0: matched)
    model_a_unmatched : float      max |config-dependent part of model A's qd rows| (> 0: A is unmatched)
    """

    robot_name: str
    n: int
    region: OperatingRegion
    gravity_form: str
    a: Interval
    a_inter: Interval
    b: Interval
    b_inter: Interval
    gamma: Interval
    ratio_a: Interval
    ratio_b: Interval
    ratio_gamma: Interval
    h_ratio: Interval
    matching_residual: float
    model_a_unmatched: float
    n_samples: int
    inflation: float
    seed: int
    polished: bool
    notes: tuple[str, ...] = field(default=())
    joint_names: tuple[str, ...] = field(default=())
    # the raw samples (kept for the centralized design's matrix bounds; not part of equality or repr)
    samples_z: np.ndarray | None = field(default=None, compare=False, repr=False)
    samples_A3: np.ndarray | None = field(default=None, compare=False, repr=False)
    samples_B: np.ndarray | None = field(default=None, compare=False, repr=False)
    samples_gamma: np.ndarray | None = field(default=None, compare=False, repr=False)
    # how the intervals were obtained: "sampled" (an estimate, decompose) or "interval" (a proof,
    # manipctl.decomposition.interval.decompose_interval, with its Enclosure kept for certificates)
    bounds_method: str = "sampled"
    rigorous: bool = False
    enclosure: object | None = field(default=None, compare=False, repr=False)

    def constants(self, mode: str = "element") -> SubsystemConstants:
        """The normalised constants of methods §3.4 for bounding ``mode`` ('element' or 'ratio')."""
        if mode not in BOUNDS_MODES:
            raise ConfigError(f"bounds: must be one of {BOUNDS_MODES} (got {mode!r})")
        n = self.n
        bbar = self.b.mid
        delta_bar = self.b.half / bbar
        off = ~np.eye(n, dtype=bool)
        g = self.a_inter.abs_max / bbar[:, None, None] * off[:, :, None]
        beta = self.b_inter.abs_max / bbar[:, None] * off
        gamma = self.gamma.abs_max / bbar
        if mode == "element":
            a_nom = self.a.mid
            w = np.zeros((n, 3))
            h = self.a.half / bbar[:, None]
        else:
            a_nom = self.a.mid
            w = self.ratio_a.mid
            h = self.h_ratio.abs_max
        return SubsystemConstants(mode=mode, a_nominal=a_nom, b_nominal=bbar, delta_bar=delta_bar, w=w, h=h,
                                  g=g, beta=beta, gamma=gamma)

    # -- lossless form --------------------------------------------------------------------------
    def to_data(self) -> dict:
        """Lossless JSON data of every field (:mod:`manipctl.serialization`), the raw samples included.

        ``{"format": DECOMPOSITION_FORMAT, "fields": {name: data}, "types": {name: kind}}`` with kind
        ``interval`` (:meth:`Interval.to_data`), ``region`` (the box arrays, payload and origin),
        ``tuple``, ``value`` (numbers, strings, arrays, None) or ``object:<module>:<class>`` (a value
        with ``to_dict`` / ``from_dict``, e.g. an enclosure). The samples ``samples_*`` (arrays of
        thousands of rows) are stored as base64 bytes; :meth:`from_data` rebuilds an equal
        decomposition whose arrays are the same bits, so every design rebuilds from it (the centralized
        one reads the samples).
        """
        data, types = {}, {}
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, Interval):
                data[f.name], types[f.name] = v.to_data(), "interval"
            elif isinstance(v, OperatingRegion):
                data[f.name], types[f.name] = {"q": ser.encode(v.q), "qd": ser.encode(v.qd), "qdd": ser.encode(v.qdd),
                                               "payload": ser.encode(list(v.payload)), "origin": v.origin}, "region"
            elif isinstance(v, tuple):
                data[f.name], types[f.name] = ser.encode(v), "tuple"
            elif v is None or isinstance(v, (str, bool, int, float, np.generic, np.ndarray)):
                data[f.name], types[f.name] = ser.encode(v), "value"
            elif hasattr(v, "to_dict") and hasattr(type(v), "from_dict"):
                cls = type(v)
                data[f.name], types[f.name] = ser.encode(v.to_dict()), f"object:{cls.__module__}:{cls.__qualname__}"
            else:
                raise TypeError(f"Decomposition.to_data: field {f.name!r} holds a {type(v).__name__}")
        return {"format": DECOMPOSITION_FORMAT, "fields": data, "types": types}

    @classmethod
    def from_data(cls, data: dict) -> "Decomposition":
        """Rebuild a decomposition from :meth:`to_data` (e.g. read from ``decomposition.json``).

        Raises
        ------
        ConfigError
            If ``data`` is not decomposition data of this format.
        """
        if not isinstance(data, dict) or data.get("format") != DECOMPOSITION_FORMAT:
            got = data.get("format") if isinstance(data, dict) else type(data).__name__
            raise ConfigError(f"decomposition data: format must be {DECOMPOSITION_FORMAT!r} (got {got!r})")
        known = {f.name for f in fields(cls)}
        kw = {}
        try:
            for name, kind in data["types"].items():
                if name not in known:
                    raise ConfigError(f"decomposition data: unknown field {name!r}")
                v = data["fields"][name]
                if kind == "interval":
                    kw[name] = Interval.from_data(v)
                elif kind == "region":
                    kw[name] = OperatingRegion(q=ser.decode(v["q"]), qd=ser.decode(v["qd"]), qdd=ser.decode(v["qdd"]),
                                               payload=tuple(ser.decode(v["payload"])), origin=v["origin"])
                elif kind == "tuple":
                    kw[name] = tuple(ser.decode(v))
                elif kind == "value":
                    val = ser.decode(v)
                    if isinstance(val, np.ndarray):
                        val.setflags(write=False)
                    kw[name] = val
                elif kind.startswith("object:manipctl."):
                    _, module, qualname = kind.split(":")
                    kw[name] = getattr(importlib.import_module(module), qualname).from_dict(ser.decode(v))
                else:
                    raise ConfigError(f"decomposition data: field {name!r} has an unknown kind {kind!r}")
            return cls(**kw)
        except KeyError as exc:
            raise ConfigError(f"decomposition data: missing field {exc.args[0]!r}") from None
        except (TypeError, ValueError) as exc:
            if isinstance(exc, ConfigError):
                raise
            raise ConfigError(f"decomposition data: invalid content ({type(exc).__name__}: {exc})") from None

    def content_hash(self) -> str:
        """SHA-256 (hex) of the canonical JSON of :meth:`to_data`, computed once per (frozen) object."""
        return ser.cached_content_hash(self)

    def to_dict(self) -> dict:
        """JSON-serialisable summary (bounds tables, both modes' constants); see :meth:`to_data` for the
        lossless form."""
        out = {
            "robot": self.robot_name, "n": self.n, "region": self.region.describe(),
            "gravity_form": self.gravity_form, "n_samples": self.n_samples, "inflation": self.inflation,
            "seed": self.seed, "polished": self.polished,
            "a": self.a.to_dict(), "a_inter": self.a_inter.to_dict(), "b": self.b.to_dict(),
            "b_inter": self.b_inter.to_dict(), "gamma": self.gamma.to_dict(),
            "ratio_a": self.ratio_a.to_dict(), "ratio_b": self.ratio_b.to_dict(),
            "ratio_gamma": self.ratio_gamma.to_dict(), "h_ratio": self.h_ratio.to_dict(),
            "matching_residual": self.matching_residual, "model_a_unmatched": self.model_a_unmatched,
            "notes": list(self.notes),
            "bounds_method": self.bounds_method, "rigorous": self.rigorous,
            "bounds_label": "proven" if self.rigorous else "estimate",
        }
        for mode in BOUNDS_MODES:
            c = self.constants(mode)
            out[f"constants_{mode}"] = {
                "a_nominal": c.a_nominal.tolist(), "b_nominal": c.b_nominal.tolist(),
                "delta_bar": c.delta_bar.tolist(), "h_hat": c.h_hat.tolist(), "g_hat": c.g_hat.tolist(),
                "beta_hat": c.beta.tolist(), "gamma_hat": c.gamma.tolist(),
            }
        return out


# -------------------------------------------------------------------------------------------------
def coefficients_at(model: IntegratedModel, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Subsystem coefficients at one point ``z = (q, qd, qdd, payload)`` of the region.

    Returns ``A3`` (N, N, 3) with ``A3[i, j, k] = (Psi_k)_ij``, ``Bth`` (N, N) = H^{-1} K_u and
    ``gam`` (N,) = gamma.
    """
    n = model.n
    q, qd, qdd, m = z[:n], z[n:2 * n], z[2 * n:3 * n], float(z[3 * n])
    mb = model.matrices_b(model.stack_state(q, qd, qdd), m)
    A3 = np.stack([mb.Psi0, mb.Psi1, mb.Psi2], axis=2)
    return A3, mb.B_theta, mb.gamma


def _flat(model, Z, rbar=None, bbar=None, abar=None) -> np.ndarray:
    """All coefficients at the points Z (S, 3N+1) as rows (the order of :func:`_split`)."""
    Z = np.atleast_2d(Z)
    if model.gravity_form == "additive":
        A3, B, g = coefficients_batch(model, Z)
    else:
        out = [coefficients_at(model, z) for z in Z]
        A3, B, g = (np.array([o[k] for o in out]) for k in range(3))
    S = Z.shape[0]
    bd = np.einsum("sii->si", B)
    parts = [A3.reshape(S, -1), B.reshape(S, -1), g, (A3 / bd[:, :, None, None]).reshape(S, -1),
             (B / bd[:, :, None]).reshape(S, -1), g / bd]
    if rbar is not None:
        idx = np.arange(model.n)
        Aii = A3[:, idx, idx, :]
        parts.append(((Aii - abar - (bd - bbar)[:, :, None] * rbar) / bbar[:, None]).reshape(S, -1))
    return np.hstack(parts)


def _split(n: int, v: np.ndarray) -> dict[str, np.ndarray]:
    sizes = [("A3", (n, n, 3)), ("B", (n, n)), ("g", (n,)), ("RA", (n, n, 3)), ("RB", (n, n)), ("RG", (n,)),
             ("H", (n, 3))]
    out, off = {}, 0
    for name, shape in sizes:
        size = int(np.prod(shape))
        if off + size > v.shape[-1]:
            break
        out[name] = v[..., off:off + size].reshape(v.shape[:-1] + shape)
        off += size
    return out


def _openblas_thread_setters() -> list:
    """``openblas_set_num_threads_local`` of every OpenBLAS loaded in this process (numpy's and scipy's
    wheels each bundle one; OpenBLAS >= 0.3.27), or none where they cannot be found (not Linux, another BLAS)."""
    try:
        maps = Path("/proc/self/maps").read_text()
    except OSError:
        return []
    paths = sorted({parts[5] for parts in (line.split(maxsplit=5) for line in maps.splitlines())
                    if len(parts) == 6 and "openblas" in parts[5].lower() and ".so" in parts[5]})
    setters = []
    for path in paths:
        try:
            fn = ctypes.CDLL(path).openblas_set_num_threads_local
        except (OSError, AttributeError):
            continue
        fn.argtypes, fn.restype = [ctypes.c_int], ctypes.c_int
        setters.append(fn)
    return setters


@contextlib.contextmanager
def single_thread_blas(setters: list | None = None):
    """Run the body with one BLAS thread *in the calling thread* (other threads keep their setting).

    ``setters`` are those of :func:`_openblas_thread_setters`, found anew when not given.

    scipy's L-BFGS-B (1.15+) calls LAPACK on its small limited-memory matrices for every iterate; OpenBLAS
    hands those to its thread pool, and on a loaded 2-core machine the hand-over costs about 20 x the work
    (17.7 ms against 0.4 ms per L-BFGS-B call in 22 variables, measured). The arithmetic is the same: OpenBLAS
    splits none of these small problems, so the iterates are the same bits.
    """
    setters = _openblas_thread_setters() if setters is None else setters
    previous = [fn(1) for fn in setters]
    try:
        yield
    finally:
        for fn, n in zip(setters, previous):
            fn(n)


#: Which coordinates of z = (q, qd, qdd, payload) each coefficient of model B depends on, in the additive
#: gravity form (the coefficients of :func:`coefficients_batch`; docs/decomposition.md, methods §3.1):
#: Psi_1 on all of them; Psi_2 = -H^-1 (B_r + R_L J_r + R_L M + Mdot + D V(qd)) not on qdd; B_theta = H^-1 K_u
#: and gamma = -H^-1 R_L G on q and the payload only; Psi_0 = 0.
_DEPENDS = {"all": (True, True, True), "no_qdd": (True, True, False), "q_only": (True, False, False)}


def _column_kinds(n: int) -> list[tuple[str, tuple, str]]:
    """Per column of :func:`_flat` (with the ratio residual H): (part, index, dependency class of _DEPENDS)."""
    k_class = ("q_only", "all", "no_qdd")  # Psi_0 (zero in the additive form), Psi_1, Psi_2
    out = []
    for part, shape in (("A3", (n, n, 3)), ("B", (n, n)), ("g", (n,)), ("RA", (n, n, 3)), ("RB", (n, n)),
                        ("RG", (n,)), ("H", (n, 3))):
        for index in np.ndindex(*shape):
            cls = k_class[index[-1]] if part in ("A3", "RA", "H") else "q_only"
            out.append((part, index, cls))
    return out


def _column(part: str, index: tuple, A3, B, g, rbar, bbar, abar) -> np.ndarray:
    """Column ``(part, index)`` of :func:`_flat` from the coefficients at the same points: the same operations
    on the same numbers (element-wise), hence the same bits, without forming the other columns."""
    if part == "A3":
        return A3[(slice(None),) + index]
    if part == "B":
        return B[(slice(None),) + index]
    if part == "g":
        return g[:, index[0]]
    i = index[0]
    bd = B[:, i, i]
    if part == "RA":
        return A3[(slice(None),) + index] / bd
    if part == "RB":
        return B[(slice(None),) + index] / bd
    if part == "RG":
        return g[:, i] / bd
    k = index[1]
    return (A3[:, i, i, k] - abar[i, k] - (bd - bbar[i]) * rbar[i, k]) / bbar[i]


def _polish(model, region, values, samples, rbar=None, bbar=None, abar=None, idx=None, maxiter=40, reduced=True):
    """Refine min and max of each selected coefficient by L-BFGS-B from the best sample.

    The gradient is a forward difference whose points are evaluated in one compiled batch. In the additive
    gravity form only the coordinates a coefficient depends on are perturbed (:data:`_DEPENDS`: 2N + 1 of
    the 3N + 1 for Psi_2, N + 1 for B_theta and gamma; fixed coordinates never) and only its column is formed:
    along the others the forward difference is exactly 0 (the perturbed point gives the same bits), so the
    iterates are the same bits as with every coordinate perturbed (``reduced=False``, the reference the tests
    hold it to), at up to 2.5 x fewer model evaluations.
    The optimisations are independent: they run on threads (:func:`manipctl._jit.threads.for_each`; the batch
    kernel releases the GIL), each with one BLAS thread, and every extreme is the same bits in any order.
    """
    from scipy.optimize import minimize  # here, not on import: unpickling a design (campaign workers) needs no scipy

    lo_box, hi_box = region.lower, region.upper
    span = np.where(hi_box > lo_box, hi_box - lo_box, 1.0)
    fixed = hi_box <= lo_box
    d = lo_box.size
    n = model.n
    step = 1e-7
    vmin = values.min(axis=0).copy()
    vmax = values.max(axis=0).copy()
    # structurally zero columns (e.g. a^i_31 in the additive form) have nothing to refine
    tasks = [(int(e), sign) for e in idx if not np.all(values[:, e] == 0.0) for sign in (+1.0, -1.0)]
    found = np.full(len(tasks), np.nan)
    setters = _openblas_thread_setters()
    compiled = model.gravity_form == "additive" and reduced
    kinds = _column_kinds(n) if compiled else None
    coord = np.repeat(np.arange(4), [n, n, n, 1])  # 0 q, 1 qd, 2 qdd, 3 payload

    def run(t: int) -> None:
        e, sign = tasks[t]
        col = values[:, e]
        k = int(np.argmin(sign * col))
        x0 = (samples[k] - lo_box) / span
        if compiled:
            part, index, cls = kinds[e]
            q_, qd_, qdd_ = _DEPENDS[cls]
            keep = np.array([q_, qd_, qdd_, True])[coord]
        else:
            keep = np.ones(d, dtype=bool)
        moved = np.flatnonzero(keep & ~fixed)  # the coordinates whose difference is formed
        eye = np.eye(d)[moved]

        def fg(x):
            xs = np.vstack([x, x + step * eye])
            xs = np.minimum(xs, 1.0 + step)
            Zs = lo_box + np.where(fixed, 0.0, xs) * span
            if compiled:
                v = sign * _column(part, index, *coefficients_batch(model, Zs), rbar, bbar, abar)
            else:
                v = sign * _flat(model, Zs, rbar, bbar, abar)[:, e]
            grad = np.zeros(d)
            grad[moved] = (v[1:] - v[0]) / step
            return v[0], grad

        with single_thread_blas(setters):
            res = minimize(fg, x0, jac=True, method="L-BFGS-B", bounds=[(0.0, 1.0)] * d,
                           options={"maxiter": maxiter})
        found[t] = res.fun

    for_each(run, len(tasks))
    for (e, sign), fun in zip(tasks, found):
        if np.isfinite(fun):
            if sign > 0:
                vmin[e] = min(vmin[e], fun)
            else:
                vmax[e] = max(vmax[e], -fun)
    return vmin, vmax


def decompose(model: IntegratedModel, region: OperatingRegion, *, samples: int = 20000, inflation: float = 0.05,
              seed: int = 0, polish: bool = True, trajectory=None) -> Decomposition:
    """Bound every subsystem coefficient over ``region`` (see the module docstring).

    Parameters
    ----------
    model : IntegratedModel
    region : OperatingRegion
    samples : int
        Number of uniform random points (>= 100); corners and trajectory points come on top.
    inflation : float
        Fraction of each interval's width added on each side (>= 0).
    seed : int
        Seed of the sampling (the result is deterministic for a given seed).
    polish : bool
        Refine each extreme by a local bounded optimisation.
    trajectory : Trajectory, optional
        Desired trajectory whose states are added to the samples at both payload ends.

    Raises
    ------
    DesignError
        If some b_i^min <= 0 (input gain not sign-definite: no design is possible).
    """
    if samples < 100:
        raise ConfigError(f"decompose: samples must be >= 100 (got {samples})")
    if not (0.0 <= inflation <= 1.0):
        raise ConfigError(f"decompose: inflation must be in [0, 1] (got {inflation})")
    if region.n != model.n:
        raise ConfigError(f"decompose: region has {region.n} joints, model has {model.n}")
    n = model.n
    rng = np.random.default_rng(seed)
    pts = [region.sample(rng, samples), region.corners(rng)]
    if trajectory is not None:
        s = trajectory.evaluate(np.linspace(0.0, trajectory.duration, 201))
        for m in region.payload:
            pts.append(np.column_stack([s.q, s.qd, s.qdd, np.full(len(s.t), m)]))
    Z = np.vstack(pts)
    V = _flat(model, Z)
    parts = _split(n, V)
    bd = np.einsum("sii->si", parts["B"])
    if np.any(bd <= 0):
        i = int(np.argwhere(bd <= 0)[0, 1])
        raise DesignError(f"decompose: b_{i + 1} = (H^-1 K_u)_ii <= 0 at a sampled point: the input gain "
                          f"of joint {model.robot.joint_names[i]!r} is not sign-definite; no design exists")
    notes = []
    idx_all = np.arange(V.shape[1])
    if polish:
        vmin, vmax = _polish(model, region, V, Z, idx=idx_all)
    else:
        vmin, vmax = V.min(axis=0), V.max(axis=0)

    def interval(lo, hi):
        w = hi - lo
        return lo - inflation * w, hi + inflation * w

    lo_all, hi_all = interval(vmin, vmax)
    lo, hi = _split(n, lo_all), _split(n, hi_all)
    if np.any(lo["B"].diagonal() <= 0):
        raise DesignError("decompose: after inflation some b_i^min <= 0; the input gain is too uncertain "
                          f"(b_min = {lo['B'].diagonal().tolist()})")
    ii = np.arange(n)
    off = ~np.eye(n, dtype=bool)
    a = Interval(lo["A3"][ii, ii, :], hi["A3"][ii, ii, :])
    a_inter = Interval(lo["A3"] * off[:, :, None], hi["A3"] * off[:, :, None])
    b = Interval(lo["B"].diagonal(), hi["B"].diagonal())
    b_inter = Interval(lo["B"] * off, hi["B"] * off)
    gamma = Interval(lo["g"], hi["g"])
    ratio_a = Interval(lo["RA"][ii, ii, :], hi["RA"][ii, ii, :])
    ratio_b = Interval(lo["RB"] * off, hi["RB"] * off)
    ratio_gamma = Interval(lo["RG"], hi["RG"])
    # correlated self residual of the ratio mode, with rbar fixed from the ratio bounds
    rbar, bbar, abar = ratio_a.mid, b.mid, a.mid
    bdiag = np.einsum("sii->si", parts["B"])
    hvals = ((parts["A3"][:, ii, ii, :] - abar - (bdiag - bbar)[:, :, None] * rbar) / bbar[:, None]).reshape(len(Z), -1)
    if polish:
        full = np.hstack([V, hvals])
        start = V.shape[1]
        hmin, hmax = _polish(model, region, full, Z, rbar=rbar, bbar=bbar, abar=abar,
                             idx=np.arange(start, start + 3 * n))
        hmin, hmax = hmin[start:], hmax[start:]
    else:
        hmin, hmax = hvals.min(axis=0), hvals.max(axis=0)
    hlo, hhi = interval(hmin, hmax)
    h_ratio = Interval(hlo.reshape(n, 3), hhi.reshape(n, 3))
    # matching: rows 1-2 of model B are exact integrator chains (methods §3.3); model A is not matched
    match_res, a_unmatched = _matching(model, Z[: min(200, len(Z))])
    if model.gravity_form == "factored":
        notes.append("gravity in the factored form G = Gbar q (a^i_31 carries gravity)")
    return Decomposition(robot_name=model.robot.name, n=n, region=region, gravity_form=model.gravity_form,
                         a=a, a_inter=a_inter, b=b, b_inter=b_inter, gamma=gamma, ratio_a=ratio_a,
                         ratio_b=ratio_b, ratio_gamma=ratio_gamma, h_ratio=h_ratio,
                         matching_residual=match_res, model_a_unmatched=a_unmatched, n_samples=len(Z),
                         inflation=inflation, seed=seed, polished=polish, notes=tuple(notes),
                         joint_names=tuple(model.robot.joint_names),
                         samples_z=_ro(Z), samples_A3=_ro(parts["A3"]), samples_B=_ro(parts["B"]),
                         samples_gamma=_ro(parts["g"]))


def _matching(model: IntegratedModel, Z: np.ndarray) -> tuple[float, float]:
    n = model.n
    chain = np.zeros((3 * n, 3 * n))
    for i in range(n):
        chain[3 * i, 3 * i + 1] = chain[3 * i + 1, 3 * i + 2] = 1.0
    rows12 = np.array([r for i in range(n) for r in (3 * i, 3 * i + 1)])
    res, unmatched = 0.0, 0.0
    for z in Z:
        q, qd, qdd, m = z[:n], z[n:2 * n], z[2 * n:3 * n], float(z[3 * n])
        mb = model.matrices_b(model.stack_state(q, qd, qdd), m)
        res = max(res, float(np.abs(mb.A[rows12] - chain[rows12]).max()), float(np.abs(mb.B[rows12]).max()),
                  float(np.abs(mb.c[rows12]).max()))
        ia = model.current_from_acceleration(q, qd, qdd, m)
        ma = model.matrices_a(model.stack_state(q, qd, ia), m)
        # in model A the configuration-dependent terms sit in the qd rows, where u does not enter
        vel_rows = np.arange(1, 3 * n, 3)
        unmatched = max(unmatched, float(np.abs(ma.A[vel_rows]).max()), float(np.abs(ma.c[vel_rows]).max()))
    return res, unmatched
