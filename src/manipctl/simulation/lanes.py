"""Lane-blocked batches: blocks of :data:`LANES` scenarios advanced together, the plant vectorised.

A batch spends almost all of its time in the plant: four model-A accelerations per RK4 step. One
scenario at a time, that is a long chain of dependent floating-point operations (latency-bound, one
multiply-add unit busy); :data:`LANES` scenarios at a time, the same straight-line code runs in a loop
over lanes that LLVM turns into SIMD code (4 or 8 doubles per instruction), with every lane still
computing exactly what the single run computes.

Layout
------
Per block, every per-scenario vector is stored *lane-minor*: row r of lane l at ``r * LANES + l`` --
the plant state ``X`` (3N rows, model-A order q, qd, i_a per joint), the held voltages ``U`` (N rows),
the parameter vector ``P`` of the generated dynamics (n_params rows) and the motor table (11 N rows, row
``a * N + i`` = ``mot[a, i]``; the dynamics read the first 8 N). This is the layout of the generated ``accel_lanes`` kernel
(:mod:`manipctl.dynamics.codegen`). The sample phase keeps its errors quantity-major (row ``c * N + i``
is quantity c = q, qd, qdd of joint i: the N rows of one metric are adjacent).

Speed
-----
Every lane loop runs from 0 over a row view (:func:`_row`), never over an index with the run-time N in
it: numba's negative-index wraparound on such an index keeps LLVM from vectorising the loop. Gain sums
take three joints' error rows per pass; statements whose result cannot change in a block are skipped
(no noise or quantisation: the measured error is the true error; no voltage limit: no clipping or
saturation count; no delay; the LINEAR law: no layer flags), and the sample count and final errors are
written once, when a lane retires. Each of these keeps the single run's arithmetic, bit for bit
(tests/simulation/test_lanes.py). Measured on puma3 (1,024 scenarios, one thread, 512-bit vectors):
0.65 s before these changes, 0.38 s after; per lane and control sample ~205 cycles (cycle counter), of
which ~130 are RK4 with its four accelerations (the first is the sensor's), ~35 the robust control law,
~18 the metric accumulator.

Per sample
----------
1. the acceleration sensor for all lanes at once (``accel_lanes`` at ``X``; also RK4's first stage);
2. the single run's sample phase (:func:`manipctl.simulation.engine.closed_loop`: measurement with noise,
   quantisation, the measurement delay's ring buffer and the per-joint estimators, the coordinator at coordinator samples, the control law, delay, saturation, the
   metric accumulator) statement by statement in lane form, each statement a loop over the lanes, then
   its divergence tests (flagged in vector form; the per-lane details only for a flagged lane);
3. RK4 of all lanes with the voltages held (stages 2-4 vectorised; at ticks between samples all four),
   then the post-step tests (again flagged in vector form).

A lane whose run stops (diverged, or H not positive definite) keeps its status and metrics and is
reset to its initial state so that its arithmetic stays harmless; a block ends when its last sample is
reached or no lane is live. Lanes beyond the end of the batch are padding (copies of the block's first
scenario, never reported). Scenarios are independent lanes: a scenario's result does not depend on
which block or lane it runs in, nor on the number of threads.

Scope: model-A plants with generated kernels (``expanded`` / ``unrolled``), every law: LINEAR (linear,
pd), ROBUST (local, global), HIER1 and HIER2 (the coordinator at its own period, its output held between
coordinator samples, both ``coord_mode`` values, the |x| and |u_prev| weights of HIER2, the
sampling-aware layers ``layer_gain`` / ``layer_gain_c``) and CENTRAL (the vector boundary layer on
||mu||). Batches lanes cannot run (model B for structural perturbations, recursive kernels) run one
scenario per thread (:mod:`manipctl.simulation.batch`).

Bits: each lane computes the single run's arithmetic except for the sine (a branch-free kernel in
``accel_lanes``) and LLVM's placement of fused multiply-adds in vector code, so lane results equal
single runs to round-off (``tests/simulation/test_lanes.py``); a scenario's result is the same in any
lane, block, batch and thread count.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic
from numba.np.arrayobj import populate_array

from manipctl.dynamics.codegen import LANES
from manipctl._jit.cache import keyed_all, plain_bools
from manipctl._jit.intrinsics import borrow_tuple, data_ptr, keep_alive
from manipctl._jit.options import JIT as _JIT, JIT_INLINE as _JIT_INLINE
from manipctl.errors import ConfigError
from manipctl.simulation.controllers import _TINY, estimator_start, estimator_update
from manipctl.simulation.metrics import (A_FINALEQ, A_FINALEQD, A_LASTFLAG, A_LASTU, A_MAXEQ, A_MAXEQD,
                                         A_MAXEQDD, A_MAXI, A_MAXTAU, A_MAXU, A_N, A_NEXIT, A_NILIM, A_NOUT,
                                         A_NSAT, A_SSEQ, A_SSEQD, A_SSEQDD, A_SSU, A_TV, N_ACC)
from manipctl.simulation.plant import MOT_IMAX, MOT_IREF, MOT_KA, MOT_KB, MOT_LA, MOT_RA, N_MOT, gauss
from manipctl.simulation.records import (ControlRecord, LimitRecord, OutputRecord, PlantRecord, ScheduleRecord,
                                         SensorRecord, record_stop)
from manipctl._jit.threads import for_each

__all__ = ["LANES", "LANE_KINDS", "run_blocks"]

#: Controller kinds whose sample phase runs in lane form (manipctl.design.runtime: LINEAR, ROBUST, HIER1,
#: HIER2, CENTRAL). The model-based baselines (PD_GRAVITY, COMPUTED_TORQUE) evaluate the nominal arm model
#: at the measured state every sample and have no lane form: their batches run one scenario per thread.
LANE_KINDS = (0, 1, 2, 3, 4)


@intrinsic
def _row(typingctx, arr, r):
    """Row r of a lane-minor 1-D array: the :data:`LANES`-long view starting at element ``r * LANES``
    (borrowed: no owner, no bounds check; r must be a row of ``arr``).

    Every lane loop runs over such views from index 0. Indexing the whole array instead, as in
    ``A[(a * N + i) * LANES + l]`` with the run-time N, keeps LLVM from vectorising the loop: the index
    could be negative as far as it knows, and numba's negative-index wraparound stays in the loop body
    (measured: 5x slower loops). A numba slice ``A[r * LANES:(r + 1) * LANES]`` would do, but normalises
    its bounds every time (~15 instructions per view); this view is one address computation.
    """
    if not (isinstance(arr, types.Array) and arr.ndim == 1 and isinstance(r, types.Integer)):
        return None
    sig = arr(arr, r)

    def codegen(context, builder, signature, args):
        aty = signature.args[0]
        ary = cgutils.create_struct_proxy(aty)(context, builder, value=args[0])
        out = cgutils.create_struct_proxy(aty)(context, builder)
        row = context.cast(builder, args[1], signature.args[1], types.intp)
        data = builder.gep(ary.data, [builder.mul(row, context.get_constant(types.intp, LANES))], inbounds=True)
        itemsize = context.get_constant(types.intp, context.get_abi_sizeof(context.get_data_type(aty.dtype)))
        populate_array(out, data=data, shape=cgutils.pack_array(builder, [context.get_constant(types.intp, LANES)]),
                       strides=cgutils.pack_array(builder, [itemsize]), itemsize=itemsize, meminfo=None)
        return out._getvalue()

    return sig, codegen


@njit(**_JIT_INLINE)
def _flagged(F):
    """Whether any of the :data:`LANES` flags in F is set (non-zero): the vector-form tests' cheap check
    before the per-lane details."""
    tot = 0.0
    for l in range(LANES):
        tot += F[l]
    return tot != 0.0


@njit(**_JIT_INLINE)
def _mechanical_rates(nl, n, XS, QDD, K):
    """The q and qd rows of the right-hand side of every lane: ``(qd, qdd)`` from ``XS`` and ``QDD``."""
    for i in range(n):
        kq = _row(K, 3 * i)
        xqd = _row(XS, 3 * i + 1)
        for l in range(nl):
            kq[l] = xqd[l]
        kqd = _row(K, 3 * i + 1)
        qdd = _row(QDD, i)
        for l in range(nl):
            kqd[l] = qdd[l]


@njit(**_JIT_INLINE)
def _current_rates(nl, n, mot, XS, U, K, has_ilim):
    """Armature rows of the model-A right-hand side of every lane at ``XS`` into ``K``:
    ``(u - R_a i_a - K_b n qd) / L_a``, with ``has_ilim`` clamped at the drives' current limits (the
    arithmetic of :func:`manipctl.simulation.plant.rk4_step_a`)."""
    for i in range(n):
        ra = _row(mot, MOT_RA * n + i)
        kb = _row(mot, MOT_KB * n + i)
        la = _row(mot, MOT_LA * n + i)
        u = _row(U, i)
        ia = _row(XS, 3 * i + 2)
        qd = _row(XS, 3 * i + 1)
        ki = _row(K, 3 * i + 2)
        for l in range(nl):
            ki[l] = ((u[l] - ra[l] * ia[l]) - kb[l] * qd[l]) / la[l]
        if has_ilim:
            im = _row(mot, MOT_IMAX * n + i)
            for l in range(nl):
                d = ki[l]
                c = ia[l]
                lim = im[l]
                ki[l] = 0.0 if ((c >= lim) & (d > 0.0)) | ((c <= -lim) & (d < 0.0)) else d


@njit(**_JIT_INLINE)
def _project_lanes(nl, n, mot, XS):
    """Every lane's currents in ``XS`` projected onto [-I_max, I_max] (plant._limit_current)."""
    for i in range(n):
        im = _row(mot, MOT_IMAX * n + i)
        ia = _row(XS, 3 * i + 2)
        for l in range(nl):
            c = ia[l]
            lim = im[l]
            ia[l] = lim if c > lim else (-lim if c < -lim else c)


@njit(**_JIT_INLINE)
def _stage(accel, pP, pmot, pQDD, pBAD, mot, XS, U, K, QDD, BAD, BADACC, nl, n, has_ilim):
    """Model-A right-hand side of every lane at ``XS`` into ``K`` (3N rows); BADACC += BAD."""
    accel(pP, pmot, data_ptr(XS), pQDD, pBAD)
    _mechanical_rates(nl, n, XS, QDD, K)
    _current_rates(nl, n, mot, XS, U, K, has_ilim)
    for l in range(nl):
        BADACC[l] += BAD[l]


@plain_bools  # its flags: one bool specialisation, not one per partial type of the caller's
@njit(**_JIT)
def _rk4(accel, pP, pmot, pQDD, pBAD, mot, X, U, h, k1_ready, K1, K2, K3, K4, XT, QDD, BAD, BADACC, nl, n,
         has_ilim):
    """One RK4 step of every lane (the arithmetic of :func:`manipctl.simulation.plant.rk4_step_a`).

    With ``k1_ready`` the mechanical rows of ``K1`` already hold (qd, qdd) at ``X``. BADACC[l] > 0 after
    the call if H lost positive definiteness at a stage of lane l. ``has_ilim``: some lane of the block has
    a drive current limit (stage states and the new state projected, current rates clamped; without one
    the projections are the identity and are skipped).
    """
    m = 3 * n * LANES
    hh = 0.5 * h
    if k1_ready:
        _current_rates(nl, n, mot, X, U, K1, has_ilim)
    else:
        _stage(accel, pP, pmot, pQDD, pBAD, mot, X, U, K1, QDD, BAD, BADACC, nl, n, has_ilim)
    for r in range(m):
        XT[r] = X[r] + hh * K1[r]
    if has_ilim:
        _project_lanes(nl, n, mot, XT)
    _stage(accel, pP, pmot, pQDD, pBAD, mot, XT, U, K2, QDD, BAD, BADACC, nl, n, has_ilim)
    for r in range(m):
        XT[r] = X[r] + hh * K2[r]
    if has_ilim:
        _project_lanes(nl, n, mot, XT)
    _stage(accel, pP, pmot, pQDD, pBAD, mot, XT, U, K3, QDD, BAD, BADACC, nl, n, has_ilim)
    for r in range(m):
        XT[r] = X[r] + h * K3[r]
    if has_ilim:
        _project_lanes(nl, n, mot, XT)
    _stage(accel, pP, pmot, pQDD, pBAD, mot, XT, U, K4, QDD, BAD, BADACC, nl, n, has_ilim)
    h6 = h / 6.0
    for r in range(m):
        X[r] = X[r] + h6 * (K1[r] + 2.0 * K2[r] + 2.0 * K3[r] + K4[r])
    if has_ilim:
        _project_lanes(nl, n, mot, X)


# ------------------------------------------------------------------------------------------------
# the sample phase in lane form (every law): the arithmetic of engine._closed_loop_body,
# controllers.control_law_into and metrics.accumulate, statement by statement, with every statement a
# loop over the lanes. Each loop writes one array (LLVM's vectoriser gives up on loops that would need
# many run-time alias checks). tests/simulation/test_lanes.py checks the bits against single runs.
# ------------------------------------------------------------------------------------------------
@plain_bools  # its flags: one bool specialisation, not one per partial type of the caller's
@njit(**_JIT)
def _measure_lanes(nl, k, n, X, QDD, xd, NOISE, NZ, has_noise, has_quant, QUANT, ET, XM, XE, measured, SX, SQDD,
                   has_est, ESTL, EF, EG, EH, EZ0, ZL, U):
    """The measured state's error XE and, when the block measures anything but the exact state (noise,
    quantisation, an estimator or a measurement delay: ``measured``), the true error ET and the measured
    state XM (3N rows each, quantity-major: row ``c * N + i`` is quantity c = q, qd, qdd of joint i).
    Otherwise the measurement is the state and the caller passes XE as ET (the same numbers as the single
    run's copy). The sensors read ``SX`` (3N state rows) and ``SQDD`` (N acceleration rows): the plant now
    (``X``, ``QDD``) or its delayed states. Lanes with ``ESTL`` set replace (q, qd, qdd) by their
    estimator's (q^, qd^, qdd^) (:func:`manipctl.simulation.controllers.estimator_update`, the single run's
    helper; state ``ZL`` row ``i * m + r``, the voltages ``U`` applied on [t_k-1, t_k)); with current sensing
    (``EG`` with two gain columns) it also reads the sensors' armature current, state row ``3 i + 2`` of ``SX``
    (model A), quantised to ``QUANT`` row ``N + i``."""
    me = EF.shape[2]
    for i in range(n):
        xq = xd[k, 0, i]
        xqd = xd[k, 1, i]
        xqdd = xd[k, 2, i]
        sq = _row(X, 3 * i)
        sqd = _row(X, 3 * i + 1)
        sqdd = _row(QDD, i)
        eq = _row(XE, i)
        eqd = _row(XE, n + i)
        eqdd = _row(XE, 2 * n + i)
        if not measured:
            for l in range(nl):
                eq[l] = sq[l] - xq
            for l in range(nl):
                eqd[l] = sqd[l] - xqd
            for l in range(nl):
                eqdd[l] = sqdd[l] - xqdd
            continue
        tq = _row(ET, i)
        tqd = _row(ET, n + i)
        tqdd = _row(ET, 2 * n + i)
        for l in range(nl):
            tq[l] = sq[l] - xq
        for l in range(nl):
            tqd[l] = sqd[l] - xqd
        for l in range(nl):
            tqdd[l] = sqdd[l] - xqdd
        mq = _row(XM, i)
        mqd = _row(XM, n + i)
        mqdd = _row(XM, 2 * n + i)
        sq = _row(SX, 3 * i)  # what the sensors read
        sqd = _row(SX, 3 * i + 1)
        sqdd = _row(SQDD, i)
        if has_noise:
            for c, src, dst in ((0, sq, mq), (1, sqd, mqd), (2, sqdd, mqdd)):
                nz = _row(NZ, c * n + i)
                ns = _row(NOISE, c * n + i)
                for l in range(nl):
                    dst[l] = src[l] + nz[l] if ns[l] > 0.0 else src[l]
        else:
            for l in range(nl):
                mq[l] = sq[l]
            for l in range(nl):
                mqd[l] = sqd[l]
            for l in range(nl):
                mqdd[l] = sqdd[l]
        qu = _row(QUANT, i)
        for l in range(nl):
            v = mq[l]
            res = qu[l]
            mq[l] = res * math.floor(v / res + 0.5) if res > 0.0 else v
        if has_est:
            u_ = _row(U, i)
            si = _row(SX, 3 * i + 2)
            qi = _row(QUANT, n + i)
            for l in range(nl):
                if ESTL[l] != 0.0:
                    zo = i * me * LANES + l
                    if k == 0:
                        a, b, c = estimator_start(ZL, zo, LANES, me, mq[l], EZ0, l, i)
                    else:
                        vi = si[l]
                        if qi[l] > 0.0:
                            vi = qi[l] * math.floor(vi / qi[l] + 0.5)
                        a, b, c = estimator_update(EF, EG, EH, l, i, ZL, zo, LANES, mq[l], u_[l], vi)
                    mq[l] = a
                    mqd[l] = b
                    mqdd[l] = c
        for l in range(nl):
            eq[l] = mq[l] - xq
        for l in range(nl):
            eqd[l] = mqd[l] - xqd
        for l in range(nl):
            eqdd[l] = mqdd[l] - xqdd


@njit(**_JIT_INLINE)
def _gain_rows(nl, W, w0, first, A, i, j, n, XE, sign):
    """One pass over the lanes: ``W[i] = (((w - A[i,3j] e0) - A[i,3j+1] e1) - A[i,3j+2] e2) ...`` over the
    error rows (quantity-major XE) of joints j, j+1, j+2 (fewer at the end), in the single run's order;
    ``first``: w = the scalar w0, else W[i]; ``sign`` -1 subtracts (u - K e), +1 adds (S e)."""
    w = _row(W, i)
    if j + 3 <= n:
        e0, e1, e2 = _row(XE, j), _row(XE, n + j), _row(XE, 2 * n + j)
        e3, e4, e5 = _row(XE, j + 1), _row(XE, n + j + 1), _row(XE, 2 * n + j + 1)
        e6, e7, e8 = _row(XE, j + 2), _row(XE, n + j + 2), _row(XE, 2 * n + j + 2)
        a0, a1, a2 = sign * A[i, 3 * j], sign * A[i, 3 * j + 1], sign * A[i, 3 * j + 2]
        a3, a4, a5 = sign * A[i, 3 * j + 3], sign * A[i, 3 * j + 4], sign * A[i, 3 * j + 5]
        a6, a7, a8 = sign * A[i, 3 * j + 6], sign * A[i, 3 * j + 7], sign * A[i, 3 * j + 8]
        if first:
            for l in range(nl):
                w[l] = ((((((((w0 + a0 * e0[l]) + a1 * e1[l]) + a2 * e2[l]) + a3 * e3[l]) + a4 * e4[l])
                          + a5 * e5[l]) + a6 * e6[l]) + a7 * e7[l]) + a8 * e8[l]
        else:
            for l in range(nl):
                w[l] = ((((((((w[l] + a0 * e0[l]) + a1 * e1[l]) + a2 * e2[l]) + a3 * e3[l]) + a4 * e4[l])
                          + a5 * e5[l]) + a6 * e6[l]) + a7 * e7[l]) + a8 * e8[l]
        return
    for jj in range(j, n):
        e0, e1, e2 = _row(XE, jj), _row(XE, n + jj), _row(XE, 2 * n + jj)
        a0, a1, a2 = sign * A[i, 3 * jj], sign * A[i, 3 * jj + 1], sign * A[i, 3 * jj + 2]
        if first and jj == j:
            for l in range(nl):
                w[l] = ((w0 + a0 * e0[l]) + a1 * e1[l]) + a2 * e2[l]
        else:
            for l in range(nl):
                w[l] = ((w[l] + a0 * e0[l]) + a1 * e1[l]) + a2 * e2[l]


@njit(**_JIT_INLINE)
def _sat_lanes(nl, rho_i, ss, e0, gain, variant, el, fl, out, add):
    """:func:`manipctl.simulation.controllers._sat_term` for every lane: phi = -rho sat(mu / eps) with
    mu = rho s (``variant`` 0) or s, the sampling-aware eps from rho when ``gain`` > 0 (else ``e0``) into
    ``el``; ``out`` += phi (``add``) or = phi; the outside-layer flags into ``fl`` unless it is None.
    rho <= 0 gives phi = 0 and no flag (a NaN rho propagates, as in the single run)."""
    if gain > 0.0:  # the sampling-aware layer: eps from rho
        for l in range(nl):
            rho = rho_i[l]
            e = (rho * rho if variant == 0 else rho) / gain
            el[l] = _TINY if e < _TINY else e
    else:
        for l in range(nl):
            el[l] = e0
    if fl is not None:
        for l in range(nl):  # mu and the flag (_sat_term with selects)
            rho = rho_i[l]
            s = ss[l]
            mu = rho * s if variant == 0 else s
            fl[l] = 0.0 if rho <= 0.0 else (1.0 if abs(mu) > el[l] else 0.0)
    for l in range(nl):  # phi
        rho = rho_i[l]
        s = ss[l]
        e = el[l]
        mu = rho * s if variant == 0 else s
        ph = (-rho if mu > 0.0 else rho) if abs(mu) > e else -rho * mu / e
        ph = 0.0 if rho <= 0.0 else ph
        out[l] = out[l] + ph if add else ph


@njit(**_JIT_INLINE)
def _s_rows(nl, n, S_rows, XE, SS):
    """s = S_rows xt of every lane (N rows), in the single run's order."""
    for i in range(n):
        for j in range(0, n, 3):
            _gain_rows(nl, SS, 0.0, j == 0, S_rows, i, j, n, XE, 1.0)


@njit(**_JIT_INLINE)
def _scaled_norm_rows(nl, n, sigma, XE, XI):
    """||sigma_i * xt_i|| of every lane (N rows), as controllers._scaled_norms."""
    for i in range(n):
        s0 = sigma[i, 0]
        s1 = sigma[i, 1]
        s2 = sigma[i, 2]
        e0, e1, e2 = _row(XE, i), _row(XE, n + i), _row(XE, 2 * n + i)
        xi = _row(XI, i)
        for l in range(nl):
            v0 = s0 * e0[l]
            v1 = s1 * e1[l]
            v2 = s2 * e2[l]
            acc = 0.0
            acc += v0 * v0
            acc += v1 * v1
            acc += v2 * v2
            xi[l] = np.sqrt(acc)


@njit(**_JIT_INLINE)
def _rho_rows(nl, n, r0k, G, XI, RHO):
    """rho_i = r0k[i] + sum_j G[i, j] xi_j of every lane (N rows), in the single run's order."""
    for i in range(n):
        rr = r0k[i]
        rho_i = _row(RHO, i)
        for j in range(n):
            gij = G[i, j]
            xj = _row(XI, j)
            if j == 0:
                for l in range(nl):
                    rho_i[l] = rr + gij * xj[l]
            else:
                for l in range(nl):
                    rho_i[l] = rho_i[l] + gij * xj[l]


@njit(**_JIT)
def _coordinator_lanes(nl, kind, ca_args, kc, n, XE, XQ, XQDD, MQ, U, COORD, SS, XI, RHO, EPSL):
    """The coordinator of HIER1 / HIER2 (:func:`manipctl.simulation.controllers.coordinator_update_into`)
    for every lane at coordinator sample ``kc``: COORD (N rows), held until the next one. ``U`` holds the
    last applied voltages (u(t_k^-)); the measured state of joint j, quantity c (q, qd, qdd), is row
    ``MQ[c, j]`` of ``XQ`` (c = 0, 1) or ``XQDD`` (c = 2): the measured rows, or without noise and
    quantisation the plant state and the acceleration-sensor rows."""
    (K, S_rows, sigma, G, r0, uff, eps, layer_gain, variant, Gc, r0c, Gx, Bu, eps_c, coord_mode,
     layer_gain_c, _m_dh, _m_mass, _m_fm, _m_Io, _m_grav, _m_mot, _m_gain, _m_xd) = ca_args
    kc = min(kc, r0c.shape[0] - 1)
    _s_rows(nl, n, S_rows, XE, SS)
    if kind == 2:
        _scaled_norm_rows(nl, n, sigma, XE, XI)
        _rho_rows(nl, n, r0c[kc], Gc, XI, RHO)
    else:
        for i in range(n):
            rho_i = _row(RHO, i)
            rr = r0c[kc, i]
            for l in range(nl):
                rho_i[l] = rr
            for j in range(n):
                for c in range(3):
                    g = Gx[i, 3 * j + c]
                    xm = _row(XQ, MQ[c, j]) if c < 2 else _row(XQDD, MQ[c, j])
                    for l in range(nl):
                        rho_i[l] = rho_i[l] + g * abs(xm[l])
            for j in range(n):
                b = Bu[i, j]
                u = _row(U, j)
                for l in range(nl):
                    rho_i[l] = rho_i[l] + b * abs(u[l])
    for i in range(n):
        co = _row(COORD, i)
        rho_i = _row(RHO, i)
        if kind == 2 and coord_mode == 1:
            for l in range(nl):
                co[l] = rho_i[l]
        else:
            _sat_lanes(nl, rho_i, _row(SS, i), eps_c[i], layer_gain_c[i], variant, _row(EPSL, i), None, co, False)


@njit(**_JIT)
def _control_lanes(nl, kind, ca_args, k, n, XE, UC, FL, SS, XI, RHO, EPSL, COORD):
    """The laws of :func:`manipctl.simulation.controllers.control_law_into` for every lane: UC (the
    command) and FL (outside-layer flags; untouched by the LINEAR law and HIER1's whole-correction mode,
    whose flags stay zero), N rows each; SS, XI, RHO, EPSL scratch (N rows); COORD the held coordinator
    output (HIER1, HIER2). XE is quantity-major (row ``c * N + j``); the gain sums take the error rows of
    up to three joints per pass over the lanes (:func:`_gain_rows`)."""
    (K, S_rows, sigma, G, r0, uff, eps, layer_gain, variant, Gc, r0c, Gx, Bu, eps_c, coord_mode,
     layer_gain_c, _m_dh, _m_mass, _m_fm, _m_Io, _m_grav, _m_mot, _m_gain, _m_xd) = ca_args
    k = min(k, r0.shape[0] - 1)
    for i in range(n):
        for j in range(0, n, 3):
            _gain_rows(nl, UC, uff[k, i], j == 0, K, i, j, n, XE, -1.0)
    if kind == 0:
        return
    if kind == 2:  # HIER1: the linear lower level plus the held coordinator term
        if coord_mode == 1:  # rho_U from the coordinator, phi with the current s
            _s_rows(nl, n, S_rows, XE, SS)
            for i in range(n):
                _sat_lanes(nl, _row(COORD, i), _row(SS, i), eps_c[i], layer_gain_c[i], variant, _row(EPSL, i),
                           _row(FL, i), _row(UC, i), True)
        else:
            for i in range(n):
                uc = _row(UC, i)
                co = _row(COORD, i)
                for l in range(nl):
                    uc[l] = uc[l] + co[l]
        return
    _s_rows(nl, n, S_rows, XE, SS)
    if kind == 4:  # centralized: the vector boundary layer on ||mu||, scalar rho
        nrm = _row(XI, 0)
        for l in range(nl):
            nrm[l] = 0.0
        for j in range(n):
            for c in range(3):
                sg = sigma[j, c]
                e_ = _row(XE, c * n + j)
                for l in range(nl):
                    v = sg * e_[l]
                    nrm[l] = nrm[l] + v * v
        rho = _row(RHO, 0)
        g00 = G[0, 0]
        rk = r0[k, 0]
        for l in range(nl):
            rho[l] = g00 * np.sqrt(nrm[l]) + rk
        mu_norm = _row(EPSL, 0)
        for l in range(nl):
            mu_norm[l] = 0.0
        for i in range(n):
            ss = _row(SS, i)
            for l in range(nl):
                t = rho[l] * ss[l]
                mu_norm[l] = mu_norm[l] + t * t
        for l in range(nl):
            mu_norm[l] = np.sqrt(mu_norm[l])
        ee = _row(XI, 0)  # ||sigma * xt||^2 is spent: its row holds eps
        e0 = eps[0]
        g0 = layer_gain[0]
        if g0 > 0.0:
            for l in range(nl):
                v = rho[l] * rho[l] / g0
                ee[l] = _TINY if _TINY > v else v
        else:
            for l in range(nl):
                ee[l] = e0
        for i in range(n):
            ss = _row(SS, i)
            uc = _row(UC, i)
            fl = _row(FL, i)
            for l in range(nl):
                r = rho[l]
                out = mu_norm[l] > ee[l]
                d = mu_norm[l] if out else ee[l]
                uc[l] = uc[l] if r <= 0.0 else uc[l] - r * (r * ss[l]) / d
            for l in range(nl):
                fl[l] = 0.0 if rho[l] <= 0.0 else (1.0 if mu_norm[l] > ee[l] else 0.0)
        return
    # ROBUST and the lower level of HIER2 (plus the held coordinator term)
    _scaled_norm_rows(nl, n, sigma, XE, XI)
    _rho_rows(nl, n, r0[k], G, XI, RHO)
    for i in range(n):
        uc = _row(UC, i)
        _sat_lanes(nl, _row(RHO, i), _row(SS, i), eps[i], layer_gain[i], variant, _row(EPSL, i), _row(FL, i), uc,
                   True)
        if kind == 3:
            co = _row(COORD, i)
            for l in range(nl):
                uc[l] = uc[l] + co[l]


@plain_bools  # its flags: one bool specialisation, not one per partial type of the caller's
@njit(**_JIT)
def _apply_lanes(nl, n, has_delay, has_vlim, UC, DELAY, UPEND, VLIM, V, U, SATF):
    """Delay and saturation (as engine._closed_loop_body): V the voltage before clipping, U the applied one,
    SATF the saturation flags (left alone, all zero, when no lane of the block has a voltage limit)."""
    for i in range(n):
        uc, v_, u = _row(UC, i), _row(V, i), _row(U, i)
        if has_delay:
            up = _row(UPEND, i)
            for l in range(nl):
                v_[l] = up[l] if DELAY[l] != 0.0 else uc[l]
            for l in range(nl):
                up[l] = uc[l] if DELAY[l] != 0.0 else up[l]
        else:
            for l in range(nl):
                v_[l] = uc[l]
        if has_vlim:
            lim_ = _row(VLIM, i)
            sat = _row(SATF, i)
            for l in range(nl):
                v = v_[l]
                lim = lim_[l]
                u[l] = lim if v > lim else (-lim if v < -lim else v)
            for l in range(nl):
                v = v_[l]
                lim = lim_[l]
                sat[l] = 1.0 if (v > lim) | (v < -lim) else 0.0
        else:
            for l in range(nl):
                u[l] = v_[l]


@njit(**_JIT_INLINE)
def _max_and_squares(nl, ACC, rmax, rss, Y, ry):
    """ACC rows ``rmax`` / ``rss``: running max of |y| and sum of y^2 (as metrics.accumulate), y = row ry of Y."""
    y = _row(Y, ry)
    mx = _row(ACC, rmax)
    for l in range(nl):
        v = abs(y[l])
        mx[l] = v if v > mx[l] else mx[l]
    ss = _row(ACC, rss)
    for l in range(nl):
        ss[l] += y[l] * y[l]


@plain_bools  # its flags: one bool specialisation, not one per partial type of the caller's
@njit(**_JIT)
def _accumulate_lanes(nl, kind, has_vlim, ACC, LASTF, LASTU, k, n, ET, U, FL, SATF, X, mot):
    """:func:`manipctl.simulation.metrics.accumulate` for every lane; ACC row ``a * N + i`` = acc[a, i], except
    the last flag and the last voltage, kept in LASTF / LASTU (N rows), and the sample count and final
    errors, which :func:`_retire` writes (the number of samples and the last sample's ET). Counts that
    stay zero are not touched: saturations without a voltage limit in the block, layer exits and
    outside-layer time of the LINEAR law. ``X`` the plant states (their currents), ``mot`` the motor table."""
    for i in range(n):
        ia = _row(X, 3 * i + 2)
        ka = _row(mot, MOT_KA * n + i)
        iref = _row(mot, MOT_IREF * n + i)
        mx = _row(ACC, A_MAXI * n + i)
        for l in range(nl):
            v = abs(ia[l])
            mx[l] = v if v > mx[l] else mx[l]
        mt = _row(ACC, A_MAXTAU * n + i)
        for l in range(nl):
            v = ka[l] * abs(ia[l])
            mt[l] = v if v > mt[l] else mt[l]
        a = _row(ACC, A_NILIM * n + i)
        for l in range(nl):
            a[l] = a[l] + 1.0 if abs(ia[l]) >= iref[l] else a[l]
        _max_and_squares(nl, ACC, A_MAXEQ * n + i, A_SSEQ * n + i, ET, i)
        _max_and_squares(nl, ACC, A_MAXEQD * n + i, A_SSEQD * n + i, ET, n + i)
        _max_and_squares(nl, ACC, A_MAXEQDD * n + i, A_SSEQDD * n + i, ET, 2 * n + i)
        _max_and_squares(nl, ACC, A_MAXU * n + i, A_SSU * n + i, U, i)
        u = _row(U, i)
        lu = _row(LASTU, i)
        if has_vlim:
            a = _row(ACC, A_NSAT * n + i)
            sat = _row(SATF, i)
            for l in range(nl):
                a[l] = a[l] + 1.0 if sat[l] != 0.0 else a[l]
        if kind != 0:
            fl = _row(FL, i)
            lf = _row(LASTF, i)
            a = _row(ACC, A_NOUT * n + i)
            for l in range(nl):
                a[l] = a[l] + 1.0 if fl[l] != 0.0 else a[l]
            a = _row(ACC, A_NEXIT * n + i)
            for l in range(nl):
                ex = (fl[l] != 0.0) & ((k == 0) | (lf[l] == 0.0))
                a[l] = a[l] + 1.0 if ex else a[l]
            for l in range(nl):
                lf[l] = fl[l]
        if k > 0:
            a = _row(ACC, A_TV * n + i)
            for l in range(nl):
                a[l] += abs(u[l] - lu[l])
        for l in range(nl):
            lu[l] = u[l]


@njit(**_JIT_INLINE)
def _stop_lane(l, live, X, U, x0L, u0L, n):
    """Retire lane l: its result is final; reset its plant to the initial state (harmless arithmetic)."""
    live[l] = False
    for r in range(3 * n):
        X[r * LANES + l] = x0L[l, r]
    for i in range(n):
        U[i * LANES + l] = u0L[l, i]


@njit(**_JIT_INLINE)
def _retire(l, s, nvalid, n, live, X, U, x0L, u0L, ACC, LASTF, LASTU, ET, accS, statusS):
    """Lane l's run is over after ``nvalid`` samples: copy its accumulator out (with the sample count and
    the errors of its last sample, still in ET), its sample count, reset its plant."""
    for a in range(N_ACC):
        for i in range(n):
            accS[s, a, i] = ACC[(a * n + i) * LANES + l]
    for i in range(n):
        accS[s, A_LASTFLAG, i] = LASTF[i * LANES + l]
        accS[s, A_LASTU, i] = LASTU[i * LANES + l]
        accS[s, A_N, i] = float(nvalid)
        if nvalid > 0:
            accS[s, A_FINALEQ, i] = ET[i * LANES + l]
            accS[s, A_FINALEQD, i] = ET[(n + i) * LANES + l]
    statusS[s, 3] = nvalid
    _stop_lane(l, live, X, U, x0L, u0L, n)


@njit(**_JIT_INLINE)
def _block_body(first, accel, plant, sensors, limits, schedule, control, out, work):
    PS1 = plant.params1
    PS2 = plant.params2
    changeS = plant.change_tick
    motS = plant.motors
    x0S = plant.x0
    noiseS = sensors.noise
    quantS = sensors.resolution
    seedS = sensors.seed
    mticks = sensors.measurement_ticks
    estS = sensors.estimator
    EFS = sensors.F
    EGS = sensors.G
    EHS = sensors.H
    EZ0S = sensors.z0
    vlimS = limits.voltage
    derrS = limits.error
    dvelS = limits.velocity
    dcurS = limits.current
    h = schedule.h
    ratio = schedule.ratio
    n_samples = schedule.n_samples
    cratio = schedule.cratio
    xd = schedule.desired
    kind = control.kind
    ca_args = control.args
    delayS = control.delay
    bumpS = control.bumpless
    U0S = control.offset
    accS = out.acc
    statusS = out.status
    valueS = out.value
    S = x0S.shape[0]
    P, mot, A3, AN, AL, NOISE, NZ, ACC, BAD, BADACC, DELAY, x0L, u0L, live, sidx, SENS = work
    n = x0S.shape[1] // 3
    n_par = PS1.shape[1]
    # separate allocations (rows of one 2D array would look like possible overlaps to LLVM)
    X, K1, K2, K3, K4, XT, XM, XE, ETS = A3
    U, QDD, UC, FL, SS, XI, RHO, UPEND, V, SATF, QUANT, VLIM, LASTF, LASTU, EPSL, COORD = AN
    TR, DERR, DVEL, DCUR = AL
    XBL, QBL, SX, SQDD, QDD2, BAD2, ZL, ESTL, EF, EG, EH, EZ0, U0L, BUMPL = SENS  # delay, estimators, start
    has_bump = False
    nb = XBL.shape[0] // (3 * n * LANES)
    me = EFS.shape[2]
    has_est = False
    all_est = True
    # the lane loops of the sample phase take their trip count from an array's shape: a constant
    # LANES would let LLVM unroll them fully, and the unrolled code is not vectorised (it cannot prove
    # that the lane arrays do not overlap); a run-time count keeps them loops, vectorised with a
    # run-time overlap check
    nl = live.shape[0]
    # ---- fill the lanes (padding lanes copy the block's first scenario and are never live)
    has_noise = False
    has_quant = False
    has_vlim = False
    has_delay = False
    has_ilim = False
    for l in range(LANES):
        s = first + l
        live[l] = s < S
        src = s if s < S else first
        sidx[l] = src
        for r in range(n_par):
            P[r * LANES + l] = PS1[src, r]
        for a in range(N_MOT):
            for i in range(n):
                mot[(a * n + i) * LANES + l] = motS[src, a, i]
        for i in range(n):
            if s < S and motS[src, MOT_IMAX, i] < np.inf:
                has_ilim = True
        for r in range(3 * n):
            X[r * LANES + l] = x0S[src, r]
            x0L[l, r] = x0S[src, r]
        DELAY[l] = 1.0 if delayS[src] else 0.0
        for i in range(n):
            # holding voltage: di_a/dt = 0 at t = 0 (as the single run)
            u0 = motS[src, MOT_RA, i] * x0S[src, 3 * i + 2] + motS[src, MOT_KB, i] * x0S[src, 3 * i + 1]
            u0L[l, i] = u0
            U[i * LANES + l] = u0
            UPEND[i * LANES + l] = u0
            QUANT[i * LANES + l] = quantS[src, i]
            QUANT[(n + i) * LANES + l] = quantS[src, n + i]
            VLIM[i * LANES + l] = vlimS[src, i]
            for c in range(3):
                NOISE[(c * n + i) * LANES + l] = noiseS[src, c, i]
                NZ[(c * n + i) * LANES + l] = 0.0
                if noiseS[src, c, i] > 0.0 and s < S:
                    has_noise = True
            if s < S and quantS[src, i] > 0.0:
                has_quant = True
            if s < S and vlimS[src, i] < np.inf:
                has_vlim = True
        if s < S and delayS[src]:
            has_delay = True
        ESTL[l] = 1.0 if estS[src] else 0.0
        if s < S and estS[src]:
            has_est = True
        if s < S and not estS[src]:
            all_est = False
        BUMPL[l] = 1.0 if bumpS[src] else 0.0
        if s < S and bumpS[src]:
            has_bump = True
        for i in range(n):
            U0L[i * LANES + l] = U0S[src, i]
            for r in range(me):
                EZ0[l, i, r] = EZ0S[src, i, r]
                for c in range(EGS.shape[3]):
                    EG[l, i, r, c] = EGS[src, i, r, c]
                EH[l, i, r] = EHS[src, i, r]
                for c in range(me):
                    EF[l, i, r, c] = EFS[src, i, r, c]
        for r in range(N_ACC * n):
            ACC[r * LANES + l] = 0.0
        if s < S:
            for r in range(4):
                statusS[s, r] = 0
            valueS[s, 0] = 0.0
    # the true error: its own rows when the measurement is not the state, else the measured error itself
    measured = has_noise or has_quant or has_est or mticks > 0
    ET = ETS if measured else XE
    # the coordinator's measured state: row MQ[c, j] of XQ (q, qd) or XQDD (qdd)
    XQ = XM if measured else X
    XQDD = XM if measured else QDD
    MQ = np.empty((3, n), dtype=np.int64)
    for j in range(n):
        MQ[0, j] = j if measured else 3 * j
        MQ[1, j] = n + j if measured else 3 * j + 1
        MQ[2, j] = 2 * n + j if measured else j
    pP = data_ptr(P)
    pmot = data_ptr(mot)
    pQDD = data_ptr(QDD)
    pBAD = data_ptr(BAD)
    # the measurement delay: before t = 0 the sensors read the initial state (and its acceleration)
    need_qdd = mticks > 0 and not all_est
    if mticks > 0:
        if need_qdd:
            accel(pP, pmot, data_ptr(X), data_ptr(QDD2), data_ptr(BAD2))
        for b in range(nb):
            for r in range(3 * n * LANES):
                XBL[b * 3 * n * LANES + r] = X[r]
            for r in range(n * LANES):
                QBL[b * n * LANES + r] = QDD2[r]
    n_ticks = ratio * (n_samples - 1)
    n_live = 0
    next_change = n_ticks + 1  # the earliest payload change still to come in this block
    for l in range(LANES):
        if live[l]:
            n_live += 1
            c = changeS[sidx[l]]
            if 0 <= c < next_change:
                next_change = c
        DERR[l] = derrS[sidx[l]]
        DVEL[l] = dvelS[sidx[l]]
        DCUR[l] = dcurS[sidx[l]]
    k = 0
    for tick in range(n_ticks + 1):
        if tick == next_change:
            next_change = n_ticks + 1
            for l in range(LANES):
                c = changeS[sidx[l]]
                if live[l] and tick == c:
                    for r in range(n_par):
                        P[r * LANES + l] = PS2[sidx[l], r]
                elif live[l] and tick < c < next_change:
                    next_change = c
        if mticks > 0 and (tick + mticks) % ratio == 0:  # the state a later sample's sensors read
            b = ((tick + mticks) // ratio) % nb
            for r in range(3 * n * LANES):
                XBL[b * 3 * n * LANES + r] = X[r]
            if need_qdd:
                accel(pP, pmot, data_ptr(X), data_ptr(QDD2), data_ptr(BAD2))
                for r in range(n * LANES):
                    QBL[b * n * LANES + r] = QDD2[r]
                if _flagged(BAD2):
                    for l in range(LANES):
                        if live[l] and BAD2[l] != 0.0 and ESTL[l] == 0.0:
                            s = sidx[l]
                            statusS[s, 0] = 5
                            statusS[s, 1] = tick
                            _retire(l, s, (tick + ratio - 1) // ratio, n, live, X, U, x0L, u0L, ACC, LASTF, LASTU,
                                    ET, accS, statusS)
                            n_live -= 1
                    if n_live == 0:
                        break
        k1_ready = False
        if tick % ratio == 0:
            k = tick // ratio
            accel(pP, pmot, data_ptr(X), pQDD, pBAD)
            _mechanical_rates(nl, n, X, QDD, K1)
            k1_ready = True
            if _flagged(BAD):  # the acceleration sensor's H must be positive definite
                for l in range(LANES):
                    if live[l] and BAD[l] != 0.0:
                        s = sidx[l]
                        statusS[s, 0] = 5
                        statusS[s, 1] = tick
                        _retire(l, s, k, n, live, X, U, x0L, u0L, ACC, LASTF, LASTU, ET, accS, statusS)
                        n_live -= 1
            if has_noise:
                for l in range(LANES):
                    if live[l]:
                        seed = seedS[sidx[l]]
                        for c in range(3):
                            for i in range(n):
                                rn = (c * n + i) * LANES + l
                                if NOISE[rn] > 0.0:
                                    NZ[rn] = NOISE[rn] * gauss(seed, k, c * n + i)
            if mticks > 0:
                b = k % nb
                for r in range(3 * n * LANES):
                    SX[r] = XBL[b * 3 * n * LANES + r]
                for r in range(n * LANES):
                    SQDD[r] = QBL[b * n * LANES + r]
                _measure_lanes(nl, k, n, X, QDD, xd, NOISE, NZ, has_noise, has_quant, QUANT, ETS, XM, XE, measured,
                               SX, SQDD, has_est, ESTL, EF, EG, EH, EZ0, ZL, U)
            else:
                _measure_lanes(nl, k, n, X, QDD, xd, NOISE, NZ, has_noise, has_quant, QUANT, ETS, XM, XE, measured,
                               X, QDD, has_est, ESTL, EF, EG, EH, EZ0, ZL, U)
            if (kind == 2 or kind == 3) and cratio > 0 and k % cratio == 0:  # held until the next one
                _coordinator_lanes(nl, kind, ca_args, k // cratio, n, XE, XQ, XQDD, MQ, U, COORD, SS, XI, RHO, EPSL)
            _control_lanes(nl, kind, ca_args, k, n, XE, UC, FL, SS, XI, RHO, EPSL, COORD)
            if has_bump:  # the bumpless start's offset (the single run's statement)
                for i in range(n):
                    uc_ = _row(UC, i)
                    u0_ = _row(U0L, i)
                    for l in range(nl):
                        uc_[l] = uc_[l] + u0_[l] if BUMPL[l] != 0.0 else uc_[l]
            _apply_lanes(nl, n, has_delay, has_vlim, UC, DELAY, UPEND, VLIM, V, U, SATF)
            _accumulate_lanes(nl, kind, has_vlim, ACC, LASTF, LASTU, k, n, ET, U, FL, SATF, X, mot)
            # the single run's divergence tests: flag the lanes in vector form, look closer if any
            for l in range(nl):
                TR[l] = 0.0
            for i in range(n):
                e_ = _row(ET, i)
                v_ = _row(V, i)
                for l in range(nl):
                    TR[l] += 0.0 if abs(e_[l]) <= DERR[l] else 1.0
                for l in range(nl):
                    TR[l] += 0.0 if abs(v_[l]) < np.inf else 1.0
            if _flagged(TR):
                for l in range(LANES):
                    if not live[l] or TR[l] == 0.0:
                        continue
                    s = sidx[l]
                    stop = False
                    for i in range(n):
                        e = ET[i * LANES + l]
                        if not abs(e) <= derrS[s]:
                            record_stop(statusS[s], valueS[s], 2 if np.isfinite(e) else 1, tick, i, e)
                            stop = True
                            break
                    if not stop:
                        bad_u = False
                        for i in range(n):
                            if not np.isfinite(V[i * LANES + l]):
                                bad_u = True
                        if bad_u:
                            for i in range(n):
                                if not np.isfinite(U[i * LANES + l]):
                                    statusS[s, 2] = i
                                    valueS[s, 0] = U[i * LANES + l]
                            statusS[s, 0] = 6
                            statusS[s, 1] = tick
                            stop = True
                    if stop:
                        _retire(l, s, k + 1, n, live, X, U, x0L, u0L, ACC, LASTF, LASTU, ET, accS, statusS)
                        n_live -= 1
            if k == n_samples - 1 or n_live == 0:
                break
        for l in range(LANES):
            BADACC[l] = 0.0
        _rk4(accel, pP, pmot, pQDD, pBAD, mot, X, U, h, k1_ready, K1, K2, K3, K4, XT, QDD, BAD, BADACC, nl, n,
             has_ilim)
        # the single run's post-step tests: flag the lanes in vector form, look closer if any
        for l in range(nl):
            TR[l] = BADACC[l]
        for i in range(n):
            xa, xb, xc = _row(X, 3 * i), _row(X, 3 * i + 1), _row(X, 3 * i + 2)
            for l in range(nl):
                a = xa[l]
                b = xb[l]
                c = xc[l]
                ok = ((abs(a) < np.inf) & (abs(b) < np.inf) & (abs(c) < np.inf) & (abs(b) <= DVEL[l])
                      & (abs(c) <= DCUR[l]))
                TR[l] += 0.0 if ok else 1.0
        if _flagged(TR):
            for l in range(LANES):
                if not live[l] or TR[l] == 0.0:
                    continue
                s = sidx[l]
                stop = False
                if BADACC[l] != 0.0:
                    statusS[s, 0] = 5
                    statusS[s, 1] = tick + 1
                    stop = True
                else:
                    for i in range(n):
                        a = X[3 * i * LANES + l]
                        b = X[(3 * i + 1) * LANES + l]
                        c = X[(3 * i + 2) * LANES + l]
                        if not (np.isfinite(a) and np.isfinite(b) and np.isfinite(c)):
                            record_stop(statusS[s], valueS[s], 1, tick + 1, i, np.nan)
                            stop = True
                            break
                        if abs(b) > dvelS[s]:
                            record_stop(statusS[s], valueS[s], 3, tick + 1, i, b)
                            stop = True
                            break
                        if abs(c) > dcurS[s]:
                            record_stop(statusS[s], valueS[s], 4, tick + 1, i, c)
                            stop = True
                            break
                if stop:
                    _retire(l, s, k + 1, n, live, X, U, x0L, u0L, ACC, LASTF, LASTU, ET, accS, statusS)
                    n_live -= 1
        if n_live == 0:
            break
    for l in range(LANES):  # lanes that reached the end
        if live[l]:
            _retire(l, sidx[l], k + 1, n, live, X, U, x0L, u0L, ACC, LASTF, LASTU, ET, accS, statusS)


@njit(**_JIT)
def _block(b, accel, plant, sensors, limits, schedule, control, out):
    """Run block ``b`` (scenarios ``b * LANES ...``): allocate its lane arrays, run on borrowed views.

    :func:`_block_body` is inlined here at numba-IR level, so LLVM optimises its code once (as a separate
    function it was optimised on its own, then again linked into this one: about 9 s of a 49 s compile);
    :func:`keep_alive` holds the owners of the borrowed views until it has run."""
    n = plant.x0.shape[1] // 3
    n_par = plant.params1.shape[1]
    P = np.zeros(n_par * LANES)
    mot = np.ones(N_MOT * n * LANES)
    m3 = 3 * n * LANES
    mn = n * LANES
    A3 = (np.zeros(m3), np.zeros(m3), np.zeros(m3), np.zeros(m3), np.zeros(m3), np.zeros(m3), np.zeros(m3),
          np.zeros(m3), np.zeros(m3))
    AN = (np.zeros(mn), np.zeros(mn), np.zeros(mn), np.zeros(mn), np.zeros(mn), np.zeros(mn), np.zeros(mn),
          np.zeros(mn), np.zeros(mn), np.zeros(mn), np.zeros(2 * mn), np.zeros(mn), np.zeros(mn), np.zeros(mn),
          np.zeros(mn), np.zeros(mn))  # QUANT (2N rows: the angle's and the current's resolutions)
    AL = (np.zeros(LANES), np.zeros(LANES), np.zeros(LANES), np.zeros(LANES))
    mticks = sensors.measurement_ticks
    nb = mticks // schedule.ratio + 1 if mticks > 0 else 1
    me = sensors.F.shape[2]
    pe = sensors.G.shape[3]
    SENS = (np.zeros(nb * m3), np.zeros(nb * mn), np.zeros(m3), np.zeros(mn), np.zeros(mn), np.zeros(LANES),
            np.zeros(max(me, 1) * mn), np.zeros(LANES), np.zeros((LANES, n, me, me)), np.zeros((LANES, n, me, pe)),
            np.zeros((LANES, n, me)), np.zeros((LANES, n, me)), np.zeros(mn), np.zeros(LANES))
    # P, mot, A3, AN, AL, NOISE, NZ, ACC, BAD, BADACC, DELAY, x0L, u0L, live, sidx, SENS
    work = (P, mot, A3, AN, AL, np.zeros(m3), np.zeros(m3), np.zeros(N_ACC * n * LANES), np.zeros(LANES),
            np.zeros(LANES), np.zeros(LANES), np.zeros((LANES, 3 * n)), np.zeros((LANES, n)),
            np.zeros(LANES, dtype=np.bool_), np.zeros(LANES, dtype=np.int64), SENS)
    _block_body(b * LANES, accel, borrow_tuple(plant), borrow_tuple(sensors), borrow_tuple(limits),
                borrow_tuple(schedule), borrow_tuple(control), borrow_tuple(out), borrow_tuple(work))
    keep_alive((plant, sensors, limits, schedule, control, out, work))  # the owners outlive the inlined body


keyed_all(globals())


def run_blocks(accel_lanes, plant: PlantRecord, sensors: SensorRecord, limits: LimitRecord,
               schedule: ScheduleRecord, control: ControlRecord, accS: np.ndarray, statusS: np.ndarray,
               valueS: np.ndarray, parallel: bool = True) -> None:
    """Run S scenarios of model A in blocks of :data:`LANES` (outputs ``accS``, ``statusS``, ``valueS``).

    Parameters
    ----------
    accel_lanes : numba cfunc
        The plant geometry's ``accel_lanes`` (:attr:`manipctl.dynamics.codegen.DynamicsKernels.accel_lanes`).
    plant, sensors, limits, schedule, control
        The batch's records (:mod:`manipctl.simulation.records`, as
        :func:`manipctl.simulation.batchprep.prepare_batch` stacks them): per scenario the plants' packed
        parameters before / after the payload change and its tick, the motor tables (row MOT_IMAX: the drives'
        current limits), initial states, saturation, sensors, estimators, divergence limits, delays and
        bumpless starts; shared the time grid, the measurement delay, the desired motion and the controller.
        A lane reads only the model-A fields (the geometry is in the packed parameters).
    accS : (S, N_ACC, N), statusS : (S, 4) int64, valueS : (S, 1)
        Outputs, as for S single runs.
    parallel : bool
        Blocks on :func:`manipctl._jit.threads.for_each`'s threads (numba's thread count; ``_block`` runs
        without the GIL) or one after the other: the same compiled ``_block``, so the same bits.

    Raises
    ------
    ConfigError
        If ``control.kind`` is not in :data:`LANE_KINDS`.
    """
    kind = int(control.kind)
    if kind not in LANE_KINDS:
        raise ConfigError(f"lanes: controller kind {kind} has no lane form (only {LANE_KINDS})")
    S = plant.x0.shape[0]
    n_blocks = (S + LANES - 1) // LANES
    none = np.zeros((1, 1))
    out = OutputRecord(False, none, none, accS, statusS, valueS)

    def block(b: int) -> None:
        _block(b, accel_lanes, plant, sensors, limits, schedule, control, out)

    for_each(block, n_blocks, parallel=parallel)
