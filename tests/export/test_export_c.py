"""Exported C laws against the simulator's compiled laws: strict compilation, 10,000 random inputs per joint
and law (bit for bit in double), and closed-loop runs of puma3 with the C laws driving the plant."""

from __future__ import annotations

import re
import shutil
import subprocess
import warnings

import numpy as np
import pytest

from manipctl.design import design
from manipctl.export import exported_laws, write_export
from manipctl.export.build import STRICT_FLAGS, check_export, find_compiler, load_export
from manipctl.export.c_source import cdef
from manipctl.export.loop import CLaw
from manipctl.simulation import Scenario, simulate, simulate_reference
from manipctl.simulation.controllers import control_law, coordinator_update
from manipctl.simulation.engine import _normalised

pytestmark = pytest.mark.skipif(not any(shutil.which(c) for c in ("cc", "gcc", "clang")),
                                reason="these tests need a C compiler (cc, gcc or clang); none is on PATH")

TUNED = dict(bounds="ratio", error_scaling=100.0, boundary_layer="sampled")
#: label -> (controller, design options, scenario options): every law, both surfaces, both boundary layers,
#: both coordinator messages, a supply limit and the one-sample delay.
CASES = {
    "linear": ("linear", dict(TUNED, feedforward=True), {}),
    "pd": ("pd", TUNED, {}),
    "local": ("local", TUNED, {}),
    "local-leitmann81-fixed-eps": ("local", dict(bounds="ratio", error_scaling=100.0, surface="leitmann81"), {}),
    "global": ("global", TUNED, {}),
    "centralized": ("centralized", TUNED, {}),
    "centralized-fixed-eps": ("centralized", dict(bounds="ratio", error_scaling=100.0), {}),
    "hier1": ("hier1", TUNED, {}),
    "hier1-rho": ("hier1", dict(TUNED, coordinator_sends="rho"), {}),
    "hier2-delay": ("hier2", TUNED, dict(delay=True)),
}
DURATION = 0.4  # s of the thesis move: 401 control samples at 1 ms
STEP = 2.5e-4  # the plant's RK4 step (4 per control period; the Python reference loop's cost is per step)


@pytest.fixture(scope="module")
def exports(puma3_decomposition, tmp_path_factory):
    """label -> (laws, C law loaded in double, design, scenario)."""
    model, dec, traj = puma3_decomposition
    root = tmp_path_factory.mktemp("exports")
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the thesis move's jerk steps at t = 0 (a TrajectoryWarning)
        for label, (controller, opts, sc_opts) in CASES.items():
            d = design(dec, controller, traj, **opts)
            sc = Scenario(payload=2.5, duration=DURATION, step=STEP, voltage_limit=40.0, **sc_opts)
            laws = exported_laws(model, d, sc, traj)
            folder = write_export(laws, root / label, "double")
            loaded = load_export(folder, cdef(laws, "double"), root / f"{label}.so")
            out[label] = (laws, loaded, d, sc)
    return out


def test_every_law_compiles_warning_free_with_strict_flags_in_both_precisions(exports, tmp_path):
    for label, (laws, *_rest) in exports.items():
        for prec in ("double", "float"):
            folder = write_export(laws, tmp_path / f"{label}-{prec}", prec)
            check_export(folder)  # raises CompileError with the compiler's message
            text = "".join(p.read_text() for p in folder.glob("*.[ch]"))
            assert set(re.findall(r"#include <([^>]+)>", text)) <= {"math.h", "stdint.h"}
            assert "malloc" not in text
            assert laws.design_hash in text
        # the integrator's Makefile builds the library with the same strict flags
        subprocess.run(["make", "-s", "-C", str(tmp_path / f"{label}-double")], check=True, capture_output=True)
        assert (tmp_path / f"{label}-double" / "libmanipctl_laws.a").is_file()


def test_no_mutable_globals_in_the_generated_code(exports, tmp_path):
    """Every file-scope object is ``static const`` (the state lives in the caller's structs)."""
    laws = exports["hier2-delay"][0]
    folder = write_export(laws, tmp_path / "e", "double")
    cc = find_compiler()
    for src in folder.glob("*.c"):
        obj = tmp_path / (src.stem + ".o")
        subprocess.run([*cc, "-O2", *STRICT_FLAGS, "-c", str(src), "-o", str(obj)], check=True, cwd=folder)
        nm = subprocess.run(["nm", str(obj)], check=True, capture_output=True, text=True).stdout
        # data (D/d), bss (B/b) and common (C) symbols would be mutable state; read-only data is R/r
        assert not re.search(r"^\S*\s+[DdBbC]\s", nm, re.M), nm


def _random_inputs(laws, rng, count):
    """count random (k, x) around the desired state: errors mostly up to 0.05 rad, 1 rad/s, 30 rad/s^2."""
    n = laws.n
    k = rng.integers(0, laws.n_samples + 20, count)  # also past the schedules' end (they hold)
    kk = np.minimum(k, laws.n_samples - 1)
    err = rng.uniform(-1, 1, (count, n, 3)) * [0.05, 1.0, 30.0]
    # a tenth of the errors tiny and a tenth huge, so that the boundary layer's inside and outside are
    # both exercised whatever its width
    err[: count // 10] *= 1e-4
    err[count // 10: count // 5] *= 1e5
    x = laws.xd[kk].transpose(0, 2, 1) + err  # (count, n, 3) in model-B layout per joint
    return k, x.reshape(count, 3 * n)


@pytest.mark.parametrize("label", list(CASES))
def test_c_step_equals_the_compiled_law_bit_for_bit_on_10000_random_inputs(exports, label):
    laws, loaded, _d, _sc = exports[label]
    ffi, lib = loaded.ffi, loaded.lib
    ca, n = laws.ca, laws.n
    rng = np.random.default_rng(20261223)
    count = 10_000
    k, x = _random_inputs(laws, rng, count)
    coord = rng.uniform(-3.0, 3.0, (count, n)) * (rng.uniform(size=(count, 1)) < 0.9)
    if laws.kind == 2 and ca.coord_mode == 1:
        coord = np.abs(coord) * 1e3  # rho_U >= 0 (some zero), large enough to saturate sometimes
    states = [ffi.new(f"mc_{c}_state *") for c in laws.c_names]
    inputs = [ffi.new(f"mc_{c}_input *") for c in laws.c_names]
    steps = [getattr(lib, f"mc_{c}_step") for c in laws.c_names]
    msg = ffi.new("mc_message *") if laws.hierarchical else None
    u_sim, fl_sim = np.empty(n), np.empty(n)
    # the law's arrays as the simulator passes them (writable float64 copies, the same values): one compiled
    # specialisation of control_law for every design instead of one per combination of read-only flags
    args = _normalised(ca.kernel_args())
    mismatches, outside, saturated = 0, 0, 0
    vlim = laws.voltage_limit
    for r in range(count):
        kk = min(int(k[r]), laws.n_samples - 1)
        xt = x[r] - laws.xd[kk].T.reshape(-1)  # the engine's measured error x_m - x_d(t_k)
        control_law(ca.kind, *args, int(k[r]), xt, x[r], coord[r], u_sim, fl_sim)
        if msg is not None:
            for j in range(n):
                msg.value[j] = coord[r, j]
        for j in range(n):
            st = states[j]
            st.k = int(k[r])
            if laws.needs_all:
                for m in range(3 * n):
                    inputs[j].x[m] = x[r, m]
            else:
                inputs[j].q, inputs[j].qd, inputs[j].qdd = x[r, 3 * j], x[r, 3 * j + 1], x[r, 3 * j + 2]
            held = st.u_pending  # with the one-sample delay, the output of the previous step is applied now
            v = steps[j](st, inputs[j], msg) if msg is not None else steps[j](st, inputs[j])
            applied = held if laws.delay else u_sim[j]
            ok = (st.u_cmd == u_sim[j] and np.signbit(st.u_cmd) == np.signbit(u_sim[j])
                  and st.outside_layer == fl_sim[j] and v == np.clip(applied, -vlim[j], vlim[j])
                  and (not laws.delay or st.u_pending == u_sim[j]))
            mismatches += not ok
            outside += st.outside_layer
            saturated += abs(u_sim[j]) > vlim[j]
    assert mismatches == 0, f"{mismatches} of {count * n} joint steps differ from the compiled law"
    if label == "centralized":
        # measured: with the sampling-aware layer (e = rho^2 / g) the centralized law never leaves its layer
        # (none of 20,000 errors of norm 1e-8 to 1e3 did), so it acts as the linear law u = uff - K xt - g s;
        # its outside branch is exercised by "centralized-fixed-eps"
        assert outside == 0
    elif laws.kind in (1, 3, 4) or (laws.kind == 2 and ca.coord_mode == 1):
        assert 0 < outside < count * n  # both sides of the boundary layer were exercised
    assert saturated > 0  # and the output saturation


@pytest.mark.parametrize("label", ["hier1", "hier1-rho", "hier2-delay"])
def test_c_coordinator_equals_the_compiled_coordinator_bit_for_bit(exports, label):
    laws, loaded, _d, _sc = exports[label]
    ffi, lib = loaded.ffi, loaded.lib
    ca, n = laws.ca, laws.n
    rng = np.random.default_rng(7)
    count = 10_000
    st = ffi.new("mc_coordinator_state *")
    msg = ffi.new("mc_message *")
    xb, ub = ffi.new(f"mc_real[{3 * n}]"), ffi.new(f"mc_real[{n}]")
    xcd = laws.coordinator_xd()
    out = np.empty(n)
    args = _normalised(ca.kernel_args())  # as the simulator passes them (see the control-law test above)
    bad = 0
    for _ in range(count):
        kc = int(rng.integers(0, laws.n_coord + 5))
        err = rng.uniform(-1, 1, (n, 3)) * [0.05, 1.0, 30.0] * (1e-4 if rng.uniform() < 0.2 else 1.0)
        x = (xcd[min(kc, laws.n_coord - 1)].T + err).reshape(-1)
        xt = x - xcd[min(kc, laws.n_coord - 1)].T.reshape(-1)
        u_prev = rng.uniform(-40, 40, n)
        coordinator_update(ca.kind, *args, kc, xt, x, u_prev, out)
        st.kc = kc
        for m in range(3 * n):
            xb[m] = x[m]
        for j in range(n):
            ub[j] = u_prev[j]
        lib.mc_coordinator_update(st, xb, ub, msg)
        bad += any(msg.value[j] != out[j] for j in range(n))
    assert bad == 0, f"{bad} of {count} coordinator updates differ"


class CompiledLaw:
    """The simulator's compiled law (numba kernels) behind the reference loop's ``law=`` hook."""

    def __init__(self, ca):
        self.ca, self.n = ca, ca.n
        self.args = _normalised(ca.kernel_args())  # as the simulator passes them (one specialisation)

    def coordinator(self, kc, xt, x, u_prev):
        out = np.empty(self.n)
        coordinator_update(self.ca.kind, *self.args, kc, xt, x, u_prev, out)
        return out

    def control(self, k, xt, x, coord):
        u, fl = np.empty(self.n), np.empty(self.n)
        control_law(self.ca.kind, *self.args, k, xt, x, np.asarray(coord, float), u, fl)
        return u, fl


#: Loops that are not stable at 1 ms: the centralized law with the thesis's fixed eps oscillates with a growing
#: voltage (saturated at 40 V on a quarter of the samples within 0.4 s, measured), so the round-off between the
#: reference loop's numpy plant and the compiled engine's (1e-21 rad at 100 ms) grows to about 1e-4 rad.
UNSTABLE = {"centralized-fixed-eps"}


@pytest.mark.parametrize("label", list(CASES))
def test_closed_loop_with_the_c_laws_follows_the_simulators_trajectory(exports, puma3_decomposition, label):
    """puma3, 2.5 kg, 0.4 s of the thesis move at 1 ms (RK4 step 0.25 ms): the exported C laws (and coordinator) drive the plant
    (the simulator's step-by-step RK4 twin). The run is bit for bit the run with the simulator's compiled law
    in the same loop, and within 1e-12 rad of the compiled simulator's own run."""
    model, _dec, traj = puma3_decomposition
    laws, loaded, d, sc = exports[label]
    claw = CLaw(laws, loaded)
    with_c = simulate_reference(model, d, sc, traj, method="rk4", law=claw)
    with_compiled = simulate_reference(model, d, sc, traj, method="rk4", law=CompiledLaw(laws.ca))
    engine = simulate(model, d, sc, traj)
    assert with_c.status == with_compiled.status == engine.status == "ok"
    assert len(claw.applied) == laws.n_samples
    np.testing.assert_array_equal(np.array(claw.applied), with_c["u"])  # C's saturation is the simulator's
    for var in ("q", "qd", "i_a", "u", "u_cmd", "outside_layer"):
        np.testing.assert_array_equal(with_c[var], with_compiled[var], err_msg=var)
    dq = float(np.abs(with_c["q"] - engine["q"]).max())
    if label in UNSTABLE:
        # the same parting without the C code: the compiled law in the reference loop against the engine
        assert float(np.abs(with_compiled["q"] - engine["q"]).max()) == dq > 1e-9
        assert float(np.asarray(engine["saturated"]).mean()) > 0.1
    else:
        assert dq < 1e-12, dq
    assert float(np.abs(engine["q"] - engine.dataset["q_d"]).max()) > 1e-6  # a run that tracks, not at rest


@pytest.mark.parametrize("label", ["local", "hier2-delay", "global"])
def test_the_readme_example_compiles(exports, tmp_path, label):
    """The integrator's README holds a complete control task; it compiles with the strict flags."""
    laws = exports[label][0]
    folder = write_export(laws, tmp_path / "e", "double")
    code = re.search(r"```c\n(.*?)```", (folder / "README.md").read_text(), re.S).group(1)
    (folder / "example.c").write_text(code)
    subprocess.run([*find_compiler(), "-O2", *STRICT_FLAGS, "-I", str(folder), "-c", str(folder / "example.c"),
                    "-o", str(tmp_path / "example.o")], check=True, capture_output=True)


def test_float_build_tracks_as_the_double_build(exports, puma3_decomposition, tmp_path):
    """--precision float: the local law in float arithmetic drives puma3 (2.5 kg, 1 ms, 0.4 s of the move)
    with the same tracking as the double build: max |e_q| per joint within 1 % (measured: about 1e-6
    relative, angles about 5e-10 rad apart; run with -s to see the numbers)."""
    model, _dec, traj = puma3_decomposition
    laws, loaded, d, sc = exports["local"]
    folder = write_export(laws, tmp_path / "float", "float")
    flt = load_export(folder, cdef(laws, "float"), tmp_path / "float.so")
    run_f = simulate_reference(model, d, sc, traj, method="rk4", law=CLaw(laws, flt))
    run_d = simulate_reference(model, d, sc, traj, method="rk4", law=CLaw(laws, loaded))
    assert run_f.status == run_d.status == "ok"
    ef = np.abs(np.asarray(run_f["e_q"])).max(axis=0)
    ed = np.abs(np.asarray(run_d["e_q"])).max(axis=0)
    rel = np.abs(ef - ed) / ed
    dq = float(np.abs(np.asarray(run_f["q"]) - np.asarray(run_d["q"])).max())
    print(f"float vs double: max |e_q| {ef} vs {ed} rad (relative {rel}); largest angle difference {dq:.3g} rad")
    assert np.all(rel < 0.01), rel
    assert dq > 0.0  # the float build really computes in float


def test_the_whole_move_with_the_c_local_law_is_the_simulators_run(exports, puma3_decomposition, tmp_path):
    """The whole 2 s thesis move and 0.5 s at rest (puma3, 2.5 kg, 1 ms, 40 V) with the exported local law
    driving the plant: within 1e-12 rad of the compiled simulator's run at every sample."""
    model, _dec, traj = puma3_decomposition
    laws0, _loaded0, d, _sc0 = exports["local"]
    sc = Scenario(payload=2.5, duration=2.5, step=STEP, voltage_limit=40.0)
    laws = exported_laws(model, d, sc, traj)
    assert laws.n_samples == 2501 and np.array_equal(laws.xd[:laws0.n_samples], laws0.xd)
    folder = write_export(laws, tmp_path / "e", "double")
    loaded = load_export(folder, cdef(laws, "double"), tmp_path / "e.so")
    with_c = simulate_reference(model, d, sc, traj, method="rk4", law=CLaw(laws, loaded))
    engine = simulate(model, d, sc, traj)
    assert with_c.status == engine.status == "ok"
    assert float(np.abs(with_c["q"] - engine["q"]).max()) < 1e-12
    assert float(np.abs(engine["e_q"]).max()) > 1e-4  # it tracks a move (errors of a few 0.1 mrad), not a rest
