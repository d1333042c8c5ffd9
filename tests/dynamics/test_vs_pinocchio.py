"""M, Coriolis, gravity and inverse dynamics (Lagrange-Euler and recursive) against Pinocchio.

Pinocchio's model is built from the Robot fields by ``factories.pinocchio_model`` (revolute-Z
joints at frame i-1, bodies through the fixed D-H part, payload as a second body on the last
joint), independently of manipctl's own parameter conversion.
"""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from manipctl.dynamics import lagrange, recursive
from manipctl.dynamics.params import rigid_body_params

from dynamics_factories import (REL_EXACT, REL_ROUNDOFF, PinocchioReference, catalog_robot,
                                random_robot, random_state, rel_err, torque_floor)

N_STATES = 4


def _check_against_pinocchio(params, ref, rng, *, with_lagrange=True):
    n = params.n
    for _ in range(N_STATES):
        q, qd, qdd = random_state(rng, n)
        M_ref = ref.mass_matrix(q)
        G_ref = ref.gravity(q)
        C_ref = ref.coriolis(q, qd)
        T_ref = ref.rnea(q, qd, qdd)
        fg = torque_floor(M_ref, params.gravity, params.mass)
        fc = torque_floor(M_ref, params.gravity, params.mass, qd**2)
        ft = torque_floor(M_ref, params.gravity, params.mass, qd**2, qdd)
        impls = [recursive] + ([lagrange] if with_lagrange else [])
        for mod in impls:
            name = mod.__name__.rsplit(".", 1)[-1]
            assert rel_err(mod.mass_matrix(params, q), M_ref) <= REL_EXACT, name
            assert rel_err(mod.gravity(params, q), G_ref, fg) <= REL_EXACT, name
            assert rel_err(mod.coriolis(params, q, qd), C_ref, fc) <= REL_EXACT, name
            assert rel_err(mod.inverse_dynamics(params, q, qd, qdd), T_ref, ft) <= REL_EXACT, name
        # hot-path kernel: M (CRBA) and bias = coriolis + gravity = Pinocchio's nonLinearEffects
        M, b = recursive.bias(params, q, qd)
        assert rel_err(M, M_ref) <= REL_EXACT
        assert rel_err(b, ref.nonlinear(q, qd), fc) <= REL_EXACT


def test_random_arms_against_pinocchio(random_arm):
    robot, params, ref, rng = random_arm
    _check_against_pinocchio(params, ref, rng)


def test_catalog_arms_against_pinocchio(catalog_arm):
    robot, params, ref, rng = catalog_arm
    _check_against_pinocchio(params, ref, rng)


@pytest.mark.parametrize("n", [17, 24])
def test_long_chain_heap_path_against_pinocchio(n):
    """N > MAX_STACK_JOINTS takes the heap-scratch path of the kernels; same answers."""
    assert n > recursive.MAX_STACK_JOINTS
    rng = np.random.default_rng(500 + n)
    robot = random_robot(rng, n)
    params = rigid_body_params(robot, 3.0)
    _check_against_pinocchio(params, PinocchioReference(robot, 3.0), rng, with_lagrange=False)


def test_dynamics_terms_equals_separate_kernels(random_arm):
    """dynamics_terms (stack scratch, fused) == CRBA and RNEA wrappers, to round-off."""
    robot, params, _, rng = random_arm
    q, qd, _ = random_state(rng, params.n)
    M, b = recursive.bias(params, q, qd)
    assert rel_err(M, recursive.mass_matrix(params, q)) <= REL_ROUNDOFF
    floor = torque_floor(M, params.gravity, params.mass, qd**2)
    assert rel_err(b, recursive.coriolis(params, q, qd) + recursive.gravity(params, q),
                   floor) <= REL_ROUNDOFF
    np.testing.assert_array_equal(M, M.T)


@njit(cache=True)
def _loop_dynamics_terms(dh, mass, fm, Io, g, qs, qds, M, b, out_M, out_b):
    for k in range(qs.shape[0]):
        recursive.dynamics_terms(dh, mass, fm, Io, g, qs[k], qds[k], M, b)
        out_M[k] = M
        out_b[k] = b


def test_dynamics_terms_callable_from_compiled_code():
    """The simulator calls dynamics_terms inside its own njit loop with preallocated outputs."""
    rng = np.random.default_rng(42)
    robot = random_robot(rng, 3)
    p = rigid_body_params(robot, 4.0)
    qs = rng.uniform(-3, 3, (5, 3))
    qds = rng.normal(size=(5, 3))
    out_M, out_b = np.empty((5, 3, 3)), np.empty((5, 3))
    _loop_dynamics_terms(p.dh, p.mass, p.first_moment, p.inertia_origin, p.gravity, qs, qds,
                         np.empty((3, 3)), np.empty(3), out_M, out_b)
    ref = PinocchioReference(robot, 4.0)
    for k in range(5):
        assert rel_err(out_M[k], ref.mass_matrix(qs[k])) <= REL_EXACT
        floor = torque_floor(out_M[k], p.gravity, p.mass, qds[k] ** 2)
        assert rel_err(out_b[k], ref.nonlinear(qs[k], qds[k]), floor) <= REL_EXACT


def test_puma3_spec_numbers():
    """methods §10.3 [N] values of the PUMA-3 set of §10.1 (toolbox inertias) at theta = 0,
    quoted there to 3-4 significant digits."""
    robot = catalog_robot("puma3")
    # §10.1 uses the toolbox link-1 and link-3 inertias; the catalog changed them to satisfy the
    # triangle inequality. Put the toolbox values back for this comparison.
    links = [jt.link for jt in robot.joints]
    from manipctl.description.robot import Link

    robot = robot.with_joint_changes(0, link=Link(links[0].mass, links[0].com,
                                                  np.diag([0.0, 0.35, 0.0])))
    robot = robot.with_joint_changes(2, link=Link(links[2].mass, links[2].com,
                                                  np.diag([0.066, 0.086, 0.0125])))
    q0 = np.zeros(3)
    p0 = rigid_body_params(robot, 0.0)
    M = recursive.mass_matrix(p0, q0)
    np.testing.assert_allclose(M, [[2.892, -0.079, -0.055], [-0.079, 1.625, 0.110],
                                   [-0.055, 0.110, 0.110]], atol=5e-4)
    np.testing.assert_allclose(recursive.gravity(p0, q0), [0.0, 31.94, 0.0], atol=5e-3)
    p20 = rigid_body_params(robot, 20.0)
    M20 = recursive.mass_matrix(p20, q0)
    assert abs(M20[1, 1] - 9.44) <= 5e-3 and abs(M20[1, 2] - 4.02) <= 5e-3
    assert abs(recursive.gravity(p20, q0)[1] - 120.6) <= 0.05


def test_catalog_link1_inertia_change_leaves_dynamics_unchanged():
    """The catalog's link-1 inertia (0, .35, 0) -> (.175, .35, .175) claim: link 1 only turns
    about y_1 = z_0 through its COM, so M, Coriolis and gravity are unchanged."""
    from manipctl.description.robot import Link

    robot = catalog_robot("puma3")
    lk = robot.joints[0].link
    toolbox = robot.with_joint_changes(0, link=Link(lk.mass, lk.com, np.diag([0.0, 0.35, 0.0])))
    pa, pb = rigid_body_params(robot, 10.0), rigid_body_params(toolbox, 10.0)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, qd, qdd = random_state(rng, 3)
        assert rel_err(recursive.inverse_dynamics(pa, q, qd, qdd),
                       recursive.inverse_dynamics(pb, q, qd, qdd)) <= REL_ROUNDOFF * 10
        assert rel_err(recursive.mass_matrix(pa, q), recursive.mass_matrix(pb, q)) <= 1e-11
