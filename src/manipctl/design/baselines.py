"""Model-based baselines: PD plus gravity compensation and computed torque (methods §9.3).

Both evaluate the controller's *nominal* arm model (the robot file at the nominal payload m0, the middle of
the design's payload range, as the inverse-dynamics feed-forward does) at the measured state at every
control sample, inside the compiled law (:func:`manipctl.simulation.controllers._model_term`):

``pd-gravity``::

    u_i = R_a,i g_i(q_m; m0) / K_r,i - (k_p,i e_q,i + k_d,i e_qd,i)

the steady-state armature voltage of the nominal gravity torque at the measured angle (qd = 0, di/dt = 0)
plus the PD voltage with the gains of the ``pd`` baseline (:func:`manipctl.design.linear.pd_gains` at the
design poles), e = measured - desired.

``computed-torque``::

    v      = qdd_d - K_p e_q - K_d e_qd
    i_cmd  = K_r^-1 (H(q_m) v + B_r qd_m + C(q_m, qd_m) qd_m + g(q_m))          H = M + J_r (nominal, m0)
    u      = R_a i_cmd + K_b n qd_m + L_a d(i_cmd)/dt

with d(i_cmd)/dt the exact rate of the commanded current along the measured motion (q, qd, qdd measured,
v_dot = qddd_d - K_p e_qd - K_d e_qdd): the voltage that keeps the armature current on i_cmd, so that on the
exact model (m0 = the true payload) the error obeys e_ddot + K_d e_dot + K_p e = 0 (to the zero-order hold).
The gains put both error poles of each joint at -omega_i, the dominant (slowest) nominal closed-loop pole
of the decentralized linear baseline on that joint: K_p = omega_i^2, K_d = 2 omega_i (critically damped).

Neither has a robust certificate; neither takes a feed-forward (gravity and the desired motion are already
in the law).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np

from manipctl import serialization as ser
from manipctl.decomposition.bounds import Decomposition
from manipctl.design.common import block_rows, joint_stage
from manipctl.design.options import DesignOptions
from manipctl.design.runtime import COMPUTED_TORQUE, PD_GRAVITY
from manipctl.design.types import Certificate, ControllerDesign
from manipctl.errors import ConfigError

__all__ = ["ModelSchedule", "design_pd_gravity", "design_computed_torque", "check_model_baseline", "MODEL_BASELINES",
           "computed_torque_gains"]

#: Controller names of the model-based baselines.
MODEL_BASELINES = ("pd-gravity", "computed-torque")


@dataclass(frozen=True)
class ModelSchedule:
    """The run-time data of a model-based baseline: plain data (robot file, nominal payload, gains).

    :meth:`evaluate` gives zero ``uff``, ``r0``, ``r0c`` and ``m_xd`` (n_t, 2, N), the desired acceleration and
    jerk; :meth:`model_arrays` the nominal model's flat arrays (:class:`~manipctl.design.runtime.ControllerArrays`
    ``m_*``). Lossless form: :meth:`to_dict` / :meth:`from_dict`, tagged ``kind: "model"``.
    """

    KIND: ClassVar[str] = "model"
    MODES: ClassVar[tuple[str, ...]] = MODEL_BASELINES

    mode: str
    robot: dict
    payload: float
    gains: np.ndarray  # (N, 2): (K_p, K_d) of computed torque (zeros for pd-gravity)

    def __post_init__(self):
        # the built model's arrays, memoised (not a field: not part of the data, its equality or its hash)
        object.__setattr__(self, "_cache", [])

    def to_dict(self) -> dict:
        return {"kind": self.KIND, "mode": self.mode, "robot": self.robot, "payload": float(self.payload),
                "gains": ser.encode(np.asarray(self.gains, float))}

    @classmethod
    def from_dict(cls, data: dict) -> "ModelSchedule":
        if data.get("kind") != cls.KIND or data.get("mode") not in cls.MODES:
            raise ConfigError(f"model schedule: bad kind/mode {data.get('kind')!r}/{data.get('mode')!r}")
        return cls(mode=data["mode"], robot=data["robot"], payload=float(data["payload"]),
                   gains=np.asarray(ser.decode(data["gains"]), float))

    def model_arrays(self) -> dict[str, np.ndarray]:
        """The nominal model as the compiled law reads it: ``m_dh, m_mass, m_fm, m_Io, m_grav, m_mot, m_gain``."""
        if not self._cache:
            from manipctl.description import Robot
            from manipctl.dynamics.integrated import build_model

            model = build_model(Robot.from_dict(self.robot))
            p = model.params(self.payload)
            m = model.motors
            # rows J_r, B_r, K_r, R_a, L_a, K_b n, K_E, K_u: the layout of manipctl.dynamics.motor_table.motor_table
            mot = np.ascontiguousarray(np.stack([m.J_r, m.B_r, m.K_r, m.resistance, m.inductance, m.back_emf_joint,
                                                 m.K_E, m.K_u]), dtype=np.float64)
            self._cache.append({"m_dh": np.asarray(p.dh, float), "m_mass": np.asarray(p.mass, float),
                                "m_fm": np.asarray(p.first_moment, float), "m_Io": np.asarray(p.inertia_origin, float),
                                "m_grav": np.asarray(p.gravity, float), "m_mot": mot,
                                "m_gain": np.asarray(self.gains, float)})
        return {k: v.copy() for k, v in self._cache[0].items()}

    def evaluate(self, times: np.ndarray, trajectory) -> dict[str, np.ndarray]:
        times = np.atleast_1d(np.asarray(times, float))
        n = trajectory.n
        zeros = np.zeros((times.size, n))
        out = {"uff": zeros, "r0": zeros, "r0c": zeros}
        if self.mode == "computed-torque":
            s = trajectory.evaluate(times)
            out["m_xd"] = np.ascontiguousarray(np.stack([s.qdd, s.qddd], axis=1))
        return out


def _nominal_payload(dec: Decomposition) -> float:
    lo, hi = dec.region.payload
    return 0.5 * (float(lo) + float(hi))


def check_model_baseline(dec: Decomposition, opts: DesignOptions, model) -> None:
    """ConfigError naming the field for options a model-based baseline cannot take (or no model)."""
    if opts.feedforward:
        raise ConfigError(f"feedforward: {opts.controller} has its own model terms (gravity"
                          + (" and the desired motion" if opts.controller == "computed-torque" else "")
                          + " at the measured state); a feed-forward would count them twice")
    if model is None:
        raise ConfigError(f"controller {opts.controller!r}: needs the robot's model (design(..., model=...))")
    if model.n != dec.n:
        raise ConfigError(f"controller {opts.controller!r}: the model has {model.n} joints, the decomposition {dec.n}")


def _base(dec: Decomposition, opts: DesignOptions, stage, trajectory, K_full: np.ndarray) -> dict:
    n = dec.n
    return dict(controller=opts.controller, options=opts, robot_name=dec.robot_name,
                joint_names=tuple(dec.joint_names) or tuple(f"joint{i + 1}" for i in range(n)),
                bounds_mode=opts.bounds, K_full=K_full, S_rows=np.zeros((n, 3 * n)), sigma=stage.S_diag,
                G=np.zeros((n, n)), eps=stage.eps, layer_gain=np.zeros(n), Gc=None, Gx=None, Bu=None, eps_c=None,
                layer_gain_c=None, trajectory=trajectory,
                decomposition_summary={"b_min": dec.b.lo.tolist(), "b_max": dec.b.hi.tolist(),
                                       "region": dec.region.describe()})


def design_pd_gravity(dec: Decomposition, opts: DesignOptions, trajectory, model=None) -> ControllerDesign:
    """PD plus the nominal gravity voltage at the measured angle (module docstring)."""
    check_model_baseline(dec, opts, model)
    stage = joint_stage(dec, opts.with_changes(controller="pd"))
    m0 = _nominal_payload(dec)
    subs = tuple(replace(s, layer_gain=0.0) for s in stage.subsystems)
    notes = ("PD plus gravity compensation: u_i = R_a,i g_i(q_m) / K_r,i - (k_p,i e_q,i + k_d,i e_qd,i), g the "
             f"nominal gravity torque at the measured angle (payload {m0:g} kg); no robust certificate",
             "PD gains of the pd baseline at the design poles (K = [k_p, k_d, 0] per joint)")
    c = Certificate(name=None, test_matrix=None, test_matrix_min_eig=None, holds=None, eta=None, eta_original=None,
                    R=None, kappa=None, eps_effective=None, notes=notes)
    sched = ModelSchedule(mode="pd-gravity", robot=model.robot.to_dict(), payload=m0, gains=np.zeros((dec.n, 2)))
    return ControllerDesign(**_base(dec, opts, stage, trajectory, block_rows(stage.K)), subsystems=subs,
                            certificate=c, kind=PD_GRAVITY, schedule=sched,
                            extra={"nominal_payload": m0, "pd_gains": stage.K[:, :2].tolist()})


def computed_torque_gains(dec: Decomposition, opts: DesignOptions) -> tuple[np.ndarray, np.ndarray]:
    """(omega (N,), gains (N, 2) = (K_p, K_d)): omega_i the slowest |Re| of the linear baseline's nominal poles
    on joint i, K_p = omega^2, K_d = 2 omega."""
    lin = joint_stage(dec, opts.with_changes(controller="linear"))
    omega = np.array([float(np.min(np.abs(np.real(s.closed_loop_poles)))) for s in lin.subsystems])
    return omega, np.stack([omega * omega, 2.0 * omega], axis=1)


def design_computed_torque(dec: Decomposition, opts: DesignOptions, trajectory, model=None) -> ControllerDesign:
    """Centralized computed torque on the nominal model, error poles at the linear baseline's bandwidth."""
    check_model_baseline(dec, opts, model)
    stage = joint_stage(dec, opts.with_changes(controller="linear"))
    omega, gains = computed_torque_gains(dec, opts)
    m0 = _nominal_payload(dec)
    n = dec.n
    subs = tuple(replace(s, K=np.array([g[0], g[1], 0.0]), closed_loop_poles=np.array([-w, -w], dtype=complex),
                         layer_gain=0.0) for s, g, w in zip(stage.subsystems, gains, omega))
    notes = ("computed torque on the nominal model (payload "
             f"{m0:g} kg): u = R_a i + K_b n qd + L_a di/dt, i = K_r^-1 (H(q) v + B_r qd + C(q, qd) qd + g(q)), "
             "v = qdd_d - K_p e - K_d e_dot; no robust certificate",
             "K shown per joint is (K_p, K_d, 0) of the error dynamics e_ddot + K_d e_dot + K_p e = 0 (1/s^2, 1/s), "
             "both poles at -omega_i, the slowest nominal pole of the linear baseline: omega = "
             + ", ".join(f"{w:.4g}" for w in omega) + " 1/s")
    c = Certificate(name=None, test_matrix=None, test_matrix_min_eig=None, holds=None, eta=None, eta_original=None,
                    R=None, kappa=None, eps_effective=None, notes=notes)
    sched = ModelSchedule(mode="computed-torque", robot=model.robot.to_dict(), payload=m0, gains=gains)
    return ControllerDesign(**_base(dec, opts, stage, trajectory, np.zeros((n, 3 * n))), subsystems=subs,
                            certificate=c, kind=COMPUTED_TORQUE, schedule=sched,
                            extra={"nominal_payload": m0, "error_gains": gains.tolist(), "omega": omega.tolist()})
