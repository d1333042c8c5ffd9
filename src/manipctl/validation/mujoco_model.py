"""The same arm in MuJoCo: links, joints, gravity and one ``dcmotor`` actuator per joint (MJCF text).

Used by tests/validation to cross-check manipctl's integrated model A (methods §2.3, §2.5)::

    H qdd = K_r i_a - B_r qd - coriolis(q, qd) - G(q),     L_a di_a/dt = u - R_a i_a - K_b n qd

against an independent simulator. ``mujoco`` (>= 3.7, the first release with ``dcmotor``) is a test
dependency only: it is imported inside the functions that need it, never at module level.

What MuJoCo's ``dcmotor`` is (read in MuJoCo's own sources and documentation, google-deepmind/mujoco
3.12.0-31-ga7255075b: doc/XMLreference.rst "actuator/dcmotor", the technical note doc/dcmotor/dcmotor.tex
(rendered at mujoco.readthedocs.io/en/latest/_static/dcmotor.pdf) §1.1.1 "Inductance" and §2.2 "Stateful
Current", src/engine/engine_forward.c ``mjDYN_DCMOTOR`` / ``mjGAIN_DCMOTOR`` / ``mjBIAS_DCMOTOR``,
src/engine/engine_support.c ``mj_nextActivation``, src/user/user_objects.cc; the same code in the 3.7.0
tag, where ``dcmotor`` and actuator-level ``armature``/``damping`` were added):

* ``input`` defaults to ``"voltage"``: ``ctrl`` is the terminal voltage v (V).
* ``inductance="L 0"`` adds one activation state, the armature current i (A), with
  ``di/dt = (v/R - (K/R) omega - i) / t_e``, ``t_e = L/R``, i.e. ``L di/dt = v - R i - K omega``, where
  ``omega = actuator_velocity = gear * qd`` is the motor-shaft speed.
* the actuator force (motor-shaft torque) is ``K i``; the joint receives ``gear * K i``.
* ``motorconst="Kt Ke"``: one effective constant ``K = sqrt(Kt Ke)`` is used for *both* the torque and
  the back-emf (a single value means K itself).
* actuator ``armature`` and ``damping`` are the rotor's inertia and viscous drag on the motor side; the
  compiler reflects both through the gear, ``armature * gear^2`` into the joint's inertia and
  ``damping * gear^2`` into its passive force.

The parameter mapping (manipctl ``Motor`` -> ``dcmotor``) is therefore exact:

=================================  =====================================================
manipctl                            MuJoCo
=================================  =====================================================
``gear_ratio`` (theta_m = n q)      ``gear`` (actuator length = gear * q)
``rotor_inertia`` J_m               ``armature`` (reflected: J_r = J_m n^2)
``viscous_friction`` B_m            ``damping`` (reflected: B_r = B_m n^2)
``resistance`` R_a                  ``resistance``
``inductance`` L_a                  ``inductance="L_a 0"``
K_a, K_b                            ``motorconst`` K = sqrt(K_a K_b), see below
u (V), i_a (A)                      ``ctrl = s u``, ``act = s i_a``, s = K_a / K
=================================  =====================================================

MuJoCo has one motor constant where manipctl has two. With ``K = sqrt(K_a K_b)`` and MuJoCo's current and
voltage scaled by ``s = K_a / K`` (``i_mj = s i_a``, ``v_mj = s u``) the two models are the same equations:
``K i_mj = K_a i_a`` and ``L di_mj/dt = s (u - R i_a - K_b omega) = v_mj - R i_mj - K omega`` (since
``s K_b = K``). For K_a = K_b (every catalog robot) s = 1 and nothing is scaled.

Two things have no exact MuJoCo counterpart, both immaterial for the catalog robots:

* a link of zero mass: MuJoCo refuses a jointed body whose mass or principal inertias are below
  ``mjMINVAL`` (src/user/user_model.cc ``CheckBodyMassInertia``), so such a link gets
  :data:`MASSLESS_LINK_MASS` at its centre of mass. For puma3's waist link (mass 0, COM at the base
  origin on the waist axis) that point never moves and the mass changes nothing.
* numerics, not physics: MuJoCo always uses ``actearly`` for ``dcmotor`` (user_objects.cc), so the torque
  of each evaluation is ``K`` times the current predicted one step ahead, ``i + (di/dt) t_e (1 - exp(-h/t_e))``,
  and it advances the current with ``t_e (1 - exp(-h/t_e))`` times the integrator's slope (exact for
  Euler, not for RK4). Both make MuJoCo's dcmotor trajectories first-order accurate in the timestep h,
  with RK4 too (docs/validation.md gives the measured rates).

The centres of mass, inertia tensors and payload are taken from
:func:`manipctl.dynamics.params.rigid_body_params` (the payload point mass folded into the last link), and
each body's principal moments and axes are computed here (``diaginertia`` + ``quat``), not by MuJoCo's
compiler from ``fullinertia``, whose diagonalisation in MuJoCo 3.7 is accurate to about 1e-9 only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from manipctl.description.robot import Robot
from manipctl.dynamics.params import rigid_body_params

__all__ = ["MASSLESS_LINK_MASS", "MujocoArm", "body_placements", "mujoco_arm", "mjcf"]

#: Mass (kg) given to a link of zero mass, which MuJoCo cannot represent (see the module docstring).
MASSLESS_LINK_MASS = 1e-9


def _num(x) -> str:
    """Space-separated floats written exactly (shortest round-trip repr)."""
    return " ".join(repr(float(v)) for v in np.ravel(x))


def _quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a proper rotation matrix (Shepperd's method)."""
    R = np.asarray(R, float)
    tr = np.trace(R)
    k = int(np.argmax([tr, R[0, 0], R[1, 1], R[2, 2]]))
    if k == 0:
        s = 2.0 * np.sqrt(1.0 + tr)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    elif k == 1:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
    elif k == 2:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s]
    q = np.array(q)
    return q / np.linalg.norm(q)


def _rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def body_placements(robot: Robot) -> list[dict[str, np.ndarray]]:
    """Where each link's MuJoCo body sits, and where its manipctl link frame sits inside that body.

    MuJoCo puts a hinge at its body's origin and turns the body about a fixed axis. Returns one dict per
    joint: ``pos`` (3,), ``rot`` (3, 3), the body's placement in its parent body (the world for joint 1)
    at q = 0; ``axis`` (3,), the hinge axis in the body frame; ``link_pos`` (3,) and ``link_rot`` (3, 3),
    the manipctl link frame i (where the link's inertials are given) in the body frame.

    * placement form (URDF, :mod:`manipctl.dynamics.frames`): ``^{i-1}T_i = [R_i, p_i] Rot(a_i, q_i)``; the
      body frame is the joint frame itself, the link frame is the body frame.
    * standard D-H, ``A_i = Rot_z(q_i + offset_i) Trans_z(d_i) Trans_x(a_i) Rot_x(alpha_i)``: body i is
      frame i-1 turned by ``offset_i`` (hinge about its z); the link frame i is ``Trans(a_i, 0, d_i)
      Rot_x(alpha_i)`` in it, and body i+1 sits there.
    """
    out = []
    if robot.kinematics == "frames":
        for j in robot.joints:
            f = j.frame
            out.append({"pos": f.translation.copy(), "rot": f.rotation.copy(), "axis": f.axis.copy(),
                        "link_pos": np.zeros(3), "link_rot": np.eye(3)})
        return out
    prev_pos, prev_rot = np.zeros(3), np.eye(3)  # link frame i-1 in body i-1 (base: the world)
    for j in robot.joints:
        dh = j.dh
        link_pos = np.array([dh.a, 0.0, dh.d])
        link_rot = _rot_x(dh.alpha)
        out.append({"pos": prev_pos, "rot": prev_rot @ _rot_z(dh.offset), "axis": np.array([0.0, 0.0, 1.0]),
                    "link_pos": link_pos, "link_rot": link_rot})
        prev_pos, prev_rot = link_pos, link_rot
    return out


@dataclass(frozen=True)
class MujocoArm:
    """An MJCF model of a manipctl robot and the scalings between the two models' motor variables.

    Attributes
    ----------
    xml : str
        The MJCF text (one hinge ``j{i}`` per joint, one ``dcmotor`` ``m{i}`` per joint, in joint order;
        no geoms, so no contacts).
    joint_names : tuple of str
        The manipctl joint names, in the order of ``qpos``, ``ctrl`` and ``act``.
    current_scale : ndarray, shape (N,)
        ``s = K_a / sqrt(K_a K_b)``: MuJoCo's ``ctrl = s u`` and ``act = s i_a`` (1 where K_a = K_b).
    """

    xml: str
    joint_names: tuple[str, ...]
    current_scale: np.ndarray

    def ctrl(self, voltage) -> np.ndarray:
        """MuJoCo ``ctrl`` for manipctl's drive voltages ``u`` (N,), V."""
        return self.current_scale * np.asarray(voltage, float)

    def act(self, current) -> np.ndarray:
        """MuJoCo ``act`` (its current states) for manipctl's armature currents ``i_a`` (N,), A."""
        return self.current_scale * np.asarray(current, float)

    def current(self, act) -> np.ndarray:
        """manipctl's armature currents from MuJoCo's ``act`` (N,) or (T, N), A."""
        return np.asarray(act, float) / self.current_scale

    def model(self, timestep: float = 1e-4, integrator: str = "RK4"):
        """Compile to a ``mujoco.MjModel`` with this ``timestep`` (s) and ``integrator`` (imports mujoco)."""
        import mujoco

        m = mujoco.MjModel.from_xml_string(self.xml)
        m.opt.timestep = float(timestep)
        m.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
        return m


def mjcf(robot: Robot, payload: float = 0.0, *, timestep: float = 1e-4, integrator: str = "RK4") -> str:
    """The MJCF text of :func:`mujoco_arm` (see there)."""
    return mujoco_arm(robot, payload, timestep=timestep, integrator=integrator).xml


def mujoco_arm(robot: Robot, payload: float = 0.0, *, timestep: float = 1e-4,
               integrator: str = "RK4") -> MujocoArm:
    """Build the MuJoCo model of ``robot`` carrying ``payload`` kg (see the module docstring).

    Parameters
    ----------
    robot : Robot
    payload : float
        Payload point mass, kg, at ``robot.payload.com`` in the last link frame (folded into the last body).
    timestep : float
        ``<option timestep>``, s.
    integrator : str
        ``<option integrator>``: ``"RK4"``, ``"Euler"``, ``"implicit"`` or ``"implicitfast"``.

    Returns
    -------
    MujocoArm
        The MJCF text and the motor-variable scalings. Joints are unlimited (the cross-check is of the
        dynamics; manipctl's model has no joint stops either) and the voltage is not clamped (manipctl's
        model A has no voltage limit; the controllers apply it).
    """
    p = rigid_body_params(robot, payload)
    places = body_placements(robot)
    n = robot.n
    lines = [f'<mujoco model="{robot.name}">',
             '  <compiler angle="radian" autolimits="true" inertiafromgeom="false" balanceinertia="false"/>',
             f'  <option timestep="{float(timestep)!r}" integrator="{integrator}" gravity="{_num(p.gravity)}">',
             '    <flag contact="disable"/>',
             '  </option>',
             '  <worldbody>']
    scale = np.ones(n)
    actuators = []
    for i, (jt, pl) in enumerate(zip(robot.joints, places)):
        m = float(p.mass[i])
        com = p.first_moment[i] / m if m > 0.0 else np.zeros(3)
        # inertia about the COM in link-frame axes (parallel-axis theorem backwards), then in body axes
        I_com = p.inertia_origin[i] - m * (np.dot(com, com) * np.eye(3) - np.outer(com, com))
        Rl = pl["link_rot"]
        I_body = Rl @ I_com @ Rl.T
        com_body = pl["link_pos"] + Rl @ com
        if m <= 0.0:
            m = MASSLESS_LINK_MASS
        # principal axes computed here rather than by MuJoCo's compiler from ``fullinertia``: MuJoCo 3.7's
        # diagonalisation is accurate to ~1e-9 only (3e-9 in puma3's mass matrix with a payload)
        moments, axes = np.linalg.eigh(0.5 * (I_body + I_body.T))
        if np.linalg.det(axes) < 0.0:
            axes[:, 0] = -axes[:, 0]
        ind = "  " * (i + 2)
        lines += [f'{ind}<body name="link{i + 1}" pos="{_num(pl["pos"])}" quat="{_num(_quat(pl["rot"]))}">',
                  f'{ind}  <joint name="j{i + 1}" type="hinge" axis="{_num(pl["axis"])}" limited="false"/>',
                  f'{ind}  <inertial pos="{_num(com_body)}" quat="{_num(_quat(axes))}" mass="{m!r}" '
                  f'diaginertia="{_num(moments)}"/>']
        mo = jt.motor
        ka, kb = float(mo.torque_constant), float(mo.back_emf_constant)
        k = ka if ka == kb else float(np.sqrt(ka * kb))
        scale[i] = ka / k
        actuators.append(
            f'    <dcmotor name="m{i + 1}" joint="j{i + 1}" gear="{float(mo.gear_ratio)!r}" '
            f'motorconst="{k!r}" resistance="{float(mo.resistance)!r}" inductance="{float(mo.inductance)!r} 0" '
            f'armature="{float(mo.rotor_inertia)!r}" damping="{float(mo.viscous_friction)!r}"/>')
    for i in reversed(range(n)):
        lines.append("  " * (i + 2) + "</body>")
    lines += ['  </worldbody>', '  <actuator>', *actuators, '  </actuator>', '</mujoco>', '']
    scale.setflags(write=False)
    return MujocoArm(xml="\n".join(lines), joint_names=robot.joint_names, current_scale=scale)
