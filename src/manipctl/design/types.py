"""Frozen results of a design: per-joint data, the certificate, and the design itself."""

from __future__ import annotations

import pickle
import threading
import weakref
from dataclasses import dataclass, field

import numpy as np

from manipctl.design.options import DesignOptions
from manipctl.design.runtime import KIND_NAMES, ControllerArrays
from manipctl.trajectory import Trajectory

__all__ = ["SubsystemDesign", "Certificate", "ControllerDesign"]

#: Memo of :meth:`ControllerDesign.to_dict`: id(design) -> (weak reference, key, pickled description);
#: entries of designs that are gone are dropped when a new one is stored (at most _TO_DICT_ENTRIES).
_TO_DICT_CACHE: dict[int, tuple] = {}
_TO_DICT_LOCK = threading.Lock()
_TO_DICT_ENTRIES = 256


def _ro(a):
    if a is None:
        return None
    arr = np.array(a, dtype=float)
    arr.setflags(write=False)
    return arr


def _jsonable(v):
    if isinstance(v, np.ndarray):
        if v.ndim and (v.dtype.kind in "iub" or (v.dtype.kind == "f" and np.isfinite(v).all())):
            return v.tolist()  # plain ints / bools / finite floats: what the element-wise path gives
        return [_jsonable(x) for x in v.tolist()] if v.ndim else _jsonable(float(v))
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (np.floating, float)):
        f = float(v)
        return f if np.isfinite(f) else (None if np.isnan(f) else ("inf" if f > 0 else "-inf"))
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    return v


@dataclass(frozen=True)
class SubsystemDesign:
    """Design data of joint i (0-based ``index``).

    ``P`` solves ``A_cl^T P + P A_cl = -Q`` in original units; ``P_scaled``/``Q_scaled`` are the same
    pair in the error coordinates xi = S x~ (S = diag(1, 1/omega_c, 1/omega_c^2); identity if unscaled).
    ``PB_norm`` = ||P_scaled B_scaled||; ``K_norm_scaled`` = ||K S^{-1}||; ``rho1`` the gain of rho on
    ||xi_i||; ``layer_gain`` g_i of the sampled boundary layer (0 if constant).
    """

    index: int
    name: str
    A_nominal: np.ndarray
    b_nominal: float
    b_min: float
    b_max: float
    K: np.ndarray
    closed_loop_poles: np.ndarray
    P: np.ndarray
    P_scaled: np.ndarray
    Q_scaled: np.ndarray
    lyapunov_residual: float
    eps: float
    q: float
    beta: float
    PB_norm: float
    K_norm_scaled: float
    rho1: float
    layer_gain: float
    worst_true_pole_real: float
    warnings: tuple[str, ...] = ()

    def __post_init__(self):
        for k in ("A_nominal", "K", "P", "P_scaled", "Q_scaled"):
            object.__setattr__(self, k, _ro(getattr(self, k)))
        object.__setattr__(self, "closed_loop_poles", np.array(self.closed_loop_poles, dtype=complex))

    def to_dict(self) -> dict:
        return _jsonable({
            "index": self.index, "name": self.name, "A_nominal": self.A_nominal, "b_nominal": self.b_nominal,
            "b_min": self.b_min, "b_max": self.b_max, "K": self.K,
            "closed_loop_poles": [[float(p.real), float(p.imag)] for p in self.closed_loop_poles],
            "P": self.P, "P_scaled": self.P_scaled, "Q_scaled": self.Q_scaled,
            "lyapunov_residual": self.lyapunov_residual, "eps": self.eps, "q": self.q, "beta": self.beta,
            "PB_norm": self.PB_norm, "K_norm_scaled": self.K_norm_scaled, "rho1": self.rho1,
            "layer_gain": self.layer_gain, "worst_true_pole_real": self.worst_true_pole_real,
            "warnings": list(self.warnings),
        })


@dataclass(frozen=True)
class Certificate:
    """Stability certificate of a design (an answer, never an error).

    ``test_matrix`` is W_L, W_G or W_H2 (None for laws without one); ``holds`` is True when the
    sufficient condition is met (W positive definite, every auxiliary condition satisfied), False when
    not, and None for the linear baseline (no robust certificate). ``eta`` is the ultimate-boundedness
    radius in the scaled error coordinates (it bounds every joint's position error, since S_11 = 1);
    ``eta_original`` bounds ||x~|| in original units. ``eps_effective`` are the boundary layers the radius
    used (sup over the certified ball when the layer is sampling-aware). ``effective_min_eig`` is
    lambda_min of the test matrix after the boundary-layer terms that grow with the error are moved into
    it (sampling-aware layer, Leitmann-81 surface); the radius needs it > 0.
    """

    name: str | None
    test_matrix: np.ndarray | None
    test_matrix_min_eig: float | None
    holds: bool | None
    eta: float | None
    eta_original: float | None
    R: float | None
    kappa: float | None
    eps_effective: np.ndarray | None
    effective_min_eig: float | None = None
    comparison_m_matrix: bool | None = None
    rho_system_ok: bool | None = None
    spectral_radius: float | None = None
    input_gain_kappa: float | None = None
    eta_subsystems: np.ndarray | None = None
    d_vector: np.ndarray | None = None
    notes: tuple[str, ...] = ()

    def __post_init__(self):
        for k in ("test_matrix", "eps_effective", "eta_subsystems", "d_vector"):
            object.__setattr__(self, k, _ro(getattr(self, k)))

    def to_dict(self) -> dict:
        return _jsonable({
            "name": self.name, "test_matrix": self.test_matrix, "test_matrix_min_eig": self.test_matrix_min_eig,
            "holds": self.holds, "eta": self.eta, "eta_original": self.eta_original, "R": self.R,
            "kappa": self.kappa, "eps_effective": self.eps_effective, "effective_min_eig": self.effective_min_eig,
            "comparison_m_matrix": self.comparison_m_matrix, "rho_system_ok": self.rho_system_ok,
            "spectral_radius": self.spectral_radius, "input_gain_kappa": self.input_gain_kappa,
            "eta_subsystems": self.eta_subsystems, "d_vector": self.d_vector, "notes": list(self.notes),
        })


@dataclass(frozen=True)
class ControllerDesign:
    """A frozen controller design with its certificate and its run-time data.

    ``schedule_fn(times, trajectory) -> dict`` (a pure function of the design's constants) gives the
    time-varying parts (feed-forward ``uff``, rho offsets ``r0``, coordinator offsets ``r0c``);
    :meth:`controller_arrays` packs everything for the compiled simulator.
    """

    controller: str
    options: DesignOptions
    robot_name: str
    joint_names: tuple[str, ...]
    bounds_mode: str
    subsystems: tuple[SubsystemDesign, ...]
    certificate: Certificate
    kind: int
    K_full: np.ndarray
    S_rows: np.ndarray
    sigma: np.ndarray
    G: np.ndarray
    eps: np.ndarray
    layer_gain: np.ndarray
    Gc: np.ndarray | None
    Gx: np.ndarray | None
    Bu: np.ndarray | None
    eps_c: np.ndarray | None
    layer_gain_c: np.ndarray | None
    trajectory: object = field(repr=False, compare=False)
    schedule_fn: object = field(repr=False, compare=False)
    decomposition_summary: dict = field(default_factory=dict, repr=False, compare=False)
    extra: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self):
        for k in ("K_full", "S_rows", "sigma", "G", "eps", "layer_gain", "Gc", "Gx", "Bu", "eps_c",
                  "layer_gain_c"):
            object.__setattr__(self, k, _ro(getattr(self, k)))

    # -- the DesignLike protocol of the simulator -------------------------------------------------
    @property
    def name(self) -> str:
        return self.controller

    @property
    def n(self) -> int:
        return len(self.joint_names)

    @property
    def control_period_s(self) -> float:
        return self.options.control_period_s

    @property
    def coordinator_period_s(self) -> float | None:
        return self.options.coordinator_period

    def schedules(self, times: np.ndarray, trajectory=None) -> dict[str, np.ndarray]:
        """Time-varying terms at ``times`` (s) for ``trajectory`` (default: the design's)."""
        return self.schedule_fn(np.asarray(times, float), self.trajectory if trajectory is None else trajectory)

    def controller_arrays(self, sample_times: np.ndarray, coordinator_times: np.ndarray | None = None,
                          trajectory=None) -> ControllerArrays:
        """Pack the design for a run whose controller samples at ``sample_times`` (and coordinator at
        ``coordinator_times``)."""
        sch = self.schedules(sample_times, trajectory)
        r0c = None
        if coordinator_times is not None and len(coordinator_times) and self.kind in (2, 3):
            r0c = self.schedules(coordinator_times, trajectory)["r0c"]
        variant = 0 if self.options.surface == "cl81" else 1
        return ControllerArrays(
            kind=self.kind, K=self.K_full, S_rows=self.S_rows, sigma=self.sigma, G=self.G, r0=sch["r0"],
            uff=sch["uff"], eps=self.eps, layer_gain=self.layer_gain, variant=variant, Gc=self.Gc, r0c=r0c,
            Gx=self.Gx, Bu=self.Bu, eps_c=self.eps_c,
            coord_mode=1 if self.options.coordinator_sends == "rho" else 0, layer_gain_c=self.layer_gain_c)

    def to_dict(self) -> dict:
        """JSON-serialisable description (options, per-joint data, certificate).

        Every call returns a new dict (changing it changes nothing else). The description is memoised per
        design: everything it reads is frozen (read-only arrays, frozen parts, a :class:`Trajectory`)
        except the mappings ``decomposition_summary`` and ``extra``, whose content is part of the memo's
        key, so a changed mapping is described afresh.
        """
        key = self._to_dict_key()
        if key is not None:
            with _TO_DICT_LOCK:
                hit = _TO_DICT_CACHE.get(id(self))
            if hit is not None and hit[0]() is self and hit[1] == key:
                return pickle.loads(hit[2])
        d = self._describe()
        if key is not None:
            try:
                blob = pickle.dumps(d, protocol=pickle.HIGHEST_PROTOCOL)
            except Exception:  # noqa: BLE001 - an unpicklable extra: no memo
                return d
            with _TO_DICT_LOCK:
                for k in [k for k, v in _TO_DICT_CACHE.items() if v[0]() is None]:
                    del _TO_DICT_CACHE[k]
                while len(_TO_DICT_CACHE) >= _TO_DICT_ENTRIES:
                    del _TO_DICT_CACHE[next(iter(_TO_DICT_CACHE))]
                _TO_DICT_CACHE[id(self)] = (weakref.ref(self), key, blob)
        return d

    def _to_dict_key(self) -> bytes | None:
        """Memo key of :meth:`to_dict`: the content of the design's mutable mappings (None: no memo)."""
        if self.trajectory is not None and type(self.trajectory) is not Trajectory:
            return None
        try:
            return pickle.dumps((self.decomposition_summary, self.extra), protocol=pickle.HIGHEST_PROTOCOL)
        except Exception:  # noqa: BLE001 - unpicklable content: no memo
            return None

    def _describe(self) -> dict:
        c = self.certificate
        return _jsonable({
            "controller": self.controller, "kernel": KIND_NAMES.get(self.kind), "robot": self.robot_name,
            "bounds_mode": self.bounds_mode, "options": self.options.to_dict(),
            "subsystems": [s.to_dict() for s in self.subsystems],
            "test_matrix_name": c.name, "test_matrix": c.test_matrix, "test_matrix_min_eig": c.test_matrix_min_eig,
            "certificate_holds": c.holds, "eta": c.eta, "certificate": c.to_dict(),
            "rho_gain_matrix": self.G, "decomposition": self.decomposition_summary,
            "trajectory": getattr(self.trajectory, "describe", lambda: None)(),
            **self.extra,
        })
