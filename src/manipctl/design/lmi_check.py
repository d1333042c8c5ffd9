"""Solver-free verification of an LMI certificate (:mod:`manipctl.design.lmi`).

Given the saved certificate (P, the decay rate, the S-procedure multipliers, the assumed hold-error and
coordinator bounds, the gains, the trajectory and the held feed-forward) and the enclosure it was computed
on, :func:`check_lmi_certificate` recomputes, with numpy only:

1. the SDP's boxes from the enclosure (the same deterministic merge; they must equal the saved ones);
2. the desired-trajectory grid, the pairing of boxes and times, the disturbance bounds per box;
3. every invariance LMI (each box, each sector vertex) from these data and the saved multipliers, and
   requires its largest eigenvalue <= -LMI_MARGIN / 2 (scaled units: a margin that floating-point
   eigenvalue errors, about 1e-15 of the matrix norm, cannot close), sum(lambda) <= 1, multipliers >= 0,
   P positive definite (and block-diagonal for a block certificate);
4. the fixed point: the hold-error and coordinator bounds that the ellipsoid implies do not exceed the
   ones the LMIs assumed;
5. the radii, the voltage bound (within the drives' limits) and that the certified ball around the desired
   trajectory lies in the region;
6. for ``sector='layer'`` (a robust law certified inside its boundary layer): that G >= 0, that the layer
   never closes, and that the ellipsoid lies inside every joint's layer |S_i x~| <= min_k r0_i(t_k) / g_i.

With the certified design given, its gains, feed-forward and robust-bound schedule must be the saved ones.

A certificate altered in any number that matters fails one of these.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["check_lmi_certificate", "EIG_MARGIN", "REL_TOL"]

#: Each LMI's largest eigenvalue must be <= -EIG_MARGIN (scaled units); the solver was asked for 2x this.
EIG_MARGIN = 5e-7
#: Relative tolerance of the re-derived numbers against the saved ones (the same floating-point steps).
REL_TOL = 1e-9


def _a(v):
    return np.asarray([np.nan if x is None else x for x in v] if isinstance(v, list) and v and not
                      isinstance(v[0], list) else v, dtype=float)


def check_lmi_certificate(cert: dict, enclosure, design=None) -> tuple[bool, list[str], float]:
    """Re-verify ``cert`` (:meth:`LmiCertificate.to_dict`) on ``enclosure`` without a solver.

    ``design`` (optional, a :class:`~manipctl.design.types.ControllerDesign`) is compared with the gains
    the certificate used.

    Returns
    -------
    (ok, problems, min_margin) : (bool, list of str, float)
        ``min_margin`` is the smallest -lambda_max over the LMIs (scaled units; nan when not reached).
    """
    from manipctl.design import lmi as L
    from manipctl.design.runtime import HIER2, LINEAR, ROBUST
    from manipctl.trajectory import Trajectory

    problems: list[str] = []
    c = L._unjson(dict(cert))
    try:
        n = enclosure.n
        M = 3 * n
        kind = int(c["kind"])
        T = float(c["control_period"])
        omega = float(c["omega"])
        alpha = float(c["decay_rate"])
        P = np.asarray(c["P"], float)
        K = np.asarray(c["K_full"], float)
        S_rows = np.asarray(c["S_rows"], float)
        gain = np.asarray(c["sector_gain"], float)
        thetas = np.asarray(c["theta_vertices"], float)
        delta_hat = np.asarray(c["delta_hat"], float)
        v_hat = np.asarray(c["v_hat"], float)
        mu = np.asarray(c["mu"], float)
        lam = np.asarray(c["lam"], float)
        uff_k = np.asarray(c["uff_k"], float)
        Gx, Bu = np.asarray(c["coord_Gx"], float), np.asarray(c["coord_Bu"], float)
        coord_const = np.asarray(c["coord_const"], float)
        vl = np.asarray(c["voltage_limit"], float)
        traj = Trajectory.from_dict(c["trajectory"])
        dt = float(c["grid_dt"])
        max_boxes = int(c.get("max_lmi_boxes", 16))
        hold = str(c.get("hold", "small-gain"))
        R = None if c.get("R") is None else np.asarray(c["R"], float)
        sector = str(c.get("sector", "cube"))
        r0_k = None if c.get("r0_k") is None else np.asarray(c["r0_k"], float)
        rho_G = None if c.get("rho_gain") is None else np.asarray(c["rho_gain"], float)
    except (KeyError, TypeError, ValueError) as exc:
        return False, [f"certificate: missing or malformed field ({exc})"], math.nan
    if not (math.isfinite(alpha) and alpha > 0) or not np.all(np.isfinite(P)):
        return False, ["no certificate: no decay rate or no finite P"], math.nan
    if P.shape != (M, M):
        return False, [f"P: shape {P.shape}, expected {(M, M)}"], math.nan
    if design is not None:
        for name, have in (("K_full", K), ("S_rows", S_rows)):
            want = getattr(design, name, None)
            want = None if want is None else np.asarray(want, float)
            if want is None or want.shape != have.shape or not np.array_equal(want, have):
                problems.append(f"{name}: the certificate's gains are not the design's")
        lg = getattr(design, "layer_gain", None)
        if kind in (ROBUST, HIER2) and (lg is None or not np.array_equal(np.asarray(lg, float), gain)):
            problems.append("sector_gain: not the design's layer gain")
    functional = hold == "functional" and T > 0
    if hold not in ("none", "small-gain", "functional") or (T > 0 and hold == "none"):
        problems.append(f"hold: {hold!r} does not say how the control period {T} s is covered")
    if functional and (R is None or R.shape != (M, M) or not np.all(np.isfinite(R))):
        return False, problems + ["R: the functional's weight is missing or malformed"], math.nan
    if functional and alpha * T >= 1.0:
        problems.append(f"decay_rate: alpha T = {alpha * T:.3g} >= 1 (the functional needs alpha T < 1)")
    # 0. structure and sector vertices
    if c.get("structure") == "block":
        mask = np.kron(np.eye(n), np.ones((3, 3)))
        if np.any(P * (1 - mask) != 0):
            problems.append("P: not block-diagonal, but the certificate claims a block structure")
        if functional and np.any(R * (1 - mask) != 0):
            problems.append("R: not block-diagonal, but the certificate claims a block structure")
    if functional and np.any(np.abs(R - R.T) > 0):
        problems.append("R: not symmetric")
    if np.any(np.abs(P - P.T) > 0):
        problems.append("P: not symmetric")
    robust = kind in (ROBUST, HIER2)
    if sector not in L.SECTOR_FORMS or (sector == "layer" and not robust):
        problems.append(f"sector: {sector!r} is not a sector form of this law")
        sector = "cube"
    want_thetas = L.theta_vertices(n, robust, sector)
    if thetas.shape != want_thetas.shape or not np.array_equal(thetas, want_thetas):
        problems.append("theta_vertices: not every vertex of the sector cube" if sector == "cube" else
                        "theta_vertices: not the single vertex theta = 1 of sector 'layer'")
    if kind in (ROBUST, HIER2) and not np.all(gain > 0):
        problems.append("sector_gain: the robust term's gain must be positive (sampling-aware layer)")
    if kind not in (LINEAR, ROBUST, HIER2):
        problems.append(f"controller kind {kind}: not covered by this certificate")
    if np.any(delta_hat < 0) or np.any(v_hat < 0):
        problems.append("delta_hat / v_hat: negative bounds")
    if T < 0:
        problems.append("control_period: negative")
    # 1. the boxes
    from manipctl.design.common import sup_times

    tk = np.arange(0.0, float(sup_times(traj)[-1]) + 0.5 * dt, dt)
    if uff_k.shape != (len(tk), n):
        return False, problems + [f"uff_k: shape {uff_k.shape}, expected {(len(tk), n)}"], math.nan
    if design is not None:
        sched = design.schedules(tk, traj)
        if not np.allclose(np.asarray(sched["uff"], float), uff_k, rtol=1e-12, atol=0.0):
            problems.append("uff_k: not the design's feed-forward")
    if sector == "layer":
        if r0_k is None or r0_k.shape != (len(tk), n) or not np.all(np.isfinite(r0_k)):
            return False, problems + ["r0_k: the robust bound's schedule is missing or malformed"], math.nan
        if rho_G is None or rho_G.shape != (n, n) or not np.all(rho_G >= 0):
            problems.append("rho_gain: missing, malformed or negative (sector 'layer' needs rho >= r0)")
        if design is not None:
            if not np.allclose(np.asarray(sched["r0"], float), r0_k, rtol=1e-12, atol=0.0):
                problems.append("r0_k: not the design's robust-bound schedule")
            if rho_G is not None and not np.array_equal(np.asarray(design.G, float), rho_G):
                problems.append("rho_gain: not the design's G")
        if not np.all(L.layer_floor(r0_k, gain) >= L._LAYER_TINY):
            problems.append("r0_k: the boundary layer closes (the robust term is not -g s near zero error)")
    grid = L.trajectory_grid(traj, tk, uff_k, dt)
    boxes, margins, w_prime = L.lmi_data(enclosure, grid, max_boxes, n)
    saved_boxes = c.get("lmi_boxes") or {}
    for k, v in boxes.items():
        sv = np.asarray(saved_boxes.get(k, []), float)
        if sv.shape != v.shape or not np.array_equal(sv, v):
            problems.append(f"lmi_boxes.{k}: not the boxes the enclosure gives")
            break
    nb = len(boxes["z_lo"])
    if mu.shape[:2] != (nb, len(thetas)) or lam.shape != (nb, len(thetas), n):
        return False, problems + [f"multipliers: shapes {mu.shape}, {lam.shape} do not match {nb} boxes x "
                                  f"{len(thetas)} vertices"], math.nan
    # 2. disturbances
    rows = np.arange(n) * 3 + 2
    Babs = np.maximum(np.abs(boxes["B_lo"]), np.abs(boxes["B_hi"]))[:, rows, :]
    w_hat = w_prime + np.einsum("bij,j->bi", Babs, delta_hat + v_hat)
    s = L.scaling(margins)
    what_s = np.maximum(w_hat * s[rows][None, :] / omega, 1e-9)
    # 3. the LMIs
    Ps = P / (s[:, None] * s[None, :])
    Ps = 0.5 * (Ps + Ps.T)
    min_margin = math.inf
    if np.linalg.eigvalsh(Ps).min() <= 0:
        problems.append("P: not positive definite")
    Rs = None
    if functional:
        Rs = R / (s[:, None] * s[None, :])
        Rs = 0.5 * (Rs + Rs.T)
        if np.linalg.eigvalsh(Rs).min() <= 0:
            problems.append("R: not positive definite")
    Kv = L.gain_vertices(K, S_rows, gain, thetas)
    worst = None
    for b in range(nb):
        A0, B0, RA, RB = L.scaled_box(boxes, b, s, omega, n)
        for v, Kt in enumerate(Kv):
            Ks = Kt / s[None, :]
            rws = (L.sampled_entries if functional else L.uncertain_entries)(RA, RB, Ks, n)[0]
            m = len(rws)
            mub = mu[b, v, :m]
            lb = lam[b, v]
            if np.any(mub < 0) or np.any(lb < 0) or np.any(mu[b, v, m:] != 0):
                problems.append(f"box {b}, vertex {v}: negative or extra multipliers")
            if lb.sum() > 1.0 + 1e-12:
                problems.append(f"box {b}, vertex {v}: sum(lambda) = {lb.sum():.12g} > 1")
            if functional:
                Lm = L.sampled_lmi_matrix(Ps, Rs, A0, B0, RA, RB, Ks, what_s[b], alpha / omega, mub, lb, n, T * omega)
            else:
                Lm = L.lmi_matrix(Ps, A0, B0, RA, RB, Ks, what_s[b], alpha / omega, mub, lb, n)
            top = float(np.linalg.eigvalsh(Lm).max())
            if -top < min_margin:
                min_margin, worst = -top, (b, v)
    if min_margin < EIG_MARGIN:
        b, v = worst
        problems.append(f"invariance LMI of box {b}, sector vertex {v}: largest eigenvalue {-min_margin:.3e} "
                        f"> -{EIG_MARGIN:g}")
    # 4. the fixed point and the radii
    eb = L.ellipsoid_bounds(P, Kv, boxes, w_hat, 0.0 if functional else T, n, np.abs(uff_k).max(axis=0), v_hat)
    if np.any(eb["delta"] > delta_hat * (1 + REL_TOL)):
        j = int(np.argmax(eb["delta"] - delta_hat))
        problems.append(f"hold error: the ellipsoid implies |delta_{j + 1}| <= {eb['delta'][j]:.6g} V, more than "
                        f"the {delta_hat[j]:.6g} V the LMIs assumed")
    if kind == HIER2:
        v_new = coord_const + Gx @ eb["eps"] + Bu @ eb["u_bound"]
        if np.any(v_new > v_hat * (1 + REL_TOL)):
            j = int(np.argmax(v_new - v_hat))
            problems.append(f"coordinator bound: the ellipsoid implies {v_new[j]:.6g} V > assumed {v_hat[j]:.6g} V")
    for name, got, idx in (("eta", eb["eps"][0::3], None), ("eta_velocity", eb["eps"][1::3], None),
                           ("eta_acceleration", eb["eps"][2::3], None), ("u_bound", eb["u_bound"], None)):
        saved = np.asarray(c.get(name), float)
        if saved.shape != got.shape or np.any(~np.isfinite(saved)) or np.any(saved < got * (1 - REL_TOL)):
            problems.append(f"{name}: saved {np.round(saved, 8).tolist()} is smaller than the verified "
                            f"{np.round(got, 8).tolist()}")
    # 5. region and drive limits
    inside, why = L.self_consistency(enclosure, grid, eb["eps"], eb["u_feedback"], n)
    if not inside:
        problems.append(f"the certified ball leaves the region: {why}")
    if np.any(eb["u_bound"] > vl):
        k = int(np.argmax(eb["u_bound"] - vl))
        problems.append(f"u_bound: {eb['u_bound'][k]:.4g} V on joint {k + 1} exceeds the drive's {vl[k]:.4g} V")
    if bool(c.get("region_contains_ball")) and not inside:
        problems.append("region_contains_ball: claimed true, verified false")
    if sector == "layer" and r0_k is not None:
        in_layer, why, _ = L.layer_check(eb["Pinv"], S_rows, L.layer_halfwidth(r0_k, gain))
        if not in_layer:
            problems.append(why)
    return not problems, problems, float(min_margin)
