"""Generated closed-form link dynamics for one robot geometry: numba C callbacks, cached on disk.

The hot path of the simulator needs two things from the rigid-body dynamics at every RK4 stage: the
mass matrix M(q) and the bias ``coriolis + gravity``, and from them the model-A joint acceleration.
The recursive kernels of :mod:`manipctl.dynamics.recursive` compute them for any arm; this module
writes *straight-line* numba source for one robot geometry instead (no loops, exact zeros of the D-H
table or of the joint placements folded away, shared subexpressions computed once), compiles it as
numba ``cfunc`` callbacks and keeps the source and the compiled code on disk.

Parameters stay runtime inputs
------------------------------
Only the geometry is baked into the code: the D-H table (or the joint placements of a URDF arm), the
gravity vector and N (the cache key, :func:`geometry_key`). The inertial parameters -- per link
``pi_i = (m, h_x, h_y, h_z, I_xx, I_xy, I_xz, I_yy, I_yz, I_zz)`` with ``h = m c`` and the inertia about the frame origin, i.e. exactly
:class:`~manipctl.dynamics.params.RigidBodyParams` -- enter through a parameter vector ``P``. Since
the dynamics are linear in them, ``P = A pi`` for a constant matrix A written by the generator, and
any payload, parameter scaling or sampled plant reuses the same compiled code (:meth:`DynamicsKernels.pack`).

Two generation methods
----------------------
``"expanded"`` (N <= 3 with axis-aligned twists and gravity, by default)
    sympy expands M and the bias into polynomials in ``c_i = cos(q_i + offset_i)``, ``s_i`` and
    ``qd_i`` (reduced with ``s_i^2 = 1 - c_i^2``), whose coefficients are linear forms in pi: the
    distinct forms (up to sign) are the *grouped parameters* ``P = A pi`` (a regressor in closed form).
    For puma3 this is ~120 multiplications over 32 grouped parameters, the trig and velocity monomials
    shared by common-subexpression elimination.
``"unrolled"`` (larger N, and every arm given by joint placements)
    The Newton-Euler bias pass and the composite-rigid-body mass matrix of
    :mod:`~manipctl.dynamics.recursive`, traced symbolically with ``P = pi`` and the D-H constants
    folded in (``cos alpha = 0``, ``a = 0`` ... remove their terms), then common-subexpression
    eliminated. The expanded polynomial of a 6-joint arm would have ~7,000 terms; the unrolled
    recursion stays linear in N. For joint placements (URDF form, a table (N, 5, 3)) the traced
    recursions are the placement ones (``_rnea_frames_core``, ``_crba_frames_core``): ``E_i = R_i Rot(a_i,
    q_i)`` with the fixed rotation, translation and axis as constants, so a URDF's axis-aligned
    rotations (entries 0 and +-1, snapped as the D-H twists are) and coordinate axes fold the same way.

``"recursive"`` is the fallback and the reference: the same C signatures around the general kernels of
:mod:`~manipctl.dynamics.recursive` (``P`` then packs the flat rigid-body arrays). The tests in
``tests/perf_kernels`` check that the generated kernels equal the recursive ones to round-off.

C signatures (all arrays float64, C order, passed as pointers)
---------------------------------------------------------------
``accel(P, mot, x, qdd) -> bool``
    Model-A joint acceleration ``qdd = H^{-1} (K_r i_a - B_r qd - coriolis - G)`` at the model-A
    state ``x = (q, qd, i_a per joint)`` (3N,), with ``H = M + diag(J_r)`` and ``mot`` the (8, N)
    motor table of :func:`manipctl.dynamics.motor_table.motor_table` (rows J_r, B_r, K_r, ...). False if
    H is not positive definite (then ``qdd`` is not written).
``terms(P, q, qd, M, bias)``
    ``M`` (N, N) and ``bias = coriolis + gravity`` (N,).
``accel_lanes(P, mot, X, QDD, BAD)`` (generated methods only; compiled on first use)
    ``accel`` for :data:`LANES` scenarios at once, in lane-minor layout: row r of lane l is element
    ``r * LANES + l`` of ``P`` (n_params rows), ``mot`` (8 N rows: row ``a * N + i`` is ``mot[a, i]``),
    ``X`` (3N rows) and ``QDD`` (N rows); ``BAD[l]`` = 1.0 where H is not positive definite (that lane's
    ``QDD`` is then meaningless), else 0.0. The body is the same straight-line code as ``accel`` in a
    loop over lanes without branches, which LLVM vectorises (AVX2/AVX-512). The batch simulator (:mod:`manipctl.simulation.lanes`) advances
    blocks of LANES scenarios with it.

Numerics
--------
Only the joint angles the dynamics depend on get ``sin``/``cos`` (libm in the scalar kernels; in the
lane kernel a branch-free Cody-Waite + Taylor kernel, within a few ulp of libm, so that its loop
vectorises; puma3: q_2, q_3). Sums and
products are printed as balanced binary trees (short dependency chains: the kernels are latency-bound
inside RK4) and compiled with ``fastmath={'contract'}`` (fused multiply-add allowed; no reassociation,
no finite-math assumptions), so results differ from the recursive kernels by round-off only
(``tests/perf_kernels``: < 1e-14 relative at random states). ``accel`` and ``accel_lanes`` agree to
round-off, not bit for bit (libm vs the lane sine, and LLVM forms FMAs differently in scalar and vector
code); every lane of ``accel_lanes`` computes the same bits as any other lane would.

Disk cache
----------
Source files ``manipctl_dyn_<method>_<key>.py`` live in :func:`cache_dir` (``$MANIPCTL_CACHE_DIR``,
else ``$XDG_CACHE_HOME/manipctl/codegen``, else ``~/.cache/manipctl/codegen``; a temporary directory
if none is writable); numba caches their compiled code beside them (``__pycache__``) or under
``NUMBA_CACHE_DIR``. The key hashes the geometry, the method, :data:`CODEGEN_VERSION` and this
module's own source, so editing the generator regenerates. Files are written atomically (temporary
file, then rename), so concurrent processes are safe. ``MANIPCTL_CODEGEN=0`` makes ``"auto"`` choose
the recursive kernels.
"""

from __future__ import annotations

import hashlib
import importlib.util
import math
import os
import sys
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numba import carray, njit, types

from manipctl._jit.cache import _compile_lock, keyed_cfunc
from manipctl.dynamics.params import RigidBodyParams
from manipctl.dynamics.recursive import chol_factor, chol_solve, dynamics_terms, is_dh_table
from manipctl.errors import ConfigError

__all__ = [
    "ACCEL_SIG",
    "CODEGEN_VERSION",
    "LANES",
    "LANES_SIG",
    "METHODS",
    "N_INERTIAL",
    "TERMS_SIG",
    "DynamicsKernels",
    "cache_dir",
    "clear_cache",
    "dynamics_kernels",
    "generate_source",
    "geometry_key",
    "inertial_vector",
]

#: Bump when the generated code's contract changes (the key also hashes this file's source).
CODEGEN_VERSION = 3
#: Scenarios per lane block of :data:`LANES_SIG` kernels (two AVX2 vectors of 4 doubles, unrolled twice:
#: LLVM's loop vectoriser needs the constant trip count and the constant row strides).
LANES = 64
#: Inertial parameters per link, in this order: m, h_x, h_y, h_z, I_xx, I_xy, I_xz, I_yy, I_yz, I_zz.
N_INERTIAL = 10
METHODS = ("auto", "expanded", "unrolled", "recursive")
#: Largest N for which ``"auto"`` expands into polynomials (above: unrolled recursion).
EXPANDED_MAX_JOINTS = 3
#: Largest N for which ``"auto"`` generates code at all (above: recursive kernels).
GENERATED_MAX_JOINTS = 12

_PTR = types.CPointer(types.float64)
#: ``accel(P, mot, x, qdd) -> bool`` (see the module docstring).
ACCEL_SIG = types.boolean(_PTR, _PTR, _PTR, _PTR)
#: ``terms(P, q, qd, M, bias)``.
TERMS_SIG = types.void(_PTR, _PTR, _PTR, _PTR, _PTR)
#: ``accel_lanes(P, mot, X, QDD, BAD)`` (see the module docstring).
LANES_SIG = types.void(_PTR, _PTR, _PTR, _PTR, _PTR)
_CFUNC_OPTIONS = dict(nogil=True, fastmath=False, error_model="numpy", boundscheck=False)
# D-H trig values this close to 0 or +-1 are taken as exact (alpha = +-pi/2 stored as a float)
_SNAP = 1e-12


# ------------------------------------------------------------------------------------------------
# parameters
# ------------------------------------------------------------------------------------------------
def inertial_vector(params: RigidBodyParams) -> np.ndarray:
    """The inertial parameters pi (10 N,) of ``params`` in :data:`N_INERTIAL` order (I symmetrised)."""
    n = params.n
    Io = np.asarray(params.inertia_origin, float)
    out = np.empty((n, N_INERTIAL))
    out[:, 0] = params.mass
    out[:, 1:4] = params.first_moment
    out[:, 4] = Io[:, 0, 0]
    out[:, 5] = 0.5 * (Io[:, 0, 1] + Io[:, 1, 0])
    out[:, 6] = 0.5 * (Io[:, 0, 2] + Io[:, 2, 0])
    out[:, 7] = Io[:, 1, 1]
    out[:, 8] = 0.5 * (Io[:, 1, 2] + Io[:, 2, 1])
    out[:, 9] = Io[:, 2, 2]
    return out.ravel()


def _recursive_pack(params: RigidBodyParams) -> np.ndarray:
    n = params.n
    # P[0] = N for a D-H table (N, 4), -N for a placement table (N, 5, 3) (URDF form)
    head = float(n) if is_dh_table(params.dh) else -float(n)
    return np.ascontiguousarray(np.concatenate([
        [head], np.asarray(params.dh, float).ravel(), params.mass, np.asarray(params.first_moment).ravel(),
        np.asarray(params.inertia_origin).ravel(), params.gravity]), dtype=np.float64)


# ------------------------------------------------------------------------------------------------
# the recursive fallback behind the same C signatures
# ------------------------------------------------------------------------------------------------
@njit(inline="always", nogil=True, error_model="numpy", boundscheck=False)
def _unpack_recursive(P):
    """The flat rigid-body arrays packed by :func:`_recursive_pack`: ``(n, dh, mass, fm, Io, grav)``."""
    n = int(P[0])
    flat = carray(P, (4 + 17 * n,))
    dh = np.ascontiguousarray(flat[1:1 + 4 * n]).reshape((n, 4))
    o = 1 + 4 * n
    mass = np.ascontiguousarray(flat[o:o + n])
    o += n
    fm = np.ascontiguousarray(flat[o:o + 3 * n]).reshape((n, 3))
    o += 3 * n
    Io = np.ascontiguousarray(flat[o:o + 9 * n]).reshape((n, 3, 3))
    o += 9 * n
    grav = np.ascontiguousarray(flat[o:o + 3])
    return n, dh, mass, fm, Io, grav


def _accel_recursive(P, mot, x, out):
    n, dh, mass, fm, Io, grav = _unpack_recursive(P)
    mt = carray(mot, (8, n))
    xs = carray(x, (3 * n,))
    q = np.empty(n)
    qd = np.empty(n)
    for i in range(n):
        q[i] = xs[3 * i]
        qd[i] = xs[3 * i + 1]
    M = np.empty((n, n))
    b = np.empty(n)
    dynamics_terms(dh, mass, fm, Io, grav, q, qd, M, b)
    r = np.empty(n)
    for i in range(n):
        M[i, i] += mt[0, i]
        r[i] = mt[2, i] * xs[3 * i + 2] - mt[1, i] * qd[i] - b[i]
    L = np.zeros((n, n))
    if not chol_factor(M, L):
        return False
    chol_solve(L, r, r)
    res = carray(out, (n,))
    for i in range(n):
        res[i] = r[i]
    return True


def _terms_recursive(P, q, qd, M, bias):
    n, dh, mass, fm, Io, grav = _unpack_recursive(P)
    qa = np.ascontiguousarray(carray(q, (n,)))
    qda = np.ascontiguousarray(carray(qd, (n,)))
    Ma = np.empty((n, n))
    ba = np.empty(n)
    dynamics_terms(dh, mass, fm, Io, grav, qa, qda, Ma, ba)
    Mo = carray(M, (n, n))
    bo = carray(bias, (n,))
    for i in range(n):
        bo[i] = ba[i]
        for j in range(n):
            Mo[i, j] = Ma[i, j]


@njit(inline="always", nogil=True, error_model="numpy", boundscheck=False)
def _unpack_recursive_frames(P):
    """:func:`_unpack_recursive` of a placement table (P[0] = -N): the geometry is (N, 5, 3)."""
    n = -int(P[0])
    flat = carray(P, (4 + 28 * n,))
    dh = np.ascontiguousarray(flat[1:1 + 15 * n]).reshape((n, 5, 3))
    o = 1 + 15 * n
    mass = np.ascontiguousarray(flat[o:o + n])
    o += n
    fm = np.ascontiguousarray(flat[o:o + 3 * n]).reshape((n, 3))
    o += 3 * n
    Io = np.ascontiguousarray(flat[o:o + 9 * n]).reshape((n, 3, 3))
    o += 9 * n
    grav = np.ascontiguousarray(flat[o:o + 3])
    return n, dh, mass, fm, Io, grav


def _accel_recursive_frames(P, mot, x, out):
    n, dh, mass, fm, Io, grav = _unpack_recursive_frames(P)
    mt = carray(mot, (8, n))
    xs = carray(x, (3 * n,))
    q = np.empty(n)
    qd = np.empty(n)
    for i in range(n):
        q[i] = xs[3 * i]
        qd[i] = xs[3 * i + 1]
    M = np.empty((n, n))
    b = np.empty(n)
    dynamics_terms(dh, mass, fm, Io, grav, q, qd, M, b)
    r = np.empty(n)
    for i in range(n):
        M[i, i] += mt[0, i]
        r[i] = mt[2, i] * xs[3 * i + 2] - mt[1, i] * qd[i] - b[i]
    L = np.zeros((n, n))
    if not chol_factor(M, L):
        return False
    chol_solve(L, r, r)
    res = carray(out, (n,))
    for i in range(n):
        res[i] = r[i]
    return True


def _terms_recursive_frames(P, q, qd, M, bias):
    n, dh, mass, fm, Io, grav = _unpack_recursive_frames(P)
    qa = np.ascontiguousarray(carray(q, (n,)))
    qda = np.ascontiguousarray(carray(qd, (n,)))
    Ma = np.empty((n, n))
    ba = np.empty(n)
    dynamics_terms(dh, mass, fm, Io, grav, qa, qda, Ma, ba)
    Mo = carray(M, (n, n))
    bo = carray(bias, (n,))
    for i in range(n):
        bo[i] = ba[i]
        for j in range(n):
            Mo[i, j] = Ma[i, j]


# ------------------------------------------------------------------------------------------------
# the kernels object
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DynamicsKernels:
    """Compiled dynamics of one robot geometry behind the C signatures of this module.

    Attributes
    ----------
    method : {'expanded', 'unrolled', 'recursive'}
    n : int
        Number of joints N.
    key : str
        Geometry key (:func:`geometry_key`); ``""`` for the recursive kernels.
    accel, terms
        numba ``cfunc`` objects (:data:`ACCEL_SIG`, :data:`TERMS_SIG`); pass them to compiled code.
    accel_lanes
        ``cfunc`` (:data:`LANES_SIG`) computing ``accel`` for :data:`LANES` scenarios at once (generated
        methods only; ``None`` for ``'recursive'``). Compiled (or loaded from numba's cache) on first access:
        it is the largest of the three kernels and only the lane-blocked batch uses it.
    n_params : int
        Length of the parameter vector P.
    source_path : Path or None
        The generated source file.
    """

    method: str
    n: int
    key: str
    accel: Any
    terms: Any
    n_params: int
    source_path: Path | None = None
    # the generated module, whose accel_lanes_py becomes the LANES_SIG cfunc accel_lanes on first access; None
    # for the recursive kernels (no lane kernel)
    lanes_module: Any = field(default=None, repr=False, compare=False)
    p_matrix: np.ndarray | None = field(default=None, repr=False)  # (n_params, 10 N); None: P = pi
    dh: np.ndarray | None = field(default=None, repr=False)
    gravity: np.ndarray | None = field(default=None, repr=False)

    @property
    def accel_lanes(self) -> Any:
        """The :data:`LANES_SIG` cfunc (see the class notes), compiled on first access; None for 'recursive'."""
        if self.lanes_module is None:
            return None
        return _lanes_cfunc(self.lanes_module, self.source_path)

    def pack(self, params: RigidBodyParams) -> np.ndarray:
        """The parameter vector P (n_params,) of ``params`` (their geometry must be this kernel's).

        Raises
        ------
        ConfigError
            If ``params`` has another number of joints, D-H table or gravity vector.
        """
        if params.n != self.n:
            raise ConfigError(f"dynamics kernels are for {self.n} joints, the parameters have {params.n}")
        if self.method == "recursive":
            P = _recursive_pack(params)
            if P.shape[0] != self.n_params:
                raise ConfigError("dynamics kernels are for another joint geometry form (D-H table or "
                                  "joint placements)")
            return P
        if not (np.array_equal(params.dh, self.dh) and np.array_equal(params.gravity, self.gravity)):
            raise ConfigError("dynamics kernels were generated for another geometry (D-H table or gravity)")
        pi = inertial_vector(params)
        P = pi if self.p_matrix is None else self.p_matrix @ pi
        return np.ascontiguousarray(P, dtype=np.float64)

    # -- Python access (tests, debugging); the simulator calls the cfuncs from compiled code --------
    def mass_and_bias(self, P: np.ndarray, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(M (N, N), coriolis + gravity (N,))`` at ``(q, qd)`` through the compiled ``terms``."""
        n = self.n
        P = np.ascontiguousarray(P, float)
        q = np.ascontiguousarray(q, float).reshape(n)
        qd = np.ascontiguousarray(qd, float).reshape(n)
        M = np.zeros((n, n))
        b = np.zeros(n)
        self.terms.ctypes(*(_ptr(a) for a in (P, q, qd, M, b)))
        return M, b

    def acceleration(self, P: np.ndarray, mot: np.ndarray, x: np.ndarray) -> tuple[bool, np.ndarray]:
        """``(ok, qdd (N,))`` of model A at state ``x`` (3N,) through the compiled ``accel``."""
        n = self.n
        P = np.ascontiguousarray(P, float)
        mot = np.ascontiguousarray(mot, float).reshape(8, n)
        x = np.ascontiguousarray(x, float).reshape(3 * n)
        qdd = np.full(n, np.nan)
        ok = bool(self.accel.ctypes(*(_ptr(a) for a in (P, mot, x, qdd))))
        return ok, qdd

    def acceleration_lanes(self, P: np.ndarray, mot: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(ok (LANES,), qdd (LANES, N))`` through ``accel_lanes`` for ``LANES`` scenarios at once.

        ``P`` (LANES, n_params), ``mot`` (LANES, 8, N) and ``x`` (LANES, 3N) hold one scenario per row;
        they are transposed here into the kernel's lane-minor layout (row r of lane l at ``r * LANES + l``).
        """
        if self.accel_lanes is None:
            raise ConfigError(f"the {self.method!r} dynamics kernels have no lane kernel")
        n = self.n
        lane = lambda a, m: np.ascontiguousarray(np.asarray(a, float).reshape(LANES, m).T).ravel()  # noqa: E731
        Pl, ml, xl = lane(P, self.n_params), lane(mot, 8 * n), lane(x, 3 * n)
        qdd = np.full(n * LANES, np.nan)
        bad = np.full(LANES, np.nan)
        self.accel_lanes.ctypes(*(_ptr(a) for a in (Pl, ml, xl, qdd, bad)))
        return bad == 0.0, qdd.reshape(n, LANES).T.copy()


def _ptr(a: np.ndarray):
    import ctypes

    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


_RECURSIVE: dict[int, DynamicsKernels] = {}
_LOADED: dict[str, DynamicsKernels] = {}
_LOCK = threading.Lock()


_RECURSIVE_CFUNCS: list = []
_RECURSIVE_FRAME_CFUNCS: list = []


def _recursive_kernels(n: int, frames: bool = False) -> DynamicsKernels:
    with _LOCK:
        if frames:  # joint placements (URDF form): their own cfuncs, compiled only when such a robot runs
            if not _RECURSIVE_FRAME_CFUNCS:
                _RECURSIVE_FRAME_CFUNCS.append(keyed_cfunc(ACCEL_SIG, **_CFUNC_OPTIONS)(_accel_recursive_frames))
                _RECURSIVE_FRAME_CFUNCS.append(keyed_cfunc(TERMS_SIG, **_CFUNC_OPTIONS)(_terms_recursive_frames))
            if (n, "frames") not in _RECURSIVE:
                _RECURSIVE[(n, "frames")] = DynamicsKernels(
                    method="recursive", n=n, key="", accel=_RECURSIVE_FRAME_CFUNCS[0],
                    terms=_RECURSIVE_FRAME_CFUNCS[1], n_params=4 + 28 * n)
            return _RECURSIVE[(n, "frames")]
        if not _RECURSIVE_CFUNCS:  # compiled (or loaded from numba's cache) on first use only
            _RECURSIVE_CFUNCS.append(keyed_cfunc(ACCEL_SIG, **_CFUNC_OPTIONS)(_accel_recursive))
            _RECURSIVE_CFUNCS.append(keyed_cfunc(TERMS_SIG, **_CFUNC_OPTIONS)(_terms_recursive))
        if n not in _RECURSIVE:
            _RECURSIVE[n] = DynamicsKernels(method="recursive", n=n, key="", accel=_RECURSIVE_CFUNCS[0],
                                            terms=_RECURSIVE_CFUNCS[1], n_params=4 + 17 * n)
        return _RECURSIVE[n]


def _axis_aligned(dh: np.ndarray, gravity: np.ndarray) -> bool:
    """Every D-H twist a multiple of pi/2 and gravity along a base axis (the expansion stays small)."""
    def snapped(x):
        return any(abs(x - v) < _SNAP for v in (0.0, 1.0, -1.0))

    ok = all(snapped(math.cos(a)) and snapped(math.sin(a)) for a in np.asarray(dh, float)[:, 1])
    return ok and int(np.count_nonzero(np.asarray(gravity, float))) <= 1


def _auto_method(dh: np.ndarray, gravity: np.ndarray) -> str:
    n = dh.shape[0]
    if os.environ.get("MANIPCTL_CODEGEN", "1").strip().lower() in ("0", "false", "no", "off"):
        return "recursive"
    if n <= EXPANDED_MAX_JOINTS and is_dh_table(dh) and _axis_aligned(dh, gravity):
        return "expanded"
    if n <= GENERATED_MAX_JOINTS:
        return "unrolled"
    return "recursive"


def dynamics_kernels(params: RigidBodyParams, method: str = "auto") -> DynamicsKernels:
    """The compiled dynamics for the geometry of ``params`` (generated and cached on first use).

    Parameters
    ----------
    params : RigidBodyParams
        Only the geometry (D-H table or joint placements, gravity, N) selects the code; the inertial
        parameters are runtime inputs (:meth:`DynamicsKernels.pack`).
    method : {'auto', 'expanded', 'unrolled', 'recursive'}
        ``'auto'``: expanded for N <= 3 when every D-H twist is a multiple of pi/2 and gravity lies
        along a base axis (the PUMA-like case: the polynomial stays small; a general 3-joint geometry
        expands to ~100 kB of source in ~45 s), unrolled up to N = 12 (joint placements: always
        unrolled up to N = 12), else recursive; recursive when the environment sets ``MANIPCTL_CODEGEN=0``.
        ``'expanded'`` needs a D-H table.

    Returns
    -------
    DynamicsKernels

    Raises
    ------
    ConfigError
        For an unknown method, or ``'expanded'`` with joint placements.

    Notes
    -----
    The first call for a new geometry runs sympy and numba (about 2-5 s for puma3, 5 s for a URDF arm
    of six or seven joints and 3 s more for its lane kernel on first batch use); later calls in
    the process are a dictionary lookup, and later processes import the cached source and load the
    compiled code from numba's cache (tens of milliseconds).
    """
    if method not in METHODS:
        raise ConfigError(f"dynamics method: must be one of {METHODS}, got {method!r}")
    fast = (method, os.environ.get("MANIPCTL_CODEGEN", ""), params.dh.tobytes(), params.gravity.tobytes())
    hit = _BY_GEOMETRY.get(fast)
    if hit is not None:  # batches ask once per scenario: skip the key hashing
        return hit
    kern = _dynamics_kernels(params, method)
    _BY_GEOMETRY[fast] = kern
    return kern


_BY_GEOMETRY: dict[tuple, DynamicsKernels] = {}


def _dynamics_kernels(params: RigidBodyParams, method: str) -> DynamicsKernels:
    n = params.n
    placements = not is_dh_table(params.dh)  # joint placements (URDF form): unrolled or recursive
    if placements and method == "expanded":
        raise ConfigError("dynamics method 'expanded' needs a D-H table; robots with joint placements "
                          "(URDF form) use 'unrolled' or 'recursive'")
    if method == "auto":
        method = _auto_method(np.asarray(params.dh, float), np.asarray(params.gravity, float))
    if method == "recursive":
        return _recursive_kernels(n, frames=placements)
    dh = np.array(params.dh, dtype=float)
    grav = np.array(params.gravity, dtype=float)
    key = geometry_key(dh, grav, method)
    with _LOCK:
        if key in _LOADED:
            return _LOADED[key]
        path = cache_dir() / f"manipctl_dyn_{method}_{key}.py"
        # generated and compiled once across processes: another process asking for the same geometry
        # meanwhile waits, then imports the source and loads the compiled code from numba's cache
        with _compile_lock(_generation_lock_path(path)):
            if not path.exists():
                _write_atomic(path, generate_source(dh, grav, method, key))
            module = _import_generated(path)
        pm = None if module.P_MATRIX is None else np.array(module.P_MATRIX, dtype=float)
        kern = DynamicsKernels(method=method, n=n, key=key, accel=module.accel, terms=module.terms,
                               n_params=int(module.N_PARAMS), source_path=path, lanes_module=module,
                               p_matrix=pm, dh=dh, gravity=grav)
        _LOADED[key] = kern
        return kern


def _lanes_cfunc(module, path: Path):
    """The lane kernel of a generated module: ``cfunc(LANES_SIG)`` of its ``accel_lanes_py`` with the module's
    own options (numba's on-disk cache beside the source), compiled once per process and, under a lock file
    beside the source's, once across processes."""
    got = module.__dict__.get("accel_lanes")
    if got is not None:
        return got
    from numba import cfunc

    with _LANES_LOCK:
        got = module.__dict__.get("accel_lanes")
        if got is None:
            with _compile_lock(_generation_lock_path(path, "lanes")):
                got = cfunc(LANES_SIG, **module._OPT)(module.accel_lanes_py)
            module.accel_lanes = got
    return got


_LANES_LOCK = threading.Lock()


def _generation_lock_path(path: Path, what: str = "generate") -> str:
    """The advisory lock file of one generated source (in ``__pycache__`` beside it, where numba keeps its
    compiled code: the cache folder itself holds only the sources)."""
    d = path.parent / "__pycache__"
    try:
        d.mkdir(exist_ok=True)
    except OSError:  # then the lock cannot be taken and the kernels are simply generated (see manipctl._jit.cache)
        pass
    return str(d / f"{path.stem}.{what}.lock")


def geometry_key(dh: np.ndarray, gravity: np.ndarray, method: str) -> str:
    """Hex key (24 chars) of the generated code for a geometry: D-H table or joint placements, gravity,
    method, generator."""
    h = hashlib.sha256()
    dh = np.ascontiguousarray(dh, dtype="<f8")
    h.update(f"v{CODEGEN_VERSION}|{method}|{dh.shape}|".encode())  # the shape: a D-H table or placements
    h.update(dh.tobytes())
    h.update(np.ascontiguousarray(gravity, dtype="<f8").tobytes())
    h.update(_GENERATOR_HASH.encode())
    return h.hexdigest()[:24]


def _generator_hash() -> str:
    try:
        return hashlib.sha256(Path(__file__).read_bytes()).hexdigest()
    except OSError:  # pragma: no cover
        return "unknown"


_GENERATOR_HASH = _generator_hash()


def cache_dir() -> Path:
    """Directory of the generated sources (created if needed; see the module docstring)."""
    env = os.environ.get("MANIPCTL_CACHE_DIR")
    if env:
        candidates = [Path(env) / "codegen"]
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        base = Path(xdg) if xdg else Path.home() / ".cache"
        candidates = [base / "manipctl" / "codegen"]
    candidates.append(Path(tempfile.gettempdir()) / f"manipctl-{_uid()}" / "codegen")
    for c in candidates:
        try:
            c.mkdir(parents=True, exist_ok=True)
            if os.access(c, os.W_OK):
                return c
        except OSError:
            continue
    raise ConfigError("no writable directory for generated kernels (set MANIPCTL_CACHE_DIR)")


def _uid() -> str:
    try:
        return str(os.getuid())
    except AttributeError:  # pragma: no cover - Windows
        return "user"


def clear_cache() -> int:
    """Delete the generated sources and their numba cache files; returns how many files were removed."""
    d = cache_dir()
    count = 0
    for pattern in ("manipctl_dyn_*.py", "__pycache__/manipctl_dyn_*"):
        for p in d.glob(pattern):
            try:
                p.unlink()
                count += 1
            except OSError:  # pragma: no cover
                pass
    with _LOCK:
        _LOADED.clear()
        _BY_GEOMETRY.clear()
    return count


def _write_atomic(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _import_generated(path: Path):
    name = path.stem
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        sys.modules.pop(name, None)
        raise
    return module


# ------------------------------------------------------------------------------------------------
# symbolic derivation (sympy, imported only when a new geometry is generated)
# ------------------------------------------------------------------------------------------------
def _vec_ops(sp):
    def cross(u, v):
        return (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])

    def add(*vs):
        return tuple(sp.Add(*x) for x in zip(*vs))

    def scale(k, u):
        return tuple(k * x for x in u)

    return cross, add, scale


def _same(e):
    return e


def _inertia_of(pi):
    """The 3 x 3 inertia about the frame origin from a link's 10 inertial parameters (symmetric)."""
    _, _, _, _, xx, xy, xz, yy, yz, zz = pi
    return ((xx, xy, xz), (xy, yy, yz), (xz, yz, zz))


def _matvec(I, v):
    return tuple(I[r][0] * v[0] + I[r][1] * v[1] + I[r][2] * v[2] for r in range(3))


def _dot(u, v):
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def _link_wrench(sp, pi, w, wd, vd, bind=_same):
    """Newton-Euler force and moment of one link about its frame origin (both tracers):
    ``F = m vd + wd x h + w x (w x h)``, ``N = I wd + w x (I w) + h x vd``; ``bind`` names intermediates
    (one expression at a time; identity for the D-H tracer)."""
    cross, add, scale = _vec_ops(sp)
    bv = lambda v: tuple(bind(x) for x in v)  # noqa: E731
    h = pi[1:4]
    I = _inertia_of(pi)
    Iw = bv(_matvec(I, w))
    F = bv(add(scale(pi[0], vd), cross(wd, h), cross(w, bv(cross(w, h)))))
    Nm = bv(add(_matvec(I, wd), cross(w, Iw), cross(h, vd)))
    return F, Nm


def _shifted_composite(Ic, rows, m, p, h, rotate, bind=_same):
    """The composite inertia ``Ic`` (about origin i, frame-i axes) seen from origin i-1 in frame i-1 axes:
    ``R Ic R^T`` with ``rows`` the rows of R, then the parallel-axis shift by ``p`` (frame i-1) for mass ``m``
    and first moment ``R h = rotate(h)``, as ``recursive._crba_core`` / ``_crba_frames_core``. Returns
    ``(cxx, cyy, czz, cxy, cxz, cyz, ch)``."""
    r0, r1, r2 = rows
    t0, t1, t2 = (tuple(bind(x) for x in _matvec(Ic, r)) for r in rows)
    hR = tuple(bind(x) for x in rotate(h))
    Rxx, Ryy, Rzz = _dot(r0, t0), _dot(r1, t1), _dot(r2, t2)
    Rxy, Rxz, Ryz = _dot(r0, t1), _dot(r0, t2), _dot(r1, t2)
    pp = _dot(p, p)
    ph2 = bind(2 * _dot(p, hR))
    cxx = bind(Rxx + m * (pp - p[0] * p[0]) + ph2 - 2 * p[0] * hR[0])
    cyy = bind(Ryy + m * (pp - p[1] * p[1]) + ph2 - 2 * p[1] * hR[1])
    czz = bind(Rzz + m * (pp - p[2] * p[2]) + ph2 - 2 * p[2] * hR[2])
    cxy = bind(Rxy - m * p[0] * p[1] - p[0] * hR[1] - hR[0] * p[1])
    cxz = bind(Rxz - m * p[0] * p[2] - p[0] * hR[2] - hR[0] * p[2])
    cyz = bind(Ryz - m * p[1] * p[2] - p[1] * hR[2] - hR[1] * p[2])
    ch = tuple(bind(x) for x in (hR[0] + m * p[0], hR[1] + m * p[1], hR[2] + m * p[2]))
    return cxx, cyy, czz, cxy, cxz, cyz, ch


def _symbolic_dynamics(sp, geo, c, s, qd, pis, grav):
    """M (dict (i, j) -> expr, i <= j) and bias (list) of the recursions of manipctl.dynamics.recursive.

    ``geo[i] = (a, ca, sa, d)`` (sympy numbers or symbols), ``pis[i]`` the 10 inertial symbols of link i,
    ``grav`` the base-frame gravity (3 sympy numbers).
    """
    cross, add, scale = _vec_ops(sp)
    n = len(geo)

    def rot_t(i, v):
        C, S = c[i], s[i]
        _, ca, sa, _ = geo[i]
        wx = C * v[0] + S * v[1]
        wy = -S * v[0] + C * v[1]
        return (wx, ca * wy + sa * v[2], -sa * wy + ca * v[2])

    def rot(i, v):
        C, S = c[i], s[i]
        _, ca, sa, _ = geo[i]
        wy = ca * v[1] - sa * v[2]
        wz = sa * v[1] + ca * v[2]
        return (C * v[0] - S * wy, S * v[0] + C * wy, wz)

    def pstar(i):
        a, ca, sa, d = geo[i]
        return (a, sa * d, ca * d)

    # ---- bias: RNEA with qdd = 0 and gravity entered as the base acceleration -g
    w = (0, 0, 0)
    wd = (0, 0, 0)
    vd = tuple(-gk for gk in grav)
    FN = []
    for i in range(n):
        b = (wd[0] + w[1] * qd[i], wd[1] - w[0] * qd[i], wd[2])
        w = rot_t(i, (w[0], w[1], w[2] + qd[i]))
        wd = rot_t(i, b)
        p = pstar(i)
        vd = add(rot_t(i, vd), cross(wd, p), cross(w, cross(w, p)))
        FN.append(_link_wrench(sp, pis[i], w, wd, vd))
    f = (0, 0, 0)
    nn = (0, 0, 0)
    bias = [None] * n
    for i in range(n - 1, -1, -1):
        F, Nm = FN[i]
        p = pstar(i)
        f = add(F, f)
        m = add(Nm, nn)
        nn = rot(i, add(m, cross(p, f)))
        f = rot(i, f)
        bias[i] = nn[2]

    # ---- mass matrix: composite rigid bodies (as recursive._crba_core)
    M = {}
    cm = 0
    ch = (0, 0, 0)
    cxx = cyy = czz = cxy = cxz = cyz = 0
    for i in range(n - 1, -1, -1):
        C, S = c[i], s[i]
        a, ca, sa, d = geo[i]
        mpar, hx, hy, hz, Ixx0, Ixy0, Ixz0, Iyy0, Iyz0, Izz0 = pis[i]
        m = cm + mpar
        h = (ch[0] + hx, ch[1] + hy, ch[2] + hz)
        Ixx, Iyy, Izz = cxx + Ixx0, cyy + Iyy0, czz + Izz0
        Ixy, Ixz, Iyz = cxy + Ixy0, cxz + Ixz0, cyz + Iyz0
        rows = ((C, -S * ca, S * sa), (S, C * ca, -C * sa), (0, sa, ca))
        Ic = ((Ixx, Ixy, Ixz), (Ixy, Iyy, Iyz), (Ixz, Iyz, Izz))
        cxx, cyy, czz, cxy, cxz, cyz, ch = _shifted_composite(Ic, rows, m, (a * C, a * S, d), h, lambda v: rot(i, v))
        cm = m
        M[(i, i)] = czz
        fv = (-ch[1], ch[0], 0)
        nv = (cxz, cyz, czz)
        for j in range(i - 1, -1, -1):
            aj, _, _, dj = geo[j]
            pj = (aj * c[j], aj * s[j], dj)
            fv = rot(j, fv)
            nv = add(rot(j, nv), cross(pj, fv))
            M[(j, i)] = nv[2]
    return M, bias


def _symbolic_dynamics_frames(sp, geo, c, s, qd, pis, grav):
    """:func:`_symbolic_dynamics` for joint placements: the recursions of ``recursive._rnea_frames_core``
    (qdd = 0, gravity as the base acceleration -g) and ``recursive._crba_frames_core``.

    ``geo[i] = (R, p, a)``: the fixed rotation (3 x 3), translation and unit axis of joint i as sympy
    numbers (exact 0 and +-1 where the table has them, so their terms vanish).

    Returns ``(M, bias, defs)``: every intermediate vector of the recursions is bound to a symbol as it is
    computed (``defs``, ``[(symbol, expression)]`` in evaluation order, equal expressions bound once), so the
    expressions stay as shallow as the recursion. Traced unbound, a general rotation's numeric entries
    distribute over the nested sums and sympy's common-subexpression pass grows steeply with N (random
    chains: 1.5 s for 3 joints, 9 s for 4; the 7-joint one did not finish in 10 minutes).
    """
    cross, add, scale = _vec_ops(sp)
    n = len(geo)
    defs: list = []
    seen: dict = {}

    def bind(e):
        e = sp.sympify(e)
        if e.is_Number or e.is_Symbol:
            return e
        neg = -e
        if neg in seen:  # -x of a bound x: keep the sign outside (one line, not two)
            return -seen[neg]
        if e not in seen:
            sym = sp.Symbol(f"u{len(defs)}")
            defs.append((sym, e))
            seen[e] = sym
        return seen[e]

    def bv(v):
        return tuple(bind(x) for x in v)

    E = []  # E_i = R_i Rot(a_i, q_i) (frame i -> frame i-1), as in recursive._fill_frames
    for i in range(n):
        R, _, (x, y, z) = geo[i]
        C, S = c[i], s[i]
        t = 1 - C
        rt = ((C + t * x * x, t * x * y - S * z, t * x * z + S * y),
              (t * x * y + S * z, C + t * y * y, t * y * z - S * x),
              (t * x * z - S * y, t * y * z + S * x, C + t * z * z))
        E.append(tuple(bv(sp.Add(*[R[r][k] * rt[k][col] for k in range(3)]) for col in range(3))
                       for r in range(3)))

    def emv(i, v):
        return tuple(sp.Add(*[E[i][r][k] * v[k] for k in range(3)]) for r in range(3))

    def emtv(i, v):
        return tuple(sp.Add(*[E[i][k][r] * v[k] for k in range(3)]) for r in range(3))

    # ---- bias: RNEA with qdd = 0
    w = (0, 0, 0)
    wd = (0, 0, 0)
    vd = tuple(-gk for gk in grav)
    FN = []
    for i in range(n):
        _, p, ax = geo[i]
        vd = bv(emtv(i, add(vd, cross(wd, p), cross(w, cross(w, p)))))
        u = bv(emtv(i, w))
        wd = bv(add(emtv(i, wd), scale(qd[i], cross(u, ax))))
        w = bv(add(u, scale(qd[i], ax)))
        FN.append(_link_wrench(sp, pis[i], w, wd, vd, bind))
    fc = (0, 0, 0)
    nc = (0, 0, 0)
    bias = [None] * n
    for i in range(n - 1, -1, -1):
        F, Nm = FN[i]
        _, p, ax = geo[i]
        f = bv(add(F, fc))
        nn = bv(add(Nm, nc))
        bias[i] = _dot(ax, nn)
        if i == 0:
            break
        fc = bv(emv(i, f))
        nc = bv(add(emv(i, nn), cross(p, fc)))

    # ---- mass matrix: composite rigid bodies about each joint origin, in joint-frame axes
    M = {}
    cm = 0
    ch = (0, 0, 0)
    cxx = cyy = czz = cxy = cxz = cyz = 0
    for i in range(n - 1, -1, -1):
        mpar, hx, hy, hz, Ixx0, Ixy0, Ixz0, Iyy0, Iyz0, Izz0 = pis[i]
        m = bind(cm + mpar)
        h = bv((ch[0] + hx, ch[1] + hy, ch[2] + hz))
        Ixx, Iyy, Izz = bv((cxx + Ixx0, cyy + Iyy0, czz + Izz0))
        Ixy, Ixz, Iyz = bv((cxy + Ixy0, cxz + Ixz0, cyz + Iyz0))
        Ic = ((Ixx, Ixy, Ixz), (Ixy, Iyy, Iyz), (Ixz, Iyz, Izz))
        ax = geo[i][2]
        Ia = bv(_matvec(Ic, ax))
        M[(i, i)] = _dot(ax, Ia)
        f = bv(cross(ax, h))
        nv = Ia
        for j in range(i, 0, -1):  # wrench at origin j (frame j) -> origin j-1 (frame j-1)
            pj = geo[j][1]
            f = bv(emv(j, f))
            nv = bv(add(emv(j, nv), cross(pj, f)))
            M[(j - 1, i)] = _dot(geo[j - 1][2], nv)
        if i == 0:
            break
        cxx, cyy, czz, cxy, cxz, cyz, ch = _shifted_composite(Ic, E[i], m, geo[i][1], h, lambda v: emv(i, v),
                                                               bind)
        cm = m
    return M, bias, defs


def _number(sp, x: float):
    for v in (0.0, 1.0, -1.0):
        if abs(x - v) < _SNAP:
            return sp.Integer(int(v))
    return sp.Float(float(x), 53)


def _expanded_model(sp, dh, grav):
    """Outputs as ``{name: {monomial: coefficient vector over pi}}`` and the generator symbols."""
    n = dh.shape[0]
    c = sp.symbols(f"c0:{n}")
    s = sp.symbols(f"s0:{n}")
    qd = sp.symbols(f"qd0:{n}")
    gens = list(c) + list(s) + list(qd)
    pis = [sp.symbols(f"m{i} hx{i} hy{i} hz{i} Ixx{i} Ixy{i} Ixz{i} Iyy{i} Iyz{i} Izz{i}") for i in range(n)]
    pi_flat = [x for row in pis for x in row]
    # geometry as symbols where nonzero (exact cancellation), trig of alpha snapped or symbolic
    geo, geo_vals = [], {}
    for i in range(n):
        a, alpha, d, _ = (float(v) for v in dh[i])
        syms = []
        for nm, val in (("a", a), ("ca", math.cos(alpha)), ("sa", math.sin(alpha)), ("d", d)):
            num = _number(sp, val)
            if num in (0, 1, -1):
                syms.append(num)
            else:
                sym = sp.Symbol(f"{nm}{i}")
                geo_vals[sym] = float(val)
                syms.append(sym)
        geo.append(tuple(syms))
    gsyms = []
    for k in range(3):
        num = _number(sp, float(grav[k]))
        if num in (0, 1, -1):
            gsyms.append(num)
        else:
            sym = sp.Symbol(f"g{k}")
            geo_vals[sym] = float(grav[k])
            gsyms.append(sym)
    M, bias = _symbolic_dynamics(sp, geo, c, s, qd, pis, gsyms)
    outputs = {}
    for (i, j), e in M.items():
        outputs[("M", i, j)] = e
    for i, e in enumerate(bias):
        outputs[("b", i)] = e
    pi_index = {sym: k for k, sym in enumerate(pi_flat)}
    geo_syms = sorted(geo_vals, key=str)
    result = {}
    for name, e in outputs.items():
        poly = sp.Poly(sp.expand(e), *gens)
        acc: dict[tuple, np.ndarray] = {}
        for mon, coef in poly.terms():
            if coef == 0:
                continue
            vec = np.zeros(len(pi_flat))
            for term, val in sp.expand(coef).as_coefficients_dict().items():
                # term = pi_k * (monomial in geometry symbols)
                pk = [f for f in term.as_ordered_factors() if f in pi_index]
                if len(pk) != 1:
                    raise RuntimeError(f"codegen: coefficient not linear in the inertial parameters: {term}")
                geo_part = term / pk[0]
                gval = float(geo_part.subs(geo_vals)) if geo_syms else float(geo_part)
                vec[pi_index[pk[0]]] += float(val) * gval
            _reduce_into(acc, list(mon), vec, n)
        result[name] = {m: v for m, v in acc.items() if np.any(v != 0.0)}
    return result, c, s, qd


def _reduce_into(acc, mon, vec, n):
    """Add ``vec * monomial`` to ``acc`` with ``s_i^2 -> 1 - c_i^2`` applied until no s_i^2 remains."""
    stack = [(mon, vec)]
    while stack:
        m, v = stack.pop()
        k = next((i for i in range(n) if m[n + i] >= 2), None)
        if k is None:
            key = tuple(m)
            acc[key] = acc[key] + v if key in acc else v.copy()
            continue
        m1 = list(m)
        m1[n + k] -= 2
        stack.append((m1, v))
        m2 = list(m1)
        m2[k] += 2
        stack.append((m2, -v))


def _monomial(sp, gens, mon):
    out = sp.Integer(1)
    for g, e in zip(gens, mon):
        if e:
            out = out * g ** e
    return out


def _generate_expanded(sp, dh, grav):
    n = dh.shape[0]
    model, c, s, qd = _expanded_model(sp, dh, grav)
    gens = list(c) + list(s) + list(qd)
    forms: dict[tuple, int] = {}
    rows: list[np.ndarray] = []
    Psym = []
    exprs = {}
    for name, terms in model.items():
        # group by velocity monomial, then trig monomial: sum_v v * (sum_t P_k t)
        by_vel: dict[tuple, Any] = {}
        for mon, vec in terms.items():
            nz = np.flatnonzero(vec)
            first = vec[nz[0]]
            sign = 1.0 if first > 0 else -1.0
            key = tuple((int(k), float(sign * vec[k])) for k in nz)
            if key not in forms:
                forms[key] = len(rows)
                rows.append(sign * vec)
                Psym.append(sp.Symbol(f"P{len(rows) - 1}"))
            k = forms[key]
            vel = mon[2 * n:]
            trig = _monomial(sp, gens[:2 * n], mon[:2 * n])
            by_vel.setdefault(vel, []).append((-Psym[k] if sign < 0 else Psym[k]) * trig)
        e = sp.Integer(0)
        for vel, parts in by_vel.items():
            e = e + _monomial(sp, gens[2 * n:], vel) * sp.Add(*parts)
        exprs[name] = e
    A = np.array(rows) if rows else np.zeros((0, N_INERTIAL * n))
    return exprs, A, Psym, c, s, qd


def _generate_unrolled(sp, dh, grav):
    n = dh.shape[0]
    c = sp.symbols(f"c0:{n}")
    s = sp.symbols(f"s0:{n}")
    qd = sp.symbols(f"qd0:{n}")
    Psym = [sp.Symbol(f"P{k}") for k in range(N_INERTIAL * n)]
    pis = [tuple(Psym[N_INERTIAL * i:N_INERTIAL * (i + 1)]) for i in range(n)]
    gsyms = [_number(sp, float(g)) for g in grav]
    if is_dh_table(dh):
        geo = []
        for i in range(n):
            a, alpha, d, _ = (float(v) for v in dh[i])
            geo.append((_number(sp, a), _number(sp, math.cos(alpha)), _number(sp, math.sin(alpha)),
                        _number(sp, d)))
        M, bias = _symbolic_dynamics(sp, geo, c, s, qd, pis, gsyms)
        defs = None
    else:  # joint placements (N, 5, 3): rows R (3), p, axis
        num = lambda row: tuple(_number(sp, float(v)) for v in row)  # noqa: E731
        geo = [(tuple(num(G[r]) for r in range(3)), num(G[3]), num(G[4])) for G in np.asarray(dh, float)]
        M, bias, defs = _symbolic_dynamics_frames(sp, geo, c, s, qd, pis, gsyms)
    exprs = {}
    for (i, j), e in M.items():
        exprs[("M", i, j)] = e
    for i, e in enumerate(bias):
        exprs[("b", i)] = e
    return exprs, None, Psym, c, s, qd, defs


# ------------------------------------------------------------------------------------------------
# source emission
# ------------------------------------------------------------------------------------------------
def _fmt_number(x: float) -> str:
    r = repr(float(x))
    return f"({r})" if r.startswith("-") else r


def _balanced(items: list[str], op: str) -> str:
    """``items`` joined by ``op`` as a balanced binary tree: sums and products of k terms then have a
    dependency depth of log2(k) operations instead of k (the evaluation order is fixed by the
    parentheses, so the result is deterministic)."""
    if len(items) == 1:
        return items[0]
    mid = (len(items) + 1) // 2
    return f"({_balanced(items[:mid], op)}{op}{_balanced(items[mid:], op)})"


class _Printer:
    """Minimal printer to Python source with exact float literals and products for integer powers."""

    def __init__(self, sp):
        self.sp = sp

    def __call__(self, e) -> str:
        sp = self.sp
        if isinstance(e, sp.Symbol):
            return e.name
        if e.is_Number:
            return _fmt_number(float(e))
        if isinstance(e, sp.Add):
            return _balanced([self(a) for a in e.args], " + ")
        if isinstance(e, sp.Mul):
            coeff, rest = e.as_coeff_Mul()
            body = _balanced([self(a) for a in sp.Mul.make_args(rest)], "*")
            if coeff == 1:
                return body
            if coeff == -1:
                return f"(-{body})"
            return f"{_fmt_number(float(coeff))}*{body}"
        if isinstance(e, sp.Pow):
            base, ex = e.args
            if ex.is_Integer and int(ex) > 0:
                b = self(base)
                return "(" + "*".join([b] * int(ex)) + ")"
        raise RuntimeError(f"codegen: cannot print {e!r}")


def _sincos_source() -> str:
    """Source of ``_sincos(x)`` (libm, for the scalar kernels) and ``_sincos_lanes(x)``: ``(sin x, cos x)``
    branch-free, so that LLVM vectorises the lane kernel's loop.

    numba's pip builds have no vector math library (SVML needs a patched LLVM), so a loop over scenarios
    that calls libm's sin/cos stays scalar. This kernel is the textbook construction instead: Cody-Waite
    reduction ``r = x - k pi/2`` with pi/2 split into three parts (C1, C2 with 33 significant bits, so
    ``k C1`` and ``k C2`` are exact for |k| < 2^20; C3 the rounded rest; the constants are computed here
    from sympy's pi at 60 digits), Taylor polynomials of sin and cos on |r| <= pi/4 (degrees 17 and 18: the
    remainder (pi/4)^19/19! < 1e-19 is far below one ulp), and the quadrant k mod 4 applied by selects.
    ``tests/perf_kernels`` checks it against libm (within a few ulp on |x| <= 1e4).
    """
    import sympy as sp

    half_pi = sp.pi / 2

    def head(v, bits=33):
        m, e = math.frexp(float(v))
        return math.ldexp(math.floor(m * 2.0 ** bits), e - bits)

    c1 = head(half_pi)
    c2 = head(half_pi.evalf(60) - sp.Float(c1, 60))
    c3 = float((half_pi - sp.Float(c1, 60) - sp.Float(c2, 60)).evalf(60))
    two_over_pi = float((2 / sp.pi).evalf(60))
    sin_c = [float(sp.Rational((-1) ** j, sp.factorial(2 * j + 1))) for j in range(1, 9)]
    cos_c = [float(sp.Rational((-1) ** j, sp.factorial(2 * j))) for j in range(2, 10)]

    def horner(cs):
        out = repr(cs[-1])
        for c in reversed(cs[:-1]):
            out = f"({c!r} + z * {out})"
        return out

    return f'''
@njit(inline="always", nogil=True, error_model="numpy", boundscheck=False)
def _sincos(x):
    # libm's sin and cos (glibc: < 1 ulp): the fastest for one scenario (the two calls overlap)
    return math.sin(x), math.cos(x)


@njit(inline="always", nogil=True, fastmath={{"contract"}}, error_model="numpy", boundscheck=False)
def _sincos_lanes(x):
    # Cody-Waite reduction by pi/2 = {c1!r} + {c2!r} + {c3!r}; Taylor on |r| <= pi/4
    k = math.floor(x * {two_over_pi!r} + 0.5)
    r = ((x - k * {c1!r}) - k * {c2!r}) - k * {c3!r}
    z = r * r
    sp = r + (r * z) * {horner(sin_c)}
    cp = (1.0 - 0.5 * z) + (z * z) * {horner(cos_c)}
    m4 = k - 4.0 * math.floor(0.25 * k)
    odd = (m4 == 1.0) | (m4 == 3.0)
    s = cp if odd else sp
    c = sp if odd else cp
    s = -s if m4 >= 2.0 else s
    c = -c if ((m4 == 1.0) | (m4 == 2.0)) else c
    return s, c
'''


def _solve_lines(n: int, lanes: bool = False) -> list[str]:
    """Straight-line SPD solve of H x = r (names H{i}_{j} with i <= j, r{i}); N <= 3: adjugate (one
    division), larger: LDL^T.

    Scalar form: writes ``out[i]`` and returns False early if H is not positive definite. Lane form
    (``lanes``): no branch (so the loop over lanes vectorises) -- the positivity tests are and-ed into the
    boolean ``ok`` and the solution is written to ``QDD[i * LANES + l]`` whatever ``ok`` says.
    """
    H = lambda i, j: f"H{min(i, j)}_{max(i, j)}"  # noqa: E731
    L = []
    if lanes:
        L.append("ok = True")

    def guard(*conds):
        if lanes:
            return ["ok = ok & " + " & ".join(f"({c})" for c in conds)]
        return [f"if not ({' and '.join(conds)}):", "    return False"]

    def store(i, expr):
        return f"QDD[{i} * LANES + l] = {expr}" if lanes else f"out[{i}] = {expr}"

    if n == 1:
        L += guard("H0_0 > 0.0") + [store(0, "r0 / H0_0")]
    elif n == 2:
        L += ["det = H0_0 * H1_1 - H0_1 * H0_1"]
        L += guard("H0_0 > 0.0", "det > 0.0")
        L += ["inv = 1.0 / det",
              store(0, "(H1_1 * r0 - H0_1 * r1) * inv"),
              store(1, "(H0_0 * r1 - H0_1 * r0) * inv")]
    elif n == 3:
        L += ["A00 = H1_1 * H2_2 - H1_2 * H1_2",
              "A01 = H0_2 * H1_2 - H0_1 * H2_2",
              "A02 = H0_1 * H1_2 - H0_2 * H1_1",
              "A11 = H0_0 * H2_2 - H0_2 * H0_2",
              "A12 = H0_1 * H0_2 - H0_0 * H1_2",
              "A22 = H0_0 * H1_1 - H0_1 * H0_1",
              "det = H0_0 * A00 + H0_1 * A01 + H0_2 * A02"]
        L += guard("H0_0 > 0.0", "A22 > 0.0", "det > 0.0")
        L += ["inv = 1.0 / det",
              store(0, "(A00 * r0 + A01 * r1 + A02 * r2) * inv"),
              store(1, "(A01 * r0 + A11 * r1 + A12 * r2) * inv"),
              store(2, "(A02 * r0 + A12 * r1 + A22 * r2) * inv")]
    else:
        # LDL^T: W_jk = L_jk d_k; d_j = H_jj - sum_k W_jk L_jk; L_ji = (H_ji - sum_k W_jk L_ik) / d_i
        for j in range(n):
            for i in range(j):
                terms = " - ".join([H(j, i)] + [f"W{j}_{k} * L{i}_{k}" for k in range(i)])
                L.append(f"W{j}_{i} = {terms}")
                L.append(f"L{j}_{i} = W{j}_{i} * e{i}")
            terms = " - ".join([H(j, j)] + [f"W{j}_{k} * L{j}_{k}" for k in range(j)])
            L.append(f"d{j} = {terms}")
            L += guard(f"d{j} > 0.0")
            L.append(f"e{j} = 1.0 / d{j}")
        for i in range(n):
            terms = " - ".join([f"r{i}"] + [f"L{i}_{k} * y{k}" for k in range(i)])
            L.append(f"y{i} = {terms}")
        for i in range(n - 1, -1, -1):
            terms = " - ".join([f"y{i} * e{i}"] + [f"L{k}_{i} * z{k}" for k in range(i + 1, n)])
            L.append(f"z{i} = {terms}")
        for i in range(n):
            L.append(store(i, f"z{i}"))
    if lanes:
        L.append("BAD[l] = 0.0 if ok else 1.0")
    return L


def generate_source(dh: np.ndarray, gravity: np.ndarray, method: str, key: str = "") -> str:
    """Python/numba source of the kernels for one geometry (see the module docstring).

    Parameters
    ----------
    dh : ndarray, shape (N, 4) or (N, 5, 3)
        D-H table (a, alpha, d, offset), or joint placements (rows of R, p, axis; ``'unrolled'`` only).
    gravity : ndarray, shape (3,)
        Base-frame gravity, m/s^2.
    method : {'expanded', 'unrolled'}
    key : str
        Recorded in the header.
    """
    import sympy as sp

    dh = np.asarray(dh, float)
    n = dh.shape[0]
    if method == "expanded" and not is_dh_table(dh):
        raise ConfigError("generate_source: the 'expanded' method needs a D-H table; joint placements "
                          "(URDF form) are generated 'unrolled'")
    if method == "expanded":
        exprs, A, Psym, c, s, qd = _generate_expanded(sp, dh, gravity)
        defs = None
    elif method == "unrolled":
        exprs, A, Psym, c, s, qd, defs = _generate_unrolled(sp, dh, gravity)
    else:
        raise ConfigError(f"generate_source: method must be 'expanded' or 'unrolled', got {method!r}")
    names = list(exprs)
    if defs is None:
        reps, reduced = sp.cse([exprs[k] for k in names], symbols=sp.numbered_symbols("t"), optimizations=None)
    else:  # the placement tracer bound its intermediates itself (see _symbolic_dynamics_frames)
        reps, reduced = defs, [exprs[k] for k in names]
    pr = _Printer(sp)
    free = set()
    for _, e in reps:
        free |= e.free_symbols
    for e in reduced:
        free |= e.free_symbols
    used_trig = [i for i in range(n) if c[i] in free or s[i] in free]
    used_qd = [i for i in range(n) if qd[i] in free]
    used_P = [k for k, sym in enumerate(Psym) if sym in free]
    body = []
    for k in used_P:
        body.append(f"P{k} = P[{k}]")
    for sym, e in reps:
        body.append(f"{sym.name} = {pr(e)}")
    out_expr = {}
    for nm, e in zip(names, reduced):
        out_expr[nm] = pr(e) if e != 0 else "0.0"

    def angle(src, i):
        off = float(dh[i, 3]) if is_dh_table(dh) else 0.0  # placements: q is the rotation about the axis
        return f"{src}" if off == 0.0 else f"{src} + {_fmt_number(off)}"

    n_params = len(Psym) if A is None else A.shape[0]
    lines = []
    lines.append('"""Generated by manipctl.dynamics.codegen -- do not edit (regenerated when the generator changes).')
    lines.append("")
    lines.append(f"method {method}, N = {n}, key {key}, codegen version {CODEGEN_VERSION}")
    if is_dh_table(dh):
        lines.append("D-H table (a, alpha, d, offset): " + repr([[float(v) for v in row] for row in dh]))
    else:
        lines.append("joint placements (rows of R, p, axis): " + repr(np.asarray(dh, float).tolist()))
    lines.append("gravity: " + repr([float(v) for v in gravity]))
    lines.append(f"P = A pi with A = P_MATRIX ({n_params} x {N_INERTIAL * n})" if A is not None else
                 "P = pi (the 10 N inertial parameters)")
    lines.append('"""')
    lines.append("import math")
    lines.append("")
    lines.append("from numba import carray, cfunc, njit, types")
    lines.append("")
    lines.append(f"N = {n}")
    lines.append(f"LANES = {LANES}")
    lines.append(f"N_PARAMS = {n_params}")
    if A is None:
        lines.append("P_MATRIX = None")
    else:
        lines.append("P_MATRIX = [")
        for row in A:
            lines.append("    [" + ", ".join(repr(float(v)) for v in row) + "],")
        lines.append("]")
    lines.append("_PTR = types.CPointer(types.float64)")
    lines.append('_OPT = dict(cache=True, nogil=True, fastmath={"contract"}, error_model="numpy", boundscheck=False)')
    lines.append(_sincos_source())
    # ---- terms
    lines.append("")
    lines.append("@cfunc(types.void(_PTR, _PTR, _PTR, _PTR, _PTR), **_OPT)")
    lines.append("def terms(P, q, qd, M, bias):")
    ind = "    "
    for i in used_trig:
        lines.append(f"{ind}s{i}, c{i} = _sincos({angle(f'q[{i}]', i)})")
    for i in used_qd:
        lines.append(f"{ind}qd{i} = qd[{i}]")
    lines += [ind + b for b in body]
    for i in range(n):
        for j in range(i, n):
            lines.append(f"{ind}M[{i * n + j}] = {out_expr[('M', i, j)]}")
            if i != j:
                lines.append(f"{ind}M[{j * n + i}] = M[{i * n + j}]")
    for i in range(n):
        lines.append(f"{ind}bias[{i}] = {out_expr[('b', i)]}")
    # ---- accel (scalar) and accel_lanes (LANES scenarios, lane-minor arrays) from one template
    def accel_body(lanes: bool) -> list[str]:
        if lanes:
            x = lambda k: f"X[{k} * LANES + l]"  # noqa: E731
            mt = lambda k: f"mot[{k} * LANES + l]"  # noqa: E731
            pp = lambda k: f"P[{k} * LANES + l]"  # noqa: E731
        else:
            x = lambda k: f"x[{k}]"  # noqa: E731
            mt = lambda k: f"mot[{k}]"  # noqa: E731
            pp = lambda k: f"P[{k}]"  # noqa: E731
        out = []
        for i in used_trig:
            out.append(f"s{i}, c{i} = {'_sincos_lanes' if lanes else '_sincos'}({angle(x(3 * i), i)})")
        for i in range(n):
            out.append(f"qd{i} = {x(3 * i + 1)}")
        for k in used_P:
            out.append(f"P{k} = {pp(k)}")
        out += [f"{sym.name} = {pr(e)}" for sym, e in reps]
        for i in range(n):
            for j in range(i, n):
                e = out_expr[("M", i, j)]
                out.append(f"H{i}_{j} = {e} + {mt(i)}" if i == j else f"H{i}_{j} = {e}")
        for i in range(n):
            out.append(f"r{i} = {mt(2 * n + i)} * {x(3 * i + 2)} - {mt(n + i)} * qd{i} - {out_expr[('b', i)]}")
        return out + _solve_lines(n, lanes)

    lines.append("")
    lines.append("")
    lines.append("@cfunc(types.boolean(_PTR, _PTR, _PTR, _PTR), **_OPT)")
    lines.append("def accel(P, mot, x, out):")
    lines += [ind + ln for ln in accel_body(False)]
    lines.append(f"{ind}return True")
    lines.append("")
    lines.append("")
    lines.append("# compiled on first use as cfunc(LANES_SIG, **_OPT) named accel_lanes (manipctl.dynamics.codegen)")
    lines.append("def accel_lanes_py(Pp, motp, Xp, QDDp, BADp):")
    lines.append(f"{ind}P = carray(Pp, (N_PARAMS * LANES,))")
    lines.append(f"{ind}mot = carray(motp, (8 * N * LANES,))")
    lines.append(f"{ind}X = carray(Xp, (3 * N * LANES,))")
    lines.append(f"{ind}QDD = carray(QDDp, (N * LANES,))")
    lines.append(f"{ind}BAD = carray(BADp, (LANES,))")
    lines.append(f"{ind}for l in range(LANES):")
    lines += [ind + ind + ln for ln in accel_body(True)]
    lines.append("")
    return "\n".join(lines)
