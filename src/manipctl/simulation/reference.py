"""Reference (plain numpy / scipy) twin of the compiled closed loop, for accuracy checks.

Same sampled-data loop and timing as :mod:`manipctl.simulation.engine` (measurement, coordinator,
control law, delay, saturation, divergence checks, payload change), but

* the controller is :func:`~manipctl.simulation.controllers.control_law_reference` /
  :func:`~manipctl.simulation.controllers.coordinator_update_reference` (numpy);
* the plant is :meth:`IntegratedModel.rhs_a` (model A), or the factorised model B built from
  :meth:`IntegratedModel.matrices_b` (perturbation), both numpy;
* between control samples the plant is integrated with the input held either adaptively
  (``method="adaptive"``: :func:`scipy.integrate.solve_ivp`, DOP853, ``rtol`` default 1e-10) or by
  fixed-step RK4 on the engine's tick grid (``method="rk4"``: the step-by-step twin of the engine).

It is slow (pure Python per step) and meant for short runs in tests and accuracy studies.
"""

from __future__ import annotations

import itertools

import numpy as np
from scipy.integrate import solve_ivp

from manipctl.description.robot import Robot
from manipctl.dynamics.integrated import IntegratedModel
from manipctl.errors import ConfigError
from manipctl.simulation.controllers import (
    control_law_reference,
    coordinator_update_reference,
)
from manipctl.simulation.engine import (
    LOG_VARS,
    DesignLike,
    _design_dict,
    _divergence_text,
    _robot_dict,
    _run_attrs,
    as_model,
    prepare_run,
)
from manipctl.simulation.plant import gauss, quantize
from manipctl.simulation.result import SimResult, build_result
from manipctl.simulation.scenario import Scenario
from manipctl.trajectory import Trajectory

__all__ = ["factorised_rhs_b", "simulate_reference"]

METHODS = ("adaptive", "rk4")


def factorised_rhs_b(model: IntegratedModel, x_b: np.ndarray, u: np.ndarray, payload: float,
                     E: np.ndarray) -> np.ndarray:
    """Model B with interconnections scaled by E (diagonal ignored), numpy reference (methods §7.4).

    Row 3 of joint i: ``sum_j E_ij [Psi0_ij q_j + Psi1_ij qd_j + Psi2_ij qdd_j + B_theta_ij u_j] + gamma_i``
    with ``E_ii = 1``, from :meth:`IntegratedModel.matrices_b`.
    """
    mb = model.matrices_b(x_b, payload)
    q, qd, qdd = model.split_state(x_b)
    Ef = np.array(E, dtype=float)
    np.fill_diagonal(Ef, 1.0)
    terms = mb.Psi0 * q[None, :] + mb.Psi1 * qd[None, :] + mb.Psi2 * qdd[None, :] + mb.B_theta * np.asarray(u)[None, :]
    jerk = (Ef * terms).sum(axis=1) + mb.gamma
    return model.stack_state(qd, qdd, jerk)


def simulate_reference(model_or_robot: IntegratedModel | Robot | str, design: DesignLike, scenario: Scenario,
                       trajectory: Trajectory | None = None, *, method: str = "adaptive", rtol: float = 1e-10,
                       atol: float = 1e-12, law=None) -> SimResult:
    """The engine's sampled-data loop in numpy / scipy (see the module docstring).

    Parameters
    ----------
    method : {"adaptive", "rk4"}
        Plant integration between control samples (input held).
    rtol, atol : float
        Tolerances of the adaptive integrator (DOP853).
    law : object, optional
        A replacement for the design's law (e.g. an exported C law, :class:`manipctl.export.loop.CLaw`):
        ``law.coordinator(kc, xt, x, u_prev) -> coord`` (N,) at coordinator samples and
        ``law.control(k, xt, x, coord) -> (u_cmd, flags)`` at every control sample, with the arguments of
        the reference kernels; ``law.init(qd0, i_a0)``, if it has one, is called first with the initial
        velocity and current. The design still provides the grid and the run's records.

    Returns
    -------
    SimResult
        Same layout as :func:`manipctl.simulation.engine.simulate` (``wall_time_s`` is the whole call).
    """
    if method not in METHODS:
        raise ConfigError(f"method: must be one of {METHODS}, got {method!r}")
    import time

    t_start = time.perf_counter()
    model = as_model(model_or_robot)
    prep = prepare_run(model, design, scenario, trajectory)
    rs, ca, pm = prep.resolved, prep.ca, prep.plant_model
    _refuse_what_it_does_not_model(rs, scenario)
    n, h, ratio = model.n, scenario.step, rs.ratio
    xd = prep.xd
    E = rs.perturbation
    payload = scenario.payload
    mot = pm.motors
    u_hold = mot.resistance * prep.x0a[2::3] + mot.back_emf_joint * prep.x0a[1::3]
    vlim = np.full(n, np.inf) if rs.voltage_limit is None else rs.voltage_limit
    quant = np.zeros(n) if rs.quantization is None else rs.quantization

    def rhs(x, u, m):
        if E is None:
            return pm.rhs_a(x, u, m)
        return factorised_rhs_b(pm, x, u, m, E)

    x = prep.x0a.copy()
    if E is not None:
        x = pm.state_a_to_b(x, payload)
    log = np.zeros((rs.n_samples, len(LOG_VARS), n))
    clog = np.zeros((max(rs.n_coord, 1), n))
    upend, uprev, uapp = u_hold.copy(), u_hold.copy(), u_hold.copy()
    coord = np.zeros(n)
    if law is not None and hasattr(law, "init"):  # a drive starts from its measured velocity and current
        law.init(prep.x0a[1::3].copy(), prep.x0a[2::3].copy())
    code, det_tick, joint, val, n_valid, kc = 0, 0, 0, 0.0, 0, 0

    def switch(x, tick):
        nonlocal payload
        if E is None:
            payload = rs.new_mass
            return x
        ia = pm.current_from_acceleration(x[0::3], x[1::3], x[2::3], payload)
        payload = rs.new_mass
        return pm.state_a_to_b(pm.stack_state(x[0::3], x[1::3], ia), payload)

    for k in range(rs.n_samples):
        tick = k * ratio
        if tick == rs.change_tick:
            x = switch(x, tick)
        q, qd = x[0::3].copy(), x[1::3].copy()
        if E is None:
            ia = x[2::3].copy()
            qdd = pm.acceleration_from_current(q, qd, ia, payload)
        else:
            qdd = x[2::3].copy()
            ia = pm.current_from_acceleration(q, qd, qdd, payload)
        eq = q - xd[k, 0]
        meas = []
        for c, (v, std) in enumerate(zip((q, qd, qdd), rs.noise)):
            vm = v.copy()
            for i in range(n):
                if std[i] > 0.0:
                    vm[i] = vm[i] + std[i] * gauss(scenario.seed, k, c * n + i)
                if c == 0 and quant[i] > 0.0:
                    vm[i] = quantize(vm[i], quant[i])
            meas.append(vm)
        xm = model.stack_state(*meas)
        xe = xm - model.stack_state(xd[k, 0], xd[k, 1], xd[k, 2])
        if rs.cratio > 0 and k % rs.cratio == 0:
            coord = (coordinator_update_reference(ca, kc, xe, xm, uprev) if law is None
                     else np.asarray(law.coordinator(kc, xe, xm, uprev), dtype=float))
            clog[kc] = coord
            kc += 1
        if law is None:
            ucmd, flags = control_law_reference(ca, k, xe, xm, coord)
        else:
            ucmd, flags = law.control(k, xe, xm, coord)
            ucmd, flags = np.asarray(ucmd, dtype=float), np.asarray(flags, dtype=float)
        if scenario.delay:
            v, upend = upend, ucmd.copy()
        else:
            v = ucmd
        uapp = np.clip(v, -vlim, vlim)
        sat = (np.abs(v) > vlim).astype(float)
        uprev = uapp.copy()
        log[k] = np.stack([q, qd, qdd, ia, meas[0], meas[1], meas[2], uapp, ucmd, flags, sat])
        n_valid = k + 1
        bad = np.flatnonzero(~(np.abs(eq) <= scenario.divergence_error))
        if bad.size:
            code, det_tick, joint, val = (2 if np.isfinite(eq[bad[0]]) else 1), tick, int(bad[0]), float(eq[bad[0]])
            break
        if E is not None:
            bad = np.flatnonzero(~(np.abs(ia) <= rs.divergence_current))
            if bad.size:
                code, det_tick, joint, val = 4, tick, int(bad[0]), float(ia[bad[0]])
                break
        if not np.all(np.isfinite(v)):
            code, det_tick = 6, tick
            break
        if k == rs.n_samples - 1:
            break
        # integrate to the next sample with uapp held
        ticks = [tick + s for s in range(ratio)]
        if method == "rk4":
            for j in ticks:
                if j != tick and j == rs.change_tick:
                    x = switch(x, j)
                k1 = rhs(x, uapp, payload)
                k2 = rhs(x + 0.5 * h * k1, uapp, payload)
                k3 = rhs(x + 0.5 * h * k2, uapp, payload)
                k4 = rhs(x + h * k3, uapp, payload)
                x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
                code, joint, val = _state_check(x, E is None, rs)
                if code:
                    det_tick = j + 1
                    break
        else:
            cuts = [tick] + [j for j in ticks[1:] if j == rs.change_tick] + [tick + ratio]
            for a, b in itertools.pairwise(cuts):
                if a != tick:
                    x = switch(x, a)
                sol = solve_ivp(lambda t, y, u=uapp, m=payload: rhs(y, u, m), (a * h, b * h), x, method="DOP853",
                                rtol=rtol, atol=atol)
                x = sol.y[:, -1].copy()
                if not sol.success:
                    code, joint, val = 1, 0, float("nan")
                else:
                    code, joint, val = _state_check(x, E is None, rs)
                if code:
                    det_tick = b
                    break
        if code:
            break
    n_cvalid = 0 if rs.cratio == 0 else (min(rs.n_coord, (n_valid - 1) // rs.cratio + 1) if n_valid else 0)
    if code == 0:
        status, message, t_div = "ok", "", None
    else:
        status = "diverged"
        message, t_div = _divergence_text(np.array([code, det_tick, joint, n_valid]), val, h,
                                          model.robot.joint_names, rs)
    return build_result(
        status=status, message=message, diverged_at=t_div, cause_code=code, times=rs.sample_times[:n_valid],
        joints=model.robot.joint_names, log={nm: log[:n_valid, j] for j, nm in enumerate(LOG_VARS)},
        xd=xd[:n_valid], coord_times=rs.coordinator_times[:n_cvalid], coord=clog[:n_cvalid],
        scenario=scenario.to_dict(), design=_design_dict(design), robot=_robot_dict(model.robot),
        seed=scenario.seed, wall_time_s=time.perf_counter() - t_start,
        attrs=_run_attrs(rs, prep, design) | {"reference_method": method, "reference_rtol": rtol})


def _refuse_what_it_does_not_model(rs, scenario: Scenario) -> None:
    """The reference twin models the ideal-sensing loop with an unlimited drive: a scenario with a drive current
    limit, encoder sensing or an estimator, a measurement delay or a bumpless start is refused by name rather
    than run without it."""
    missing = []
    lim = np.asarray(rs.current_limit, dtype=float) if rs.current_limit is not None else np.array([np.inf])
    if np.isfinite(lim).any():
        missing.append("current_limit (a drive current limit; give current_limit=None)")
    if scenario.sensing != "ideal" or rs.observer != "none":
        missing.append("sensing / observer (encoder sensing and estimators)")
    if rs.measurement_ticks:
        missing.append("measurement_delay")
    if scenario.start != "rest":
        missing.append("start (a bumpless start)")
    if missing:
        raise ConfigError("simulate_reference models the ideal-sensing loop with an unlimited drive; not "
                          "covered: " + "; ".join(missing) + " (manipctl.simulation.simulate covers them)")


def _state_check(x: np.ndarray, model_a: bool, rs) -> tuple[int, int, float]:
    n = x.size // 3
    for i in range(n):
        a, b, c = x[3 * i], x[3 * i + 1], x[3 * i + 2]
        if not (np.isfinite(a) and np.isfinite(b) and np.isfinite(c)):
            return 1, i, float("nan")
        if abs(b) > rs.divergence_velocity:
            return 3, i, float(b)
        if model_a and abs(c) > rs.divergence_current:
            return 4, i, float(c)
    return 0, 0, 0.0
