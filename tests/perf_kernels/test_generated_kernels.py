"""Generated closed-form dynamics (manipctl.dynamics.codegen) against the recursive reference kernels.

The generated kernels and the recursive ones evaluate the same rigid-body dynamics through different
formulas (expanded polynomials / unrolled recursion with balanced sums and fused multiply-adds versus
the Newton-Euler and composite-rigid-body loops): they agree to round-off, i.e. to a few ulps of the
largest term. No timing here (benchmarks/ measures speed).
"""

from __future__ import annotations

import numpy as np
import pytest

from manipctl.description import load_robot
from manipctl.description.robot import DH, Joint, Link, Motor, Payload, Robot
from manipctl.dynamics import codegen as cg
from manipctl._jit import cache as jitcache
from manipctl.dynamics.integrated import build_model
from manipctl.dynamics.params import rigid_body_params
from manipctl.dynamics.recursive import bias as recursive_bias
from manipctl.errors import ConfigError
from manipctl.simulation.plant import motor_table

#: Round-off: observed <= 4e-15 relative to the largest entry over all cases below; 1e-13 leaves a
#: margin of ~25x for other CPUs (FMA or not) while any wrong term is O(1e-3) relative or more.
REL_ROUNDOFF = 1e-13
N_STATES = 40


def _rel(got, want):
    return float(np.abs(np.asarray(got) - np.asarray(want)).max() / max(np.abs(want).max(), 1e-300))


def _random_robot(rng, n, axis_aligned):
    """A random revolute arm: D-H rows with offsets, twists multiples of pi/2 (or general), products of
    inertia, a payload off-axis; gravity along -z (or a random direction)."""
    joints = []
    for i in range(n):
        alpha = rng.choice([-np.pi / 2, 0.0, np.pi / 2]) if axis_aligned else rng.uniform(-np.pi, np.pi)
        m = rng.uniform(0.5, 8.0)
        R, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        pm = np.sort(rng.uniform(0.01, 0.1, 3))
        pm[2] = min(pm[2], pm[0] + pm[1])  # a physical inertia: triangle inequality of the principal moments
        Ic = R @ np.diag(pm) @ R.T  # rotated: products of inertia present
        link = Link(mass=m, com=rng.uniform(-0.2, 0.2, 3), inertia=Ic)
        motor = Motor(rotor_inertia=rng.uniform(1e-5, 3e-4), viscous_friction=1e-3, torque_constant=0.2,
                      back_emf_constant=0.2, resistance=1.5, inductance=4e-3, gear_ratio=rng.uniform(20, 100))
        joints.append(Joint(name=f"j{i + 1}", dh=DH(a=rng.uniform(-0.4, 0.4), alpha=float(alpha),
                                                     d=rng.uniform(-0.3, 0.3), offset=rng.uniform(-1, 1)),
                            q_limits=(-3.0, 3.0), qd_limits=(-3.0, 3.0), link=link, motor=motor))
    g = np.array([0.0, 0.0, -9.81])
    if not axis_aligned:
        u = rng.normal(size=3)
        g = 9.81 * u / np.linalg.norm(u)
    return Robot(name=f"rand{n}", description="random test arm", source="tests/perf_kernels", gravity=g,
                 joints=tuple(joints), payload=Payload(mass_range=(0.0, 10.0), com=rng.uniform(-0.2, 0.2, 3)))


# (label, robot factory, expected method of "auto")
CASES = [
    ("puma3", lambda: load_robot("puma3"), "expanded"),
    ("planar2", lambda: load_robot("planar2"), "expanded"),
    ("puma560", lambda: load_robot("puma560"), "unrolled"),
    ("random3-aligned", lambda: _random_robot(np.random.default_rng(11), 3, True), "expanded"),
    ("random4-general", lambda: _random_robot(np.random.default_rng(12), 4, False), "unrolled"),
    # URDF arms (joint placements): generated from the placement recursions
    ("ur5", lambda: load_robot("ur5"), "unrolled"),
    ("panda", lambda: load_robot("panda"), "unrolled"),
]


@pytest.fixture(scope="module", params=CASES, ids=[c[0] for c in CASES])
def arm(request):
    label, make, method = request.param
    robot = make()
    return label, robot, method


def _states(rng, n):
    for _ in range(N_STATES):
        yield rng.uniform(-np.pi, np.pi, n), rng.normal(scale=2.0, size=n)


def test_auto_picks_the_documented_method(arm):
    _, robot, method = arm
    assert cg.dynamics_kernels(rigid_body_params(robot, 0.0)).method == method


def test_generated_mass_matrix_and_bias_equal_the_recursive_kernels(arm):
    label, robot, _ = arm
    rng = np.random.default_rng(1)
    for payload in (0.0, 7.5, 20.0):
        params = rigid_body_params(robot, payload)
        kern = cg.dynamics_kernels(params)
        P = kern.pack(params)
        for q, qd in _states(rng, robot.n):
            M, b = kern.mass_and_bias(P, q, qd)
            M0, b0 = recursive_bias(params, q, qd)
            assert _rel(M, M0) <= REL_ROUNDOFF, (label, payload)
            assert _rel(b, b0) <= REL_ROUNDOFF, (label, payload)
            np.testing.assert_array_equal(M, M.T)


def test_generated_acceleration_equals_recursive_callback_and_numpy_model(arm):
    label, robot, _ = arm
    model = build_model(robot)
    mot = motor_table(model.motors)
    rng = np.random.default_rng(2)
    params = rigid_body_params(robot, 4.0)
    gen = cg.dynamics_kernels(params)
    rec = cg.dynamics_kernels(params, "recursive")
    Pg, Pr = gen.pack(params), rec.pack(params)
    for q, qd in _states(rng, robot.n):
        x = model.stack_state(q, qd, rng.normal(scale=3.0, size=robot.n))
        ok_g, a_g = gen.acceleration(Pg, mot, x)
        ok_r, a_r = rec.acceleration(Pr, mot, x)
        assert ok_g and ok_r
        want = model.acceleration_from_current(q, qd, x[2::3], 4.0)
        assert _rel(a_r, want) <= REL_ROUNDOFF, label
        assert _rel(a_g, want) <= REL_ROUNDOFF, label


def test_parameters_are_runtime_inputs_of_one_compiled_kernel():
    """Payload and parameter scalings change P, not the code: one kernel object, P affine in the payload."""
    robot = load_robot("puma3")
    p0, p10, p20 = (rigid_body_params(robot, m) for m in (0.0, 10.0, 20.0))
    k0, k10 = cg.dynamics_kernels(p0), cg.dynamics_kernels(p10)
    assert k0 is k10 and k0.key == cg.geometry_key(p0.dh, p0.gravity, "expanded")
    P0, P10, P20 = (k0.pack(p) for p in (p0, p10, p20))
    np.testing.assert_allclose(P10, 0.5 * (P0 + P20), rtol=1e-14, atol=1e-14 * np.abs(P20).max())
    from manipctl.simulation.scenario import ParameterScale

    scaled = rigid_body_params(ParameterScale(link_mass=(1.0, 1.3, 0.7), link_inertia=1.2).apply(robot), 5.0)
    M, b = k0.mass_and_bias(k0.pack(scaled), [0.2, 0.4, -0.3], [0.5, -1.0, 0.8])
    M0, b0 = recursive_bias(scaled, np.array([0.2, 0.4, -0.3]), np.array([0.5, -1.0, 0.8]))
    assert _rel(M, M0) <= REL_ROUNDOFF and _rel(b, b0) <= REL_ROUNDOFF


def test_indefinite_inertia_is_reported_not_solved():
    """H = M + diag(J_r) not positive definite -> accel returns False (generated and recursive alike)."""
    robot = load_robot("puma3")
    model = build_model(robot)
    params = rigid_body_params(robot, 0.0)
    mot = motor_table(model.motors).copy()
    mot[0] = -50.0  # J_r << 0 makes every leading minor negative
    x = model.stack_state(np.array([0.1, 0.2, 0.3]), np.zeros(3), np.zeros(3))
    for method in ("auto", "recursive"):
        kern = cg.dynamics_kernels(params, method)
        ok, qdd = kern.acceleration(kern.pack(params), mot, x)
        assert not ok, method
        assert np.all(np.isnan(qdd))  # untouched output


def test_geometry_key_and_pack_guard_the_geometry():
    puma = rigid_body_params(load_robot("puma3"), 0.0)
    other_dh = puma.dh.copy()
    other_dh[1, 0] += 1e-3
    assert cg.geometry_key(puma.dh, puma.gravity, "expanded") == cg.geometry_key(puma.dh.copy(), puma.gravity,
                                                                                 "expanded")
    assert cg.geometry_key(other_dh, puma.gravity, "expanded") != cg.geometry_key(puma.dh, puma.gravity, "expanded")
    assert cg.geometry_key(puma.dh, puma.gravity, "unrolled") != cg.geometry_key(puma.dh, puma.gravity, "expanded")
    # the same numbers as a D-H table (15, 4) and as joint placements (4, 5, 3) are two geometries
    numbers = np.random.default_rng(3).normal(size=60)
    assert cg.geometry_key(numbers.reshape(15, 4), puma.gravity, "unrolled") != cg.geometry_key(
        numbers.reshape(4, 5, 3), puma.gravity, "unrolled")
    kern = cg.dynamics_kernels(puma)
    planar = rigid_body_params(load_robot("planar2"), 0.0)
    with pytest.raises(ConfigError, match="joints"):
        kern.pack(planar)
    from manipctl.dynamics.params import RigidBodyParams

    moved = RigidBodyParams(dh=other_dh, mass=puma.mass, first_moment=puma.first_moment,
                            inertia_origin=puma.inertia_origin, gravity=puma.gravity)
    with pytest.raises(ConfigError, match="geometry"):
        kern.pack(moved)
    with pytest.raises(ConfigError, match="method"):
        cg.dynamics_kernels(puma, "closed-form")


def test_generated_source_is_written_once_and_reloaded(tmp_path, monkeypatch):
    """A fresh cache directory gets the source file (atomically, no temporary left); a second request
    in the process returns the loaded kernels; the file names the geometry key."""
    monkeypatch.setenv("MANIPCTL_CACHE_DIR", str(tmp_path))
    params = rigid_body_params(load_robot("planar2"), 1.0)
    monkeypatch.setattr(cg, "_LOADED", {})
    monkeypatch.setattr(cg, "_BY_GEOMETRY", {})
    kern = cg.dynamics_kernels(params)
    assert kern.source_path.parent == tmp_path / "codegen"
    assert kern.key in kern.source_path.name
    assert sorted(p.suffix for p in (tmp_path / "codegen").iterdir() if p.is_file()) == [".py"]
    assert cg.dynamics_kernels(params) is kern
    text = kern.source_path.read_text()
    assert "do not edit" in text and f"key {kern.key}" in text


def test_engine_trajectory_is_the_same_with_generated_and_recursive_kernels():
    """The whole sampled loop on puma3 with the local robust law: generated vs recursive kernels differ
    by round-off only (1e-12 relative over 0.5 s of a stable loop)."""
    from manipctl.design import design_for_robot
    from manipctl.simulation import Scenario, simulate

    bundle = design_for_robot("puma3", "linear", samples=2000)
    sc = Scenario(payload=12.0, duration=0.5, step=1e-3, control_period=1e-3, payload_change=(0.2, 3.0))
    a = simulate(bundle.model, bundle.design, sc)
    b = simulate(bundle.model, bundle.design, sc, dynamics="recursive")
    assert a.status == b.status == "ok"
    for var in ("q", "qd", "qdd", "i_a", "u"):
        assert _rel(a[var], b[var]) <= 1e-12, var


def test_hot_path_caches_are_keyed_by_the_source_hash():
    """numba's cache would not see an edit of a callee in another file; the keyed cache adds the hash of
    every hot-path source to each index key."""
    from manipctl.simulation import controllers, engine, lanes, plant

    h = jitcache.source_hash()
    assert len(h) == 64
    for disp in (engine._closed_loop, engine._closed_loop_body, plant.rk4_step, controllers.control_law,
                 lanes._block):
        assert isinstance(disp._cache, jitcache._KeyedCache), disp
        assert disp._cache._extra == h
    key = engine._closed_loop._cache._index_key((), engine._closed_loop.targetctx.codegen())
    assert key[-1] == h
