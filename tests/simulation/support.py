"""Helpers of the simulation and results tests: a linear pole-placement design (the methods §9.1 baseline)
and small robots. Loaded by the conftest files under the module name ``simulation_support``."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from manipctl.description.robot import DH, Joint, Link, Motor, Payload, Robot
from manipctl.simulation.controllers import ControllerArrays, estimator_start, estimator_update, linear_arrays
from manipctl.trajectory import thesis_move

#: methods §4.1 / §9.1 closed-loop poles of every subsystem, 1/s.
POLES = (-20.0, -150.0, -250.0)


def companion_gain(a_row, b, poles=POLES) -> np.ndarray:
    """K = [c3 + a1, c2 + a2, c1 + a3] / b for the target polynomial s^3 + c1 s^2 + c2 s + c3."""
    c1, c2, c3 = np.real(np.poly(poles))[1:]
    a1, a2, a3 = a_row
    return np.array([c3 + a1, c2 + a2, c1 + a3]) / b


@dataclass(frozen=True)
class LinearDesign:
    """Independent-joint linear state feedback u_i = uff_i - K_i xt_i (satisfies DesignLike)."""

    K_blocks: np.ndarray
    control_period_s: float = 1e-3
    coordinator_period_s: float | None = None
    name: str = "linear"
    controller: str = "linear"
    uff: np.ndarray | None = None  # optional (n_s, N) feed-forward schedule (tests of the timing)
    nominal: dict = field(default_factory=dict)

    def controller_arrays(self, sample_times, coordinator_times, trajectory) -> ControllerArrays:
        n = self.K_blocks.shape[0]
        uff = np.zeros((len(sample_times), n)) if self.uff is None else np.asarray(self.uff, float)
        return linear_arrays(self.K_blocks, uff)

    def to_dict(self) -> dict:
        return {"name": self.name, "controller": self.controller, "K": np.asarray(self.K_blocks).tolist(),
                "control_period_s": self.control_period_s, "poles": list(POLES), **self.nominal}


def nominal_midpoints(model, trajectory, payload_range=(0.0, 20.0), n_points=400, seed=0):
    """Nominal (a_i, b_i) as element midpoints of Psi diag entries and B_theta diag over sampled points of
    the trajectory envelope (q box +- 0.1 rad, 1.5 x peak qd, qdd) x payload range (methods §3.2, Q5)."""
    from manipctl.decomposition import region_from_trajectory

    region = region_from_trajectory(model.robot, trajectory, payload_range=payload_range)
    rng = np.random.default_rng(seed)
    Z = region.sample(rng, n_points)
    n = model.n
    A = np.empty((len(Z), n, 3))
    B = np.empty((len(Z), n))
    for s, z in enumerate(Z):
        mb = model.matrices_b(model.stack_state(z[:n], z[n:2 * n], z[2 * n:3 * n]), z[3 * n])
        A[s] = np.stack([np.diag(mb.Psi0), np.diag(mb.Psi1), np.diag(mb.Psi2)], axis=1)
        B[s] = np.diag(mb.B_theta)
    a_mid = 0.5 * (A.min(axis=0) + A.max(axis=0))
    b_mid = 0.5 * (B.min(axis=0) + B.max(axis=0))
    return a_mid, b_mid


def linear_design_for(model, trajectory, control_period=1e-3, **kw) -> LinearDesign:
    a, b = nominal_midpoints(model, trajectory, **kw)
    K = np.stack([companion_gain(a[i], b[i]) for i in range(model.n)])
    return LinearDesign(K_blocks=K, control_period_s=control_period,
                        nominal={"a_nominal": a.tolist(), "b_nominal": b.tolist()})


# ----------------------------------------------------------------------------------------------
def _motor(**kw) -> Motor:
    base = {"rotor_inertia": 2e-4, "viscous_friction": 1.48e-3, "torque_constant": 0.228, "back_emf_constant": 0.228,
                "resistance": 1.6, "inductance": 4.8e-3, "gear_ratio": 62.6111}
    base.update(kw)
    return Motor(**base)


def one_joint_robot(I_zz=0.35, payload_r=0.3) -> Robot:
    """A single link turning about the vertical z_0 axis: no gravity torque, constant inertia, so model A is
    linear (as tests/dynamics/test_integrated.py)."""
    link = Link(mass=2.0, com=np.zeros(3), inertia=np.diag([I_zz / 2, I_zz / 2, I_zz]))
    joint = Joint(name="j1", dh=DH(a=0.0, alpha=0.0, d=0.0), q_limits=(-3.0, 3.0), qd_limits=(-3.0, 3.0),
                  link=link, motor=_motor())
    return Robot(name="one", description="one joint", source="test", gravity=np.array([0.0, 0.0, -9.81]),
                 joints=(joint,), payload=Payload(mass_range=(0.0, 5.0), com=np.array([payload_r, 0.0, 0.0])))


def one_joint_linear_system(model, payload):
    """(A, B, C) of the 1-joint model A: xdot = A x + B u, measured qdd = C x."""
    m = model.motors
    J = float(model.total_inertia([0.0], payload)[0, 0])
    A = np.array([[0.0, 1.0, 0.0],
                  [0.0, -m.B_r[0] / J, m.K_r[0] / J],
                  [0.0, -m.back_emf_joint[0] / m.inductance[0], -m.R_L[0]]])
    B = np.array([[0.0], [0.0], [1.0 / m.inductance[0]]])
    C = A[1].copy()
    return A, B, C




#: Bounds of the baseline's nominal model as in methods §13: ~2e4 samples of the trajectory envelope x
#: [0, 20] kg, element bounds inflated 5 % (midpoints do not depend on the inflation).
BASELINE_SAMPLES = 20000


def baseline_design(model, trajectory=None, control_period=1e-3, seed=0) -> LinearDesign:
    """Linear baseline with the nominal (a_i, b_i) = element midpoints of ``decompose`` (methods §9.1, Q5)."""
    from manipctl.decomposition import decompose, region_from_trajectory

    traj = thesis_move() if trajectory is None else trajectory
    dec = decompose(model, region_from_trajectory(model.robot, traj), samples=BASELINE_SAMPLES, polish=False,
                    seed=seed, trajectory=traj)
    c = dec.constants("element")
    K = np.stack([companion_gain(c.a_nominal[i], c.b_nominal[i]) for i in range(model.n)])
    return LinearDesign(K_blocks=K, control_period_s=control_period,
                        nominal={"a_nominal": c.a_nominal.tolist(), "b_nominal": c.b_nominal.tolist(),
                                 "nominal_from": f"decompose, {BASELINE_SAMPLES} samples, element midpoints"})


def hanging_two_link_robot() -> Robot:
    """A 2-dof arm whose zero pose is gravity-free (gravity along -x_0 through both joint axes at q = 0), so
    the factored gravity form G = Gbar q applies (as tests/dynamics/test_integrated.py)."""
    j1 = Joint(name="j1", dh=DH(0.0, np.pi / 2, 0.0), q_limits=(-3, 3), qd_limits=(-3, 3),
               link=Link(0.0, np.zeros(3), np.diag([0.175, 0.35, 0.175])), motor=_motor())
    j2 = Joint(name="j2", dh=DH(0.4, 0.0, 0.0), q_limits=(-3, 3), qd_limits=(-3, 3),
               link=Link(3.0, np.array([-0.2, 0.0, 0.0]), np.diag([0.01, 0.04, 0.04])), motor=_motor())
    return Robot(name="hang", description="", source="test", gravity=np.array([-9.81, 0.0, 0.0]), joints=(j1, j2),
                 payload=Payload((0.0, 2.0), np.zeros(3)))


#: Lane blocks against the per-scenario path (tests/simulation/test_lanes.py's module docstring): relative
#: tolerance of the metrics, and an absolute floor for metrics that are ~0 (e.g. final errors).
LANE_RTOL = 1e-9
LANE_ATOL = 1e-12


def metric_values(row) -> np.ndarray:
    """A batch row's metrics (METRIC_NAMES order) as one float array, None as nan, for comparisons."""
    from manipctl.results.metrics import METRIC_NAMES

    out = []
    for name in METRIC_NAMES:
        v = row[name]
        out.append([np.nan if x is None else x for x in (v if isinstance(v, list) else [v])])
    return np.array(out, dtype=float)


def run_estimator(F, g, h, y, u, y2=None):
    """The compiled per-sample helper over a sequence of one joint's samples (what the loops call); ``g`` (m,)
    for the angle alone, (m, 2) with the current ``y2``."""
    m = F.shape[0]
    g = g[:, None] if g.ndim == 1 else g
    Fa, Ga, Ha = F[None, None].copy(), g[None, None].copy(), h[None, None].copy()
    y2 = np.zeros(len(y)) if y2 is None else y2
    Z = np.zeros(m)
    out = np.empty((len(y), 3))
    Z0 = np.zeros((1, 1, m))
    if g.shape[1] > 1:  # current sensing: the bias starts at the first measured current (as the loops)
        Z0[0, 0, -1] = y2[0]
    out[0] = estimator_start(Z, 0, 1, m, float(y[0]), Z0, 0, 0)
    for k in range(1, len(y)):
        out[k] = estimator_update(Fa, Ga, Ha, 0, 0, Z, 0, 1, float(y[k]), float(u[k - 1]), float(y2[k]))
    return out


def assert_batches_match_single_runs(model, design, scenarios, trajectory) -> list:
    """The per-scenario batch equals single runs bit for bit and the lane blocks equal them to round-off (the
    lanes' own sine, as for every lane run), every run 'ok'; returns the per-scenario batch's metrics."""
    from manipctl.results.metrics import compute_metrics
    from manipctl.simulation import simulate, simulate_batch

    lanes = simulate_batch(model, design, scenarios, trajectory, lanes=True)
    per = simulate_batch(model, design, scenarios, trajectory, lanes=False)
    for j, sc in enumerate(scenarios):
        single = compute_metrics(simulate(model, design, sc, trajectory))
        assert per[j]["status"] == single["status"] == lanes[j]["status"] == "ok"
        np.testing.assert_array_equal(metric_values(per[j]), metric_values(single))
        np.testing.assert_allclose(metric_values(lanes[j]), metric_values(per[j]), rtol=LANE_RTOL, atol=LANE_ATOL,
                                   equal_nan=True)
    return per
