"""Frozen results of a design: per-joint data, the certificate, and the design itself.

Two dict forms (docs/design.md, "Saving and reloading stages"):

* ``to_dict()`` of :class:`ControllerDesign` is the *description* (what ``manipctl design --json`` prints
  and run manifests hold: lists of floats, ``"inf"`` strings, no schedule); it cannot be loaded back;
* ``to_data()`` / ``from_data()`` is the *lossless* form (:mod:`manipctl.serialization`): every array and
  float, the options, the certificate, the trajectory and the schedule (:class:`DecentralizedSchedule`
  or :class:`CentralSchedule`, plain data) come back bit for bit, and ``content_hash()`` is its SHA-256.
"""

from __future__ import annotations

import pickle
import threading
from collections import OrderedDict
from dataclasses import dataclass, field, fields

import numpy as np

from manipctl import serialization as ser
from manipctl.design.options import DesignOptions
from manipctl.design.runtime import KIND_NAMES, ControllerArrays
from manipctl.errors import ConfigError
from manipctl.trajectory import Trajectory

__all__ = ["SubsystemDesign", "Certificate", "ControllerDesign", "DescriptionMemo", "schedule_from_data",
           "DESIGN_FORMAT"]

#: ``format`` tag of :meth:`ControllerDesign.to_data`.
DESIGN_FORMAT = "manipctl.ControllerDesign/1"


class DescriptionMemo:
    """Memo of :meth:`ControllerDesign.to_dict` (run manifests describe the same design on every run).

    Key: the design's :meth:`~ControllerDesign.content_hash` (its lossless content, not its identity) and
    the pickled content of its two mutable mappings ``decomposition_summary`` and ``extra`` (a changed
    mapping is described afresh). Value: the pickled description (every hit is a new dict). At most
    ``max_entries`` entries, least recently used dropped first.
    """

    def __init__(self, max_entries: int = 256):
        self.max_entries = int(max_entries)
        self._lock = threading.Lock()
        self._entries: OrderedDict[tuple, bytes] = OrderedDict()

    def get(self, key: tuple) -> dict | None:
        with self._lock:
            blob = self._entries.get(key)
            if blob is not None:
                self._entries.move_to_end(key)
        return None if blob is None else pickle.loads(blob)

    def put(self, key: tuple, description: dict) -> None:
        try:
            blob = pickle.dumps(description, protocol=pickle.HIGHEST_PROTOCOL)
        except Exception:  # noqa: BLE001 - an unpicklable extra: no memo
            return
        with self._lock:
            self._entries[key] = blob
            self._entries.move_to_end(key)
            while len(self._entries) > self.max_entries:
                self._entries.popitem(last=False)

    def clear(self) -> None:
        with self._lock:
            self._entries.clear()


_DESCRIPTIONS = DescriptionMemo()


def _ro(a):
    if a is None:
        return None
    arr = np.array(a, dtype=float)
    arr.setflags(write=False)
    return arr



def fields_to_data(obj, skip: tuple[str, ...] = ()) -> dict:
    """Lossless data of a frozen dataclass: every init field through :func:`manipctl.serialization.encode`."""
    return {f.name: ser.encode(getattr(obj, f.name)) for f in fields(obj) if f.init and f.name not in skip}


def fields_from_data(cls, data: dict, tuples: tuple[str, ...] = (), **given):
    """Inverse of :func:`fields_to_data`: decode every field of ``cls`` found in ``data``; the names in
    ``tuples`` become tuples (None stays None); ``given`` overrides (already rebuilt nested values)."""
    kw = {}
    for f in fields(cls):
        if not f.init or f.name in given or f.name not in data:
            continue
        v = ser.decode(data[f.name])
        if f.name in tuples and v is not None:
            v = tuple(v)
        kw[f.name] = v
    kw.update(given)
    return cls(**kw)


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
        return ser.plain({
            "index": self.index, "name": self.name, "A_nominal": self.A_nominal, "b_nominal": self.b_nominal,
            "b_min": self.b_min, "b_max": self.b_max, "K": self.K,
            "closed_loop_poles": [[float(p.real), float(p.imag)] for p in self.closed_loop_poles],
            "P": self.P, "P_scaled": self.P_scaled, "Q_scaled": self.Q_scaled,
            "lyapunov_residual": self.lyapunov_residual, "eps": self.eps, "q": self.q, "beta": self.beta,
            "PB_norm": self.PB_norm, "K_norm_scaled": self.K_norm_scaled, "rho1": self.rho1,
            "layer_gain": self.layer_gain, "worst_true_pole_real": self.worst_true_pole_real,
            "warnings": list(self.warnings),
        }, nonfinite="null", str_keys=False)

    def to_data(self) -> dict:
        """Lossless JSON data (:mod:`manipctl.serialization`); :meth:`from_data` rebuilds it bit for bit."""
        return fields_to_data(self)

    @classmethod
    def from_data(cls, data: dict) -> "SubsystemDesign":
        """Rebuild from :meth:`to_data`."""
        return fields_from_data(cls, data, tuples=("warnings",))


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
        return ser.plain({
            "name": self.name, "test_matrix": self.test_matrix, "test_matrix_min_eig": self.test_matrix_min_eig,
            "holds": self.holds, "eta": self.eta, "eta_original": self.eta_original, "R": self.R,
            "kappa": self.kappa, "eps_effective": self.eps_effective, "effective_min_eig": self.effective_min_eig,
            "comparison_m_matrix": self.comparison_m_matrix, "rho_system_ok": self.rho_system_ok,
            "spectral_radius": self.spectral_radius, "input_gain_kappa": self.input_gain_kappa,
            "eta_subsystems": self.eta_subsystems, "d_vector": self.d_vector, "notes": list(self.notes),
        }, nonfinite="null", str_keys=False)

    def to_data(self) -> dict:
        """Lossless JSON data (:mod:`manipctl.serialization`); :meth:`from_data` rebuilds it bit for bit."""
        return fields_to_data(self)

    @classmethod
    def from_data(cls, data: dict) -> "Certificate":
        """Rebuild from :meth:`to_data`."""
        return fields_from_data(cls, data, tuples=("notes",))


def schedule_from_data(data: dict):
    """The schedule of a design from its data: a tagged union on ``data["kind"]``.

    ``"decentralized"``: :class:`manipctl.design.common.DecentralizedSchedule` (linear, pd, local, global,
    hier1, hier2); ``"central"``: :class:`manipctl.design.centralized.CentralSchedule`; ``"model"``:
    :class:`manipctl.design.baselines.ModelSchedule` (pd-gravity, computed-torque).

    Raises
    ------
    ConfigError
        For an unknown kind.
    """
    kind = data.get("kind") if isinstance(data, dict) else None
    if kind == "decentralized":
        from manipctl.design.common import DecentralizedSchedule

        return DecentralizedSchedule.from_dict(data)
    if kind == "central":
        from manipctl.design.centralized import CentralSchedule

        return CentralSchedule.from_dict(data)
    if kind == "model":
        from manipctl.design.baselines import ModelSchedule

        return ModelSchedule.from_dict(data)
    raise ConfigError(f"design schedule: unknown kind {kind!r} (expected 'decentralized', 'central' or 'model')")


_ARRAY_FIELDS = ("K_full", "S_rows", "sigma", "G", "eps", "layer_gain", "Gc", "Gx", "Bu", "eps_c", "layer_gain_c")


@dataclass(frozen=True)
class ControllerDesign:
    """A frozen controller design with its certificate and its run-time data.

    ``schedule`` is plain data: a :class:`~manipctl.design.common.DecentralizedSchedule` or a
    :class:`~manipctl.design.centralized.CentralSchedule`, whose ``evaluate(times, trajectory)`` gives the
    time-varying parts (feed-forward ``uff``, rho offsets ``r0``, coordinator offsets ``r0c``) as a pure
    function of the design's constants; :meth:`schedules` calls it and :meth:`controller_arrays` packs
    everything for the compiled simulator.

    ``to_dict()`` is the description (reports, ``design --json``, run manifests); ``to_data()`` /
    ``from_data()`` the lossless form and ``content_hash()`` its SHA-256 (module docstring). The mappings
    ``decomposition_summary`` and ``extra`` are descriptive; the content hash is computed once per object
    (the design is frozen), so change them before the first ``content_hash()`` if at all.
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
    schedule: object = field(repr=False, compare=False)
    decomposition_summary: dict = field(default_factory=dict, repr=False, compare=False)
    extra: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self):
        for k in _ARRAY_FIELDS:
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
        return self.schedule.evaluate(np.asarray(times, float), self.trajectory if trajectory is None else trajectory)

    def controller_arrays(self, sample_times: np.ndarray, coordinator_times: np.ndarray | None = None,
                          trajectory=None) -> ControllerArrays:
        """Pack the design for a run whose controller samples at ``sample_times`` (and coordinator at
        ``coordinator_times``)."""
        sch = self.schedules(sample_times, trajectory)
        r0c = None
        if coordinator_times is not None and len(coordinator_times) and self.kind in (2, 3):
            r0c = self.schedules(coordinator_times, trajectory)["r0c"]
        variant = 0 if self.options.surface == "cl81" else 1
        model = self.schedule.model_arrays() if hasattr(self.schedule, "model_arrays") else {}
        if "m_xd" in sch:
            model["m_xd"] = sch["m_xd"]
        return ControllerArrays(**model,
            kind=self.kind, K=self.K_full, S_rows=self.S_rows, sigma=self.sigma, G=self.G, r0=sch["r0"],
            uff=sch["uff"], eps=self.eps, layer_gain=self.layer_gain, variant=variant, Gc=self.Gc, r0c=r0c,
            Gx=self.Gx, Bu=self.Bu, eps_c=self.eps_c,
            coord_mode=1 if self.options.coordinator_sends == "rho" else 0, layer_gain_c=self.layer_gain_c)

    # -- lossless form ----------------------------------------------------------------------------
    def to_data(self) -> dict:
        """Lossless JSON data of the design (:mod:`manipctl.serialization`).

        Holds every field: options, per-joint data, certificate, the run-time arrays, the trajectory
        (:meth:`manipctl.trajectory.Trajectory.to_dict`), the schedule (its ``to_dict``, tagged by
        ``kind``) and the two descriptive mappings. :meth:`from_data` rebuilds an equal design whose
        schedules and controller arrays are the same bits.

        Raises
        ------
        TypeError
            If the trajectory is not a :class:`~manipctl.trajectory.Trajectory` or the schedule has no
            ``to_dict`` (a design assembled by hand from other objects).
        """
        if not isinstance(self.trajectory, Trajectory):
            raise TypeError(f"ControllerDesign.to_data: the trajectory is a {type(self.trajectory).__name__}, "
                            "not a manipctl Trajectory")
        if not hasattr(self.schedule, "to_dict"):
            raise TypeError(f"ControllerDesign.to_data: the schedule ({type(self.schedule).__name__}) is not "
                            "a design schedule")
        out = {"format": DESIGN_FORMAT, "controller": self.controller, "options": ser.encode(self.options.to_dict()),
               "robot_name": self.robot_name, "joint_names": list(self.joint_names), "bounds_mode": self.bounds_mode,
               "subsystems": [s.to_data() for s in self.subsystems], "certificate": self.certificate.to_data(),
               "kind": int(self.kind)}
        for k in _ARRAY_FIELDS:
            out[k] = ser.encode(getattr(self, k))
        out["trajectory"] = self.trajectory.to_dict()
        out["schedule"] = self.schedule.to_dict()
        out["decomposition_summary"] = ser.encode(self.decomposition_summary)
        out["extra"] = ser.encode(self.extra)
        return out

    @classmethod
    def from_data(cls, data: dict) -> "ControllerDesign":
        """Rebuild a design from :meth:`to_data` (e.g. read back from ``design.json``).

        Raises
        ------
        ConfigError
            If ``data`` is not design data of this format (one line naming what is wrong).
        """
        if not isinstance(data, dict) or data.get("format") != DESIGN_FORMAT:
            got = data.get("format") if isinstance(data, dict) else type(data).__name__
            raise ConfigError(f"design data: format must be {DESIGN_FORMAT!r} (got {got!r})")
        try:
            opts = ser.decode(data["options"])
            options = DesignOptions(**opts)
            kw = {k: ser.decode(data[k]) for k in _ARRAY_FIELDS}
            return cls(controller=data["controller"], options=options, robot_name=data["robot_name"],
                       joint_names=tuple(data["joint_names"]), bounds_mode=data["bounds_mode"],
                       subsystems=tuple(SubsystemDesign.from_data(s) for s in data["subsystems"]),
                       certificate=Certificate.from_data(data["certificate"]), kind=int(data["kind"]),
                       trajectory=Trajectory.from_dict(data["trajectory"]),
                       schedule=schedule_from_data(data["schedule"]),
                       decomposition_summary=ser.decode(data["decomposition_summary"]),
                       extra=ser.decode(data["extra"]), **kw)
        except KeyError as exc:
            raise ConfigError(f"design data: missing field {exc.args[0]!r}") from None
        except (TypeError, ValueError) as exc:
            if isinstance(exc, ConfigError):
                raise
            raise ConfigError(f"design data: invalid content ({type(exc).__name__}: {exc})") from None

    def content_hash(self) -> str:
        """SHA-256 (hex) of the canonical JSON of :meth:`to_data`, computed once per design object."""
        return ser.cached_content_hash(self)

    # -- description -------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """JSON-serialisable description (options, per-joint data, certificate); not loadable (see
        :meth:`to_data` for the lossless form).

        Every call returns a new dict (changing it changes nothing else). Descriptions are memoised in a
        :class:`DescriptionMemo` keyed by the design's content hash and the content of its mutable
        mappings ``decomposition_summary`` and ``extra`` (a changed mapping is described afresh); a design
        without a lossless form (see :meth:`to_data`) is described on every call.
        """
        key = self._to_dict_key()
        if key is not None:
            hit = _DESCRIPTIONS.get(key)
            if hit is not None:
                return hit
        d = self._describe()
        if key is not None:
            _DESCRIPTIONS.put(key, d)
        return d

    def _to_dict_key(self) -> tuple | None:
        """Memo key of :meth:`to_dict`: (content hash, pickled mutable mappings), or None: no memo."""
        try:
            mappings = pickle.dumps((self.decomposition_summary, self.extra), protocol=pickle.HIGHEST_PROTOCOL)
            return (self.content_hash(), mappings)
        except Exception:  # noqa: BLE001 - no lossless form or unpicklable content: no memo
            return None

    def _describe(self) -> dict:
        c = self.certificate
        return ser.plain({
            "controller": self.controller, "kernel": KIND_NAMES.get(self.kind), "robot": self.robot_name,
            "bounds_mode": self.bounds_mode, "options": self.options.to_dict(),
            "subsystems": [s.to_dict() for s in self.subsystems],
            "test_matrix_name": c.name, "test_matrix": c.test_matrix, "test_matrix_min_eig": c.test_matrix_min_eig,
            "certificate_holds": c.holds, "eta": c.eta, "certificate": c.to_dict(),
            "rho_gain_matrix": self.G, "decomposition": self.decomposition_summary,
            "trajectory": getattr(self.trajectory, "describe", lambda: None)(),
            **self.extra,
        }, nonfinite="null", str_keys=False)
