"""Proven enclosures of the tube form's error dynamics (``--lmi-form tube --bounds-method interval``).

:func:`interval_tube_enclosure` returns the :class:`~manipctl.design.tube.TubeEnclosure` of
:mod:`manipctl.design.tube` with ``method="interval"`` and ``rigorous=True``: every interval is computed in
python-flint ``arb`` ball arithmetic (outward rounding) and contains the exact value, for the exact
real-number model whose data are the robot file's floats and the desired trajectory whose data are its
floats. With the law ``u = uff_k + u_fb`` held on ``[t_k, t_k + T)``, the error dynamics split exactly as

    x~' = [f(x, uff_k) - f(x_d, uff_k)] + [f(x, u) - f(x, uff_k)] + [f(x_d, uff_k) - x_d']
        =  J(xi, uff_k) x~              +  B(x) u_fb               +  w(t, m)

(the sampled form of :mod:`manipctl.design.tube` takes ``B`` at ``x_d`` and ``J`` at ``u`` instead; here
the feedback voltage never enters ``J``, whose angle columns it would widen through ``dB/dq u_fb``, so the
enclosure assumes no feedback-voltage range: ``u_feedback`` is empty). Over each time segment of the move:

* **J** (the jerk rows of the state matrix): :meth:`~manipctl.decomposition.jerk_interval.JerkInterval.
  jacobian_centred` encloses ``df/dx`` (centred form, second derivatives over the box) over the segment's box,
  the hull of ``x_d(t)`` over the segment (each control period enclosed by
  :mod:`manipctl.decomposition.trajectory_interval`) plus and minus the tube's half-widths, the inputs in the
  hull of the segment's ``uff_k``, and the payload range (split into ``payload_splits`` pieces, and each angle
  on which the mass matrix depends halved: the hull of the sub-boxes). The mean-value point ``xi`` of each
  jerk row lies on the segment from ``x_d(t)`` to ``x(t)``, inside this box while the error stays in the tube.
* **B(x, m)**: the same evaluator over the segment's tube box.
* **w(t, m) = f(x_d(t), uff_k, m) - qddd_d(t)** on each control period ``[t_k, t_k + T)`` (cut at the
  trajectory's knots, where the jerk jumps): at the period's start ``a`` in the second-order form in the
  payload about the range's middle ``m0`` (:meth:`~manipctl.decomposition.jerk_interval.JerkInterval.
  f_over_payload`), minus ``qddd_d(a)``; over the rest of the period ``|w(t)| <= |w(a)| + (t - a) sup |w'|`` with
  ``w' = J(x_d, uff_k) x_d' - qdddd_d`` enclosed over runs of ``w_group`` periods (``J`` over their desired
  states only, ``x_d'`` and ``qdddd_d`` over the run). The
  cancellation between the feed-forward and the dynamics is kept exactly where it happens, at each sample.

Coverage in time: the control periods from ``t = 0`` to the last sample of the design's time grid plus one
period. The last segment lies in the hold after the move, where ``x_d`` and ``uff_k`` are constant; when
every ``uff_k`` of that segment is the same value, its bounds hold for every later time too, and
``stats["covers_all_time"]`` says so.

Not covered (stated in docs/certificates.md §8): the float rounding of the controller's own evaluation of
``x_d(t_k)`` (about 1e-16 relative, a measurement error of the order of the float's resolution).
"""

from __future__ import annotations

import numpy as np

from manipctl.decomposition.region import OperatingRegion

__all__ = ["interval_tube_enclosure"]


def _down(x):
    return np.nextafter(np.asarray(x, float), -np.inf)


def _up(x):
    return np.nextafter(np.asarray(x, float), np.inf)


def _split(lo: np.ndarray, hi: np.ndarray, dims) -> list[tuple[np.ndarray, np.ndarray]]:
    """The box halved along each of ``dims`` (2^len(dims) sub-boxes)."""
    boxes = [(lo, hi)]
    for d in dims:
        nxt = []
        for a, b in boxes:
            mid = 0.5 * (a[d] + b[d])
            a2, b1 = a.copy(), b.copy()
            b1[d] = mid
            a2[d] = mid
            nxt += [(a, b1), (a2, b)]
        boxes = nxt
    return boxes


def interval_tube_enclosure(model, design, trajectory, region: OperatingRegion, margins, *, control_period: float,
                            segments: int = 16, payload_splits: int = 4, angle_splits: bool = True,
                            w_group: int = 10, kernel=None):
    """The proven tube enclosure (module docstring); the arguments are those of
    :func:`manipctl.design.tube.tube_enclosure` but ``u_feedback`` (not assumed here).

    Parameters
    ----------
    segments : int
        Time segments of the move (one box, one set of LMIs each).
    payload_splits : int
        Pieces of the payload range whose enclosures of ``J`` and ``B`` are joined (tighter than one piece:
        the payload enters ``H^-1`` and ``N`` together).
    angle_splits : bool
        Also halve each angle on which the mass matrix depends (the hull of the sub-boxes' Jacobians).
    w_group : int
        Control periods per enclosure of ``w'`` (its ``J`` is taken over their desired states only).
    kernel : IntervalKernel, optional
        A prebuilt :func:`~manipctl.decomposition.interval.interval_kernel` of ``model``.
    """
    import time

    from manipctl.decomposition import trajectory_interval as ti
    from manipctl.decomposition.interval import _lo_hi, interval_kernel
    from manipctl.decomposition.jerk_interval import jerk_interval
    from manipctl.design.common import sup_times
    from manipctl.design.tube import TubeEnclosure, _ro, state_matrices

    t_start = time.perf_counter()
    n = model.n
    M = 3 * n
    mq, mv, ma = (float(v) for v in margins)
    marg = np.tile([mq, mv, ma], n)
    marg_k = np.concatenate([np.full(n, mq), np.full(n, mv), np.full(n, ma)])  # kernel layout
    T = float(control_period)
    if not T > 0:
        raise ValueError("interval tube enclosure: needs the control period T > 0")
    t_end = float(sup_times(trajectory)[-1])
    tk = np.arange(0.0, t_end + 0.5 * T, T)
    uff_k = np.asarray(design.schedules(tk, trajectory)["uff"], float)
    JI = jerk_interval(interval_kernel(model) if kernel is None else kernel)
    plo, phi = (float(v) for v in region.payload)
    cover = float(tk[-1] + T)
    edges = np.linspace(0.0, cover, segments + 1)
    seg_of = np.clip(np.searchsorted(edges, tk, side="right") - 1, 0, segments - 1)

    def bounds(balls) -> tuple[np.ndarray, np.ndarray]:
        lh = np.array([_lo_hi(b) for b in balls], float)
        return lh[:, 0], lh[:, 1]

    S = segments
    xlo = np.full((S, 3 * n), np.inf)  # kernel layout hull of x_d per segment
    xhi = np.full((S, 3 * n), -np.inf)
    groups: list[dict] = []  # runs of w_group control periods: their x_d hull, x_d' and qdddd_d balls, starts
    n_pieces = 0
    for k, t in enumerate(tk):
        s = int(seg_of[k])
        if k % w_group == 0 or s != groups[-1]["segment"]:
            groups.append({"segment": s, "lo": np.full(3 * n, np.inf), "hi": np.full(3 * n, -np.inf),
                           "dot": [None] * M, "q4": [None] * n, "k": [], "starts": []})
        g = groups[-1]
        g["k"].append(k)
        for a, b in ti.pieces(trajectory, float(t), float(t + T)):
            n_pieces += 1
            E = ti.enclose(trajectory, a, b)
            P = ti.enclose(trajectory, a, a)
            lo, hi = bounds([E[o, j] for o in range(3) for j in range(n)])
            g["lo"], g["hi"] = np.minimum(g["lo"], lo), np.maximum(g["hi"], hi)
            for j in range(n):
                for o in range(3):
                    c = 3 * j + o
                    g["dot"][c] = E[o + 1, j] if g["dot"][c] is None else g["dot"][c].union(E[o + 1, j])
                g["q4"][j] = E[4, j] if g["q4"][j] is None else g["q4"][j].union(E[4, j])
            plo_x, phi_x = bounds([P[o, j] for o in range(3) for j in range(n)])
            fM = JI.f_over_payload(plo_x, phi_x, uff_k[k], plo, phi)
            if fM is None:
                raise ValueError(f"interval tube: H not provably invertible at t = {a}")
            wa = []
            for i in range(n):
                lo_w, hi_w = _lo_hi(fM[i] - P[3, i])
                wa.append(max(abs(lo_w), abs(hi_w)))
            g["starts"].append((np.array(wa), b - a))
        xlo[s], xhi[s] = np.minimum(xlo[s], g["lo"]), np.maximum(xhi[s], g["hi"])
    msplit = np.linspace(plo, phi, payload_splits + 1) if phi > plo else np.array([plo, phi])
    # |w(t)| <= |w(a)| + (t - a) sup |w'| on each period, w' = J(x_d, uff_k, m) x_d' - qdddd_d over its group
    w_seg = np.zeros((S, n))
    w_start = np.zeros(n)  # the two parts of the bound, for the record
    w_drift = np.zeros(n)
    for g in groups:
        ku = g["k"]
        acc = [-g["q4"][i] for i in range(n)]
        Jg = None
        for ma_, mb_ in zip(msplit[:-1], msplit[1:]):
            ev = JI.evaluate(np.r_[g["lo"], ma_], np.r_[g["hi"], mb_], uff_k[ku].min(axis=0), uff_k[ku].max(axis=0))
            if ev is None:
                raise ValueError("interval tube: H not provably invertible along the desired motion")
            Jg = ev["J"] if Jg is None else [[x.union(y) for x, y in zip(r1, r2)] for r1, r2 in zip(Jg, ev["J"])]
        wp = np.zeros(n)
        for i in range(n):
            for c in range(M):
                acc[i] = acc[i] + Jg[i][c] * g["dot"][c]
            lo, hi = _lo_hi(acc[i])
            wp[i] = max(abs(lo), abs(hi))
        for wa, length in g["starts"]:
            w_start, w_drift = np.maximum(w_start, wa), np.maximum(w_drift, length * wp)
            w_seg[g["segment"]] = np.maximum(w_seg[g["segment"]], _up(_up(wa) + _up(length * wp)))
    out = {k: [] for k in ("t_lo", "t_hi", "A_lo", "A_hi", "B_lo", "B_hi", "w", "z_lo", "z_hi")}
    split_dims = JI.kernel.q_dims if angle_splits else []
    n_jac = 0
    for s in range(S):
        idx = np.flatnonzero(seg_of == s)
        if idx.size == 0:
            continue
        blo, bhi = _down(xlo[s] - marg_k), _up(xhi[s] + marg_k)
        ulo = uff_k[idx].min(axis=0)
        uhi = uff_k[idx].max(axis=0)
        jlo = np.full((n, M), np.inf)
        jhi = np.full((n, M), -np.inf)
        Blo = np.full((n, n), np.inf)
        Bhi = np.full((n, n), -np.inf)
        for ma_, mb_ in zip(msplit[:-1], msplit[1:]):
            evB = JI.evaluate(np.r_[blo, ma_], np.r_[bhi, mb_], ulo, uhi, jacobian=False)
            if evB is None:
                raise ValueError(f"interval tube: H not provably invertible on segment {s}")
            for i in range(n):
                lo, hi = bounds(evB["B"][i])
                Blo[i], Bhi[i] = np.minimum(Blo[i], lo), np.maximum(Bhi[i], hi)
            for zl, zh in _split(np.r_[blo, ma_], np.r_[bhi, mb_], split_dims):
                Jc = JI.jacobian_centred(zl, zh, ulo, uhi)
                if Jc is None:
                    raise ValueError(f"interval tube: H not provably invertible on segment {s}")
                for i in range(n):
                    lo, hi = bounds(Jc[i])
                    jlo[i], jhi[i] = np.minimum(jlo[i], lo), np.maximum(jhi[i], hi)
                n_jac += 1
        w = w_seg[s]
        A_lo, A_hi, B_lo, B_hi = state_matrices(jlo, jhi, Blo, Bhi)
        out["t_lo"].append(float(tk[idx].min()))
        out["t_hi"].append(float(tk[idx].max() + T))
        out["A_lo"].append(A_lo)
        out["A_hi"].append(A_hi)
        out["B_lo"].append(B_lo)
        out["B_hi"].append(B_hi)
        out["w"].append(w)
        out["z_lo"].append(np.r_[blo, plo].tolist())
        out["z_hi"].append(np.r_[bhi, phi].tolist())
    last = np.flatnonzero(seg_of == seg_of[-1])
    covers_all = bool(tk[last[0]] >= trajectory.duration and np.all(uff_k[last] == uff_k[last[0]]))
    stats = {"segments": len(out["t_lo"]), "payload_splits": int(payload_splits), "pieces": n_pieces,
             "angle_splits": bool(angle_splits), "jacobian_boxes": n_jac,
             "z_lo": out.pop("z_lo"), "z_hi": out.pop("z_hi"), "w_max": np.max(out["w"], axis=0).tolist(),
             "w_start_max": w_start.tolist(), "w_drift_max": w_drift.tolist(), "covers_t": [0.0, cover], "covers_all_time": covers_all, "time_s": time.perf_counter() - t_start,
             "note": "interval enclosure (arb ball arithmetic, outward rounding)"}
    return TubeEnclosure(region=region, margins=_ro(marg), **{k: _ro(v) for k, v in out.items()},
                         u_feedback=_ro(np.zeros(0)), control_period=T, robot_name=model.robot.name, method="interval",
                         rigorous=True, stats=stats)
