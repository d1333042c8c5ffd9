"""The run-time contract between a design and the compiled simulator: flat controller arrays.

A :class:`ControllerArrays` holds everything one of the compiled laws of
:mod:`manipctl.simulation.controllers` needs for one run; see that module for the laws.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from manipctl.dynamics.recursive import geometry_array

__all__ = ["LINEAR", "ROBUST", "HIER1", "HIER2", "CENTRAL", "PD_GRAVITY", "COMPUTED_TORQUE", "MODEL_KINDS",
           "KIND_NAMES", "ControllerArrays", "linear_arrays"]

LINEAR, ROBUST, HIER1, HIER2, CENTRAL = 0, 1, 2, 3, 4
#: The model-based baselines (manipctl.design.baselines): they evaluate the nominal arm model at the measured
#: state at every sample.
PD_GRAVITY, COMPUTED_TORQUE = 5, 6
MODEL_KINDS = (PD_GRAVITY, COMPUTED_TORQUE)
KIND_NAMES = {LINEAR: "linear", ROBUST: "robust", HIER1: "hier1", HIER2: "hier2", CENTRAL: "centralized",
              PD_GRAVITY: "pd-gravity", COMPUTED_TORQUE: "computed-torque"}


def _f(a, shape=None) -> np.ndarray:
    arr = np.ascontiguousarray(np.asarray(a, dtype=np.float64))
    if shape is not None and arr.shape != shape:
        raise ValueError(f"expected shape {shape}, got {arr.shape}")
    return arr


@dataclass(frozen=True)
class ControllerArrays:
    """Everything a compiled control law needs for one run, as contiguous float64 arrays.

    ``r0`` and ``uff`` are schedules over the run's control samples (n_s, N); ``r0c`` over its
    coordinator samples (n_c, N). Unused arrays are zeros of the right shape.

    The model-based kinds (PD_GRAVITY, COMPUTED_TORQUE) also carry the controller's nominal arm model: the
    flat rigid-body arrays ``m_dh`` (N, 4) (or a placement table (N, 5, 3)), ``m_mass`` (N,), ``m_fm`` (N, 3),
    ``m_Io`` (N, 3, 3), ``m_grav`` (3,) (:class:`~manipctl.dynamics.params.RigidBodyParams` at the nominal
    payload), the motor table ``m_mot`` (8, N) (:func:`manipctl.dynamics.motor_table.motor_table` of the robot
    file's motors), the error gains ``m_gain`` (N, 2) = (K_p, K_d) of COMPUTED_TORQUE, and the schedule
    ``m_xd`` (n_s, 2, N) of the desired acceleration and jerk at the control samples. Other kinds get small
    zero arrays (never read).
    """

    kind: int
    K: np.ndarray  # (N, 3N)
    S_rows: np.ndarray  # (N, 3N)
    sigma: np.ndarray  # (N, 3)
    G: np.ndarray  # (N, N)
    r0: np.ndarray  # (n_s, N)
    uff: np.ndarray  # (n_s, N)
    eps: np.ndarray  # (N,)
    layer_gain: np.ndarray  # (N,)  > 0: sampling-aware boundary layer
    variant: int = 0  # 0: mu = rho s (CL81); 1: mu = s (Leitmann 81)
    Gc: np.ndarray | None = None  # (N, N) coordinator gain on ||xi|| (HIER1)
    r0c: np.ndarray | None = None  # (n_c, N)
    Gx: np.ndarray | None = None  # (N, 3N) coordinator weights on |x| (HIER2)
    Bu: np.ndarray | None = None  # (N, N) coordinator weights on |u_prev| (HIER2)
    eps_c: np.ndarray | None = None  # (N,)
    coord_mode: int = 0  # 0: whole correction, 1: rho only (HIER1)
    layer_gain_c: np.ndarray | None = None  # (N,) > 0: sampling-aware layer of the coordinator
    m_dh: np.ndarray | None = None  # (N, 4) or (N, 5, 3): nominal geometry (model-based kinds)
    m_mass: np.ndarray | None = None  # (N,)
    m_fm: np.ndarray | None = None  # (N, 3)
    m_Io: np.ndarray | None = None  # (N, 3, 3)
    m_grav: np.ndarray | None = None  # (3,)
    m_mot: np.ndarray | None = None  # (8, N) nominal motor table
    m_gain: np.ndarray | None = None  # (N, 2) computed torque's (K_p, K_d)
    m_xd: np.ndarray | None = None  # (n_s, 2, N) desired qdd, qddd at the control samples

    def __post_init__(self):
        n = self.K.shape[0]
        ns = self.r0.shape[0] if np.ndim(self.r0) == 2 else 1
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        set_("K", _f(self.K, (n, 3 * n)))
        set_("S_rows", _f(self.S_rows, (n, 3 * n)))
        set_("sigma", _f(self.sigma, (n, 3)))
        set_("G", _f(self.G, (n, n)))
        set_("r0", _f(self.r0, (ns, n)))
        set_("uff", _f(self.uff, (ns, n)))
        set_("eps", _f(self.eps, (n,)))
        set_("layer_gain", _f(self.layer_gain, (n,)))
        set_("Gc", _f(np.zeros((n, n)) if self.Gc is None else self.Gc, (n, n)))
        r0c = np.zeros((1, n)) if self.r0c is None else self.r0c
        set_("r0c", _f(r0c, (np.shape(r0c)[0], n)))
        set_("Gx", _f(np.zeros((n, 3 * n)) if self.Gx is None else self.Gx, (n, 3 * n)))
        set_("Bu", _f(np.zeros((n, n)) if self.Bu is None else self.Bu, (n, n)))
        set_("eps_c", _f(np.ones(n) if self.eps_c is None else self.eps_c, (n,)))
        set_("layer_gain_c", _f(np.zeros(n) if self.layer_gain_c is None else self.layer_gain_c, (n,)))
        dh = _f(np.zeros((n, 4)) if self.m_dh is None else self.m_dh)
        if dh.shape not in ((n, 4), (n, 5, 3)):
            raise ValueError(f"expected shape {(n, 4)} or {(n, 5, 3)}, got {dh.shape}")
        set_("m_dh", dh)
        set_("m_mass", _f(np.zeros(n) if self.m_mass is None else self.m_mass, (n,)))
        set_("m_fm", _f(np.zeros((n, 3)) if self.m_fm is None else self.m_fm, (n, 3)))
        set_("m_Io", _f(np.zeros((n, 3, 3)) if self.m_Io is None else self.m_Io, (n, 3, 3)))
        set_("m_grav", _f(np.zeros(3) if self.m_grav is None else self.m_grav, (3,)))
        set_("m_mot", _f(np.zeros((8, n)) if self.m_mot is None else self.m_mot, (8, n)))
        set_("m_gain", _f(np.zeros((n, 2)) if self.m_gain is None else self.m_gain, (n, 2)))
        m_xd = np.zeros((1, 2, n)) if self.m_xd is None else self.m_xd
        set_("m_xd", _f(m_xd, (np.shape(m_xd)[0], 2, n)))

    @property
    def n(self) -> int:
        return self.K.shape[0]

    @property
    def n_samples(self) -> int:
        return self.r0.shape[0]

    def kernel_args(self) -> tuple:
        """The positional arguments of :func:`control_law` / :func:`coordinator_update` after ``kind`` (the
        nominal geometry as the 3-D array of :func:`~manipctl.dynamics.recursive.geometry_array`: one compiled
        law for D-H and URDF arms)."""
        return (self.K, self.S_rows, self.sigma, self.G, self.r0, self.uff, self.eps, self.layer_gain,
                self.variant, self.Gc, self.r0c, self.Gx, self.Bu, self.eps_c, self.coord_mode, self.layer_gain_c,
                geometry_array(self.m_dh), self.m_mass, self.m_fm, self.m_Io, self.m_grav, self.m_mot, self.m_gain,
                self.m_xd)


def linear_arrays(K_blocks: np.ndarray, uff: np.ndarray) -> ControllerArrays:
    """ControllerArrays of the independent-joint linear law u = uff[k] - K_i xt_i.

    K_blocks : (N, 3) per-joint gains; uff : (n_s, N) feed-forward schedule (zeros for none).
    """
    K_blocks = _f(K_blocks)
    n = K_blocks.shape[0]
    K = np.zeros((n, 3 * n))
    for i in range(n):
        K[i, 3 * i:3 * i + 3] = K_blocks[i]
    uff = _f(uff)
    return ControllerArrays(kind=LINEAR, K=K, S_rows=np.zeros((n, 3 * n)), sigma=np.ones((n, 3)),
                            G=np.zeros((n, n)), r0=np.zeros_like(uff), uff=uff, eps=np.ones(n),
                            layer_gain=np.zeros(n))


