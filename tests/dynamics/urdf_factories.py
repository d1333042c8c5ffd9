"""URDF writers for the URDF dynamics tests: random chains and the D-H -> URDF form of a catalog arm.

Loaded by ``test_urdf_dynamics.py`` under the name ``urdf_factories`` (the suite runs with
``--import-mode=importlib``).

* :func:`random_urdf` writes a seeded random URDF tree: a ``world`` link above ``base_link``, revolute
  and continuous joints with random placements (``xyz``, ``rpy``) and axes (aligned and general), fixed
  joints with massive intermediate links between them, a massive link fixed beside the chain, a moving
  side branch off the chain (locked at zero by manipctl), and a ``tool`` link fixed beyond the last
  moving joint, as the tip. Every inertial has a random pose and a physical inertia.
* :func:`dh_robot_to_urdf` writes a D-H robot as URDF: link i's frame is D-H frame i-1 turned by
  ``q_i``; joint i's origin is the fixed part ``Trans_z(d) Trans_x(a) Rot_x(alpha)`` of row i-1 times
  ``Rot_z(offset_i)``; link inertials get the pose of the fixed part of their own row; a ``flange`` link
  fixed to the last link at D-H frame N carries the payload point.
"""

from __future__ import annotations

import numpy as np

MOTOR = {"rotor_inertia": 2.0e-4, "viscous_friction": 1.0e-3, "torque_constant": 0.2,
         "back_emf_constant": 0.2, "resistance": 1.5, "inductance": 3.0e-3, "gear_ratio": 80.0,
         "voltage_limit": 48.0}


def rpy_of(R: np.ndarray) -> tuple[float, float, float]:
    """URDF roll, pitch, yaw of a rotation (R = Rz(y) Ry(p) Rx(r)), away from pitch = +-pi/2."""
    p = float(np.arcsin(-np.clip(R[2, 0], -1.0, 1.0)))
    r = float(np.arctan2(R[2, 1], R[2, 2]))
    y = float(np.arctan2(R[1, 0], R[0, 0]))
    return r, p, y


def _v(x) -> str:
    return " ".join(repr(float(v)) for v in x)


def _inertial(mass: float, xyz, rpy, inertia: np.ndarray) -> str:
    I = np.asarray(inertia, dtype=float).tolist()
    return (f'<inertial><origin xyz="{_v(xyz)}" rpy="{_v(rpy)}"/><mass value="{float(mass)!r}"/>'
            f'<inertia ixx="{I[0][0]!r}" ixy="{I[0][1]!r}" ixz="{I[0][2]!r}" iyy="{I[1][1]!r}" '
            f'iyz="{I[1][2]!r}" izz="{I[2][2]!r}"/></inertial>')


def _random_inertial(rng) -> str:
    dims = rng.uniform(0.05, 0.5, 3)  # a solid box: principal moments satisfy the triangle inequality
    m = float(rng.uniform(0.3, 6.0))
    moments = m / 12.0 * np.array([dims[1] ** 2 + dims[2] ** 2, dims[0] ** 2 + dims[2] ** 2,
                                   dims[0] ** 2 + dims[1] ** 2])
    return _inertial(m, rng.uniform(-0.3, 0.3, 3), rng.uniform(-np.pi, np.pi, 3), np.diag(moments))


def _random_axis(rng) -> np.ndarray:
    kind = rng.integers(0, 3)
    if kind == 0:
        a = np.zeros(3)
        a[rng.integers(0, 3)] = rng.choice([-1.0, 1.0])
        return a
    a = rng.normal(size=3)
    return a / np.linalg.norm(a)


def random_urdf(rng, n: int) -> tuple[str, list[str], list[str]]:
    """``(urdf text, moving chain joint names, off-chain moving joint names)`` for ``n`` chain joints."""
    links = ['<link name="world">' + _random_inertial(rng) + '</link>', '<link name="base_link"/>']
    joints = ['<joint name="world_to_base" type="fixed"><parent link="world"/><child link="base_link"/>'
              f'<origin xyz="{_v(rng.uniform(-1, 1, 3))}" rpy="{_v(rng.uniform(-1, 1, 3))}"/></joint>']
    names, side = [], []
    parent = "base_link"
    for i in range(n):
        if rng.uniform() < 0.4:  # a fixed intermediate link with mass and an offset
            mid = f"mid{i}"
            links.append(f'<link name="{mid}">{_random_inertial(rng)}</link>')
            joints.append(f'<joint name="fix{i}" type="fixed"><parent link="{parent}"/><child link="{mid}"/>'
                          f'<origin xyz="{_v(rng.uniform(-0.5, 0.5, 3))}" rpy="{_v(rng.uniform(-3, 3, 3))}"/>'
                          '</joint>')
            parent = mid
        child = f"link{i + 1}"
        links.append(f'<link name="{child}">{_random_inertial(rng)}</link>')
        jtype = "continuous" if rng.uniform() < 0.3 else "revolute"
        limit = '<limit lower="-2.5" upper="2.5" effort="100" velocity="3"/>' if jtype == "revolute" else \
            '<limit effort="100" velocity="3"/>'
        name = f"j{i + 1}"
        joints.append(f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/><child link="{child}"/>'
                      f'<origin xyz="{_v(rng.uniform(-0.5, 0.5, 3))}" rpy="{_v(rng.uniform(-3, 3, 3))}"/>'
                      f'<axis xyz="{_v(_random_axis(rng))}"/>{limit}</joint>')
        names.append(name)
        parent = child
        if i == n // 2:  # beside the chain: a fixed massive link and a moving branch
            links.append(f'<link name="camera">{_random_inertial(rng)}</link>')
            joints.append(f'<joint name="camera_mount" type="fixed"><parent link="{child}"/>'
                          f'<child link="camera"/><origin xyz="{_v(rng.uniform(-0.3, 0.3, 3))}" '
                          f'rpy="{_v(rng.uniform(-3, 3, 3))}"/></joint>')
            links.append(f'<link name="finger">{_random_inertial(rng)}</link>')
            joints.append(f'<joint name="finger_joint" type="revolute"><parent link="{child}"/>'
                          f'<child link="finger"/><origin xyz="{_v(rng.uniform(-0.3, 0.3, 3))}" '
                          f'rpy="{_v(rng.uniform(-3, 3, 3))}"/><axis xyz="0 1 0"/>'
                          '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>')
            side.append("finger_joint")
    links.append(f'<link name="tool">{_random_inertial(rng)}</link>')
    joints.append(f'<joint name="tool_mount" type="fixed"><parent link="{parent}"/><child link="tool"/>'
                  f'<origin xyz="{_v(rng.uniform(-0.2, 0.2, 3))}" rpy="{_v(rng.uniform(-3, 3, 3))}"/></joint>')
    text = '<?xml version="1.0"?>\n<robot name="random">\n  ' + "\n  ".join(links + joints) + "\n</robot>\n"
    return text, names, side


def _fixed_part(a: float, alpha: float, d: float) -> np.ndarray:
    ca, sa = np.cos(alpha), np.sin(alpha)
    return np.array([[1.0, 0.0, 0.0, a], [0.0, ca, -sa, 0.0], [0.0, sa, ca, d], [0.0, 0.0, 0.0, 1.0]])


def _rot_z(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0.0, 0.0], [s, c, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])


def dh_robot_to_urdf(robot) -> str:
    """The URDF of a standard-D-H robot (see the module notes); link names ``link0`` .. ``linkN``,
    joint names the robot's, ``flange`` at D-H frame N."""
    links = ['<link name="link0"/>']
    joints = []
    F_prev = np.eye(4)
    for i, jt in enumerate(robot.joints):
        dh = jt.dh
        O = F_prev @ _rot_z(dh.offset)
        F = _fixed_part(dh.a, dh.alpha, dh.d)
        c = F[:3, :3] @ np.asarray(jt.link.com, float) + F[:3, 3]
        links.append(f'<link name="link{i + 1}">'
                     + _inertial(float(jt.link.mass), c, rpy_of(F[:3, :3]), np.asarray(jt.link.inertia, float))
                     + '</link>')
        lo, hi = jt.q_limits
        joints.append(f'<joint name="{jt.name}" type="revolute"><parent link="link{i}"/>'
                      f'<child link="link{i + 1}"/><origin xyz="{_v(O[:3, 3])}" rpy="{_v(rpy_of(O[:3, :3]))}"/>'
                      f'<axis xyz="0 0 1"/><limit lower="{lo!r}" upper="{hi!r}" effort="100" '
                      f'velocity="{jt.qd_limits[1]!r}"/></joint>')
        F_prev = F
    links.append('<link name="flange"/>')
    joints.append(f'<joint name="flange_mount" type="fixed"><parent link="link{robot.n}"/><child link="flange"/>'
                  f'<origin xyz="{_v(F_prev[:3, 3])}" rpy="{_v(rpy_of(F_prev[:3, :3]))}"/></joint>')
    return (f'<?xml version="1.0"?>\n<!-- {robot.name} written from its standard D-H table by '
            'tests/dynamics/urdf_factories.py (dh_robot_to_urdf) -->\n'
            f'<robot name="{robot.name}">\n  ' + "\n  ".join(links + joints) + "\n</robot>\n")
