"""What a drive needs of a design: its laws as plain data, per joint, for one control grid.

:func:`exported_laws` unpacks a :class:`~manipctl.design.types.ControllerDesign` for a run grid (the
same run inputs as the simulator: :func:`manipctl.simulation.engine.run_inputs`, without the plant) into an
:class:`ExportedLaws`: the flat controller arrays of :mod:`manipctl.simulation.controllers`, the desired
state on the control samples, the drive constants for the start-up voltage, and which measurements each
joint's law reads (its own, or those of every joint for the global and centralized laws).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from manipctl.design.runtime import CENTRAL, HIER1, HIER2, LINEAR, MODEL_KINDS, ROBUST, ControllerArrays
from manipctl.errors import ConfigError

__all__ = ["ExportedLaws", "exported_laws", "c_identifier"]

#: Law kinds with a coordinator (an upper level at its own period).
HIERARCHICAL = (HIER1, HIER2)


def c_identifier(name: str) -> str:
    """A C identifier from a joint name: lower case, ``[a-z0-9_]``, not starting with a digit."""
    s = re.sub(r"[^0-9a-zA-Z_]", "_", name).lower()
    if not s or s[0].isdigit():
        s = "j_" + s
    return s


@dataclass(frozen=True)
class ExportedLaws:
    """A design's control laws for one control grid, as data (see the module docstring).

    Attributes
    ----------
    controller : str
        The design's law (``linear``, ``pd``, ``local``, ``global``, ``centralized``, ``hier1``, ``hier2``).
    kind : int
        Kernel kind of :mod:`manipctl.simulation.controllers`.
    joint_names, c_names : tuple of str
        The robot's joint names and their C identifiers (unique).
    ca : ControllerArrays
        The flat arrays of the simulator's compiled law for this grid.
    xd : ndarray (n_samples, 3, N)
        Desired angle, velocity and acceleration on the control samples.
    control_period, coordinator_period : float
        T and T_c (s); T_c is 0 without a coordinator.
    cratio : int
        Control samples per coordinator sample (0: none).
    delay : bool
        One-sample computation delay (the voltage computed at t_k is applied from t_{k+1}).
    voltage_limit : ndarray (N,)
        Saturation of the output, V (inf: none).
    resistance, back_emf : ndarray (N,)
        Armature resistance (ohm) and joint-side back-emf constant (V s/rad): the start-up voltage
        ``R_a i_a + K_b qd`` that holds the measured current.
    needs_all : bool
        The law of each joint reads every joint's measurements (global, centralized).
    design_hash, robot_name, robot_hash : str
        Identity of what is exported.
    certificate : dict
        The design's certificate summary (holds, eta, ...).
    """

    controller: str
    kind: int
    joint_names: tuple[str, ...]
    c_names: tuple[str, ...]
    ca: ControllerArrays
    xd: np.ndarray
    control_period: float
    coordinator_period: float
    cratio: int
    delay: bool
    voltage_limit: np.ndarray
    resistance: np.ndarray
    back_emf: np.ndarray
    needs_all: bool
    design_hash: str
    robot_name: str
    robot_hash: str
    certificate: dict

    @property
    def n(self) -> int:
        return len(self.joint_names)

    @property
    def n_samples(self) -> int:
        return self.xd.shape[0]

    @property
    def hierarchical(self) -> bool:
        return self.kind in HIERARCHICAL

    @property
    def n_coord(self) -> int:
        return self.ca.r0c.shape[0] if self.hierarchical else 0

    def coordinator_xd(self) -> np.ndarray:
        """Desired state (n_coord, 3, N) at the coordinator samples (control sample kc * cratio)."""
        idx = np.minimum(np.arange(self.n_coord) * self.cratio, self.n_samples - 1)
        return self.xd[idx]


def _off_block(A: np.ndarray) -> float:
    n = A.shape[0]
    mask = np.ones_like(A, dtype=bool)
    for i in range(n):
        mask[i, 3 * i:3 * i + 3] = False
    return float(np.abs(A[mask]).max()) if mask.any() else 0.0


def _check_finite(name: str, a: np.ndarray) -> None:
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"export: the design's {name} has non-finite values; nothing to export for a drive")


def exported_laws(model, design, scenario, trajectory=None) -> ExportedLaws:
    """The laws of ``design`` on the control grid of ``scenario`` (see :class:`ExportedLaws`).

    Raises
    ------
    ConfigError
        If the design does not fit the robot or the grid, or has non-finite arrays.
    """
    from manipctl.simulation.engine import run_inputs
    from manipctl.trajectory import run_trajectory

    traj = run_trajectory(model.robot, design, trajectory)
    if traj.n != model.n:
        raise ConfigError(f"trajectory has {traj.n} joints, robot {model.robot.name!r} has {model.n}")
    rs = scenario.resolve(model.robot, design.control_period_s, design.coordinator_period_s)
    xd, ca = run_inputs(design, traj, rs, model.n)
    n = model.n
    for name in ("K", "S_rows", "sigma", "G", "r0", "uff", "eps", "layer_gain", "Gc", "r0c", "Gx", "Bu",
                 "eps_c", "layer_gain_c"):
        _check_finite(name, getattr(ca, name))
    if ca.kind in MODEL_KINDS:
        from manipctl.design.baselines import MODEL_BASELINES
        from manipctl.design.options import CONTROLLERS

        raise ConfigError(f"export: {design.controller!r} evaluates the arm's nominal model (gravity, or the whole "
                          "inverse dynamics) at the measured state, which no per-joint C law carries; export "
                          f"exists for {', '.join(c for c in CONTROLLERS if c not in MODEL_BASELINES)}")
    if ca.kind not in (LINEAR, ROBUST, HIER1, HIER2, CENTRAL):  # pragma: no cover - a programming error
        raise ConfigError(f"export: unknown law kind {ca.kind}")
    needs_all = ca.kind == CENTRAL or (ca.kind == ROBUST and bool(np.any(ca.G != np.diag(np.diag(ca.G)))))
    if ca.kind != CENTRAL and (_off_block(ca.K) != 0.0 or _off_block(ca.S_rows) != 0.0):
        raise ConfigError("export: a decentralized law with gains on other joints' states (K or S not block "
                          "diagonal); not exportable per joint")
    if ca.kind == HIER2 and np.any(ca.G != np.diag(np.diag(ca.G))):
        raise ConfigError("export: hier2's lower level must use its own joint's error only (G not diagonal)")
    names = tuple(model.robot.joint_names)
    c_names = tuple(c_identifier(j) for j in names)
    if len(set(c_names)) != len(c_names):
        c_names = tuple(f"{c}_{i}" for i, c in enumerate(c_names))
    vlim = np.full(n, np.inf) if rs.voltage_limit is None else np.asarray(rs.voltage_limit, float).reshape(n)
    mot = model.motors  # the drive knows the robot file's data, not a run's parameter scaling
    cert = design.certificate.to_dict() if getattr(design, "certificate", None) is not None else {}
    robot = model.robot
    return ExportedLaws(
        controller=design.options.controller if hasattr(design, "options") else design.controller,
        kind=int(ca.kind), joint_names=names, c_names=c_names, ca=ca,
        xd=np.ascontiguousarray(xd[:, :3, :]), control_period=float(rs.ratio * scenario.step),
        coordinator_period=float(rs.cratio * rs.ratio * scenario.step) if rs.cratio else 0.0,
        cratio=int(rs.cratio), delay=bool(scenario.delay), voltage_limit=vlim,
        resistance=np.asarray(mot.resistance, float), back_emf=np.asarray(mot.back_emf_joint, float),
        needs_all=needs_all, design_hash=design.content_hash(), robot_name=robot.name,
        robot_hash=robot.content_hash(), certificate=cert)
