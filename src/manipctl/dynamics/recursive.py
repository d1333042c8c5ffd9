"""Compiled recursive link dynamics: Newton-Euler (RNEA), composite rigid body (CRBA) and exact
forward-mode derivatives, for a serial revolute arm in standard D-H form or with joint placements.

Two geometry forms are accepted wherever a kernel takes ``dh``: a standard D-H table of shape (N, 4)
(described below; this path is the one of methods §1 and is unchanged), or a placement table of shape
(N, 5, 3) (URDF form, :mod:`manipctl.dynamics.frames`): joint i's frame sits at the fixed rotation
``R_i`` and translation ``p_i`` in link i-1's frame and turns by ``q_i`` about the unit axis ``a_i``,
so ``E_i = R_i Rot(a_i, q_i)`` maps frame i to frame i-1 and link i's inertials are in the joint frame.
The kernels test ``dh.ndim``, which numba turns into a constant and prunes: the D-H specialisations
hold only the D-H code, and the placement recursions (``_rnea_frames_core``, ``_crba_frames_core``,
``_rnea_directional_frames_core``) compile only for robots that use them. A third form is a D-H table
carried as a 3-D array (N, 1, 4) (:func:`geometry_array`): the large compiled callers (the simulator's
closed loop, model B's batch) take every arm's geometry as a 3-D array, so they compile once for D-H and
URDF arms alike; each kernel sends that form, at run time, to its D-H specialisation (the same code and
bits as a 2-D table).

Frames and conventions are those of :mod:`manipctl.dynamics.kinematics`; row ``i`` (0-based) of
every array is joint/link ``i + 1`` of methods §1. Let ``R_i`` be the rotation of ``A_i^{i-1}``; the
recursion uses the two constant vectors of a D-H link expressed in its own frame i,

* ``p*_i = R_i^T (a_i cos th_i, a_i sin th_i, d_i) = (a_i, d_i sin alpha_i, d_i cos alpha_i)``,
  the origin of frame i seen from frame i-1, and
* ``z_i = R_i^T e_3 = (0, sin alpha_i, cos alpha_i)``, the axis of joint i,

and link inertials about the frame origin (:class:`~manipctl.dynamics.params.RigidBodyParams`):

forward (base to tip, gravity entered as a base acceleration ``vd_0 = -g``)::

    w_i   = R_i^T (w_{i-1} + e3 qd_i)
    wd_i  = R_i^T (wd_{i-1} + e3 qdd_i + w_{i-1} x e3 qd_i)
    vd_i  = R_i^T vd_{i-1} + wd_i x p*_i + w_i x (w_i x p*_i)           (origin of frame i)
    F_i   = m_i vd_i + wd_i x h_i + w_i x (w_i x h_i)                   (h_i = m_i c_i)
    N_i   = I_i wd_i + w_i x (I_i w_i) + h_i x vd_i                     (about origin i)

backward (tip to base), wrench of links i..N on frame i-1 expressed in frame i-1::

    f~_i = R_i (F_i + f~_{i+1}),   n~_i = R_i (N_i + n~_{i+1} + p*_i x (F_i + f~_{i+1}))
    tau_i = e3 . n~_i

The mass matrix (CRBA) accumulates composite inertias of links i..N about the origin of frame
i-1 and carries the wrench of a unit acceleration of joint i down the chain.

Exact derivatives come from forward-mode automatic differentiation: every quantity of the RNEA
carries its directional derivative (a dual number), using ``d(R_i^T v) = R_i^T (dv - dq_i e3 x v)``
and ``d(R_i v) = R_i dv + dq_i e3 x (R_i v)``. No finite differences are used anywhere.

All kernels are ``@njit(cache=True)`` with fastmath off and work for any N >= 1. The Python
wrappers take :class:`RigidBodyParams`; the ``*_kernel`` functions and :func:`dynamics_terms` take
the flat arrays and can be called from other compiled code.

Speed: the public kernels (a) re-bind their array arguments as *borrowed* views without a
reference-counted owner, because numba's atomic reference counting of ~10 arrays cost ~100 ns
per call, and (b) keep their per-link scratch on the stack for N <= ``MAX_STACK_JOINTS`` (one
heap allocation per call beyond). Compile time: numba compiles one specialisation per argument
type (read-only vs writable, contiguous vs strided, a literal ``True`` vs a ``bool`` are different
types), each taking seconds the first time, and every compiled caller re-optimises the code it links.
So :func:`dynamics_terms`, :func:`rnea_kernel`, :func:`crba_kernel` and
:func:`rnea_directional_kernel` are inlined into their callers and only pass *writable-typed*
borrowed views of their arrays (and the gravity flag as a float) to one compiled recursion each,
which picks stack or heap scratch itself: read-only parameters (:class:`RigidBodyParams`) and
writable ones share that one specialisation per array layout.
"""

from __future__ import annotations

import math

import numpy as np
from numba import carray, njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from manipctl._jit.cache import keyed_all
from manipctl._jit.intrinsics import view as _view
from manipctl.dynamics.kinematics import check_q
from manipctl.dynamics.lagrange import velocity_factor
from manipctl.dynamics.params import RigidBodyParams
# _JIT_INLINE: cores inlined at numba-IR level into the hot kernels: one straight function per kernel lets
# LLVM schedule the three passes together (measured 195 vs 247 ns per dynamics_terms call, N = 3)
from manipctl._jit.options import JIT as _JIT, JIT_INLINE as _JIT_INLINE

__all__ = [
    # Python wrappers
    "inverse_dynamics",
    "mass_matrix",
    "coriolis",
    "gravity",
    "bias",
    "coriolis_factor",
    "coriolis_matrix",
    "velocity_factor",
    "rnea_directional",
    "rnea_derivatives",
    "mass_matrix_dot",
    "mass_matrix_derivatives",
    "christoffel_matrix",
    "coriolis_factor_dot",
    "gravity_jacobian",
    "torque_rate",
    # compiled kernels on flat arrays
    "dynamics_terms",
    "rnea_kernel",
    "crba_kernel",
    "rnea_directional_kernel",
    "factor_times_velocity",
    "chol_factor",
    "chol_solve",
    "MAX_STACK_JOINTS",
    "DH_COLUMNS",
    "FRAME_ROWS",
    "geometry_array",
    "is_dh_table",
]

#: Largest N for which :func:`dynamics_terms` keeps its scratch space on the stack (larger arms
#: fall back to one heap allocation per call).
MAX_STACK_JOINTS = 16
_W = 10  # scratch doubles per link: cos th, sin th, cos alpha, sin alpha, F (3), N (3)
_WD = 16  # dual RNEA: cos th, sin th, cos alpha, sin alpha, F, dF, N, dN
_WF = 24  # placement form (single and dual passes): E (9), F, dF, N, dN (12)
_STACK = MAX_STACK_JOINTS * max(_WD, _WF)
#: Columns of a standard D-H geometry table (N, 4): ``(a, alpha, d, offset)``.
DH_COLUMNS = 4
#: Rows of one joint of a placement-form geometry table (N, 5, 3): the fixed rotation R of the joint frame
#: in the parent link's frame (3 rows), its translation p, then the unit joint axis a in the joint frame.
FRAME_ROWS = 5


def is_dh_table(dh) -> bool:
    """Whether a geometry array is a D-H table, (N, 4) or (N, 1, 4), rather than a placement table (N, 5, 3)."""
    return np.shape(dh)[-1] == DH_COLUMNS


def geometry_array(dh) -> np.ndarray:
    """The geometry as the 3-D array the large compiled callers take for every arm: a D-H table (N, 4) as
    (N, 1, 4) (a view of the same numbers), a placement table (N, 5, 3) as it is (C-contiguous float64)."""
    g = np.ascontiguousarray(dh, dtype=np.float64)
    return g.reshape(g.shape[0], 1, DH_COLUMNS) if g.ndim == 2 else g


@intrinsic
def _stack_scratch(typingctx):
    """Pointer to ``_STACK`` float64 on the caller's stack (entry-block alloca)."""
    size = _STACK
    sig = types.CPointer(types.float64)()

    def codegen(context, builder, signature, args):
        return cgutils.alloca_once(builder, context.get_value_type(types.float64), size=size)

    return sig, codegen


# ------------------------------------------------------------------------------------------------
# small dense linear algebra (Cholesky of the SPD total inertia H)
# ------------------------------------------------------------------------------------------------
@njit(**_JIT_INLINE)
def chol_factor(A, L):
    """Cholesky factor of the SPD (n, n) ``A`` into ``L`` (lower part), with the *reciprocals* of the
    diagonal stored on L's diagonal (so the solves multiply instead of divide). Returns False if ``A``
    is not positive definite."""
    n = A.shape[0]
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        dinv = 1.0 / math.sqrt(s)
        L[j, j] = dinv
        for i in range(j + 1, n):
            t = A[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t * dinv
    return True


@njit(**_JIT_INLINE)
def chol_solve(L, b, x):
    """Solve ``A x = b`` with ``L`` from :func:`chol_factor` (vectors (n,)); ``x`` may be ``b``."""
    n = L.shape[0]
    for i in range(n):
        t = b[i]
        for k in range(i):
            t -= L[i, k] * x[k]
        x[i] = t * L[i, i]
    for i in range(n - 1, -1, -1):
        t = x[i]
        for k in range(i + 1, n):
            t -= L[k, i] * x[k]
        x[i] = t * L[i, i]


@njit(**_JIT)
def factor_times_velocity(D, v, out):
    """``out = D V(v)`` (N, N) for a Coriolis factor ``D`` (N, N(N+1)/2) in the column order of
    :func:`coriolis_factor` (pairs (k, m), k <= m, row-major): ``out[i, m] = sum_{k <= m} D[i, col(k, m)] v_k``,
    so that ``coriolis(q, qd) = D(q) V(qd) qd`` (methods §1.4)."""
    n = out.shape[0]
    for i in range(n):
        for m in range(n):
            out[i, m] = 0.0
    col = 0
    for k in range(n):
        for m in range(k, n):
            for i in range(n):
                out[i, m] += D[i, col] * v[k]
            col += 1


# ------------------------------------------------------------------------------------------------
# small 3-vector helpers on tuples (LLVM keeps them in registers)
# ------------------------------------------------------------------------------------------------
@njit(**_JIT)
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(**_JIT)
def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(**_JIT)
def _add3(a, b, c):
    return (a[0] + b[0] + c[0], a[1] + b[1] + c[1], a[2] + b[2] + c[2])


@njit(**_JIT)
def _scale(s, a):
    return (s * a[0], s * a[1], s * a[2])


@njit(**_JIT)
def _matvec(A, i, v):
    """``A[i] @ v`` for a (N, 3, 3) array."""
    return (
        A[i, 0, 0] * v[0] + A[i, 0, 1] * v[1] + A[i, 0, 2] * v[2],
        A[i, 1, 0] * v[0] + A[i, 1, 1] * v[1] + A[i, 1, 2] * v[2],
        A[i, 2, 0] * v[0] + A[i, 2, 1] * v[1] + A[i, 2, 2] * v[2],
    )


@njit(**_JIT)
def _rot(c, s, ca, sa, v):
    """``R v`` with ``R = Rot_z(th) Rot_x(alpha)`` (frame i -> frame i-1)."""
    wy = ca * v[1] - sa * v[2]
    wz = sa * v[1] + ca * v[2]
    return (c * v[0] - s * wy, s * v[0] + c * wy, wz)


@njit(**_JIT)
def _rot_t(c, s, ca, sa, v):
    """``R^T v`` (frame i-1 -> frame i)."""
    wx = c * v[0] + s * v[1]
    wy = -s * v[0] + c * v[1]
    return (wx, ca * wy + sa * v[2], -sa * wy + ca * v[2])


@njit(**_JIT)
def _zperp(v):
    """``-e3 x v = (v_y, -v_x, 0)``."""
    return (v[1], -v[0], 0.0)


@njit(**_JIT)
def _ezx(v):
    """``e3 x v = (-v_y, v_x, 0)``."""
    return (-v[1], v[0], 0.0)


@njit(**_JIT)
def _dcross(a, da, b, db):
    """Value and derivative of ``a x b``."""
    return _cross(a, b), _add(_cross(da, b), _cross(a, db))


# ------------------------------------------------------------------------------------------------
# placement form (URDF joints): geometry tables (N, FRAME_ROWS, 3); compiled only when used (the
# dispatchers test ``dh.ndim``, a compile-time constant, so the D-H specialisations hold no placement code)
# ------------------------------------------------------------------------------------------------


@njit(**_JIT)
def _emv(buf, i, v):
    """``E_i v`` for E_i stored row-major in ``buf[i, 0:9]`` (frame i -> frame i-1)."""
    return (buf[i, 0] * v[0] + buf[i, 1] * v[1] + buf[i, 2] * v[2],
            buf[i, 3] * v[0] + buf[i, 4] * v[1] + buf[i, 5] * v[2],
            buf[i, 6] * v[0] + buf[i, 7] * v[1] + buf[i, 8] * v[2])


@njit(**_JIT)
def _emtv(buf, i, v):
    """``E_i^T v`` (frame i-1 -> frame i)."""
    return (buf[i, 0] * v[0] + buf[i, 3] * v[1] + buf[i, 6] * v[2],
            buf[i, 1] * v[0] + buf[i, 4] * v[1] + buf[i, 7] * v[2],
            buf[i, 2] * v[0] + buf[i, 5] * v[1] + buf[i, 8] * v[2])


@njit(**_JIT_INLINE)
def _link_wrench(mass, fm, Io, i, w, wd, vd):
    """Newton-Euler wrench of link i about its frame origin, in its frame: ``F = m vd + wd x h + w x (w x h)``,
    ``N = I wd + w x (I w) + h x vd`` (``h`` the first moment, ``I`` the inertia about the origin)."""
    h = (fm[i, 0], fm[i, 1], fm[i, 2])
    F = _add3(_scale(mass[i], vd), _cross(wd, h), _cross(w, _cross(w, h)))
    Nm = _add3(_matvec(Io, i, wd), _cross(w, _matvec(Io, i, w)), _cross(h, vd))
    return F, Nm


@njit(**_JIT_INLINE)
def _composite_add(cm, ch, cI, mass, fm, Io, i):
    """The composite (m, h, I) of links i..N about origin i: that of links i+1..N (``cm``, ``ch``, ``cI`` =
    (Ixx, Iyy, Izz, Ixy, Ixz, Iyz)) plus link i (its inertia symmetrised)."""
    m = cm + mass[i]
    h = (ch[0] + fm[i, 0], ch[1] + fm[i, 1], ch[2] + fm[i, 2])
    I = (cI[0] + Io[i, 0, 0], cI[1] + Io[i, 1, 1], cI[2] + Io[i, 2, 2], cI[3] + 0.5 * (Io[i, 0, 1] + Io[i, 1, 0]),
         cI[4] + 0.5 * (Io[i, 0, 2] + Io[i, 2, 0]), cI[5] + 0.5 * (Io[i, 1, 2] + Io[i, 2, 1]))
    return m, h, I


@njit(**_JIT_INLINE)
def _composite_shift(m, I, r0, r1, r2, hR, p):
    """A composite (mass ``m``, inertia ``I`` as in :func:`_composite_add`) about the previous origin in the
    previous frame's axes: ``R I R^T`` (R's rows r0, r1, r2), then the parallel-axis shift by ``p`` with the
    rotated first moment ``hR``: ``I_O = R I R^T + m(|p|^2 1 - p p^T) + 2(p.h) 1 - p h^T - h p^T``. Returns
    the shifted inertia and first moment ``hR + m p``."""
    Ixx, Iyy, Izz, Ixy, Ixz, Iyz = I
    # columns of I R^T are I r_k
    t0 = (Ixx * r0[0] + Ixy * r0[1] + Ixz * r0[2],
          Ixy * r0[0] + Iyy * r0[1] + Iyz * r0[2],
          Ixz * r0[0] + Iyz * r0[1] + Izz * r0[2])
    t1 = (Ixx * r1[0] + Ixy * r1[1] + Ixz * r1[2],
          Ixy * r1[0] + Iyy * r1[1] + Iyz * r1[2],
          Ixz * r1[0] + Iyz * r1[1] + Izz * r1[2])
    t2 = (Ixx * r2[0] + Ixy * r2[1] + Ixz * r2[2],
          Ixy * r2[0] + Iyy * r2[1] + Iyz * r2[2],
          Ixz * r2[0] + Iyz * r2[1] + Izz * r2[2])
    Rxx = r0[0] * t0[0] + r0[1] * t0[1] + r0[2] * t0[2]
    Ryy = r1[0] * t1[0] + r1[1] * t1[1] + r1[2] * t1[2]
    Rzz = r2[0] * t2[0] + r2[1] * t2[1] + r2[2] * t2[2]
    Rxy = r0[0] * t1[0] + r0[1] * t1[1] + r0[2] * t1[2]
    Rxz = r0[0] * t2[0] + r0[1] * t2[1] + r0[2] * t2[2]
    Ryz = r1[0] * t2[0] + r1[1] * t2[1] + r1[2] * t2[2]
    pp = p[0] * p[0] + p[1] * p[1] + p[2] * p[2]
    ph2 = 2.0 * (p[0] * hR[0] + p[1] * hR[1] + p[2] * hR[2])
    shifted = (Rxx + m * (pp - p[0] * p[0]) + ph2 - 2.0 * p[0] * hR[0],
               Ryy + m * (pp - p[1] * p[1]) + ph2 - 2.0 * p[1] * hR[1],
               Rzz + m * (pp - p[2] * p[2]) + ph2 - 2.0 * p[2] * hR[2],
               Rxy - m * p[0] * p[1] - p[0] * hR[1] - hR[0] * p[1],
               Rxz - m * p[0] * p[2] - p[0] * hR[2] - hR[0] * p[2],
               Ryz - m * p[1] * p[2] - p[1] * hR[2] - hR[1] * p[2])
    return shifted, (hR[0] + m * p[0], hR[1] + m * p[1], hR[2] + m * p[2])


@njit(**_JIT)
def _fill_frames(G, q, buf):
    """``E_i = R_i Rot(a_i, q_i)`` (Rodrigues) into ``buf[i, 0:9]``, row-major."""
    for i in range(q.shape[0]):
        c = math.cos(q[i])
        s = math.sin(q[i])
        t = 1.0 - c
        x = G[i, 4, 0]
        y = G[i, 4, 1]
        z = G[i, 4, 2]
        # Rot(a, q) = c I + s [a]x + t a a^T
        r00 = c + t * x * x
        r01 = t * x * y - s * z
        r02 = t * x * z + s * y
        r10 = t * x * y + s * z
        r11 = c + t * y * y
        r12 = t * y * z - s * x
        r20 = t * x * z - s * y
        r21 = t * y * z + s * x
        r22 = c + t * z * z
        for r in range(3):
            g0 = G[i, r, 0]
            g1 = G[i, r, 1]
            g2 = G[i, r, 2]
            buf[i, 3 * r] = g0 * r00 + g1 * r10 + g2 * r20
            buf[i, 3 * r + 1] = g0 * r01 + g1 * r11 + g2 * r21
            buf[i, 3 * r + 2] = g0 * r02 + g1 * r12 + g2 * r22


@njit(**_JIT)
def _rnea_frames_core(G, mass, fm, Io, gvec, gscale, q, qd, qdd, use_qdd, tau, buf):
    """RNEA in placement form with ``E_i`` already in ``buf[:, 0:9]`` (uses ``buf[:, 9:15]``).

    Link frame i is the joint frame (origin on the axis); with ``p_i`` the joint's translation::

        w_i  = E_i^T w_{i-1} + a_i qd_i
        wd_i = E_i^T wd_{i-1} + a_i qdd_i + (E_i^T w_{i-1}) x a_i qd_i
        vd_i = E_i^T (vd_{i-1} + wd_{i-1} x p_i + w_{i-1} x (w_{i-1} x p_i))
        f_i  = F_i + E_{i+1} f_{i+1},  n_i = N_i + E_{i+1} n_{i+1} + p_{i+1} x E_{i+1} f_{i+1},
        tau_i = a_i . n_i
    """
    n = q.shape[0]
    w = (0.0, 0.0, 0.0)
    wd = (0.0, 0.0, 0.0)
    vd = (-gscale * gvec[0], -gscale * gvec[1], -gscale * gvec[2])
    for i in range(n):
        ax = (G[i, 4, 0], G[i, 4, 1], G[i, 4, 2])
        p = (G[i, 3, 0], G[i, 3, 1], G[i, 3, 2])
        qdi = qd[i]
        qddi = qdd[i] if use_qdd else 0.0
        vd = _emtv(buf, i, _add3(vd, _cross(wd, p), _cross(w, _cross(w, p))))
        u = _emtv(buf, i, w)
        wd = _add3(_emtv(buf, i, wd), _scale(qddi, ax), _scale(qdi, _cross(u, ax)))
        w = _add(u, _scale(qdi, ax))
        F, Nm = _link_wrench(mass, fm, Io, i, w, wd, vd)
        for k in range(3):
            buf[i, 9 + k] = F[k]
            buf[i, 12 + k] = Nm[k]
    fc = (0.0, 0.0, 0.0)
    nc = (0.0, 0.0, 0.0)
    for i in range(n - 1, -1, -1):
        f = (buf[i, 9] + fc[0], buf[i, 10] + fc[1], buf[i, 11] + fc[2])
        nn = (buf[i, 12] + nc[0], buf[i, 13] + nc[1], buf[i, 14] + nc[2])
        tau[i] = G[i, 4, 0] * nn[0] + G[i, 4, 1] * nn[1] + G[i, 4, 2] * nn[2]
        p = (G[i, 3, 0], G[i, 3, 1], G[i, 3, 2])
        fc = _emv(buf, i, f)
        nc = _add(_emv(buf, i, nn), _cross(p, fc))


@njit(**_JIT)
def _crba_frames_core(G, mass, fm, Io, M, buf):
    """CRBA in placement form with ``E_i`` already in ``buf[:, 0:9]``; writes the full symmetric ``M``.

    The composite of links i..N is kept about origin i in frame-i axes; a unit acceleration of joint i
    (rotation about a_i through origin i) needs the wrench ``(a_i x h, I a_i)``, carried down the chain.
    """
    n = M.shape[0]
    cm = 0.0
    ch = (0.0, 0.0, 0.0)
    cI = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    for i in range(n - 1, -1, -1):
        m, h, I = _composite_add(cm, ch, cI, mass, fm, Io, i)
        Ixx, Iyy, Izz, Ixy, Ixz, Iyz = I
        ax = (G[i, 4, 0], G[i, 4, 1], G[i, 4, 2])
        Ia = (Ixx * ax[0] + Ixy * ax[1] + Ixz * ax[2],
              Ixy * ax[0] + Iyy * ax[1] + Iyz * ax[2],
              Ixz * ax[0] + Iyz * ax[1] + Izz * ax[2])
        M[i, i] = ax[0] * Ia[0] + ax[1] * Ia[1] + ax[2] * Ia[2]
        f = _cross(ax, h)
        nn = Ia
        for j in range(i, 0, -1):  # wrench at origin j (frame j) -> origin j-1 (frame j-1)
            pj = (G[j, 3, 0], G[j, 3, 1], G[j, 3, 2])
            f = _emv(buf, j, f)
            nn = _add(_emv(buf, j, nn), _cross(pj, f))
            Mji = G[j - 1, 4, 0] * nn[0] + G[j - 1, 4, 1] * nn[1] + G[j - 1, 4, 2] * nn[2]
            M[j - 1, i] = Mji
            M[i, j - 1] = Mji
        if i == 0:
            break
        # composite about origin i-1, frame i-1 axes: R I R^T, then the parallel-axis shift by p_i
        cI, ch = _composite_shift(m, I, (buf[i, 0], buf[i, 1], buf[i, 2]), (buf[i, 3], buf[i, 4], buf[i, 5]),
                                  (buf[i, 6], buf[i, 7], buf[i, 8]), _emv(buf, i, h),
                                  (G[i, 3, 0], G[i, 3, 1], G[i, 3, 2]))
        cm = m


@njit(**_JIT)
def _rnea_directional_frames_core(G, mass, fm, Io, gravity, q, qd, qdd, dq, dqd, dqdd, gs,
                                  tau_out, dtau_out, buf):
    """Dual-number RNEA in placement form; ``buf`` (>= N, 21): E, F, dF, N, dN per link.

    ``dE_i = E_i [a_i]x dq_i``, so ``d(E^T v) = E^T dv - dq a x (E^T v)`` and
    ``d(E v) = E dv + dq E (a x v)``.
    """
    _fill_frames(G, q, buf)
    _rnea_directional_frames_filled(G, mass, fm, Io, gravity, q, qd, qdd, dq, dqd, dqdd, gs, tau_out, dtau_out, buf)


@njit(**_JIT)
def _rnea_directional_frames_filled(G, mass, fm, Io, gravity, q, qd, qdd, dq, dqd, dqdd, gs,
                                    tau_out, dtau_out, buf):
    """:func:`_rnea_directional_frames_core` with ``E_i`` of this ``q`` already in ``buf[:, 0:9]`` (the pass
    writes only ``buf[:, 9:21]``, so many passes at one q share one :func:`_fill_frames`)."""
    n = q.shape[0]
    w = (0.0, 0.0, 0.0)
    dw = (0.0, 0.0, 0.0)
    wd = (0.0, 0.0, 0.0)
    dwd = (0.0, 0.0, 0.0)
    vd = (-gs * gravity[0], -gs * gravity[1], -gs * gravity[2])
    dvd = (0.0, 0.0, 0.0)
    for i in range(n):
        ax = (G[i, 4, 0], G[i, 4, 1], G[i, 4, 2])
        p = (G[i, 3, 0], G[i, 3, 1], G[i, 3, 2])
        dth = dq[i]
        qdi = qd[i]
        dqdi = dqd[i]
        # vd_i = E^T b, b = vd + wd x p + w x (w x p)
        wxp = _cross(w, p)
        dwxp = _cross(dw, p)
        wwp, dwwp = _dcross(w, dw, wxp, dwxp)
        b = _add3(vd, _cross(wd, p), wwp)
        db = _add3(dvd, _cross(dwd, p), dwwp)
        vd = _emtv(buf, i, b)
        dvd = _add(_emtv(buf, i, db), _scale(-dth, _cross(ax, vd)))
        # u = E^T w
        u = _emtv(buf, i, w)
        du = _add(_emtv(buf, i, dw), _scale(-dth, _cross(ax, u)))
        t = _emtv(buf, i, wd)
        dt = _add(_emtv(buf, i, dwd), _scale(-dth, _cross(ax, t)))
        uxa = _cross(u, ax)
        duxa = _cross(du, ax)
        wd = _add3(t, _scale(qdd[i], ax), _scale(qdi, uxa))
        dwd = _add3(_add(dt, _scale(dqdd[i], ax)), _scale(dqdi, uxa), _scale(qdi, duxa))
        w = _add(u, _scale(qdi, ax))
        dw = _add(du, _scale(dqdi, ax))
        h = (fm[i, 0], fm[i, 1], fm[i, 2])
        mi = mass[i]
        wxh = _cross(w, h)
        dwxh = _cross(dw, h)
        wwh, dwwh = _dcross(w, dw, wxh, dwxh)
        F = _add3(_scale(mi, vd), _cross(wd, h), wwh)
        dF = _add3(_scale(mi, dvd), _cross(dwd, h), dwwh)
        Iw = _matvec(Io, i, w)
        dIw = _matvec(Io, i, dw)
        wIw, dwIw = _dcross(w, dw, Iw, dIw)
        Nm = _add3(_matvec(Io, i, wd), wIw, _cross(h, vd))
        dNm = _add3(_matvec(Io, i, dwd), dwIw, _cross(h, dvd))
        for k in range(3):
            buf[i, 9 + k] = F[k]
            buf[i, 12 + k] = dF[k]
            buf[i, 15 + k] = Nm[k]
            buf[i, 18 + k] = dNm[k]
    fc = (0.0, 0.0, 0.0)
    dfc = (0.0, 0.0, 0.0)
    nc = (0.0, 0.0, 0.0)
    dnc = (0.0, 0.0, 0.0)
    for i in range(n - 1, -1, -1):
        ax = (G[i, 4, 0], G[i, 4, 1], G[i, 4, 2])
        p = (G[i, 3, 0], G[i, 3, 1], G[i, 3, 2])
        dth = dq[i]
        f = (buf[i, 9] + fc[0], buf[i, 10] + fc[1], buf[i, 11] + fc[2])
        df = (buf[i, 12] + dfc[0], buf[i, 13] + dfc[1], buf[i, 14] + dfc[2])
        nn = (buf[i, 15] + nc[0], buf[i, 16] + nc[1], buf[i, 17] + nc[2])
        dnn = (buf[i, 18] + dnc[0], buf[i, 19] + dnc[1], buf[i, 20] + dnc[2])
        tau_out[i] = ax[0] * nn[0] + ax[1] * nn[1] + ax[2] * nn[2]
        dtau_out[i] = ax[0] * dnn[0] + ax[1] * dnn[1] + ax[2] * dnn[2]
        fc = _emv(buf, i, f)
        dfc = _add(_emv(buf, i, df), _scale(dth, _emv(buf, i, _cross(ax, f))))
        nc = _add(_emv(buf, i, nn), _cross(p, fc))
        dnc = _add3(_emv(buf, i, dnn), _scale(dth, _emv(buf, i, _cross(ax, nn))), _cross(p, dfc))


# ------------------------------------------------------------------------------------------------
# core recursions on a scratch buffer
# ------------------------------------------------------------------------------------------------
@njit(**_JIT_INLINE)
def _fill_trig(dh, q, buf):
    for i in range(q.shape[0]):
        th = q[i] + dh[i, 3]
        buf[i, 0] = math.cos(th)
        buf[i, 1] = math.sin(th)
        buf[i, 2] = math.cos(dh[i, 1])
        buf[i, 3] = math.sin(dh[i, 1])


@njit(**_JIT_INLINE)
def _rnea_core(dh, mass, fm, Io, gvec, gscale, q, qd, qdd, use_qdd, tau, buf):
    """RNEA with trig already in ``buf[:, 0:4]``; writes ``tau`` (uses ``buf[:, 4:10]``)."""
    n = q.shape[0]
    w = (0.0, 0.0, 0.0)
    wd = (0.0, 0.0, 0.0)
    vd = (-gscale * gvec[0], -gscale * gvec[1], -gscale * gvec[2])
    for i in range(n):
        c = buf[i, 0]
        s = buf[i, 1]
        ca = buf[i, 2]
        sa = buf[i, 3]
        qdi = qd[i]
        qddi = qdd[i] if use_qdd else 0.0
        b = (wd[0] + w[1] * qdi, wd[1] - w[0] * qdi, wd[2] + qddi)
        w = _rot_t(c, s, ca, sa, (w[0], w[1], w[2] + qdi))
        wd = _rot_t(c, s, ca, sa, b)
        p = (dh[i, 0], sa * dh[i, 2], ca * dh[i, 2])
        vd = _add3(_rot_t(c, s, ca, sa, vd), _cross(wd, p), _cross(w, _cross(w, p)))
        F, Nm = _link_wrench(mass, fm, Io, i, w, wd, vd)
        buf[i, 4] = F[0]
        buf[i, 5] = F[1]
        buf[i, 6] = F[2]
        buf[i, 7] = Nm[0]
        buf[i, 8] = Nm[1]
        buf[i, 9] = Nm[2]
    f = (0.0, 0.0, 0.0)
    nn = (0.0, 0.0, 0.0)
    for i in range(n - 1, -1, -1):
        c = buf[i, 0]
        s = buf[i, 1]
        ca = buf[i, 2]
        sa = buf[i, 3]
        p = (dh[i, 0], sa * dh[i, 2], ca * dh[i, 2])
        f = (buf[i, 4] + f[0], buf[i, 5] + f[1], buf[i, 6] + f[2])
        m = (buf[i, 7] + nn[0], buf[i, 8] + nn[1], buf[i, 9] + nn[2])
        nn = _rot(c, s, ca, sa, _add(m, _cross(p, f)))
        f = _rot(c, s, ca, sa, f)
        tau[i] = nn[2]


@njit(**_JIT_INLINE)
def _crba_core(dh, mass, fm, Io, M, buf):
    """CRBA with trig already in ``buf[:, 0:4]``; writes the full symmetric ``M``."""
    n = M.shape[0]
    # composite of links i+1..N about the origin of frame i, frame-i axes (after transformation)
    cm = 0.0
    ch = (0.0, 0.0, 0.0)
    cI = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    for i in range(n - 1, -1, -1):
        c = buf[i, 0]
        s = buf[i, 1]
        ca = buf[i, 2]
        sa = buf[i, 3]
        # add link i (frame i), rotate into frame i-1 axes (R = [r0; r1; r2], rows) and translate from origin
        # i to origin i-1: p = (a c, a s, d) in frame i-1
        m, h, I = _composite_add(cm, ch, cI, mass, fm, Io, i)
        a = dh[i, 0]
        cI, ch = _composite_shift(m, I, (c, -s * ca, s * sa), (s, c * ca, -c * sa), (0.0, sa, ca),
                                  _rot(c, s, ca, sa, h), (a * c, a * s, dh[i, 2]))
        cm = m
        cxz, cyz, czz = cI[4], cI[5], cI[2]
        # unit acceleration of joint i (rotation about e3 through origin i-1):
        # force e3 x h, moment I e3 (about origin i-1, frame i-1 axes)
        M[i, i] = czz
        f = (-ch[1], ch[0], 0.0)
        nn = (cxz, cyz, czz)
        for j in range(i - 1, -1, -1):
            cj = buf[j, 0]
            sj = buf[j, 1]
            caj = buf[j, 2]
            saj = buf[j, 3]
            aj = dh[j, 0]
            pj = (aj * cj, aj * sj, dh[j, 2])
            f = _rot(cj, sj, caj, saj, f)
            nn = _add(_rot(cj, sj, caj, saj, nn), _cross(pj, f))
            M[j, i] = nn[2]
            M[i, j] = nn[2]


@njit(**_JIT)
def _dynamics_terms_frames(G, mass, fm, Io, gvec, q, qd, M_out, bias_out, buf):
    _fill_frames(G, q, buf)
    _rnea_frames_core(G, mass, fm, Io, gvec, 1.0, q, qd, qd, False, bias_out, buf)
    _crba_frames_core(G, mass, fm, Io, M_out, buf)


@njit(**_JIT_INLINE)
def _dynamics_terms_buf(dh, mass, fm, Io, gvec, q, qd, M_out, bias_out, buf):
    _fill_trig(dh, q, buf)
    _rnea_core(dh, mass, fm, Io, gvec, 1.0, q, qd, qd, False, bias_out, buf)
    _crba_core(dh, mass, fm, Io, M_out, buf)


# The compiled kernels below come in two layers. The public kernels (dynamics_terms, rnea_kernel, crba_kernel,
# rnea_directional_kernel) are inlined into their callers: they only re-bind their arguments as writable
# borrowed views (_view) and call one ``_*_impl`` function, which holds the recursion and picks its scratch
# (stack for N <= MAX_STACK_JOINTS, else one heap allocation). So an impl compiles once per array layout,
# whatever the caller passes: read-only or writable arrays, a literal True/False flag or a bool.
@njit(**_JIT)
def _dynamics_terms_dh(dh, mass, fm, Io, gvec, q, qd, M_out, bias_out):
    n = q.shape[0]
    if n <= MAX_STACK_JOINTS:
        buf = carray(_stack_scratch(), (MAX_STACK_JOINTS, _W))
    else:
        buf = np.empty((n, _W))
    _dynamics_terms_buf(dh, mass, fm, Io, gvec, q, qd, M_out, bias_out, buf)


# Each impl below: a D-H table (N, 4) takes the D-H code and a placement table (N, 5, 3) the placement code
# (numba prunes the other branch on dh.ndim); a D-H table carried as (N, 1, 4) (geometry_array) takes the
# D-H code at run time, on a 2-D view of its numbers.
@njit(**_JIT)
def _dynamics_terms_impl(dh, mass, fm, Io, gvec, q, qd, M_out, bias_out):
    n = q.shape[0]
    if dh.ndim == 2:
        _dynamics_terms_dh(dh, mass, fm, Io, gvec, q, qd, M_out, bias_out)
    elif dh.shape[2] == DH_COLUMNS:
        _dynamics_terms_dh(dh.reshape((n, DH_COLUMNS)), mass, fm, Io, gvec, q, qd, M_out, bias_out)
    else:
        if n <= MAX_STACK_JOINTS:
            fbuf = carray(_stack_scratch(), (MAX_STACK_JOINTS, _WF))
        else:
            fbuf = np.empty((n, _WF))
        _dynamics_terms_frames(dh, mass, fm, Io, gvec, q, qd, M_out, bias_out, fbuf)


@njit(**_JIT_INLINE)
def dynamics_terms(dh, mass, first_moment, inertia_origin, gravity, q, qd, M_out, bias_out):
    """Mass matrix and bias torque at one state, into preallocated outputs (hot path).

    Allocation-free for ``N <= MAX_STACK_JOINTS`` (scratch space on the stack, one heap
    allocation per call beyond); shapes are not checked.

    Parameters
    ----------
    dh : ndarray, shape (N, 4)
        D-H table ``(a, alpha, d, offset)``.
    mass : ndarray, shape (N,)
        kg.
    first_moment : ndarray, shape (N, 3)
        kg m, frame i.
    inertia_origin : ndarray, shape (N, 3, 3)
        kg m^2 about origin i.
    gravity : ndarray, shape (3,)
        m/s^2, base frame.
    q, qd : ndarray, shape (N,)
        rad, rad/s.
    M_out : ndarray, shape (N, N)
        Filled with the mass matrix M(q) (CRBA), kg m^2.
    bias_out : ndarray, shape (N,)
        Filled with ``coriolis + gravity`` (RNEA with qdd = 0), N m.
    """
    # borrowed views: no atomic reference counting below this line
    _dynamics_terms_impl(_view(dh), _view(mass), _view(first_moment), _view(inertia_origin), _view(gravity),
                         _view(q), _view(qd), _view(M_out), _view(bias_out))


@njit(**_JIT)
def _rnea_dh(dh, mass, fm, Io, gvec, gscale, q, qd, qdd, tau):
    n = q.shape[0]
    if n <= MAX_STACK_JOINTS:
        buf = carray(_stack_scratch(), (MAX_STACK_JOINTS, _W))
    else:
        buf = np.empty((n, _W))
    _fill_trig(dh, q, buf)
    _rnea_core(dh, mass, fm, Io, gvec, gscale, q, qd, qdd, True, tau, buf)


@njit(**_JIT)
def _rnea_impl(dh, mass, fm, Io, gvec, gscale, q, qd, qdd, tau):
    n = q.shape[0]
    if dh.ndim == 2:
        _rnea_dh(dh, mass, fm, Io, gvec, gscale, q, qd, qdd, tau)
    elif dh.shape[2] == DH_COLUMNS:
        _rnea_dh(dh.reshape((n, DH_COLUMNS)), mass, fm, Io, gvec, gscale, q, qd, qdd, tau)
    else:
        if n <= MAX_STACK_JOINTS:
            fbuf = carray(_stack_scratch(), (MAX_STACK_JOINTS, _WF))
        else:
            fbuf = np.empty((n, _WF))
        _fill_frames(dh, q, fbuf)
        _rnea_frames_core(dh, mass, fm, Io, gvec, gscale, q, qd, qdd, True, tau, fbuf)


@njit(**_JIT_INLINE)
def rnea_kernel(dh, mass, first_moment, inertia_origin, gravity, q, qd, qdd, with_gravity,
                tau_out):
    """Recursive Newton-Euler inverse dynamics ``tau = M qdd + coriolis (+ gravity)``.

    Allocation-free for ``N <= MAX_STACK_JOINTS``.

    Parameters
    ----------
    dh, mass, first_moment, inertia_origin, gravity
        Flat parameters as in :func:`dynamics_terms`.
    q, qd, qdd : ndarray, shape (N,)
        rad, rad/s, rad/s^2.
    with_gravity : bool
        Include the gravity torque.
    tau_out : ndarray, shape (N,)
        Filled with the joint torques, N m.
    """
    gs = 1.0 if with_gravity else 0.0
    _rnea_impl(_view(dh), _view(mass), _view(first_moment), _view(inertia_origin), _view(gravity), gs, _view(q),
               _view(qd), _view(qdd), _view(tau_out))


@njit(**_JIT)
def _crba_dh(dh, mass, fm, Io, q, M):
    n = q.shape[0]
    if n <= MAX_STACK_JOINTS:
        buf = carray(_stack_scratch(), (MAX_STACK_JOINTS, _W))
    else:
        buf = np.empty((n, _W))
    _fill_trig(dh, q, buf)
    _crba_core(dh, mass, fm, Io, M, buf)


@njit(**_JIT)
def _crba_impl(dh, mass, fm, Io, q, M):
    n = q.shape[0]
    if dh.ndim == 2:
        _crba_dh(dh, mass, fm, Io, q, M)
    elif dh.shape[2] == DH_COLUMNS:
        _crba_dh(dh.reshape((n, DH_COLUMNS)), mass, fm, Io, q, M)
    else:
        if n <= MAX_STACK_JOINTS:
            fbuf = carray(_stack_scratch(), (MAX_STACK_JOINTS, _WF))
        else:
            fbuf = np.empty((n, _WF))
        _fill_frames(dh, q, fbuf)
        _crba_frames_core(dh, mass, fm, Io, M, fbuf)


@njit(**_JIT_INLINE)
def crba_kernel(dh, mass, first_moment, inertia_origin, q, M_out):
    """Composite-rigid-body mass matrix into ``M_out`` (N, N), kg m^2 (allocation-free for
    ``N <= MAX_STACK_JOINTS``)."""
    _crba_impl(_view(dh), _view(mass), _view(first_moment), _view(inertia_origin), _view(q), _view(M_out))


# ------------------------------------------------------------------------------------------------
# forward-mode (dual-number) RNEA
# ------------------------------------------------------------------------------------------------
@njit(**_JIT_INLINE)
def rnea_directional_kernel(dh, mass, first_moment, inertia_origin, gravity, q, qd, qdd,
                            dq, dqd, dqdd, with_gravity, tau_out, dtau_out):
    """RNEA and its exact directional derivative (forward-mode AD, dual numbers).

    ``dtau_out = d/de tau(q + e dq, qd + e dqd, qdd + e dqdd)`` at ``e = 0``; the parameters and
    gravity are held fixed. Arguments as in :func:`rnea_kernel`. Allocation-free for
    ``N <= MAX_STACK_JOINTS``.
    """
    gs = 1.0 if with_gravity else 0.0
    _rnea_directional_impl(_view(dh), _view(mass), _view(first_moment), _view(inertia_origin), _view(gravity),
                           _view(q), _view(qd), _view(qdd), _view(dq), _view(dqd), _view(dqdd), gs,
                           _view(tau_out), _view(dtau_out))


@njit(**_JIT)
def _rnea_directional_dh(dh, mass, fm, Io, gravity, q, qd, qdd, dq, dqd, dqdd, gs, tau_out, dtau_out):
    n = q.shape[0]
    if n <= MAX_STACK_JOINTS:
        buf = carray(_stack_scratch(), (MAX_STACK_JOINTS, _WD))
    else:
        buf = np.empty((n, _WD))
    _rnea_directional_core(dh, mass, fm, Io, gravity, q, qd, qdd, dq, dqd, dqdd, gs, tau_out, dtau_out, buf)


@njit(**_JIT)
def _rnea_directional_impl(dh, mass, fm, Io, gravity, q, qd, qdd, dq, dqd, dqdd, gs, tau_out, dtau_out):
    n = q.shape[0]
    if dh.ndim == 2:
        _rnea_directional_dh(dh, mass, fm, Io, gravity, q, qd, qdd, dq, dqd, dqdd, gs, tau_out, dtau_out)
    elif dh.shape[2] == DH_COLUMNS:
        _rnea_directional_dh(dh.reshape((n, DH_COLUMNS)), mass, fm, Io, gravity, q, qd, qdd, dq, dqd, dqdd, gs,
                             tau_out, dtau_out)
    else:
        if n <= MAX_STACK_JOINTS:
            fbuf = carray(_stack_scratch(), (MAX_STACK_JOINTS, _WF))
        else:
            fbuf = np.empty((n, _WF))
        _rnea_directional_frames_core(dh, mass, fm, Io, gravity, q, qd, qdd, dq, dqd, dqdd, gs,
                                      tau_out, dtau_out, fbuf)


@njit(**_JIT_INLINE)
def _rnea_directional_core(dh, mass, fm, Io, gravity, q, qd, qdd, dq, dqd, dqdd, gs,
                           tau_out, dtau_out, buf):
    """Dual-number RNEA; ``buf`` (>= N, 16) holds c, s, ca, sa, F, dF, N, dN per link."""
    n = q.shape[0]
    w = (0.0, 0.0, 0.0)
    dw = (0.0, 0.0, 0.0)
    wd = (0.0, 0.0, 0.0)
    dwd = (0.0, 0.0, 0.0)
    vd = (-gs * gravity[0], -gs * gravity[1], -gs * gravity[2])
    dvd = (0.0, 0.0, 0.0)
    for i in range(n):
        th = q[i] + dh[i, 3]
        c = math.cos(th)
        s = math.sin(th)
        ca = math.cos(dh[i, 1])
        sa = math.sin(dh[i, 1])
        dth = dq[i]
        qdi = qd[i]
        dqdi = dqd[i]
        # w_i = R^T u, u = w + e3 qd
        u = (w[0], w[1], w[2] + qdi)
        du = (dw[0], dw[1], dw[2] + dqdi)
        # wd_i = R^T b, b = wd + e3 qdd + w x e3 qd
        b = (wd[0] + w[1] * qdi, wd[1] - w[0] * qdi, wd[2] + qdd[i])
        db = (dwd[0] + dw[1] * qdi + w[1] * dqdi,
              dwd[1] - dw[0] * qdi - w[0] * dqdi,
              dwd[2] + dqdd[i])
        w = _rot_t(c, s, ca, sa, u)
        dw = _rot_t(c, s, ca, sa, _add(du, _scale(dth, _zperp(u))))
        wd = _rot_t(c, s, ca, sa, b)
        dwd = _rot_t(c, s, ca, sa, _add(db, _scale(dth, _zperp(b))))
        p = (dh[i, 0], sa * dh[i, 2], ca * dh[i, 2])
        # vd_i = R^T vd + wd x p + w x (w x p)
        v0 = _rot_t(c, s, ca, sa, vd)
        dv0 = _rot_t(c, s, ca, sa, _add(dvd, _scale(dth, _zperp(vd))))
        wxp = _cross(w, p)
        dwxp = _cross(dw, p)
        wwp, dwwp = _dcross(w, dw, wxp, dwxp)
        vd = _add3(v0, _cross(wd, p), wwp)
        dvd = _add3(dv0, _cross(dwd, p), dwwp)
        h = (fm[i, 0], fm[i, 1], fm[i, 2])
        mi = mass[i]
        wxh = _cross(w, h)
        dwxh = _cross(dw, h)
        wwh, dwwh = _dcross(w, dw, wxh, dwxh)
        F = _add3(_scale(mi, vd), _cross(wd, h), wwh)
        dF = _add3(_scale(mi, dvd), _cross(dwd, h), dwwh)
        Iw = _matvec(Io, i, w)
        dIw = _matvec(Io, i, dw)
        wIw, dwIw = _dcross(w, dw, Iw, dIw)
        Nm = _add3(_matvec(Io, i, wd), wIw, _cross(h, vd))
        dNm = _add3(_matvec(Io, i, dwd), dwIw, _cross(h, dvd))
        buf[i, 0] = c
        buf[i, 1] = s
        buf[i, 2] = ca
        buf[i, 3] = sa
        for k in range(3):
            buf[i, 4 + k] = F[k]
            buf[i, 7 + k] = dF[k]
            buf[i, 10 + k] = Nm[k]
            buf[i, 13 + k] = dNm[k]
    f = (0.0, 0.0, 0.0)
    df = (0.0, 0.0, 0.0)
    nn = (0.0, 0.0, 0.0)
    dnn = (0.0, 0.0, 0.0)
    for i in range(n - 1, -1, -1):
        c = buf[i, 0]
        s = buf[i, 1]
        ca = buf[i, 2]
        sa = buf[i, 3]
        dth = dq[i]
        p = (dh[i, 0], sa * dh[i, 2], ca * dh[i, 2])
        f = (buf[i, 4] + f[0], buf[i, 5] + f[1], buf[i, 6] + f[2])
        df = (buf[i, 7] + df[0], buf[i, 8] + df[1], buf[i, 9] + df[2])
        m = _add(_add(nn, (buf[i, 10], buf[i, 11], buf[i, 12])), _cross(p, f))
        dm = _add(_add(dnn, (buf[i, 13], buf[i, 14], buf[i, 15])), _cross(p, df))
        nn = _rot(c, s, ca, sa, m)
        dnn = _add(_rot(c, s, ca, sa, dm), _scale(dth, _ezx(nn)))
        Rf = _rot(c, s, ca, sa, f)
        df = _add(_rot(c, s, ca, sa, df), _scale(dth, _ezx(Rf)))
        f = Rf
        tau_out[i] = nn[2]
        dtau_out[i] = dnn[2]


# ------------------------------------------------------------------------------------------------
# derived exact quantities (compiled loops over directional derivatives); the four that
# manipctl.dynamics.modelb evaluates per point are inlined there (one compilation, not one per caller)
# ------------------------------------------------------------------------------------------------
@njit(**_JIT)  # not inlined: numba prunes the branch on dh.ndim of a function's own argument
def _frames_once(dh, q):
    """Placement form: the joint rotations ``E_i`` at ``q`` for many directional passes at the same ``q``
    (:func:`_directional_at`); D-H: an unused placeholder (its passes compute their trigonometry as before)."""
    if dh.ndim == 2:  # D-H table; a placement table is 3-D (numba prunes the other branch)
        return np.empty((1, _WF))
    if dh.shape[2] == DH_COLUMNS:  # a D-H table carried as (N, 1, 4) (geometry_array)
        return np.empty((1, _WF))
    buf = np.empty((q.shape[0], _WF))
    _fill_frames(dh, q, buf)
    return buf


@njit(**_JIT)
def _directional_at(dh, fbuf, mass, fm, Io, g, q, qd, qdd, dq, dqd, dqdd, with_gravity, tau, dtau):
    """:func:`rnea_directional_kernel` at the ``q`` of ``fbuf = _frames_once(dh, q)``: the same operations on
    the same numbers (hence the same bits) without recomputing the rotations in placement form."""
    if dh.ndim == 2:  # D-H table; a placement table is 3-D (numba prunes the other branch)
        rnea_directional_kernel(dh, mass, fm, Io, g, q, qd, qdd, dq, dqd, dqdd, with_gravity, tau, dtau)
    elif dh.shape[2] == DH_COLUMNS:  # a D-H table carried as (N, 1, 4) (geometry_array)
        rnea_directional_kernel(dh.reshape((q.shape[0], DH_COLUMNS)), mass, fm, Io, g, q, qd, qdd, dq, dqd, dqdd,
                                with_gravity, tau, dtau)
    else:
        gs = 1.0 if with_gravity else 0.0
        _rnea_directional_frames_filled(dh, mass, fm, Io, g, q, qd, qdd, dq, dqd, dqdd, gs, tau, dtau, fbuf)


@njit(**_JIT_INLINE)
def coriolis_factor_into(dh, fb, mass, fm, Io, g, q, D, z, ek, em, tau, dtau):
    """D(q) of methods §1.4 into ``D`` (N, N(N+1)/2): column (k,k) = c(e_k) = h_kk, column (k,m) =
    d c(e_k)[e_m] = 2 h_km.

    Scratch: ``fb = _frames_once(dh, q)``; ``z``, ``ek``, ``em`` (N,) zero on entry and on return; ``tau``,
    ``dtau`` (N,). The allocation-free core of :func:`coriolis_factor` and of model B's coefficients
    (:func:`manipctl.dynamics.modelb.model_b_matrices`).
    """
    n = q.shape[0]
    col = 0
    for k in range(n):
        ek[k] = 1.0
        for m in range(k, n):
            em[m] = 1.0
            # c(v) = sum_km h_km v_k v_m is quadratic: its derivative at e_k along e_m is 2 h_km
            _directional_at(dh, fb, mass, fm, Io, g, q, ek, z, z, em, z, False, tau, dtau)
            for i in range(n):
                D[i, col] = tau[i] if m == k else dtau[i]
            em[m] = 0.0
            col += 1
        ek[k] = 0.0


@njit(**_JIT_INLINE)
def _coriolis_factor_kernel(dh, mass, fm, Io, g, q, D):
    n = q.shape[0]
    coriolis_factor_into(dh, _frames_once(dh, q), mass, fm, Io, g, q, D, np.zeros(n), np.zeros(n), np.zeros(n),
                         np.empty(n), np.empty(n))


@njit(**_JIT_INLINE)
def coriolis_factor_dot_into(dh, fb, mass, fm, Io, g, q, qd, Dd, z, v, dk, tau, dtau):
    """Ddot = sum_j dD/dq_j qd_j into ``Dd``, by polarisation of c(v) and AD along dq = qd.

    Scratch as :func:`coriolis_factor_into` (``v`` (N,) zero on entry and on return) and ``dk`` (N, N):
    ``dk[k] = d/dt c(e_k)`` on return.
    """
    n = q.shape[0]
    for k in range(n):
        v[k] = 1.0
        _directional_at(dh, fb, mass, fm, Io, g, q, v, z, qd, z, z, False, tau, dtau)
        for i in range(n):
            dk[k, i] = dtau[i]
        v[k] = 0.0
    col = 0
    for k in range(n):
        for m in range(k, n):
            if m == k:
                for i in range(n):
                    Dd[i, col] = dk[k, i]
            else:
                v[k] = 1.0
                v[m] = 1.0
                _directional_at(dh, fb, mass, fm, Io, g, q, v, z, qd, z, z, False, tau, dtau)
                # 2 h_km = c(e_k + e_m) - c(e_k) - c(e_m)  (algebraically exact)
                for i in range(n):
                    Dd[i, col] = dtau[i] - dk[k, i] - dk[m, i]
                v[k] = 0.0
                v[m] = 0.0
            col += 1


@njit(**_JIT_INLINE)
def _coriolis_factor_dot_kernel(dh, mass, fm, Io, g, q, qd, Dd):
    n = q.shape[0]
    coriolis_factor_dot_into(dh, _frames_once(dh, q), mass, fm, Io, g, q, qd, Dd, np.zeros(n), np.zeros(n),
                             np.empty((n, n)), np.empty(n), np.empty(n))


@njit(**_JIT_INLINE)
def mass_matrix_dot_into(dh, fb, mass, fm, Io, g, q, qd, Md, z, e, tau, dtau):
    """Mdot into ``Md``: column j = d/dt (M e_j) = directional derivative of RNEA(q, 0, e_j) along dq = qd.
    Scratch as :func:`coriolis_factor_into` (``e`` (N,) zero on entry and on return)."""
    n = q.shape[0]
    for j in range(n):
        e[j] = 1.0
        _directional_at(dh, fb, mass, fm, Io, g, q, z, e, qd, z, z, False, tau, dtau)
        for i in range(n):
            Md[i, j] = dtau[i]
        e[j] = 0.0


@njit(**_JIT_INLINE)
def _mass_matrix_dot_kernel(dh, mass, fm, Io, g, q, qd, Md):
    n = q.shape[0]
    mass_matrix_dot_into(dh, _frames_once(dh, q), mass, fm, Io, g, q, qd, Md, np.zeros(n), np.zeros(n), np.empty(n),
                         np.empty(n))


@njit(**_JIT)
def _mass_matrix_derivatives_kernel(dh, mass, fm, Io, g, q, dM):
    """dM[k] = dM/dq_k (exact)."""
    n = q.shape[0]
    z = np.zeros(n)
    e = np.zeros(n)
    d = np.zeros(n)
    tau = np.empty(n)
    dtau = np.empty(n)
    for k in range(n):
        d[k] = 1.0
        for j in range(n):
            e[j] = 1.0
            rnea_directional_kernel(dh, mass, fm, Io, g, q, z, e, d, z, z, False, tau, dtau)
            for i in range(n):
                dM[k, i, j] = dtau[i]
            e[j] = 0.0
        d[k] = 0.0


@njit(**_JIT)
def _rnea_jacobians_kernel(dh, mass, fm, Io, g, q, qd, qdd, with_gravity, Jq, Jqd, Jqdd):
    n = q.shape[0]
    z = np.zeros(n)
    e = np.zeros(n)
    tau = np.empty(n)
    dtau = np.empty(n)
    for j in range(n):
        e[j] = 1.0
        rnea_directional_kernel(dh, mass, fm, Io, g, q, qd, qdd, e, z, z, with_gravity, tau, dtau)
        for i in range(n):
            Jq[i, j] = dtau[i]
        rnea_directional_kernel(dh, mass, fm, Io, g, q, qd, qdd, z, e, z, with_gravity, tau, dtau)
        for i in range(n):
            Jqd[i, j] = dtau[i]
        # d tau / d qdd = M(q): RNEA is linear in qdd, so this directional derivative is exact
        rnea_directional_kernel(dh, mass, fm, Io, g, q, qd, qdd, z, z, e, with_gravity, tau, dtau)
        for i in range(n):
            Jqdd[i, j] = dtau[i]
        e[j] = 0.0


@njit(**_JIT_INLINE)
def gravity_jacobian_into(dh, fb, mass, fm, Io, g, q, Gq, z, e, tau, dtau):
    """G_q into ``Gq``: column j = directional derivative of RNEA(q, 0, 0) with gravity along dq = e_j; on
    return ``tau`` holds G(q). Scratch as :func:`mass_matrix_dot_into`."""
    n = q.shape[0]
    for j in range(n):
        e[j] = 1.0
        _directional_at(dh, fb, mass, fm, Io, g, q, z, z, e, z, z, True, tau, dtau)
        for i in range(n):
            Gq[i, j] = dtau[i]
        e[j] = 0.0


@njit(**_JIT_INLINE)
def _gravity_jacobian_kernel(dh, mass, fm, Io, g, q, Gq):
    n = q.shape[0]
    gravity_jacobian_into(dh, _frames_once(dh, q), mass, fm, Io, g, q, Gq, np.zeros(n), np.zeros(n), np.empty(n),
                          np.empty(n))


# ------------------------------------------------------------------------------------------------
# Python wrappers on RigidBodyParams
# ------------------------------------------------------------------------------------------------
def _flat(p: RigidBodyParams):
    return p.dh, p.mass, p.first_moment, p.inertia_origin, p.gravity


def inverse_dynamics(params: RigidBodyParams, q: np.ndarray, qd: np.ndarray,
                     qdd: np.ndarray) -> np.ndarray:
    """Link torque ``T = M(q) qdd + coriolis(q, qd) + gravity(q)`` by RNEA.

    Parameters
    ----------
    params : RigidBodyParams
    q, qd, qdd : ndarray, shape (N,)
        rad, rad/s, rad/s^2.

    Returns
    -------
    ndarray, shape (N,)
        N m.
    """
    n = params.n
    tau = np.empty(n)
    rnea_kernel(*_flat(params), check_q(q, n), check_q(qd, n, "qd"), check_q(qdd, n, "qdd"),
                True, tau)
    return tau


def mass_matrix(params: RigidBodyParams, q: np.ndarray) -> np.ndarray:
    """Mass matrix M(q) by CRBA, shape (N, N), kg m^2 (exactly symmetric)."""
    n = params.n
    M = np.empty((n, n))
    crba_kernel(params.dh, params.mass, params.first_moment, params.inertia_origin,
                check_q(q, n), M)
    return M


def coriolis(params: RigidBodyParams, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Coriolis/centrifugal torque ``D(q, qd) = sum h_ikm qd_k qd_m``, shape (N,), N m."""
    n = params.n
    tau = np.empty(n)
    rnea_kernel(*_flat(params), check_q(q, n), check_q(qd, n, "qd"), np.zeros(n), False, tau)
    return tau


def gravity(params: RigidBodyParams, q: np.ndarray) -> np.ndarray:
    """Gravity torque G(q), shape (N,), N m."""
    n = params.n
    tau = np.empty(n)
    z = np.zeros(n)
    rnea_kernel(*_flat(params), check_q(q, n), z, z, True, tau)
    return tau


def bias(params: RigidBodyParams, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(M(q), coriolis + gravity)`` via :func:`dynamics_terms`; shapes (N, N), (N,)."""
    n = params.n
    M = np.empty((n, n))
    b = np.empty(n)
    dynamics_terms(*_flat(params), check_q(q, n), check_q(qd, n, "qd"), M, b)
    return M, b


def coriolis_factor(params: RigidBodyParams, q: np.ndarray) -> np.ndarray:
    """The Coriolis factor D(q) of methods §1.4, shape (N, N(N+1)/2), kg m^2.

    Columns are ordered (0,0), (0,1), .., (0,N-1), (1,1), .., (N-1,N-1) (0-based pairs k <= m;
    :func:`manipctl.dynamics.lagrange.coriolis_pairs`) with entry ``(2 - delta_km) h_ikm``, so that
    ``coriolis(q, qd) = D(q) @ velocity_factor(qd) @ qd``. Column (k,k) is the Coriolis torque at
    ``qd = e_k``; column (k,m), k < m, is the exact directional derivative of that torque along
    ``e_m`` (forward-mode AD), which equals ``2 h_ikm`` without any cancellation.
    """
    n = params.n
    D = np.empty((n, n * (n + 1) // 2))
    _coriolis_factor_kernel(*_flat(params), check_q(q, n), D)
    return D


def coriolis_matrix(params: RigidBodyParams, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """``Dbar(q, qd) = D(q) V(qd)`` (methods §1.4), shape (N, N), so ``coriolis = Dbar @ qd``."""
    n = params.n
    qd = check_q(qd, n, "qd")
    return coriolis_factor(params, q) @ velocity_factor(qd)


def rnea_directional(params: RigidBodyParams, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                     dq: np.ndarray, dqd: np.ndarray, dqdd: np.ndarray,
                     with_gravity: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Inverse dynamics and its exact directional derivative (forward-mode AD).

    Parameters
    ----------
    params : RigidBodyParams
    q, qd, qdd : ndarray, shape (N,)
        State and acceleration, rad, rad/s, rad/s^2.
    dq, dqd, dqdd : ndarray, shape (N,)
        Direction (tangent) in (q, qd, qdd).
    with_gravity : bool
        Include gravity in tau.

    Returns
    -------
    tau : ndarray, shape (N,)
        N m.
    dtau : ndarray, shape (N,)
        ``d/de tau(q + e dq, qd + e dqd, qdd + e dqdd)`` at e = 0.
    """
    n = params.n
    tau = np.empty(n)
    dtau = np.empty(n)
    rnea_directional_kernel(*_flat(params), check_q(q, n), check_q(qd, n, "qd"),
                            check_q(qdd, n, "qdd"), check_q(dq, n, "dq"), check_q(dqd, n, "dqd"),
                            check_q(dqdd, n, "dqdd"), bool(with_gravity), tau, dtau)
    return tau, dtau


def rnea_derivatives(params: RigidBodyParams, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                     with_gravity: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact Jacobians of the inverse dynamics, each shape (N, N).

    Returns
    -------
    dtau_dq, dtau_dqd, dtau_dqdd : ndarray, shape (N, N)
        ``dtau_dqdd`` equals M(q).
    """
    n = params.n
    Jq, Jqd, Jqdd = np.empty((n, n)), np.empty((n, n)), np.empty((n, n))
    _rnea_jacobians_kernel(*_flat(params), check_q(q, n), check_q(qd, n, "qd"),
                           check_q(qdd, n, "qdd"), bool(with_gravity), Jq, Jqd, Jqdd)
    return Jq, Jqd, Jqdd


def mass_matrix_dot(params: RigidBodyParams, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """``Mdot = sum_k dM/dq_k qd_k``, shape (N, N), kg m^2/s (exact)."""
    n = params.n
    Md = np.empty((n, n))
    _mass_matrix_dot_kernel(*_flat(params), check_q(q, n), check_q(qd, n, "qd"), Md)
    return Md


def mass_matrix_derivatives(params: RigidBodyParams, q: np.ndarray) -> np.ndarray:
    """Partial derivatives of M, shape (N, N, N): ``dM[k] = dM/dq_k`` (kg m^2/rad, exact)."""
    n = params.n
    dM = np.empty((n, n, n))
    _mass_matrix_derivatives_kernel(*_flat(params), check_q(q, n), dM)
    return dM


def christoffel_matrix(params: RigidBodyParams, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Christoffel Coriolis matrix ``C_ij = sum_k c_ijk qd_k``, shape (N, N), kg m^2/s.

    ``c_ijk = 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i)``; then ``C qd = coriolis`` and
    ``Mdot - 2 C`` is skew-symmetric.
    """
    qd = check_q(qd, params.n, "qd")
    dM = mass_matrix_derivatives(params, q)  # dM[k, i, j] = dM_ij / dq_k
    # c[i, j, k] = 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i)
    c = 0.5 * (np.transpose(dM, (1, 2, 0)) + np.transpose(dM, (1, 0, 2))
               - np.transpose(dM, (0, 1, 2)))
    return np.einsum("ijk,k->ij", c, qd)


def coriolis_factor_dot(params: RigidBodyParams, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """``Ddot = sum_k dD/dq_k qd_k``, shape (N, N(N+1)/2), kg m^2/s (exact; methods §2.4)."""
    n = params.n
    Dd = np.empty((n, n * (n + 1) // 2))
    _coriolis_factor_dot_kernel(*_flat(params), check_q(q, n), check_q(qd, n, "qd"), Dd)
    return Dd


def gravity_jacobian(params: RigidBodyParams, q: np.ndarray) -> np.ndarray:
    """``G_q = dG/dq``, shape (N, N), N m/rad (exact)."""
    n = params.n
    Gq = np.empty((n, n))
    _gravity_jacobian_kernel(*_flat(params), check_q(q, n), Gq)
    return Gq


def torque_rate(params: RigidBodyParams, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                qddd: np.ndarray) -> np.ndarray:
    """Time derivative of the link torque along a trajectory (methods §2.4), shape (N,), N m/s.

    ``Tdot = d/dt tau(q, qd, qdd) = M qddd + Ctilde qdd + Dtilde qd + G_q qd``, computed as one
    directional derivative of the RNEA along ``(qd, qdd, qddd)``.
    """
    _, dtau = rnea_directional(params, q, qd, qdd, qd, qdd, qddd, True)
    return dtau


# the source-keyed cache and its cross-process compile lock (manipctl._jit.cache): the test suite's
# two workers (and a campaign's) would otherwise both compile the same specialisations of these kernels
keyed_all(globals())
