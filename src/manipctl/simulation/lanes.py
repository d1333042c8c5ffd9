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
the parameter vector ``P`` of the generated dynamics (n_params rows) and the motor table (8 N rows, row
``a * N + i`` = ``mot[a, i]``). This is the layout of the generated ``accel_lanes`` kernel
(:mod:`manipctl.dynamics.codegen`).

Per sample
----------
1. the acceleration sensor for all lanes at once (``accel_lanes`` at ``X``; also RK4's first stage);
2. the single run's sample phase (:func:`manipctl.simulation.engine.closed_loop`: measurement with noise
   and quantisation, the control law, delay, saturation, the metric accumulator) statement by
   statement in lane form, each statement a loop over the lanes, then its divergence tests (flagged in
   vector form; the per-lane details only for a flagged lane);
3. RK4 of all lanes with the voltages held (stages 2-4 vectorised; at ticks between samples all four),
   then the post-step tests (again flagged in vector form).

A lane whose run stops (diverged, or H not positive definite) keeps its status and metrics and is
reset to its initial state so that its arithmetic stays harmless; a block ends when its last sample is
reached or no lane is live. Lanes beyond the end of the batch are padding (copies of the block's first
scenario, never reported). Scenarios are independent lanes: a scenario's result does not depend on
which block or lane it runs in, nor on the number of threads.

Scope: model-A plants with generated kernels (``expanded`` / ``unrolled``) and the laws whose sample
phase exists in lane form -- LINEAR and ROBUST (independent-joint, local and global). Other batches
(hierarchical and centralized laws, model B for structural perturbations, recursive kernels) run one
scenario per thread (:mod:`manipctl.simulation.batch`).

Bits: each lane computes the single run's arithmetic except for the sine (a branch-free kernel in
``accel_lanes``) and LLVM's placement of fused multiply-adds in vector code, so lane results equal
single runs to round-off (``tests/simulation/test_lanes.py``); a scenario's result is the same in any
lane, block, batch and thread count.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from manipctl.dynamics.codegen import LANES
from manipctl.dynamics.jitcache import keyed_all
from manipctl.dynamics.recursive import borrow, borrow_tuple, data_ptr
from manipctl.errors import ConfigError
from manipctl.results.metrics import (A_FINALEQ, A_FINALEQD, A_LASTFLAG, A_LASTU, A_MAXEQ, A_MAXEQD, A_MAXEQDD,
                                      A_MAXU, A_N, A_NEXIT, A_NOUT, A_NSAT, A_SSEQ, A_SSEQD, A_SSEQDD, A_SSU, A_TV,
                                      N_ACC)
from manipctl.simulation.controllers import _TINY
from manipctl.simulation.plant import MOT_KB, MOT_LA, MOT_RA, gauss

__all__ = ["LANES", "LANE_KINDS", "run_blocks"]

#: Controller kinds whose sample phase runs in lane form (manipctl.design.runtime: LINEAR, ROBUST).
LANE_KINDS = (0, 1)

_JIT = {"cache": True, "nogil": True, "fastmath": False, "error_model": "numpy", "boundscheck": False}
_JIT_INLINE = dict(_JIT, inline="always")


@njit(**_JIT_INLINE)
def _mechanical_rates(n, XS, QDD, K):
    """The q and qd rows of the right-hand side of every lane: ``(qd, qdd)`` from ``XS`` and ``QDD``."""
    for i in range(n):
        for l in range(LANES):
            K[3 * i * LANES + l] = XS[(3 * i + 1) * LANES + l]
        for l in range(LANES):
            K[(3 * i + 1) * LANES + l] = QDD[i * LANES + l]


@njit(**_JIT_INLINE)
def _current_rates(n, mot, XS, U, K):
    """Armature rows of the model-A right-hand side of every lane at ``XS`` into ``K``:
    ``(u - R_a i_a - K_b n qd) / L_a`` (the arithmetic of :func:`manipctl.simulation.plant.rk4_step_a`)."""
    for i in range(n):
        r_ra = (MOT_RA * n + i) * LANES
        r_kb = (MOT_KB * n + i) * LANES
        r_la = (MOT_LA * n + i) * LANES
        for l in range(LANES):
            K[(3 * i + 2) * LANES + l] = ((U[i * LANES + l] - mot[r_ra + l] * XS[(3 * i + 2) * LANES + l])
                                          - mot[r_kb + l] * XS[(3 * i + 1) * LANES + l]) / mot[r_la + l]


@njit(**_JIT_INLINE)
def _stage(accel, pP, pmot, pQDD, pBAD, mot, XS, U, K, QDD, BAD, BADACC, n):
    """Model-A right-hand side of every lane at ``XS`` into ``K`` (3N rows); BADACC += BAD."""
    accel(pP, pmot, data_ptr(XS), pQDD, pBAD)
    _mechanical_rates(n, XS, QDD, K)
    _current_rates(n, mot, XS, U, K)
    for l in range(LANES):
        BADACC[l] += BAD[l]


@njit(**_JIT)
def _rk4(accel, pP, pmot, pQDD, pBAD, mot, X, U, h, k1_ready, K1, K2, K3, K4, XT, QDD, BAD, BADACC, n):
    """One RK4 step of every lane (the arithmetic of :func:`manipctl.simulation.plant.rk4_step_a`).

    With ``k1_ready`` the mechanical rows of ``K1`` already hold (qd, qdd) at ``X``. BADACC[l] > 0 after
    the call if H lost positive definiteness at a stage of lane l.
    """
    m = 3 * n * LANES
    hh = 0.5 * h
    if k1_ready:
        _current_rates(n, mot, X, U, K1)
    else:
        _stage(accel, pP, pmot, pQDD, pBAD, mot, X, U, K1, QDD, BAD, BADACC, n)
    for r in range(m):
        XT[r] = X[r] + hh * K1[r]
    _stage(accel, pP, pmot, pQDD, pBAD, mot, XT, U, K2, QDD, BAD, BADACC, n)
    for r in range(m):
        XT[r] = X[r] + hh * K2[r]
    _stage(accel, pP, pmot, pQDD, pBAD, mot, XT, U, K3, QDD, BAD, BADACC, n)
    for r in range(m):
        XT[r] = X[r] + h * K3[r]
    _stage(accel, pP, pmot, pQDD, pBAD, mot, XT, U, K4, QDD, BAD, BADACC, n)
    h6 = h / 6.0
    for r in range(m):
        X[r] = X[r] + h6 * (K1[r] + 2.0 * K2[r] + 2.0 * K3[r] + K4[r])


# ------------------------------------------------------------------------------------------------
# the sample phase in lane form (LINEAR and ROBUST laws): the arithmetic of engine._closed_loop_body,
# controllers.control_law_into and metrics.accumulate, statement by statement, with every statement a
# loop over the lanes. Each loop writes one array (LLVM's vectoriser gives up on loops that would need
# many run-time alias checks). tests/simulation/test_lanes.py checks the bits against single runs.
# ------------------------------------------------------------------------------------------------
@njit(**_JIT)
def _measure_lanes(nl, k, n, X, QDD, xd, NOISE, NZ, has_noise, QUANT, EQ, EQD, EQDD, XM, XE):
    """True errors (EQ, EQD, EQDD: N rows) and the measured state / its error (XM, XE: 3N rows)."""
    for i in range(n):
        xq = xd[k, 0, i]
        xqd = xd[k, 1, i]
        xqdd = xd[k, 2, i]
        rq = 3 * i * LANES
        rqd = (3 * i + 1) * LANES
        rqdd = (3 * i + 2) * LANES
        ri = i * LANES
        for l in range(nl):
            EQ[ri + l] = X[rq + l] - xq
        for l in range(nl):
            EQD[ri + l] = X[rqd + l] - xqd
        for l in range(nl):
            EQDD[ri + l] = QDD[ri + l] - xqdd
        if has_noise:
            for c in range(3):
                rn = (c * n + i) * LANES
                rs = rq if c == 0 else (rqd if c == 1 else -1)
                ro = (3 * i + c) * LANES
                if c < 2:
                    for l in range(nl):
                        XM[ro + l] = X[rs + l] + NZ[rn + l] if NOISE[rn + l] > 0.0 else X[rs + l]
                else:
                    for l in range(nl):
                        XM[ro + l] = QDD[ri + l] + NZ[rn + l] if NOISE[rn + l] > 0.0 else QDD[ri + l]
        else:
            for l in range(nl):
                XM[rq + l] = X[rq + l]
            for l in range(nl):
                XM[rqd + l] = X[rqd + l]
            for l in range(nl):
                XM[rqdd + l] = QDD[ri + l]
        for l in range(nl):
            v = XM[rq + l]
            res = QUANT[ri + l]
            XM[rq + l] = res * math.floor(v / res + 0.5) if res > 0.0 else v
        for l in range(nl):
            XE[rq + l] = XM[rq + l] - xq
        for l in range(nl):
            XE[rqd + l] = XM[rqd + l] - xqd
        for l in range(nl):
            XE[rqdd + l] = XM[rqdd + l] - xqdd


@njit(**_JIT)
def _control_lanes(nl, kind, K, S_rows, sigma, G, r0, uff, eps, layer_gain, variant, k, n, XE, UC, FL, SS, XI, RHO, MU, EPSL):
    """LINEAR / ROBUST laws of :func:`manipctl.simulation.controllers.control_law_into` for every lane:
    UC (the command) and FL (outside-layer flags), N rows each; SS, XI, RHO, MU, EPSL scratch (N rows)."""
    k = min(k, r0.shape[0] - 1)
    for i in range(n):
        ri = i * LANES
        u0 = uff[k, i]
        for l in range(nl):
            UC[ri + l] = u0
        for m in range(3 * n):
            kim = K[i, m]
            for l in range(nl):
                UC[ri + l] = UC[ri + l] - kim * XE[m * LANES + l]
        for l in range(nl):
            FL[ri + l] = 0.0
    if kind == 0:
        return
    for i in range(n):
        ri = i * LANES
        for l in range(nl):
            SS[ri + l] = 0.0
        for m in range(3 * n):
            sim = S_rows[i, m]
            for l in range(nl):
                SS[ri + l] = SS[ri + l] + sim * XE[m * LANES + l]
        s0 = sigma[i, 0]
        s1 = sigma[i, 1]
        s2 = sigma[i, 2]
        for l in range(nl):
            v0 = s0 * XE[3 * i * LANES + l]
            v1 = s1 * XE[(3 * i + 1) * LANES + l]
            v2 = s2 * XE[(3 * i + 2) * LANES + l]
            acc = 0.0
            acc += v0 * v0
            acc += v1 * v1
            acc += v2 * v2
            XI[ri + l] = np.sqrt(acc)
    for i in range(n):
        ri = i * LANES
        rr = r0[k, i]
        for l in range(nl):
            RHO[ri + l] = rr
        for j in range(n):
            gij = G[i, j]
            for l in range(nl):
                RHO[ri + l] = RHO[ri + l] + gij * XI[j * LANES + l]
        e0 = eps[i]
        gain = layer_gain[i]
        if gain > 0.0:  # sampling-aware layer: eps from rho
            for l in range(nl):
                rho = RHO[ri + l]
                e = (rho * rho if variant == 0 else rho) / gain
                EPSL[ri + l] = _TINY if e < _TINY else e
        else:
            for l in range(nl):
                EPSL[ri + l] = e0
        for l in range(nl):  # _sat_term with selects: mu, the flag, phi
            rho = RHO[ri + l]
            s = SS[ri + l]
            MU[ri + l] = rho * s if variant == 0 else s
        for l in range(nl):
            FL[ri + l] = 1.0 if (RHO[ri + l] > 0.0) & (abs(MU[ri + l]) > EPSL[ri + l]) else 0.0
        for l in range(nl):
            rho = RHO[ri + l]
            mu = MU[ri + l]
            e = EPSL[ri + l]
            out = -rho if mu > 0.0 else rho
            ins = -rho * mu / e
            phi = out if abs(mu) > e else ins
            UC[ri + l] = UC[ri + l] + (phi if rho > 0.0 else 0.0)


@njit(**_JIT)
def _apply_lanes(nl, n, UC, DELAY, UPEND, VLIM, V, U, SATF, UPREV):
    """Delay and saturation (as engine._closed_loop_body): V the voltage before clipping, U the applied one."""
    for i in range(n):
        ri = i * LANES
        for l in range(nl):
            V[ri + l] = UPEND[ri + l] if DELAY[l] != 0.0 else UC[ri + l]
        for l in range(nl):
            UPEND[ri + l] = UC[ri + l] if DELAY[l] != 0.0 else UPEND[ri + l]
        for l in range(nl):
            v = V[ri + l]
            lim = VLIM[ri + l]
            U[ri + l] = lim if v > lim else (-lim if v < -lim else v)
        for l in range(nl):
            v = V[ri + l]
            lim = VLIM[ri + l]
            SATF[ri + l] = 1.0 if (v > lim) | (v < -lim) else 0.0
        for l in range(nl):
            UPREV[ri + l] = U[ri + l]


@njit(**_JIT_INLINE)
def _max_and_squares(nl, ACC, rmax, rss, Y, ri):
    """ACC rows ``rmax`` / ``rss``: running max of |y| and sum of y^2 (as metrics.accumulate), y = Y[ri + l]."""
    for l in range(nl):
        v = abs(Y[ri + l])
        ACC[rmax + l] = v if v > ACC[rmax + l] else ACC[rmax + l]
    for l in range(nl):
        ACC[rss + l] += Y[ri + l] * Y[ri + l]


@njit(**_JIT)
def _accumulate_lanes(nl, ACC, LASTF, LASTU, k, n, EQ, EQD, EQDD, U, FL, SATF):
    """:func:`manipctl.results.metrics.accumulate` for every lane; ACC row ``a * N + i`` = acc[a, i], except
    the last flag and the last voltage, kept in LASTF / LASTU (N rows; one array per loop operand lets
    the loops vectorise)."""
    for i in range(n):
        ri = i * LANES

        _max_and_squares(nl, ACC, (A_MAXEQ * n + i) * LANES, (A_SSEQ * n + i) * LANES, EQ, ri)
        _max_and_squares(nl, ACC, (A_MAXEQD * n + i) * LANES, (A_SSEQD * n + i) * LANES, EQD, ri)
        _max_and_squares(nl, ACC, (A_MAXEQDD * n + i) * LANES, (A_SSEQDD * n + i) * LANES, EQDD, ri)
        _max_and_squares(nl, ACC, (A_MAXU * n + i) * LANES, (A_SSU * n + i) * LANES, U, ri)
        r = (A_NSAT * n + i) * LANES
        for l in range(nl):
            ACC[r + l] = ACC[r + l] + 1.0 if SATF[ri + l] != 0.0 else ACC[r + l]
        r = (A_NOUT * n + i) * LANES
        for l in range(nl):
            ACC[r + l] = ACC[r + l] + 1.0 if FL[ri + l] != 0.0 else ACC[r + l]
        r = (A_NEXIT * n + i) * LANES
        for l in range(nl):
            ex = (FL[ri + l] != 0.0) & ((k == 0) | (LASTF[ri + l] == 0.0))
            ACC[r + l] = ACC[r + l] + 1.0 if ex else ACC[r + l]
        if k > 0:
            r = (A_TV * n + i) * LANES
            for l in range(nl):
                ACC[r + l] += abs(U[ri + l] - LASTU[ri + l])
        for l in range(nl):
            LASTF[ri + l] = FL[ri + l]
        for l in range(nl):
            LASTU[ri + l] = U[ri + l]
        r = (A_FINALEQ * n + i) * LANES
        for l in range(nl):
            ACC[r + l] = EQ[ri + l]
        r = (A_FINALEQD * n + i) * LANES
        for l in range(nl):
            ACC[r + l] = EQD[ri + l]
        r = (A_N * n + i) * LANES
        for l in range(nl):
            ACC[r + l] += 1.0


@njit(**_JIT_INLINE)
def _stop_lane(l, live, X, U, x0L, u0L, n):
    """Retire lane l: its result is final; reset its plant to the initial state (harmless arithmetic)."""
    live[l] = False
    for r in range(3 * n):
        X[r * LANES + l] = x0L[l, r]
    for i in range(n):
        U[i * LANES + l] = u0L[l, i]


@njit(**_JIT_INLINE)
def _retire(l, s, nvalid, n, live, X, U, x0L, u0L, ACC, LASTF, LASTU, accS, statusS):
    """Lane l's run is over after ``nvalid`` samples: copy its accumulator and sample count out, reset
    its plant."""
    for a in range(N_ACC):
        for i in range(n):
            accS[s, a, i] = ACC[(a * n + i) * LANES + l]
    for i in range(n):
        accS[s, A_LASTFLAG, i] = LASTF[i * LANES + l]
        accS[s, A_LASTU, i] = LASTU[i * LANES + l]
    statusS[s, 3] = nvalid
    _stop_lane(l, live, X, U, x0L, u0L, n)


@njit(**_JIT)
def _block_body(first, S, accel, PS1, PS2, changeS, motS, x0S, h, ratio, n_samples, cratio, vlimS, noiseS,
                quantS, delayS, seedS, derrS, dvelS, dcurS, xd, kind, ca_args, accS, statusS, valueS,
                P, mot, A3, AN, AL, NOISE, NZ, ACC, BAD, BADACC, DELAY, x0L, u0L, live, sidx):
    n = x0S.shape[1] // 3
    n_par = PS1.shape[1]
    # separate allocations (rows of one 2D array would look like possible overlaps to LLVM)
    X, K1, K2, K3, K4, XT, XM, XE = A3
    U, QDD, EQ, EQD, EQDD, UC, FL, SS, XI, RHO, UPEND, UPREV, V, SATF, QUANT, VLIM, MU, EPSL, LASTF, LASTU = AN
    TR, DERR, DVEL, DCUR = AL
    # the lane loops of the sample phase take their trip count from an array's shape: a constant
    # LANES would let LLVM unroll them fully, and the unrolled code is not vectorised (it cannot prove
    # that the lane arrays do not overlap); a run-time count keeps them loops, vectorised with a
    # run-time overlap check
    nl = live.shape[0]
    (K, S_rows, sigma, G, r0, uff, eps, layer_gain, variant, Gc, r0c, Gx, Bu, eps_c, coord_mode,
     layer_gain_c) = ca_args
    # ---- fill the lanes (padding lanes copy the block's first scenario and are never live)
    has_noise = False
    for l in range(LANES):
        s = first + l
        live[l] = s < S
        src = s if s < S else first
        sidx[l] = src
        for r in range(n_par):
            P[r * LANES + l] = PS1[src, r]
        for a in range(8):
            for i in range(n):
                mot[(a * n + i) * LANES + l] = motS[src, a, i]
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
            UPREV[i * LANES + l] = u0
            QUANT[i * LANES + l] = quantS[src, i]
            VLIM[i * LANES + l] = vlimS[src, i]
            for c in range(3):
                NOISE[(c * n + i) * LANES + l] = noiseS[src, c, i]
                NZ[(c * n + i) * LANES + l] = 0.0
                if noiseS[src, c, i] > 0.0 and s < S:
                    has_noise = True
        for r in range(N_ACC * n):
            ACC[r * LANES + l] = 0.0
        if s < S:
            for r in range(4):
                statusS[s, r] = 0
            valueS[s, 0] = 0.0
    pP = data_ptr(P)
    pmot = data_ptr(mot)
    pQDD = data_ptr(QDD)
    pBAD = data_ptr(BAD)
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
        k1_ready = False
        if tick % ratio == 0:
            k = tick // ratio
            accel(pP, pmot, data_ptr(X), pQDD, pBAD)
            _mechanical_rates(n, X, QDD, K1)
            k1_ready = True
            tot = 0.0
            for l in range(LANES):
                tot += BAD[l]
            if tot != 0.0:  # the acceleration sensor's H must be positive definite
                for l in range(LANES):
                    if live[l] and BAD[l] != 0.0:
                        s = sidx[l]
                        statusS[s, 0] = 5
                        statusS[s, 1] = tick
                        _retire(l, s, k, n, live, X, U, x0L, u0L, ACC, LASTF, LASTU, accS, statusS)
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
            _measure_lanes(nl, k, n, X, QDD, xd, NOISE, NZ, has_noise, QUANT, EQ, EQD, EQDD, XM, XE)
            _control_lanes(nl, kind, K, S_rows, sigma, G, r0, uff, eps, layer_gain, variant, k, n, XE, UC, FL, SS,
                           XI, RHO, MU, EPSL)
            _apply_lanes(nl, n, UC, DELAY, UPEND, VLIM, V, U, SATF, UPREV)
            _accumulate_lanes(nl, ACC, LASTF, LASTU, k, n, EQ, EQD, EQDD, U, FL, SATF)
            # the single run's divergence tests: flag the lanes in vector form, look closer if any
            for l in range(nl):
                TR[l] = 0.0
            for i in range(n):
                for l in range(nl):
                    TR[l] += 0.0 if abs(EQ[i * LANES + l]) <= DERR[l] else 1.0
                for l in range(nl):
                    TR[l] += 0.0 if abs(V[i * LANES + l]) < np.inf else 1.0
            tot = 0.0
            for l in range(LANES):
                tot += TR[l]
            if tot != 0.0:
                for l in range(LANES):
                    if not live[l] or TR[l] == 0.0:
                        continue
                    s = sidx[l]
                    stop = False
                    for i in range(n):
                        e = EQ[i * LANES + l]
                        if not abs(e) <= derrS[s]:
                            statusS[s, 0] = 2 if np.isfinite(e) else 1
                            statusS[s, 1] = tick
                            statusS[s, 2] = i
                            valueS[s, 0] = e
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
                        _retire(l, s, k + 1, n, live, X, U, x0L, u0L, ACC, LASTF, LASTU, accS, statusS)
                        n_live -= 1
            if k == n_samples - 1 or n_live == 0:
                break
        for l in range(LANES):
            BADACC[l] = 0.0
        _rk4(accel, pP, pmot, pQDD, pBAD, mot, X, U, h, k1_ready, K1, K2, K3, K4, XT, QDD, BAD, BADACC, n)
        # the single run's post-step tests: flag the lanes in vector form, look closer if any
        for l in range(nl):
            TR[l] = BADACC[l]
        for i in range(n):
            for l in range(nl):
                a = X[3 * i * LANES + l]
                b = X[(3 * i + 1) * LANES + l]
                c = X[(3 * i + 2) * LANES + l]
                ok = ((abs(a) < np.inf) & (abs(b) < np.inf) & (abs(c) < np.inf) & (abs(b) <= DVEL[l])
                      & (abs(c) <= DCUR[l]))
                TR[l] += 0.0 if ok else 1.0
        tot = 0.0
        for l in range(LANES):
            tot += TR[l]
        if tot != 0.0:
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
                            statusS[s, 0] = 1
                            statusS[s, 1] = tick + 1
                            statusS[s, 2] = i
                            valueS[s, 0] = np.nan
                            stop = True
                            break
                        if abs(b) > dvelS[s]:
                            statusS[s, 0] = 3
                            statusS[s, 1] = tick + 1
                            statusS[s, 2] = i
                            valueS[s, 0] = b
                            stop = True
                            break
                        if abs(c) > dcurS[s]:
                            statusS[s, 0] = 4
                            statusS[s, 1] = tick + 1
                            statusS[s, 2] = i
                            valueS[s, 0] = c
                            stop = True
                            break
                if stop:
                    _retire(l, s, k + 1, n, live, X, U, x0L, u0L, ACC, LASTF, LASTU, accS, statusS)
                    n_live -= 1
        if n_live == 0:
            break
    for l in range(LANES):  # lanes that reached the end
        if live[l]:
            _retire(l, sidx[l], k + 1, n, live, X, U, x0L, u0L, ACC, LASTF, LASTU, accS, statusS)


@njit(**_JIT)
def _block(b, S, accel, PS1, PS2, changeS, motS, x0S, h, ratio, n_samples, cratio, vlimS, noiseS, quantS, delayS,
           seedS, derrS, dvelS, dcurS, xd, kind, ca_args, accS, statusS, valueS):
    """Run block ``b`` (scenarios ``b * LANES ...``): allocate its lane arrays, run on borrowed views."""
    n = x0S.shape[1] // 3
    n_par = PS1.shape[1]
    P = np.zeros(n_par * LANES)
    mot = np.ones(8 * n * LANES)
    m3 = 3 * n * LANES
    mn = n * LANES
    A3 = (np.zeros(m3), np.zeros(m3), np.zeros(m3), np.zeros(m3), np.zeros(m3), np.zeros(m3), np.zeros(m3),
          np.zeros(m3))
    AN = (np.zeros(mn), np.zeros(mn), np.zeros(mn), np.zeros(mn), np.zeros(mn), np.zeros(mn), np.zeros(mn),
          np.zeros(mn), np.zeros(mn), np.zeros(mn), np.zeros(mn), np.zeros(mn), np.zeros(mn), np.zeros(mn),
          np.zeros(mn), np.zeros(mn), np.zeros(mn), np.zeros(mn), np.zeros(mn), np.zeros(mn))
    AL = (np.zeros(LANES), np.zeros(LANES), np.zeros(LANES), np.zeros(LANES))
    NOISE = np.zeros(m3)
    NZ = np.zeros(m3)
    ACC = np.zeros(N_ACC * n * LANES)
    BAD = np.zeros(LANES)
    BADACC = np.zeros(LANES)
    DELAY = np.zeros(LANES)
    x0L = np.zeros((LANES, 3 * n))
    u0L = np.zeros((LANES, n))
    live = np.zeros(LANES, dtype=np.bool_)
    sidx = np.zeros(LANES, dtype=np.int64)
    _block_body(b * LANES, S, accel, borrow(PS1), borrow(PS2), borrow(changeS), borrow(motS), borrow(x0S), h, ratio,
                n_samples, cratio, borrow(vlimS), borrow(noiseS), borrow(quantS), borrow(delayS), borrow(seedS),
                borrow(derrS), borrow(dvelS), borrow(dcurS), borrow(xd), kind, borrow_tuple(ca_args), borrow(accS),
                borrow(statusS), borrow(valueS), borrow(P), borrow(mot), borrow_tuple(A3), borrow_tuple(AN), borrow_tuple(AL),
                borrow(NOISE), borrow(NZ), borrow(ACC), borrow(BAD), borrow(BADACC), borrow(DELAY), borrow(x0L), borrow(u0L),
                borrow(live), borrow(sidx))


@njit(parallel=True, **_JIT)
def _blocks_parallel(n_blocks, S, accel, PS1, PS2, changeS, motS, x0S, h, ratio, n_samples, cratio, vlimS, noiseS,
                     quantS, delayS, seedS, derrS, dvelS, dcurS, xd, kind, ca_args, accS, statusS, valueS):
    for b in prange(n_blocks):
        _block(b, S, accel, PS1, PS2, changeS, motS, x0S, h, ratio, n_samples, cratio, vlimS, noiseS, quantS,
               delayS, seedS, derrS, dvelS, dcurS, xd, kind, ca_args, accS, statusS, valueS)


@njit(**_JIT)
def _blocks_serial(n_blocks, S, accel, PS1, PS2, changeS, motS, x0S, h, ratio, n_samples, cratio, vlimS, noiseS,
                   quantS, delayS, seedS, derrS, dvelS, dcurS, xd, kind, ca_args, accS, statusS, valueS):
    for b in range(n_blocks):
        _block(b, S, accel, PS1, PS2, changeS, motS, x0S, h, ratio, n_samples, cratio, vlimS, noiseS, quantS,
               delayS, seedS, derrS, dvelS, dcurS, xd, kind, ca_args, accS, statusS, valueS)


keyed_all(globals())


def run_blocks(accel_lanes, PS1: np.ndarray, PS2: np.ndarray, changeS: np.ndarray, motS: np.ndarray,
               x0S: np.ndarray, h: float, ratio: int, n_samples: int, cratio: int, vlimS: np.ndarray,
               noiseS: np.ndarray, quantS: np.ndarray, delayS: np.ndarray, seedS: np.ndarray, derrS: np.ndarray,
               dvelS: np.ndarray, dcurS: np.ndarray, xd: np.ndarray, kind: int, ca_args: tuple,
               accS: np.ndarray, statusS: np.ndarray, valueS: np.ndarray, parallel: bool = True) -> None:
    """Run S scenarios of model A in blocks of :data:`LANES` (outputs ``accS``, ``statusS``, ``valueS``).

    Parameters
    ----------
    accel_lanes : numba cfunc
        The plant geometry's ``accel_lanes`` (:attr:`manipctl.dynamics.codegen.DynamicsKernels.accel_lanes`).
    PS1, PS2 : (S, n_params)
        Parameter vectors of the plants before / after the payload change at tick ``changeS`` (S,) (-1: never).
    motS : (S, 8, N)
        Motor tables. ``x0S`` (S, 3N) initial model-A states.
    h, ratio, n_samples, cratio
        The shared time grid (as :func:`manipctl.simulation.engine.closed_loop`).
    vlimS (S, N), noiseS (S, 3, N), quantS (S, N), delayS (S,) bool, seedS (S,) int64, derrS, dvelS, dcurS (S,)
        Per-scenario saturation, sensors and divergence limits.
    xd : (n_samples, 4, N)
        Desired trajectory at the control samples; ``kind``, ``ca_args`` the shared controller.
    accS : (S, N_ACC, N), statusS : (S, 4) int64, valueS : (S, 1)
        Outputs, as for S single runs.

    Raises
    ------
    ConfigError
        If ``kind`` is not in :data:`LANE_KINDS`.
    parallel : bool
        Blocks over numba's threads (``prange``) or one after the other; the results are identical.
    """
    if int(kind) not in LANE_KINDS:
        raise ConfigError(f"lanes: controller kind {kind} has no lane form (only {LANE_KINDS}: linear, robust)")
    S = PS1.shape[0]
    n_blocks = (S + LANES - 1) // LANES
    kernel = _blocks_parallel if parallel else _blocks_serial
    kernel(n_blocks, S, accel_lanes, PS1, PS2, changeS, motS, x0S, h, ratio, n_samples, cratio, vlimS, noiseS, quantS,
           delayS, seedS, derrS, dvelS, dcurS, xd, kind, ca_args, accS, statusS, valueS)
