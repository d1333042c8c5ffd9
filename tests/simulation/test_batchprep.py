"""The array-form batch preparation (manipctl.simulation.batchprep) builds, bit for bit, the kernel inputs a
single run's prepare_run builds for each scenario, and the result rows the per-scenario code built; and it
raises the same ConfigErrors, in the same order.

Bits are compared as bytes (``tobytes``), so a -0.0 where the single run has 0.0 fails as well."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from simulation_support import LinearDesign, hanging_two_link_robot

from manipctl.description import load_robot
from manipctl.dynamics.integrated import build_model
from manipctl.errors import ConfigError
from manipctl.results.metrics import (A_FINALEQ, A_FINALEQD, A_MAXEQ, A_MAXEQD, A_MAXEQDD, A_MAXI, A_MAXTAU, A_MAXU,
                                      A_N, A_NEXIT, A_NILIM,
                                      A_NOUT, A_NSAT, A_SSEQ, A_SSEQD, A_SSEQDD, A_SSU, A_TV, METRIC_NAMES,
                                      METRIC_UNITS, N_ACC)
from manipctl.simulation import ParameterScale, Scenario, simulate, simulate_batch
from manipctl.simulation.batchprep import batch_rows, prepare_batch
from manipctl.simulation.engine import _divergence_text, prepare_run
from manipctl.simulation.records import PER_SCENARIO
from manipctl.simulation.scenario import stack_parameter_scales
from manipctl.trajectory import cycloidal, thesis_move

DURATION = 0.05  # the preparation does not depend on the length of the run; short keeps xd small

_PS_FIELDS = ("link_mass", "link_inertia", "rotor_inertia", "viscous_friction", "motor_constant", "resistance",
              "inductance")


def _vec(rng, n, lo, hi):
    """A scalar or a per-joint tuple, at random."""
    return float(rng.uniform(lo, hi)) if rng.random() < 0.5 else tuple(rng.uniform(lo, hi, n).tolist())


def _random_scale(rng, n):
    kw = {f: _vec(rng, n, 0.7, 1.3) for f in _PS_FIELDS if rng.random() < 0.5}
    return ParameterScale(**kw) if kw else None


def _random_scenarios(n: int, count: int, seed: int, step=1e-4) -> list[Scenario]:
    """Scenarios on one time grid exercising every field of Scenario that reaches the kernels."""
    rng = np.random.default_rng(seed)
    srng = np.random.default_rng(seed + 7919)  # the sensing fields: the other draws stay as they were
    out = []
    for j in range(count):
        kw = dict(duration=DURATION, step=step, name=f"s{j}", seed=int(rng.integers(0, 2**40)),
                  payload=0.0 if j % 5 == 0 else float(rng.uniform(0.0, 25.0)), delay=bool(rng.random() < 0.3),
                  parameter_scale=_random_scale(rng, n))
        if rng.random() < 0.3:
            kw["payload_change"] = (float(rng.uniform(0.0, DURATION)), 0.0 if rng.random() < 0.3
                                    else float(rng.uniform(0.0, 25.0)))
        if rng.random() < 0.2:
            kw["initial_state"] = tuple(rng.uniform(-0.5, 0.5, 3 * n).tolist())
        if rng.random() < 0.4:
            kw["voltage_limit"] = _vec(rng, n, 5.0, 60.0)
        for nm in ("noise_q", "noise_qd", "noise_qdd"):
            if rng.random() < 0.3:
                kw[nm] = _vec(rng, n, 0.0, 1e-2)
        if rng.random() < 0.3:
            kw["quantization"] = _vec(rng, n, 1e-6, 1e-4)
        if rng.random() < 0.15:
            kw["perturbation"] = (float(rng.uniform(-1, 1)) if rng.random() < 0.5
                                  else tuple(tuple(r) for r in rng.uniform(-1, 1, (n, n)).tolist()))
        if rng.random() < 0.3:
            kw["divergence_error"] = float(rng.uniform(0.1, 2.0))
        if rng.random() < 0.3:
            kw["divergence_velocity"] = float(rng.uniform(1.0, 50.0))
        if rng.random() < 0.3:
            kw["divergence_current"] = float(rng.uniform(10.0, 500.0))
        if srng.random() < 0.25 and "noise_qd" not in kw and "noise_qdd" not in kw:  # an encoder (its own draws)
            kw.pop("quantization", None)
            kw.update(sensing="encoder", observer="filtered-difference", encoder_counts=int(srng.integers(100, 10**6)),
                      encoder_side="motor" if srng.random() < 0.5 else "link",
                      observer_cutoff=float(srng.uniform(10.0, 300.0)))
        out.append(Scenario(**kw))
    # settings shared with an earlier scenario (the memoised path), other payload / scale / seed / name
    for j in range(0, count, 4):
        out.append(out[j].with_(payload=float(rng.uniform(0.0, 20.0)), seed=j + 1, name=f"copy{j}",
                                parameter_scale=_random_scale(rng, n)))
    # negative zeros: equal to 0.0 and hashed alike, but their own bits in the arrays
    z = (0.0,) * (3 * n)
    out += [Scenario(duration=DURATION, step=step, noise_q=0.0, initial_state=z, perturbation=0.0),
            Scenario(duration=DURATION, step=step, noise_q=-0.0, initial_state=(-0.0,) + z[1:], perturbation=-0.0),
            Scenario(duration=DURATION, step=step, noise_q=0.0, initial_state=z, perturbation=0.0, payload=2.0)]
    return out


def _same_bits(a, b, what):
    if isinstance(b, np.ndarray):
        assert isinstance(a, np.ndarray), what
        assert a.dtype == b.dtype and a.shape == b.shape, (what, a.dtype, b.dtype, a.shape, b.shape)
        assert a.tobytes() == b.tobytes(), what
    elif isinstance(b, bool):  # Python scalars of the single run; the batch's per-scenario ones are array items
        assert isinstance(a, (bool, np.bool_)) and bool(a) == b, what
    elif isinstance(b, int):
        assert isinstance(a, (int, np.integer)) and int(a) == b, what
    else:
        assert isinstance(b, float) and isinstance(a, (float, np.floating)), what
        assert np.float64(a).tobytes() == np.float64(b).tobytes(), (what, a, b)


_RECORDS = ("plant", "sensors", "limits", "schedule", "control")
_EST = ("F", "G", "H", "z0")  # (1, N, m, ...) per run; the batch's rows zero-padded to its largest m and p


def _assert_equals_prepare_run(model, design, scs, traj, dynamics):
    b = prepare_batch(model, design, scs, traj, dynamics)
    S = len(scs)
    for rname in _RECORDS:
        rec = getattr(b, rname)
        per = PER_SCENARIO[type(rec)]
        for name, a in zip(rec._fields, rec):
            if isinstance(a, np.ndarray):
                assert a.flags.c_contiguous and a.flags.writeable, (rname, name)
            if name in per:
                assert isinstance(a, np.ndarray) and a.shape[0] == S, (rname, name)
    for a in (b.plant.model, b.plant.change_tick, b.sensors.seed):
        assert a.dtype == np.int64
    assert b.control.delay.dtype == np.bool_ and b.control.bumpless.dtype == np.bool_
    assert b.sensors.estimator.dtype == np.bool_
    for s, sc in enumerate(scs):
        prep = prepare_run(model, design, sc, traj, dynamics=dynamics)
        row = b.row(s)
        for rname, got_row in zip(_RECORDS, row):
            got_rec, ref_rec = getattr(b, rname), getattr(prep, rname)
            per = PER_SCENARIO[type(got_rec)]
            # the row a batch's per-scenario path runs has the single run's numba types: one specialisation
            assert numba.typeof(got_row) == numba.typeof(ref_rec), (s, rname)
            for name in ref_rec._fields:
                got, ref = getattr(got_rec, name), getattr(ref_rec, name)
                if name == "args":  # the controller's kernel tuple (shared)
                    assert len(got) == len(ref)
                    for j, (x, y) in enumerate(zip(got, ref)):
                        _same_bits(x, y, (s, rname, name, j))
                    continue
                if name in _EST:
                    pad = got[s:s + 1]
                    inner = (slice(None),) + tuple(slice(0, d) for d in ref.shape[1:])
                    _same_bits(np.ascontiguousarray(pad[inner]), ref, (s, name))
                    rest = pad.copy()
                    rest[inner] = 0.0
                    assert not rest.any(), (s, name)  # the padding is zeros
                    continue
                _same_bits(got[s] if name in per else got, ref, (s, rname, name))
                if name not in _EST:
                    _same_bits(getattr(got_row, name), ref, (s, rname, name, "row"))
        assert b.dyn_accel is prep.kernels.accel and b.kernels is prep.kernels
    return b


@pytest.mark.parametrize("dynamics", ["auto", "recursive"])
def test_batch_arrays_equal_prepare_run_bit_for_bit_puma3(puma3, puma_design, dynamics):
    scs = _random_scenarios(3, 40, seed=5)
    b = _assert_equals_prepare_run(puma3, puma_design, scs, thesis_move(3), dynamics)
    # the set covers what it should: both plants, payload changes, given and default initial states and limits
    assert set(b.plant.model.tolist()) == {0, 1}
    assert (b.plant.change_tick >= 0).any() and (b.plant.change_tick < 0).any()
    assert any(sc.initial_state is None for sc in scs) and any(sc.initial_state is not None for sc in scs)
    assert any(sc.divergence_current is None for sc in scs) and any(sc.divergence_current is not None for sc in scs)
    assert np.signbit(b.sensors.noise[:, 0, 0]).any()  # the -0.0 scenario kept its sign
    if dynamics == "auto":
        assert b.kernels.p_matrix is not None  # P = p_matrix @ pi, one product per row


def test_batch_arrays_equal_prepare_run_puma560():
    model = build_model(load_robot("puma560"))
    design = LinearDesign(K_blocks=np.ones((6, 3)))
    traj = cycloidal(np.zeros(6), np.full(6, 0.3), DURATION)
    b = _assert_equals_prepare_run(model, design, _random_scenarios(6, 6, seed=8), traj, "auto")
    assert b.kernels.method == "unrolled" and b.kernels.p_matrix is None  # P = pi


def test_batch_arrays_equal_prepare_run_without_robot_voltage_limits(one_joint, one_joint_design, one_joint_traj):
    # no voltage limit in the robot file: the default current limit comes from the 100 V supply
    scs = _random_scenarios(1, 12, seed=3, step=1e-4)
    _assert_equals_prepare_run(one_joint, one_joint_design, scs, one_joint_traj, "auto")


def test_factored_gravity_form_is_prepared_scenario_by_scenario():
    model = build_model(hanging_two_link_robot(), gravity_form="factored")
    design = LinearDesign(K_blocks=np.ones((2, 3)))
    scs = [Scenario(duration=DURATION, payload=1.0),
           Scenario(duration=DURATION, payload=0.5, parameter_scale=ParameterScale(link_mass=(1.0, 1.2))),
           Scenario(duration=DURATION, perturbation=0.5, payload_change=(0.01, 2.0))]
    b = _assert_equals_prepare_run(model, design, scs, cycloidal([0.0, 0.0], [0.3, -0.2], DURATION), "recursive")
    assert b.plant.factored is True


# ------------------------------------------------------------------------------------------------
# rows
# ------------------------------------------------------------------------------------------------
def _reference_row(s, sc, rs, acc, st, value, h, tc, joint_names):
    """A row as simulate_batch built it scenario by scenario before the array form: the arithmetic of the
    per-scenario finalize and metrics_to_dict, written out."""
    n = acc[A_N]
    safe = np.where(n > 0, n, 1.0)
    span = np.where(n > 1, (n - 1.0) * tc, np.inf)
    values = np.stack([acc[A_MAXEQ], np.sqrt(acc[A_SSEQ] / safe), acc[A_MAXEQD], np.sqrt(acc[A_SSEQD] / safe),
                       acc[A_MAXEQDD], np.sqrt(acc[A_SSEQDD] / safe), acc[A_FINALEQ], acc[A_FINALEQD], acc[A_MAXU],
                       np.sqrt(acc[A_SSU] / safe), acc[A_NSAT] / safe, acc[A_NOUT] * tc, acc[A_NEXIT],
                       acc[A_TV] / span, acc[A_MAXI], acc[A_MAXTAU], acc[A_NILIM] / safe])
    if st[0] == 0:
        status, message, t_div = "ok", "", None
    else:
        status = "diverged"
        message, t_div = _divergence_text(st, float(value), h, joint_names, rs)
    row = {"index": s, "name": sc.name, "payload": sc.payload, "seed": sc.seed, "message": message,
           "diverged_at": t_div, "joints": list(joint_names), "units": dict(METRIC_UNITS), "status": status,
           "n_samples": int(st[3])}
    for name, r in zip(METRIC_NAMES, values):
        row[name] = [float(v) if math.isfinite(v) else None for v in r]
    # some joint's current at (or above) its limit at some sample
    row["current_limit_exceeded"] = bool(np.any(acc[A_NILIM] > 0.0))
    return row


def test_rows_equal_the_per_scenario_rows(puma3, puma_design):
    scs = _random_scenarios(3, 24, seed=9)
    b = prepare_batch(puma3, puma_design, scs, thesis_move(3))
    S, n = len(scs), puma3.n
    rng = np.random.default_rng(17)
    acc = rng.uniform(0.0, 3.0, (S, N_ACC, n)) * 10.0 ** rng.integers(-8, 4, (S, N_ACC, n))
    acc[:, A_N] = rng.integers(0, 60, (S, n))  # incl. 0 and 1 samples (no rms, no total variation)
    acc[0, A_N] = [0, 1, 2]
    acc[1, A_SSEQ, 0] = np.nan  # non-finite metrics become None
    acc[2, A_MAXU, 2] = np.inf
    status = np.zeros((S, 4), dtype=np.int64)
    status[:, 3] = acc[:, A_N, 0]
    for s, code in zip(range(3, 10), (1, 2, 3, 4, 5, 6, 7)):  # every divergence cause (and an unknown code)
        status[s] = [code, int(rng.integers(0, 400)), s % (n + 1), int(status[s, 3])]  # joint n: unknown ("?")
    value = rng.normal(size=(S, 1)) * 100.0
    rows = batch_rows(b, puma3.robot.joint_names, acc, status, value)
    tc = b.schedule.ratio * b.schedule.h
    dcp = puma_design.control_period_s
    for s, sc in enumerate(scs):
        rs = sc.resolve(puma3.robot, dcp, getattr(puma_design, "coordinator_period_s", None))
        ref = _reference_row(s, sc, rs, acc[s], status[s], value[s, 0], b.schedule.h, tc, puma3.robot.joint_names)
        assert list(rows[s]) == list(ref), s  # the same keys in the same order
        for k, v in ref.items():
            assert rows[s][k] == v and type(rows[s][k]) is type(v), (s, k)
    assert rows[1]["rms_e_q"][0] is None and rows[2]["max_u"][2] is None
    assert rows[0]["tv_u_per_s"][:2] == [0.0, 0.0]
    assert all(rows[s]["status"] == "diverged" and rows[s]["message"] for s in range(3, 10))


def test_batch_rows_equal_single_runs_end_to_end(puma3, puma_design):
    # the whole chain (array preparation, per-scenario kernel, rows) against single runs, incl. a divergence
    scs = [Scenario(payload=7.0, duration=0.2, noise_q=1e-4, seed=4,
                    parameter_scale=ParameterScale(link_mass=(1.1, 0.9, 1.05), resistance=1.02)),
           Scenario(payload=0.0, duration=0.2, payload_change=(0.1, 12.0), delay=True),
           Scenario(payload=3.0, duration=0.2, divergence_error=1e-4, name="tight")]
    rows = simulate_batch(puma3, puma_design, scs, lanes=False)
    for row, sc in zip(rows, scs):
        single = simulate(puma3, puma_design, sc)
        assert row["status"] == single.status and row["message"] == single.message
        assert row["diverged_at"] == single.diverged_at
    assert rows[2]["status"] == "diverged" and "divergence_error" in rows[2]["message"]


# ------------------------------------------------------------------------------------------------
# validation: today's messages, in today's order
# ------------------------------------------------------------------------------------------------
def _message(fn):
    with pytest.raises(ConfigError) as err:
        fn()
    return str(err.value)


def test_errors_are_the_per_scenario_ones(puma3, puma_design):
    good = Scenario(duration=DURATION)
    bad_scale = Scenario(duration=DURATION, parameter_scale=ParameterScale(link_mass=(1.0, 1.1)))
    bad_noise = Scenario(duration=DURATION, noise_q=(1e-3, 1e-3))
    single = _message(lambda: simulate(puma3, puma_design, bad_scale))
    assert "parameter_scale.link_mass" in single and "must have 3 entries" in single
    assert _message(lambda: simulate_batch(puma3, puma_design, [good, bad_scale])) == single
    # the first bad scenario raises, whatever the kind of problem
    noise = _message(lambda: simulate(puma3, puma_design, bad_noise))
    assert _message(lambda: simulate_batch(puma3, puma_design, [good, bad_scale, bad_noise])) == single
    assert _message(lambda: simulate_batch(puma3, puma_design, [good, bad_noise, bad_scale])) == noise
    # resolution problems come before the shared-grid check (as scenario-by-scenario resolution had it)
    other_step = Scenario(duration=DURATION, step=2e-4)
    assert _message(lambda: simulate_batch(puma3, puma_design, [good, other_step, bad_scale])) == single
    assert _message(lambda: simulate_batch(puma3, puma_design, [good, other_step])) == (
        "scenarios[1].step: a batch shares one time grid; differs from scenarios[0]")
    assert _message(lambda: simulate_batch(puma3, puma_design, [good, good.with_(duration=2 * DURATION)])) == (
        "scenarios[1].duration: a batch shares one time grid; differs from scenarios[0]")
    assert _message(lambda: simulate_batch(puma3, puma_design, [])) == "scenarios: the batch is empty"
    with pytest.raises(ConfigError, match="the batch is empty"):
        prepare_batch(puma3, puma_design, [], thesis_move(3))
    with pytest.raises(ConfigError, match="dynamics method"):
        prepare_batch(puma3, puma_design, [good], thesis_move(3), "magic")


def test_stacked_parameter_scales_are_the_per_scale_factors():
    rng = np.random.default_rng(2)
    scales = [_random_scale(rng, 3) for _ in range(30)] + [None, ParameterScale(resistance=(1.0, 2.0))]
    factors, bad = stack_parameter_scales(scales, 3)
    assert bad == [31]
    for s, ps in enumerate(scales[:-1]):
        ref = (ParameterScale() if ps is None else ps).factors(3)
        for f in _PS_FIELDS:
            assert factors[f][s].tobytes() == ref[f].tobytes(), (s, f)
