"""The sampled-data loop on a plant whose model A is linear (1 joint about a vertical axis): exact ZOH
discretisation, RK4's own discretisation, the timing convention and the one-sample delay."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm
from simulation_support import LinearDesign, one_joint_linear_system

from manipctl.simulation import Scenario, simulate

PAYLOAD = 1.0
DURATION = 0.5
TC = 1e-3
# Roundoff only: the engine and the matrix recursion evaluate the same RK4 map in a different order;
# 500 samples of a stable loop keep the relative difference at a few hundred ulps.
RTOL_ROUNDOFF = 1e-11


def _exact_maps(A, B, T):
    """ZOH discretisation over T: x+ = Phi x + Gamma u (augmented matrix exponential)."""
    n = A.shape[0]
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n], aug[:n, n:] = A, B
    E = expm(aug * T)
    return E[:n, :n], E[:n, n:]


def _rk4_maps(A, B, h, r):
    """RK4 with u held is itself linear: one step x+ = R x + S u, R = sum_{j<=4} (hA)^j/j!,
    S = h sum_{j<=3} (hA)^j/(j+1)! B; r steps per sample."""
    n = A.shape[0]
    Z = h * A
    I = np.eye(n)
    R = I + Z + Z @ Z / 2 + Z @ Z @ Z / 6 + Z @ Z @ Z @ Z / 24
    S = h * (I + Z / 2 + Z @ Z / 6 + Z @ Z @ Z / 24) @ B
    Phi, Gam = np.eye(n), np.zeros((n, 1))
    for _ in range(r):
        Phi, Gam = R @ Phi, R @ Gam + S
    return Phi, Gam


def _closed_loop_recursion(Phi, Gam, C, K, uff, xd, x0, delay=False, u_hold=0.0):
    """Sampled closed loop: u_k = uff_k - K (x_meas,k - x_d,k), x_meas = (q, qd, qdd = C x)."""
    n_s = xd.shape[0]
    X = np.zeros((n_s, 3))
    U = np.zeros(n_s)
    x = x0.copy()
    pending = u_hold
    for k in range(n_s):
        X[k] = x
        meas = np.array([x[0], x[1], C @ x])
        ucmd = uff[k] - K @ (meas - xd[k])
        if delay:
            U[k], pending = pending, ucmd
        else:
            U[k] = ucmd
        x = Phi @ x + Gam[:, 0] * U[k]
    return X, U


def _assert_close_columns(got, want, rtol):
    """|got - want| <= rtol * max|want| column by column (each state component on its own scale)."""
    scale = np.abs(want).max(axis=0)
    err = np.abs(got - want) / scale
    assert err.max() <= rtol, (err.max(axis=0), rtol)


def _xd(result):
    ds = result.dataset
    return np.stack([ds["q_d"].values[:, 0], ds["qd_d"].values[:, 0], ds["qdd_d"].values[:, 0]], axis=1)


@pytest.fixture(scope="module")
def setup(one_joint, one_joint_design):
    rng = np.random.default_rng(0)
    n_s = round(DURATION / TC) + 1
    uff = rng.normal(scale=2.0, size=(n_s, 1))  # a rich input: the feedback and a random schedule
    design = LinearDesign(K_blocks=one_joint_design.K_blocks, control_period_s=TC, uff=uff)
    A, B, C = one_joint_linear_system(one_joint, PAYLOAD)
    return design, A, B, C, uff


def _state(result):
    return np.stack([result["q"][:, 0], result["qd"][:, 0], result["i_a"][:, 0]], axis=1)


def test_engine_is_exactly_rk4_with_the_input_held(one_joint, one_joint_traj, setup):
    design, A, B, C, uff = setup
    for step in (1e-4, 1e-3):  # 10 ticks per sample, and control at every tick
        res = simulate(one_joint, design, Scenario(payload=PAYLOAD, duration=DURATION, step=step), one_joint_traj)
        assert res.status == "ok"
        Phi, Gam = _rk4_maps(A, B, step, round(TC / step))
        X, U = _closed_loop_recursion(Phi, Gam, C, design.K_blocks[0], uff[:, 0], _xd(res), np.zeros(3))
        Xe = _state(res)
        _assert_close_columns(Xe, X, RTOL_ROUNDOFF)
        np.testing.assert_allclose(res["u"][:, 0], U, rtol=0, atol=RTOL_ROUNDOFF * np.abs(U).max())
        # the logged acceleration is the sensor reading C x of the true state
        np.testing.assert_allclose(res["qdd"][:, 0], Xe @ C, rtol=0, atol=1e-12 * np.abs(Xe @ C).max())


def test_engine_converges_to_the_exact_zoh_discretisation_at_fourth_order(one_joint, one_joint_traj, setup):
    design, A, B, C, uff = setup
    Phi, Gam = _exact_maps(A, B, TC)
    errs = []
    for step in (2e-4, 1e-4):
        res = simulate(one_joint, design, Scenario(payload=PAYLOAD, duration=DURATION, step=step), one_joint_traj)
        X, _ = _closed_loop_recursion(Phi, Gam, C, design.K_blocks[0], uff[:, 0], _xd(res), np.zeros(3))
        errs.append(np.max(np.abs(_state(res) - X) / np.abs(X).max(axis=0)))
    # RK4 global error ~ T |lambda|^5 h^4 / 120 relative; the fastest eigenvalue of A is ~ -333 1/s (R/L) and
    # the closed-loop poles reach -250: with T = 0.5 s, h = 1e-4 this is ~2e-6. Allow 5x that.
    lam = np.max(np.abs(np.linalg.eigvals(A)))
    bound = 5 * DURATION * lam**5 * 1e-4**4 / 120
    assert errs[1] < bound, (errs, bound)
    # halving h divides the error by 2^4 = 16 (asymptotic regime; 12..20 allows the next-order term)
    assert 12.0 < errs[0] / errs[1] < 20.0, errs


def test_controller_reads_the_state_at_t_k_and_its_output_is_held(one_joint, one_joint_traj, setup):
    design, _, _, _, uff = setup
    res = simulate(one_joint, design, Scenario(payload=PAYLOAD, duration=DURATION), one_joint_traj)
    meas = np.stack([res["q"][:, 0], res["qd"][:, 0], res["qdd"][:, 0]], axis=1)
    want = uff[:, 0] - (meas - _xd(res)) @ design.K_blocks[0]
    np.testing.assert_allclose(res["u_cmd"][:, 0], want, rtol=1e-13, atol=1e-13)
    np.testing.assert_array_equal(res["u"], res["u_cmd"])  # no delay, no saturation
    np.testing.assert_array_equal(res["q_meas"], res["q"])  # no noise
    np.testing.assert_array_equal(res.time, np.arange(len(res.time)) * 10 * 1e-4)
    # held, not interpolated: within one sample the state follows the constant-input solution.
    # A run at T = 1 ms with 10 ticks is identical at its samples to one that controls every tick with the
    # same voltage repeated (here: open loop, K = 0).
    open_loop = LinearDesign(K_blocks=np.zeros((1, 3)), control_period_s=TC, uff=uff)
    fine = LinearDesign(K_blocks=np.zeros((1, 3)), control_period_s=1e-4, uff=np.repeat(uff, 10, axis=0)[:5001])
    r1 = simulate(one_joint, open_loop, Scenario(payload=PAYLOAD, duration=DURATION), one_joint_traj)
    r2 = simulate(one_joint, fine, Scenario(payload=PAYLOAD, duration=DURATION), one_joint_traj)
    np.testing.assert_array_equal(_state(r2)[::10], _state(r1))


def test_one_sample_delay_shifts_the_applied_voltage(one_joint, one_joint_traj, setup):
    design, A, B, C, uff = setup
    x0 = np.array([0.0, 0.0, 0.5])  # a non-zero initial current makes the holding voltage visible
    m = one_joint.motors
    u_hold = m.resistance[0] * 0.5
    res = simulate(one_joint, design, Scenario(payload=PAYLOAD, duration=DURATION, delay=True,
                                               initial_state=tuple(x0)), one_joint_traj)
    assert res["u"][0, 0] == u_hold
    np.testing.assert_array_equal(res["u"][1:, 0], res["u_cmd"][:-1, 0])
    Phi, Gam = _rk4_maps(A, B, 1e-4, 10)
    X, _ = _closed_loop_recursion(Phi, Gam, C, design.K_blocks[0], uff[:, 0], _xd(res), x0, delay=True,
                                  u_hold=u_hold)
    _assert_close_columns(_state(res), X, RTOL_ROUNDOFF)
    # open loop: a delayed run equals an undelayed run whose schedule is shifted by one sample
    ol = LinearDesign(K_blocks=np.zeros((1, 3)), control_period_s=TC, uff=uff)
    shifted = LinearDesign(K_blocks=np.zeros((1, 3)), control_period_s=TC,
                           uff=np.vstack([[[u_hold]], uff[:-1]]))
    r_del = simulate(one_joint, ol, Scenario(payload=PAYLOAD, duration=DURATION, delay=True,
                                             initial_state=tuple(x0)), one_joint_traj)
    r_sh = simulate(one_joint, shifted, Scenario(payload=PAYLOAD, duration=DURATION, initial_state=tuple(x0)),
                    one_joint_traj)
    np.testing.assert_array_equal(_state(r_del), _state(r_sh))
    np.testing.assert_array_equal(r_del["u"], r_sh["u"])
    # the delay matters: without it the trajectory differs
    r_now = simulate(one_joint, ol, Scenario(payload=PAYLOAD, duration=DURATION, initial_state=tuple(x0)),
                     one_joint_traj)
    assert np.abs(_state(r_now) - _state(r_del)).max() > 1e-3
