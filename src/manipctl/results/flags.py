"""What a run's answer must say about its physics beyond the metrics: the design's payload range and the
drive's ratings (used by ``manipctl simulate``)."""

from __future__ import annotations

import warnings

import numpy as np

__all__ = ["physical_flags", "beyond_rating", "payload_beyond_rating"]

#: A value beyond its rating by less than this relative amount is round-off, not beyond it.
RATING_RTOL = 1e-9
#: The same for a payload against the arm's rated payload.
PAYLOAD_RTOL = 1e-12


def beyond_rating(value, rating) -> bool:
    """Whether ``value`` (a peak |u|, |i_a| or motor torque) exceeds ``rating``; False where either is missing
    (None) or not finite (no rating, or no value)."""
    if value is None or rating is None:
        return False
    v, r = float(value), float(rating)
    return bool(np.isfinite(v) and np.isfinite(r) and v > r * (1 + RATING_RTOL))


def payload_beyond_rating(payload: float, rated_mass) -> bool:
    """Whether ``payload`` is heavier than the arm's rated payload (False where the robot file gives none)."""
    return rated_mass is not None and float(payload) > float(rated_mass) * (1 + PAYLOAD_RTOL)


def physical_flags(model, design, result, metrics: dict, payload: float) -> dict:
    """What a run's answer must say about its physics, with a warning line for each problem:

    * ``payload_outside_design_range``: the true payload lies outside the payload range the design was
      bounded for; then the design's certificate says nothing about this run (``certificate_applies``
      false, ``certificate_holds`` null; the design's own verdict stays in ``design_certificate_holds``);
    * ``beyond_drive_rating``: joints whose peak |u| exceeds the robot file's ``voltage_limit``, whose
      peak |i_a| exceeds the stall current at that voltage (``voltage_limit / resistance``), or whose peak
      motor torque ``K_a |i_a|`` exceeds the motor's torque rating (``rated_torque``, else ``peak_torque``);
    * ``payload_beyond_rating``: the payload is heavier than the arm's rated payload (``payload.rated_mass``;
      false when the file gives none), with ``rated_payload``.
    """
    region = (getattr(design, "decomposition_summary", None) or {}).get("region") or {}
    pr = region.get("payload")
    flags: dict = {"design_payload_range": None if pr is None else [float(pr[0]), float(pr[1])]}
    outside = pr is not None and not (float(pr[0]) <= payload <= float(pr[1]))
    flags["payload_outside_design_range"] = bool(outside)
    holds = design.certificate.holds
    flags["design_certificate_holds"] = holds
    flags["certificate_applies"] = holds is not None and not outside
    if outside:
        flags["certificate_holds"] = None
        warnings.warn(f"payload {payload:g} kg is outside the design's payload range [{float(pr[0]):g}, "
                      f"{float(pr[1]):g}] kg: the design's certificate does not apply to this run", UserWarning,
                      stacklevel=2)
    joints = list(metrics["joints"])
    vlim = np.asarray(model.motors.voltage_limit, dtype=float)
    ilim = vlim / np.asarray(model.motors.resistance, dtype=float)
    umax = np.array([np.nan if v is None else float(v) for v in metrics["max_u"]])
    try:
        ia = np.asarray(result["i_a"], dtype=float)
        imax = np.nanmax(np.abs(ia), axis=0) if ia.size else np.full(len(joints), np.nan)
    except (KeyError, ValueError):
        imax = np.full(len(joints), np.nan)
    over_v = [j for j, u, v in zip(joints, umax, vlim) if beyond_rating(u, v)]
    over_i = [j for j, i, c in zip(joints, imax, ilim) if beyond_rating(i, c)]
    robot = model.robot
    trat = np.array([np.nan if j.motor.torque_rating is None else j.motor.torque_rating for j in robot.joints])
    tmax = imax * np.array([float(j.motor.torque_constant) for j in robot.joints])
    over_t = [j for j, t, r in zip(joints, tmax, trat) if beyond_rating(t, r)]
    flags["drive_rating"] = {"voltage_limit": [float(v) if np.isfinite(v) else None for v in vlim],
                             "stall_current": [float(c) if np.isfinite(c) else None for c in ilim],
                             "max_abs_current": [float(i) if np.isfinite(i) else None for i in imax],
                             "torque_rating": [float(r) if np.isfinite(r) else None for r in trat],
                             "max_abs_torque": [float(t) if np.isfinite(t) else None for t in tmax]}
    flags["beyond_drive_rating"] = {"voltage": over_v, "current": over_i, "torque": over_t}
    rated = robot.payload.rated_mass
    flags["rated_payload"] = None if rated is None else float(rated)
    flags["payload_beyond_rating"] = payload_beyond_rating(payload, rated)
    if flags["payload_beyond_rating"]:
        warnings.warn(f"payload {payload:g} kg is beyond the arm's rated payload {float(rated):g} kg "
                      f"(the robot file's payload.rated_mass)", UserWarning, stacklevel=2)
    if over_t:
        k = joints.index(over_t[0])
        warnings.warn(f"motor torque K_a |i_a| beyond the motor's rating on {', '.join(over_t)} (e.g. {over_t[0]}: "
                      f"{tmax[k]:.4g} N m > {trat[k]:.4g} N m)", UserWarning, stacklevel=2)
    if over_v:
        k = joints.index(over_v[0])
        warnings.warn(f"|u| beyond the drive's voltage rating on {', '.join(over_v)} (e.g. {over_v[0]}: "
                      f"{umax[k]:.4g} V > {vlim[k]:.4g} V; simulate with --robot-voltage-limit to saturate)",
                      UserWarning, stacklevel=2)
    if over_i:
        k = joints.index(over_i[0])
        warnings.warn(f"|i_a| beyond the drive's stall current on {', '.join(over_i)} (e.g. {over_i[0]}: "
                      f"{imax[k]:.4g} A > {ilim[k]:.4g} A = voltage_limit / resistance)", UserWarning, stacklevel=2)
    return flags
