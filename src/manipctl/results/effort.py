"""Where a run's control effort goes: u = u_ff + u_start + u_linear + u_robust per joint, from its time series.

At every control sample k the law's output (``u_cmd``, before delay and saturation) is split with the
design's own arrays for the run's grid:

* ``u_ff[k]``: the feed-forward schedule (zero without feed-forward);
* ``u_start[k]``: a bumpless start's constant offset ``u0 = R_a i_a(0) + K_b n qd(0)``, the voltage that held
  the arm at t = 0 (the run's ``start_offset`` attribute; zero for a start at rest);
* ``u_linear[k] = -K x~_m[k]``: the linear state feedback on the measured error;
* ``u_robust[k] = u_cmd[k] - u_ff[k] - u_start[k] - u_linear[k]``: everything else (the robust term phi, the
  coordinator's correction of the hierarchical laws, the centralized vector term).

Metrics per joint (SI units): RMS and peak of each part; ``tv_feedback_per_s``, the total variation per
second of the feedback ``u_cmd - u_ff - u_start`` (what the feed-forward does not explain); and
``hf_feedback_fraction``, the fraction of the feedback's power (its mean removed) above the joint's servo
bandwidth ``f_bw``, the largest |pole| / 2 pi of the nominal closed loop of the gain the law applies near
zero error (``K_i + g_i S_i`` with a sampling-aware boundary layer, ``K_i`` otherwise): power far above the
loop's own dynamics is chattering.
"""

from __future__ import annotations

import json

import numpy as np

from manipctl.design.linear import closed_loop_poles

__all__ = ["EFFORT_NAMES", "effort_split", "effort_metrics", "servo_bandwidth_hz", "start_offset"]

EFFORT_NAMES = ("rms_u_ff", "peak_u_ff", "peak_u_start", "rms_u_linear", "peak_u_linear", "rms_u_robust",
                "peak_u_robust", "tv_feedback_per_s", "hf_feedback_fraction", "servo_bandwidth_hz")


def servo_bandwidth_hz(design) -> np.ndarray:
    """Per joint: the largest |pole| / 2 pi of the nominal loop of the gain applied near zero error, Hz."""
    K = np.asarray(design.K_full, float)
    g = np.asarray(getattr(design, "layer_gain", np.zeros(K.shape[0])), float)
    S = np.asarray(design.S_rows, float)
    n = K.shape[0]
    out = np.empty(n)
    for i, sub in enumerate(design.subsystems):
        k = K[i, 3 * i:3 * i + 3] + (g[i] * S[i, 3 * i:3 * i + 3] if design.kind != 0 and g[i] > 0 else 0.0)
        out[i] = float(np.abs(closed_loop_poles(sub.A_nominal, sub.b_nominal, k)).max()) / (2.0 * np.pi)
    return out


def start_offset(result) -> np.ndarray | None:
    """A run's bumpless-start offset u0 (N,), V, from its ``start_offset`` attribute; None for a start at rest."""
    try:
        raw = result._attr("start_offset")
    except KeyError:
        return None
    return np.asarray(json.loads(raw) if isinstance(raw, str) else raw, dtype=float)


def effort_split(result, design) -> dict[str, np.ndarray]:
    """``u_ff``, ``u_start``, ``u_linear``, ``u_robust`` (n_samples, N) and ``u_cmd`` of a run of ``design``."""
    times = np.asarray(result.time, float)
    ca = design.controller_arrays(times, None, design.trajectory)
    n = ca.n
    xm = np.stack([np.asarray(result[v], float) for v in ("q_meas", "qd_meas", "qdd_meas")], axis=2)
    xd = np.stack([np.asarray(result[v], float) for v in ("q_d", "qd_d", "qdd_d")], axis=2)
    xt = (xm - xd).reshape(len(times), 3 * n)  # (n_s, 3N), model-B layout per joint
    u_cmd = np.asarray(result["u_cmd"], float)
    u_ff = np.asarray(ca.uff[: len(times)], float)
    u_lin = -(xt @ np.asarray(ca.K, float).T)
    u0 = start_offset(result)
    u_start = np.zeros_like(u_cmd) if u0 is None else np.broadcast_to(u0, u_cmd.shape).copy()
    return {"u_cmd": u_cmd, "u_ff": u_ff, "u_start": u_start, "u_linear": u_lin,
            "u_robust": u_cmd - u_ff - u_start - u_lin}


def _hf_fraction(fb: np.ndarray, dt: float, f_bw: float) -> float:
    x = fb - fb.mean()
    if x.size < 4 or not np.any(x):
        return 0.0
    p = np.abs(np.fft.rfft(x * np.hanning(x.size))) ** 2
    f = np.fft.rfftfreq(x.size, dt)
    tot = float(p[1:].sum())
    return float(p[f > f_bw].sum() / tot) if tot > 0 else 0.0


def effort_metrics(result, design) -> dict:
    """Per-joint effort metrics of a run (see the module docstring): ``{name: [value per joint]}`` plus ``joints``."""
    parts = effort_split(result, design)
    times = np.asarray(result.time, float)
    dt = float(times[1] - times[0]) if times.size > 1 else float(design.control_period_s)
    span = max(float(times[-1] - times[0]), dt) if times.size else dt
    fb = parts["u_cmd"] - parts["u_ff"] - parts["u_start"]
    f_bw = servo_bandwidth_hz(design)
    out: dict = {"joints": list(result.joints)}
    for name in ("u_ff", "u_linear", "u_robust"):
        a = parts[name]
        out[f"rms_{name}"] = np.sqrt(np.mean(a * a, axis=0)).tolist()
        out[f"peak_{name}"] = np.abs(a).max(axis=0).tolist()
    out["peak_u_start"] = np.abs(parts["u_start"]).max(axis=0).tolist()
    out["tv_feedback_per_s"] = (np.abs(np.diff(fb, axis=0)).sum(axis=0) / span).tolist()
    out["hf_feedback_fraction"] = [_hf_fraction(fb[:, j], dt, f_bw[j]) for j in range(fb.shape[1])]
    out["servo_bandwidth_hz"] = f_bw.tolist()
    return out
