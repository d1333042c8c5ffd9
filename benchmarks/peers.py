"""The same arm, the same move, in the tools a user would otherwise write the loop with.

Every peer is built from manipctl's :class:`~manipctl.description.robot.Robot` and the *true* rigid-body
parameters of the scenario (payload included, :func:`manipctl.dynamics.params.rigid_body_params`), via
the D-H table: joint i turns about its own z axis; the fixed part of D-H row i,
``T_i = Rot_z(offset_i) Trans_z(d_i) Trans_x(a_i) Rot_x(alpha_i)``, places joint i+1 in joint i's frame,
and link i's inertial (given in D-H frame i) is moved into joint i's frame through ``T_i``. A URDF arm
(placement form, :mod:`manipctl.dynamics.frames`) gives each joint's placement in its parent's frame and its
axis directly, and its link inertials in the joint frames already: the peers take them as they are.

Two plants are simulated:

* **model A** (the manipctl plant: link dynamics, reflected rotor inertia J_r, viscous friction B_r and
  the armature circuit ``L_a di_a/dt = u - R_a i_a - K_b n qd``), driven by manipctl's own control law
  (the design's :class:`~manipctl.design.runtime.ControllerArrays`: same samples, same law, sampled and
  held, with the acceleration-sensor reading): the Pinocchio loop (``aba`` with ``model.armature = J_r``)
  and the Robotics Toolbox loop (``accel`` with ``Jm G^2 = J_r``). Their trajectories must equal
  manipctl's to round-off.
* **torque-level** (no motor states, what MuJoCo's ``rollout`` can run in its C loop): PD on the desired
  trajectory plus gravity compensation, ``tau = K_p (q_d - q) + K_v (qd_d - qd) + G(q)``, q_d held over
  each step, armature J_r and damping B_r: MuJoCo ``rollout`` (position + velocity actuators, body
  ``gravcomp``) and MuJoCo ``mj_step`` in a Python loop, checked against the same law integrated with
  Pinocchio.

All loops use the classical RK4 with one step of h per control sample (h = the control period here).
"""

from __future__ import annotations

import math

import numpy as np

from manipctl.design.runtime import LINEAR, ROBUST
from manipctl.dynamics.params import RigidBodyParams

_TINY = 1e-12


# ------------------------------------------------------------------------------------------------
# geometry and inertials
# ------------------------------------------------------------------------------------------------
def dh_fixed(row) -> tuple[np.ndarray, np.ndarray]:
    """``(R, p)`` of ``T = Rot_z(offset) Trans_z(d) Trans_x(a) Rot_x(alpha)`` for a D-H row (a, alpha, d, offset)."""
    a, alpha, d, off = (float(v) for v in row)
    co, so = math.cos(off), math.sin(off)
    ca, sa = math.cos(alpha), math.sin(alpha)
    Rz = np.array([[co, -so, 0.0], [so, co, 0.0], [0.0, 0.0, 1.0]])
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]])
    R = Rz @ Rx
    p = Rz @ np.array([a, 0.0, d])
    return R, p


def _is_dh(params: RigidBodyParams) -> bool:
    return np.asarray(params.dh).ndim == 2


def link_inertials(params: RigidBodyParams) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """Per link: ``(mass, com, inertia about the com)`` in the link's *joint* frame (before T_i; in the
    placement form (URDF arms) link i's frame is its joint frame already)."""
    out = []
    for i in range(params.n):
        m = float(params.mass[i])
        h = np.asarray(params.first_moment[i], float)
        Io = np.asarray(params.inertia_origin[i], float)
        c = h / m if m > 0 else np.zeros(3)
        Ic = Io - m * (np.dot(c, c) * np.eye(3) - np.outer(c, c))
        if _is_dh(params):
            R, p = dh_fixed(params.dh[i])
            out.append((m, R @ c + p, R @ Ic @ R.T))
        else:
            out.append((m, c, Ic))
    return out


def joint_placements(params: RigidBodyParams) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per joint: ``(R, p, axis)`` of its frame in the parent joint's frame and its axis (joint-frame
    coordinates). D-H: joint 1 at the base origin, joint i+1 at ``T_i`` of D-H row i, every axis z (the
    frames :func:`link_inertials` uses); placements (URDF arms): the table's own rows."""
    G = np.asarray(params.dh, float)
    if _is_dh(params):
        out, R, p = [], np.eye(3), np.zeros(3)
        for i in range(params.n):
            out.append((R, p, np.array([0.0, 0.0, 1.0])))
            R, p = dh_fixed(G[i])
        return out
    return [(G[i, 0:3].copy(), G[i, 3].copy(), G[i, 4].copy()) for i in range(params.n)]


def motor_arrays(model) -> dict[str, np.ndarray]:
    """Joint-side motor data of an IntegratedModel (J_r, B_r, K_r, R_a, L_a, K_b n)."""
    mo = model.motors
    return {"Jr": np.array(mo.J_r), "Br": np.array(mo.B_r), "Kr": np.array(mo.K_r), "Ra": np.array(mo.resistance),
            "La": np.array(mo.inductance), "Kb": np.array(mo.back_emf_joint)}


# ------------------------------------------------------------------------------------------------
# manipctl's control law, lean numpy (the Python peers' controller)
# ------------------------------------------------------------------------------------------------
def make_law(ca):
    """A fast numpy closure ``law(k, xt) -> u`` of the LINEAR or ROBUST (local / global) law of ``ca``.

    Same formulas as :func:`manipctl.simulation.controllers.control_law_reference` (which the tests
    check against the compiled law), vectorised over the joints.
    """
    kind = int(ca.kind)
    if kind not in (LINEAR, ROBUST):
        raise ValueError(f"benchmark peers implement the linear and robust laws only, got kind {kind}")
    n = ca.n
    K, S, sigma, G, r0, uff = ca.K, ca.S_rows, ca.sigma, ca.G, ca.r0, ca.uff
    eps, gain, variant = ca.eps, ca.layer_gain, int(ca.variant)
    last = ca.n_samples - 1
    use_gain = gain > 0.0

    def law(k, xt):
        k = min(k, last)
        u = uff[k] - K @ xt
        if kind == LINEAR:
            return u
        s = S @ xt
        xi = np.sqrt(((sigma * xt.reshape(n, 3)) ** 2).sum(axis=1))
        rho = r0[k] + G @ xi
        mu = rho * s if variant == 0 else s
        e = np.where(use_gain, np.maximum((rho * rho if variant == 0 else rho) / np.where(use_gain, gain, 1.0),
                                          _TINY), eps)
        phi = np.where(np.abs(mu) > e, -rho * np.sign(mu), -rho * mu / e)
        return u + np.where(rho > 0.0, phi, 0.0)

    return law


# ------------------------------------------------------------------------------------------------
# Pinocchio
# ------------------------------------------------------------------------------------------------
def pinocchio_model(params: RigidBodyParams, armature: np.ndarray):
    """A Pinocchio model of the arm (revolute joints at their placements: D-H or the URDF arm's placement
    table; inertials; armature J_r)."""
    import pinocchio as pin

    model = pin.Model()
    parent = 0
    for i, ((m, c, Ic), (R, p, axis)) in enumerate(zip(link_inertials(params), joint_placements(params))):
        jm = pin.JointModelRZ() if np.array_equal(axis, [0.0, 0.0, 1.0]) else pin.JointModelRevoluteUnaligned(axis)
        jid = model.addJoint(parent, jm, pin.SE3(R, p), f"joint{i + 1}")
        model.appendBodyToJoint(jid, pin.Inertia(m, c, Ic), pin.SE3.Identity())
        parent = jid
    model.gravity = pin.Motion(np.asarray(params.gravity, float), np.zeros(3))
    model.armature = np.asarray(armature, float).copy()
    return model


def pinocchio_model_a_loop(pmodel, mot: dict, x0a: np.ndarray, xd: np.ndarray, law, h: float, n_samples: int):
    """Model A with manipctl's sampled law, RK4 one step per sample (Python loop over ``pin.aba``).

    Returns the final model-A state (3N,) after ``n_samples - 1`` steps and q at every sample (n_samples, N).
    """
    import pinocchio as pin

    data = pmodel.createData()
    aba = pin.aba
    n = pmodel.nq
    Kr, Br, Ra, La, Kb = mot["Kr"], mot["Br"], mot["Ra"], mot["La"], mot["Kb"]
    q = x0a[0::3].copy()
    qd = x0a[1::3].copy()
    ia = x0a[2::3].copy()
    xt = np.empty(3 * n)
    hh, h6 = 0.5 * h, h / 6.0
    Q = np.empty((n_samples, n))
    for k in range(n_samples):
        Q[k] = q
        a1 = aba(pmodel, data, q, qd, Kr * ia - Br * qd).copy()
        xt[0::3] = q - xd[k, 0]
        xt[1::3] = qd - xd[k, 1]
        xt[2::3] = a1 - xd[k, 2]
        if k == n_samples - 1:
            break
        u = law(k, xt)
        c1 = (u - Ra * ia - Kb * qd) / La
        q2, qd2, ia2 = q + hh * qd, qd + hh * a1, ia + hh * c1
        a2 = aba(pmodel, data, q2, qd2, Kr * ia2 - Br * qd2).copy()
        c2 = (u - Ra * ia2 - Kb * qd2) / La
        q3, qd3, ia3 = q + hh * qd2, qd + hh * a2, ia + hh * c2
        a3 = aba(pmodel, data, q3, qd3, Kr * ia3 - Br * qd3).copy()
        c3 = (u - Ra * ia3 - Kb * qd3) / La
        q4, qd4, ia4 = q + h * qd3, qd + h * a3, ia + h * c3
        a4 = aba(pmodel, data, q4, qd4, Kr * ia4 - Br * qd4)
        c4 = (u - Ra * ia4 - Kb * qd4) / La
        q = q + h6 * (qd + 2.0 * qd2 + 2.0 * qd3 + qd4)
        qd = qd + h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        ia = ia + h6 * (c1 + 2.0 * c2 + 2.0 * c3 + c4)
    out = np.empty(3 * n)
    out[0::3], out[1::3], out[2::3] = q, qd, ia
    return out, Q


def pinocchio_torque_loop(pmodel, Br: np.ndarray, kp: np.ndarray, kv: np.ndarray, q0: np.ndarray,
                          qref: np.ndarray, qdref: np.ndarray, h: float):
    """The torque-level reference of the MuJoCo peers: PD + gravity compensation, RK4.

    Returns q after every step (n_steps, N) and the final qd."""
    import pinocchio as pin

    data = pmodel.createData()
    q = q0.copy()
    qd = np.zeros_like(q0)

    def acc(q, qd, qr, qdr):
        tau = kp * (qr - q) + kv * (qdr - qd) + pin.computeGeneralizedGravity(pmodel, data, q) - Br * qd
        return pin.aba(pmodel, data, q, qd, tau).copy()

    Q = np.empty((qref.shape[0], q0.shape[0]))
    for k in range(qref.shape[0]):
        qr, qdr = qref[k], qdref[k]
        a1 = acc(q, qd, qr, qdr)
        q2, qd2 = q + 0.5 * h * qd, qd + 0.5 * h * a1
        a2 = acc(q2, qd2, qr, qdr)
        q3, qd3 = q + 0.5 * h * qd2, qd + 0.5 * h * a2
        a3 = acc(q3, qd3, qr, qdr)
        q4, qd4 = q + h * qd3, qd + h * a3
        a4 = acc(q4, qd4, qr, qdr)
        q = q + h / 6.0 * (qd + 2 * qd2 + 2 * qd3 + qd4)
        qd = qd + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
        Q[k] = q
    return Q, qd


# ------------------------------------------------------------------------------------------------
# Robotics Toolbox
# ------------------------------------------------------------------------------------------------
def rtb_robot(params: RigidBodyParams, model):
    """A Robotics Toolbox DHRobot: the D-H rows, inertials about the COM in D-H frame i, motor inertia
    ``Jm G^2 = J_r`` (the toolbox adds it to M), no toolbox friction (B_r is applied in the loop)."""
    import roboticstoolbox as rtb

    mo = model.motors
    links = []
    for i in range(params.n):
        a, alpha, d, off = (float(v) for v in params.dh[i])
        m = float(params.mass[i])
        h = np.asarray(params.first_moment[i], float)
        Io = np.asarray(params.inertia_origin[i], float)
        c = h / m if m > 0 else np.zeros(3)
        Ic = Io - m * (np.dot(c, c) * np.eye(3) - np.outer(c, c))
        links.append(rtb.RevoluteDH(d=d, a=a, alpha=alpha, offset=off, m=m, r=c, I=Ic,
                                    Jm=float(mo.rotor_inertia[i]), G=float(mo.gear_ratio[i]), B=0.0, Tc=[0.0, 0.0]))
    robot = rtb.DHRobot(links, name="bench")
    robot.gravity = np.asarray(params.gravity, float)
    return robot


def rtb_model_a_loop(robot, mot: dict, x0a, xd, law, h, n_samples):
    """As :func:`pinocchio_model_a_loop` with ``robot.accel`` (Walker-Orin method 1 over the toolbox RNE)."""
    n = robot.n
    Kr, Br, Ra, La, Kb = mot["Kr"], mot["Br"], mot["Ra"], mot["La"], mot["Kb"]
    q, qd, ia = x0a[0::3].copy(), x0a[1::3].copy(), x0a[2::3].copy()
    xt = np.empty(3 * n)
    hh, h6 = 0.5 * h, h / 6.0
    acc = robot.accel
    Q = np.empty((n_samples, n))
    for k in range(n_samples):
        Q[k] = q
        a1 = acc(q, qd, Kr * ia - Br * qd)
        xt[0::3], xt[1::3], xt[2::3] = q - xd[k, 0], qd - xd[k, 1], a1 - xd[k, 2]
        if k == n_samples - 1:
            break
        u = law(k, xt)
        c1 = (u - Ra * ia - Kb * qd) / La
        q2, qd2, ia2 = q + hh * qd, qd + hh * a1, ia + hh * c1
        a2 = acc(q2, qd2, Kr * ia2 - Br * qd2)
        c2 = (u - Ra * ia2 - Kb * qd2) / La
        q3, qd3, ia3 = q + hh * qd2, qd + hh * a2, ia + hh * c2
        a3 = acc(q3, qd3, Kr * ia3 - Br * qd3)
        c3 = (u - Ra * ia3 - Kb * qd3) / La
        q4, qd4, ia4 = q + h * qd3, qd + h * a3, ia + h * c3
        a4 = acc(q4, qd4, Kr * ia4 - Br * qd4)
        c4 = (u - Ra * ia4 - Kb * qd4) / La
        q = q + h6 * (qd + 2.0 * qd2 + 2.0 * qd3 + qd4)
        qd = qd + h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        ia = ia + h6 * (c1 + 2.0 * c2 + 2.0 * c3 + c4)
    out = np.empty(3 * n)
    out[0::3], out[1::3], out[2::3] = q, qd, ia
    return out, Q


# ------------------------------------------------------------------------------------------------
# MuJoCo
# ------------------------------------------------------------------------------------------------
def _quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix."""
    w = math.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2.0
    x = math.copysign(math.sqrt(max(0.0, 1.0 + R[0, 0] - R[1, 1] - R[2, 2])) / 2.0, R[2, 1] - R[1, 2])
    y = math.copysign(math.sqrt(max(0.0, 1.0 - R[0, 0] + R[1, 1] - R[2, 2])) / 2.0, R[0, 2] - R[2, 0])
    z = math.copysign(math.sqrt(max(0.0, 1.0 - R[0, 0] - R[1, 1] + R[2, 2])) / 2.0, R[1, 0] - R[0, 1])
    qv = np.array([w, x, y, z])
    return qv / np.linalg.norm(qv)


def mjcf(params: RigidBodyParams, Jr: np.ndarray, Br: np.ndarray, kp: np.ndarray, kv: np.ndarray, h: float,
         gravcomp: bool = True) -> str:
    """MJCF of the arm: nested bodies at the joint placements (D-H or the placement table), hinge joints about
    their axes (z in D-H), the inertials
    (``fullinertia`` about the COM in the joint frame), ``armature = J_r``, ``damping = B_r``, body
    ``gravcomp``, one position (kp) and one velocity (kv) actuator per joint, RK4 at step h, no contacts."""
    fmt = lambda v: " ".join(repr(float(x)) for x in v)  # noqa: E731
    lines = ['<mujoco model="manipctl_bench">',
             f'  <option timestep="{float(h)!r}" integrator="RK4" gravity="{fmt(params.gravity)}">',
             '    <flag contact="disable"/>', "  </option>", "  <worldbody>"]
    inert = link_inertials(params)
    indent = "    "
    for i, ((m, c, Ic), (R_prev, p_prev, axis)) in enumerate(zip(inert, joint_placements(params))):
        m_eff = max(m, 1e-9)  # MuJoCo needs a positive body mass (puma3's link 1 has m = 0; its com is on the axis)
        full = [Ic[0, 0], Ic[1, 1], Ic[2, 2], Ic[0, 1], Ic[0, 2], Ic[1, 2]]
        full = [max(v, 1e-12) if k < 3 else v for k, v in enumerate(full)]
        gc = ' gravcomp="1"' if gravcomp else ""
        lines.append(f'{indent}<body name="link{i + 1}" pos="{fmt(p_prev)}" quat="{fmt(_quat(R_prev))}"{gc}>')
        lines.append(f'{indent}  <joint name="j{i + 1}" type="hinge" axis="{fmt(axis)}" armature="{float(Jr[i])!r}" '
                     f'damping="{float(Br[i])!r}" limited="false"/>')
        lines.append(f'{indent}  <inertial pos="{fmt(c)}" mass="{m_eff!r}" fullinertia="{fmt(full)}"/>')
        indent += "  "
    for i in range(len(inert) - 1, -1, -1):
        indent = indent[:-2]
        lines.append(f"{indent}</body>")
    lines.append("  </worldbody>")
    lines.append("  <actuator>")
    for i in range(len(inert)):
        lines.append(f'    <position joint="j{i + 1}" kp="{float(kp[i])!r}" ctrllimited="false"/>')
    for i in range(len(inert)):
        lines.append(f'    <velocity joint="j{i + 1}" kv="{float(kv[i])!r}" ctrllimited="false"/>')
    lines.append("  </actuator>")
    lines.append("</mujoco>")
    return "\n".join(lines)


def mujoco_setup(xml: str, q0: np.ndarray):
    import mujoco

    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    data.qpos[:] = q0
    data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state0, spec)
    return model, data, state0


def mujoco_rollout(model, data, state0: np.ndarray, control: np.ndarray):
    """``mujoco.rollout`` of the control sequence (n_steps, 2N); returns qpos after every step (n_steps, N)
    and the final qvel (the full-physics state is laid out time, qpos, qvel, ...)."""
    from mujoco import rollout

    state, _ = rollout.rollout(model, data, state0[None, :], control[None, :, :])
    n = model.nq
    return state[0, :, 1:1 + n].copy(), state[0, -1, 1 + n:1 + 2 * n].copy()


def mujoco_step_loop(model, data, state0: np.ndarray, control: np.ndarray):
    """``mj_step`` in a Python loop (control written each step); returns qpos after every step and the
    final qvel, as :func:`mujoco_rollout`."""
    import mujoco

    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    mujoco.mj_setState(model, data, state0, spec)
    step = mujoco.mj_step
    ctrl = data.ctrl
    Q = np.empty((control.shape[0], model.nq))
    for k in range(control.shape[0]):
        ctrl[:] = control[k]
        step(model, data)
        Q[k] = data.qpos
    return Q, data.qvel.copy()
