"""The integrated third-order link + motor + gear models of methods §2.

Two state forms, both **subsystem-major** (methods §0.3): joint i owns rows 3i, 3i+1, 3i+2.

* model A, ``x_A = [q_1, qd_1, i_a1, ..., q_N, qd_N, i_aN]`` (the physical state, used as the plant)::

      H qdd = K_r i_a - B_r qd - coriolis(q, qd) - G(q)
      L_a di_a/dt = u - R_a i_a - K_b n qd                   (n = gear_ratio = 1/N_i)

* model B, ``x_B = [q_1, qd_1, qdd_1, ..., q_N, qd_N, qdd_N]`` (the design model)::

      H qddd = K_u u - [B_r + R_L J_r + R_L M + C~] qdd
                     - [R_L B_r + K_E + R_L Dbar + D~ + G_q] qd - R_L G

with ``H = M + J_r`` and the diagonal shorthand of methods §2.1 (:class:`MotorArrays`). The torque
derivative terms ``C~ = Mdot + D(q) V(qd)`` and ``D~ = Ddot V(qd) + D(q) V(qdd)`` are exact (forward-mode
automatic differentiation of the Newton-Euler recursion, :mod:`manipctl.dynamics.recursive`).

Gravity is an explicit additive term by default (methods §1.5, §12.2): ``xdot = A x + B u + c``. The factored
form ``G = Gbar q`` is offered for robots whose zero pose is gravity-free, with the mean-value factor
``Gbar(q) = int_0^1 G_q(s q) ds`` (so ``Gbar q = G(q) - G(0)`` exactly; evaluated by 24-point
Gauss-Legendre quadrature, accurate to round-off for the trigonometric G of a revolute arm).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from manipctl.description.robot import Robot
from manipctl.dynamics import lagrange, recursive
from manipctl.dynamics.params import RigidBodyParams, rigid_body_params
from manipctl.errors import ConfigError

__all__ = [
    "MotorArrays",
    "IntegratedModel",
    "ModelAMatrices",
    "ModelBMatrices",
    "build_model",
    "GRAVITY_FORMS",
]

GRAVITY_FORMS = ("additive", "factored")


def _ro(a) -> np.ndarray:
    arr = np.ascontiguousarray(a, dtype=float)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class MotorArrays:
    """Motor and gear data of every joint, motor side, plus the joint-side shorthand of methods §2.1.

    All attributes are arrays of shape (N,). ``gear_ratio`` is 1/N_i; ``voltage_limit`` is ``inf`` where
    the robot file gives none.
    """

    rotor_inertia: np.ndarray  # J_m, kg m^2
    viscous_friction: np.ndarray  # B_m, N m s/rad
    torque_constant: np.ndarray  # K_a, N m/A
    back_emf_constant: np.ndarray  # K_b, V s/rad
    resistance: np.ndarray  # R_a, ohm
    inductance: np.ndarray  # L_a, H
    gear_ratio: np.ndarray  # 1/N_i
    voltage_limit: np.ndarray  # V (inf: none)

    @classmethod
    def from_robot(cls, robot: Robot) -> "MotorArrays":
        vl = [np.inf if j.motor.voltage_limit is None else j.motor.voltage_limit for j in robot.joints]
        return cls(
            rotor_inertia=_ro(robot.motor_array("rotor_inertia")),
            viscous_friction=_ro(robot.motor_array("viscous_friction")),
            torque_constant=_ro(robot.motor_array("torque_constant")),
            back_emf_constant=_ro(robot.motor_array("back_emf_constant")),
            resistance=_ro(robot.motor_array("resistance")),
            inductance=_ro(robot.motor_array("inductance")),
            gear_ratio=_ro(robot.motor_array("gear_ratio")),
            voltage_limit=_ro(vl),
        )

    # joint-side shorthand (methods §2.1), each (N,)
    @property
    def inv_gear_ratio(self) -> np.ndarray:
        """N_i = 1 / gear_ratio."""
        return 1.0 / self.gear_ratio

    @property
    def J_r(self) -> np.ndarray:
        """Reflected rotor inertia J_m / N^2, kg m^2."""
        return self.rotor_inertia * self.gear_ratio**2

    @property
    def B_r(self) -> np.ndarray:
        """Reflected viscous friction B_m / N^2, N m s/rad."""
        return self.viscous_friction * self.gear_ratio**2

    @property
    def K_r(self) -> np.ndarray:
        """Joint-side torque per ampere K_a / N, N m/A."""
        return self.torque_constant * self.gear_ratio

    @property
    def back_emf_joint(self) -> np.ndarray:
        """Back-emf per joint velocity K_b / N, V s/rad."""
        return self.back_emf_constant * self.gear_ratio

    @property
    def R_L(self) -> np.ndarray:
        """Electrical pole R_a / L_a, 1/s."""
        return self.resistance / self.inductance

    @property
    def K_E(self) -> np.ndarray:
        """K_a K_b / (N^2 L_a), N m s / (rad H) = kg m^2 / s^3 per rad/s."""
        return self.torque_constant * self.back_emf_constant * self.gear_ratio**2 / self.inductance

    @property
    def K_u(self) -> np.ndarray:
        """K_a / (N L_a), N m / (V s)."""
        return self.torque_constant * self.gear_ratio / self.inductance

    def derived(self) -> dict[str, list[float]]:
        """Derived joint-side quantities as plain lists (for reports and JSON)."""
        return {
            "reflected_inertia": self.J_r.tolist(),
            "reflected_friction": self.B_r.tolist(),
            "torque_per_ampere_joint": self.K_r.tolist(),
            "back_emf_joint": self.back_emf_joint.tolist(),
            "electrical_pole": self.R_L.tolist(),
            "electrical_time_constant": (1.0 / self.R_L).tolist(),
            "K_E": self.K_E.tolist(),
            "K_u": self.K_u.tolist(),
            "stall_torque_per_volt_joint": (self.K_r / self.resistance).tolist(),
        }


@dataclass(frozen=True)
class ModelAMatrices:
    """Model A in matrix form at one state: ``xdot_A = A x_A + B u + c`` (methods §2.3).

    A : (3N, 3N), B : (3N, N) constant block-diagonal, c : (3N,) gravity (additive form; zero in the
    factored form).
    """

    A: np.ndarray
    B: np.ndarray
    c: np.ndarray


@dataclass(frozen=True)
class ModelBMatrices:
    """Model B in matrix form at one state (methods §2.4).

    Psi0, Psi1, Psi2 : (N, N) coefficients of q, qd, qdd in the jerk rows (Psi0 = 0 in the additive form);
    B_theta : (N, N) = H^{-1} K_u; gamma : (N,) = -H^{-1} R_L G (zero in the factored form);
    A : (3N, 3N), B : (3N, N), c : (3N,) with ``xdot_B = A x_B + B u + c``.
    """

    Psi0: np.ndarray
    Psi1: np.ndarray
    Psi2: np.ndarray
    B_theta: np.ndarray
    gamma: np.ndarray
    A: np.ndarray
    B: np.ndarray
    c: np.ndarray


_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(24)
_GL_NODES = 0.5 * (_GL_NODES + 1.0)
_GL_WEIGHTS = 0.5 * _GL_WEIGHTS


@dataclass(frozen=True)
class IntegratedModel:
    """The exact integrated link + motor model of one robot (methods §2), for any payload in kg.

    Every method takes the payload mass ``payload`` (kg, point mass at the robot file's payload
    position) explicitly: the model is the truth for the plant, and the design samples it over the
    payload range. Vectors are (N,) or, for states, (3N,) subsystem-major.
    """

    robot: Robot
    gravity_form: str = "additive"

    def __post_init__(self):
        if self.gravity_form not in GRAVITY_FORMS:
            raise ConfigError(f"gravity_form: must be one of {GRAVITY_FORMS} (got {self.gravity_form!r})")
        if self.gravity_form == "factored":
            g0 = self.gravity(np.zeros(self.n), self.robot.payload.mass_range[1])
            scale = max(1.0, float(np.abs(self.gravity(np.full(self.n, 0.5), 0.0)).max()))
            if np.abs(g0).max() > 1e-9 * scale:
                raise ConfigError(
                    "gravity_form: 'factored' (G = Gbar q) needs a gravity-free zero pose, but "
                    f"G(0) = {np.round(g0, 6).tolist()} N m for robot {self.robot.name!r}; use 'additive'"
                )

    # -- basic data ------------------------------------------------------------------------------
    @property
    def n(self) -> int:
        return self.robot.n

    @cached_property
    def motors(self) -> MotorArrays:
        return MotorArrays.from_robot(self.robot)

    @cached_property
    def _param_base_and_delta(self) -> tuple[RigidBodyParams, RigidBodyParams]:
        base = rigid_body_params(self.robot, 0.0)
        unit = rigid_body_params(self.robot, 1.0)
        return base, unit

    def params(self, payload: float) -> RigidBodyParams:
        """Rigid-body parameters with the payload (kg) added exactly to the last link.

        The parameters are affine in the payload mass, so they are formed as base + m (unit - base)
        from two validated parameter sets (no re-validation on this hot path).
        """
        m = float(payload)
        base, unit = self._param_base_and_delta
        if m == 0.0:
            return base
        if not np.isfinite(m) or m < 0.0:
            raise ConfigError(f"payload mass must be finite and >= 0 kg, got {payload!r}")
        out = object.__new__(RigidBodyParams)
        for name in ("mass", "first_moment", "inertia_origin"):
            b, u = getattr(base, name), getattr(unit, name)
            arr = b + m * (u - b)
            arr.setflags(write=False)
            object.__setattr__(out, name, arr)
        object.__setattr__(out, "dh", base.dh)
        object.__setattr__(out, "gravity", base.gravity)
        return out

    def state_labels(self, form: str = "A") -> list[str]:
        """Names of the state components, subsystem-major: e.g. ``q[waist], qd[waist], i_a[waist]``."""
        third = {"A": "i_a", "B": "qdd"}
        if form not in third:
            raise ConfigError(f"form: must be 'A' or 'B' (got {form!r})")
        return [f"{s}[{name}]" for name in self.robot.joint_names for s in ("q", "qd", third[form])]

    @staticmethod
    def split_state(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Split a subsystem-major state (3N,) into its three (N,) components."""
        x = np.asarray(x, float)
        return x[0::3], x[1::3], x[2::3]

    @staticmethod
    def stack_state(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`split_state`."""
        x = np.empty(3 * len(a))
        x[0::3], x[1::3], x[2::3] = a, b, c
        return x

    # -- link dynamics -------------------------------------------------------------------------
    def mass_matrix(self, q, payload: float) -> np.ndarray:
        """Link mass matrix M(q), (N, N), kg m^2."""
        return recursive.mass_matrix(self.params(payload), np.asarray(q, float))

    def coriolis(self, q, qd, payload: float) -> np.ndarray:
        """Coriolis/centrifugal vector D(q, qd) = D(q) V(qd) qd, (N,), N m."""
        return recursive.coriolis(self.params(payload), np.asarray(q, float), np.asarray(qd, float))

    def gravity(self, q, payload: float) -> np.ndarray:
        """Gravity vector G(q), (N,), N m."""
        return recursive.gravity(self.params(payload), np.asarray(q, float))

    def inverse_dynamics(self, q, qd, qdd, payload: float) -> np.ndarray:
        """Link-side torque T = M qdd + coriolis + G (no motors), (N,), N m."""
        return recursive.inverse_dynamics(
            self.params(payload), np.asarray(q, float), np.asarray(qd, float), np.asarray(qdd, float)
        )

    def total_inertia(self, q, payload: float) -> np.ndarray:
        """H(q) = M(q) + J_r, (N, N)."""
        return self.mass_matrix(q, payload) + np.diag(self.motors.J_r)

    def gravity_factor(self, q, payload: float) -> np.ndarray:
        """Gbar(q) with Gbar q = G(q) - G(0) (mean-value form), (N, N). See module docstring."""
        q = np.asarray(q, float)
        p = self.params(payload)
        return sum(w * recursive.gravity_jacobian(p, s * q) for s, w in zip(_GL_NODES, _GL_WEIGHTS))

    # -- motors ----------------------------------------------------------------------------------
    def acceleration_from_current(self, q, qd, i_a, payload: float) -> np.ndarray:
        """The 'measured' joint acceleration of methods §2.5: H^{-1}(K_r i_a - B_r qd - coriolis - G)."""
        m = self.motors
        p = self.params(payload)
        q, qd, i_a = (np.asarray(v, float) for v in (q, qd, i_a))
        H = recursive.mass_matrix(p, q) + np.diag(m.J_r)
        bias = recursive.inverse_dynamics(p, q, qd, np.zeros(self.n))
        return np.linalg.solve(H, m.K_r * i_a - m.B_r * qd - bias)

    def current_from_acceleration(self, q, qd, qdd, payload: float) -> np.ndarray:
        """Armature currents that produce ``qdd``: K_r^{-1}(H qdd + B_r qd + coriolis + G), A."""
        m = self.motors
        T = self.inverse_dynamics(q, qd, qdd, payload)
        return (m.J_r * np.asarray(qdd, float) + m.B_r * np.asarray(qd, float) + T) / m.K_r

    def equilibrium_current(self, q, payload: float) -> np.ndarray:
        """Static holding currents K_r^{-1} G(q) (methods §11 initial state), A."""
        return self.gravity(q, payload) / self.motors.K_r

    def state_a_to_b(self, x_a, payload: float) -> np.ndarray:
        """Convert (q, qd, i_a) to (q, qd, qdd), both subsystem-major (3N,)."""
        q, qd, i_a = self.split_state(x_a)
        return self.stack_state(q, qd, self.acceleration_from_current(q, qd, i_a, payload))

    def state_b_to_a(self, x_b, payload: float) -> np.ndarray:
        """Convert (q, qd, qdd) to (q, qd, i_a)."""
        q, qd, qdd = self.split_state(x_b)
        return self.stack_state(q, qd, self.current_from_acceleration(q, qd, qdd, payload))

    # -- model A ---------------------------------------------------------------------------------
    def rhs_a(self, x_a, u, payload: float) -> np.ndarray:
        """Right-hand side of model A, d/dt (q, qd, i_a), (3N,)."""
        m = self.motors
        q, qd, i_a = self.split_state(x_a)
        u = np.asarray(u, float)
        qdd = self.acceleration_from_current(q, qd, i_a, payload)
        di = (u - m.resistance * i_a - m.back_emf_joint * qd) / m.inductance
        return self.stack_state(qd, qdd, di)

    def matrices_a(self, x_a, payload: float) -> ModelAMatrices:
        """Model A as ``A(x) x + B u + c(q)`` (methods §2.3 block layout), with Dbar = D(q) V(qd)."""
        n, m = self.n, self.motors
        q, qd, _ = self.split_state(x_a)
        p = self.params(payload)
        H = recursive.mass_matrix(p, q) + np.diag(m.J_r)
        Hinv = np.linalg.inv(H)
        Dbar = recursive.coriolis_factor(p, q) @ lagrange.velocity_factor(qd)
        G = recursive.gravity(p, q)
        A = np.zeros((3 * n, 3 * n))
        B = np.zeros((3 * n, n))
        c = np.zeros(3 * n)
        Gbar = self.gravity_factor(q, payload) if self.gravity_form == "factored" else None
        vel = -Hinv @ (np.diag(m.B_r) + Dbar)
        cur = Hinv @ np.diag(m.K_r)
        for i in range(n):
            A[3 * i, 3 * i + 1] = 1.0
            A[3 * i + 2, 3 * i + 1] = -m.back_emf_joint[i] / m.inductance[i]
            A[3 * i + 2, 3 * i + 2] = -m.R_L[i]
            B[3 * i + 2, i] = 1.0 / m.inductance[i]
            A[3 * i + 1, 1::3] = vel[i]
            A[3 * i + 1, 2::3] = cur[i]
            if Gbar is not None:
                A[3 * i + 1, 0::3] = -(Hinv @ Gbar)[i]
        if Gbar is None:
            c[1::3] = -Hinv @ G
        return ModelAMatrices(A=A, B=B, c=c)

    # -- model B ---------------------------------------------------------------------------------
    def rhs_b(self, x_b, u, payload: float) -> np.ndarray:
        """Right-hand side of model B, d/dt (q, qd, qdd), (3N,), from the exact torque rate."""
        m = self.motors
        q, qd, qdd = self.split_state(x_b)
        u = np.asarray(u, float)
        p = self.params(payload)
        H = recursive.mass_matrix(p, q) + np.diag(m.J_r)
        T = recursive.inverse_dynamics(p, q, qd, qdd)
        # C~ qdd + (D~ + G_q) qd: the torque rate with zero jerk (exact directional derivative)
        tdot_rest = recursive.torque_rate(p, q, qd, qdd, np.zeros(self.n))
        rhs = (m.K_u * u - m.B_r * qdd - m.R_L * (m.J_r * qdd + m.B_r * qd + T)
               - m.K_E * qd - tdot_rest)
        return self.stack_state(qd, qdd, np.linalg.solve(H, rhs))

    def torque_derivative_terms(self, q, qd, qdd, payload: float, _p: RigidBodyParams | None = None
                                ) -> dict[str, np.ndarray]:
        """The matrices of Tdot = M qddd + C~ qdd + D~ qd + G_q qd (methods §2.4), each (N, N).

        Returns a dict with ``M, Mdot, D, Ddot, Dbar, Ctilde, Dtilde, G_q`` (``D``, ``Ddot`` are
        N x N(N+1)/2 Coriolis factors).
        """
        q, qd, qdd = (np.asarray(v, float) for v in (q, qd, qdd))
        p = self.params(payload) if _p is None else _p
        D = recursive.coriolis_factor(p, q)
        Ddot = recursive.coriolis_factor_dot(p, q, qd)
        Vqd = lagrange.velocity_factor(qd)
        Mdot = recursive.mass_matrix_dot(p, q, qd)
        return {
            "M": recursive.mass_matrix(p, q),
            "Mdot": Mdot,
            "D": D,
            "Ddot": Ddot,
            "Dbar": D @ Vqd,
            "Ctilde": Mdot + D @ Vqd,
            "Dtilde": Ddot @ Vqd + D @ lagrange.velocity_factor(qdd),
            "G_q": recursive.gravity_jacobian(p, q),
        }

    def matrices_b(self, x_b, payload: float) -> ModelBMatrices:
        """Model B as ``A(x) x + B(x) u + c(q)`` with the Psi matrices of methods §2.4."""
        n, m = self.n, self.motors
        q, qd, qdd = self.split_state(x_b)
        p = self.params(payload)
        t = self.torque_derivative_terms(q, qd, qdd, payload, _p=p)
        H = t["M"] + np.diag(m.J_r)
        Hinv = np.linalg.inv(H)
        RL = np.diag(m.R_L)
        Psi2 = -Hinv @ (np.diag(m.B_r + m.R_L * m.J_r) + RL @ t["M"] + t["Ctilde"])
        Psi1 = -Hinv @ (np.diag(m.R_L * m.B_r + m.K_E) + RL @ t["Dbar"] + t["Dtilde"] + t["G_q"])
        B_theta = Hinv @ np.diag(m.K_u)
        G = recursive.gravity(p, q)
        if self.gravity_form == "factored":
            Psi0 = -Hinv @ RL @ self.gravity_factor(q, payload)
            gamma = np.zeros(n)
        else:
            Psi0 = np.zeros((n, n))
            gamma = -Hinv @ (m.R_L * G)
        A = np.zeros((3 * n, 3 * n))
        B = np.zeros((3 * n, n))
        c = np.zeros(3 * n)
        for i in range(n):
            A[3 * i, 3 * i + 1] = 1.0
            A[3 * i + 1, 3 * i + 2] = 1.0
            A[3 * i + 2, 0::3] = Psi0[i]
            A[3 * i + 2, 1::3] = Psi1[i]
            A[3 * i + 2, 2::3] = Psi2[i]
            B[3 * i + 2] = B_theta[i]
            c[3 * i + 2] = gamma[i]
        return ModelBMatrices(Psi0=Psi0, Psi1=Psi1, Psi2=Psi2, B_theta=B_theta, gamma=gamma, A=A, B=B, c=c)

    # -- reporting -------------------------------------------------------------------------------
    def describe(self) -> dict:
        """Parameters, derived quantities and state layouts, JSON-serialisable."""
        r = self.robot
        joints = []
        for j in r.joints:
            joints.append({
                "name": j.name,
                "type": j.type,
                **({"dh": {"a": j.dh.a, "alpha": j.dh.alpha, "d": j.dh.d, "offset": j.dh.offset}}
                   if j.frame is None else  # a joint placement (URDF form)
                   {"origin": {"xyz": j.frame.translation.tolist(), "rotation": j.frame.rotation.tolist()},
                    "axis": j.frame.axis.tolist()}),
                "limits": {"q": list(j.q_limits), "qd": list(j.qd_limits)},
                "link": {"mass": j.link.mass, "com": j.link.com.tolist(), "inertia": j.link.inertia.tolist()},
                "motor": {
                    "rotor_inertia": j.motor.rotor_inertia,
                    "viscous_friction": j.motor.viscous_friction,
                    "torque_constant": j.motor.torque_constant,
                    "back_emf_constant": j.motor.back_emf_constant,
                    "resistance": j.motor.resistance,
                    "inductance": j.motor.inductance,
                    "gear_ratio": j.motor.gear_ratio,
                    "voltage_limit": j.motor.voltage_limit,
                },
            })
        q0 = np.zeros(r.n)
        lo, hi = r.payload.mass_range
        return {
            "name": r.name,
            "description": r.description,
            "source": r.source,
            "n_joints": r.n,
            "gravity": r.gravity.tolist(),
            "joints": joints,
            "payload": {"mass_range": list(r.payload.mass_range), "com": r.payload.com.tolist()},
            "derived": self.motors.derived(),
            "at_zero_pose": {
                f"mass_matrix_{lbl}": self.mass_matrix(q0, mass).tolist() for lbl, mass in (("min_payload", lo), ("max_payload", hi))
            } | {
                f"gravity_{lbl}": self.gravity(q0, mass).tolist() for lbl, mass in (("min_payload", lo), ("max_payload", hi))
            },
            "state_layout": {"A": self.state_labels("A"), "B": self.state_labels("B")},
            "gravity_form": self.gravity_form,
        }


def build_model(robot: Robot, gravity_form: str = "additive") -> IntegratedModel:
    """Build the integrated model of ``robot`` (methods §2). See :class:`IntegratedModel`."""
    return IntegratedModel(robot=robot, gravity_form=gravity_form)
