"""Certification of a design on a robot: bounds, certificate, self-consistency and envelopes.

``certify(robot, options)`` runs robot -> model -> region -> enclosure / decomposition -> design ->
certificate and returns a :class:`CertifyReport`, the one answer the ``manipctl certify`` command
prints and saves. Two certificates:

* ``lmi`` (default): a common quadratic Lyapunov function found by semidefinite programming,
  block-diagonal (one block per joint: a decentralized vector Lyapunov function) and, as a separate
  weaker result, full; it covers the digital controller at its control period
  (:mod:`manipctl.design.lmi`, docs/certificates.md);
* ``thesis``: the design's own scalar test (test matrix W_L / W_G / W_H2 and its radius eta,
  :mod:`manipctl.design.certificate`), continuous-time, unchanged.

Two bounds methods: ``interval`` (proven enclosures, :mod:`manipctl.decomposition.interval`) and
``sampled`` (extremes of samples, inflated: an estimate). Only ``interval`` makes
``bounds_rigorous`` true.

A certificate holds only if the certified ball around the desired trajectory lies inside the region
the bounds were computed on (``region_contains_ball``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from manipctl.errors import ConfigError
from manipctl.serialization import plain

__all__ = ["CERTIFICATES", "BOUNDS_METHODS", "CERTIFIABLE", "CertifyReport", "certify", "certify_design",
           "payload_envelope",
           "gear_envelope", "ball_inside_region", "scale_gears"]

CERTIFICATES = ("lmi", "thesis")
BOUNDS_METHODS = ("interval", "sampled")
CERTIFIABLE = ("linear", "local", "global", "hier2")
#: How the LMI certificate encloses the error dynamics (see :func:`certify`).
LMI_FORMS = ("region", "tube")
#: Default feedback-voltage range (V) the tube form's Jacobian samples assume.
TUBE_FEEDBACK_VOLTAGE = 10.0
#: Default time segments of the tube per bounds method (the interval enclosure needs narrower boxes: §8).
TUBE_SEGMENTS = {"sampled": 16, "interval": 64}



@dataclass(frozen=True)
class CertifyReport:
    """The answer of :func:`certify` (frozen; ``holds`` may be False: that is a result).

    ``eta``, ``eta_velocity``, ``eta_acceleration`` bound every joint's position (rad), velocity (rad/s)
    and acceleration (rad/s^2) tracking error after the reaching time; ``u_bound`` (V) bounds every
    joint's voltage inside the certified set. ``detail`` holds the certificate's own data (P blocks,
    multipliers, ...), ``full`` the full-P result of the LMI certificate (None for ``thesis``).
    """

    robot: str
    controller: str
    certificate: str
    bounds_method: str
    bounds_rigorous: bool
    holds: bool
    decay_rate: float | None
    eta: np.ndarray | None
    eta_velocity: np.ndarray | None
    eta_acceleration: np.ndarray | None
    u_bound: np.ndarray | None
    region_contains_ball: bool
    control_period: float
    payload_range: tuple[float, float]
    solver: str
    time_s: float
    failure: str = ""
    reach_time_s: float | None = None
    detail: dict = field(default_factory=dict, compare=False, repr=False)
    full: dict | None = field(default=None, compare=False, repr=False)
    envelope: dict | None = field(default=None, compare=False)
    design: object = field(default=None, compare=False, repr=False)
    decomposition: object = field(default=None, compare=False, repr=False)
    enclosure: object = field(default=None, compare=False, repr=False)
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        """The ``--json`` answer (the keys of the command's documentation, plus detail)."""
        return plain({
            "robot": self.robot, "controller": self.controller, "certificate": self.certificate,
            "bounds_method": self.bounds_method, "bounds_rigorous": self.bounds_rigorous,
            "bounds_label": "proven" if self.bounds_rigorous else "estimate",
            "holds": self.holds, "decay_rate": self.decay_rate, "eta": self.eta,
            "eta_velocity": self.eta_velocity, "eta_acceleration": self.eta_acceleration,
            "u_bound": self.u_bound, "region_contains_ball": self.region_contains_ball,
            "control_period": self.control_period, "payload_range": list(self.payload_range),
            "solver": self.solver, "time_s": self.time_s, "failure": self.failure,
            "reach_time_s": self.reach_time_s, "envelope": self.envelope, "full_p": self.full,
            "sector": (self.detail or {}).get("sector") if self.certificate == "lmi" else None,
            "objective": (self.detail or {}).get("objective") if self.certificate == "lmi" else None,
            "layer_halfwidth": (self.detail or {}).get("layer_halfwidth"),
            "s_extent": (self.detail or {}).get("s_extent"),
            "notes": list(self.notes),
        }, nonfinite="null", str_keys=False)  # NaN as null, as the designs'



# -------------------------------------------------------------------------------------------------
def ball_inside_region(region, trajectory, eta_q, eta_qd, eta_qdd, *, n_eval: int = 2001) -> tuple[bool, str]:
    """Whether ``x_d(t) +- eta`` lies inside ``region`` for every t of the move and its hold.

    Returns (inside, the first component that leaves the region, described; "" when inside).
    """
    from manipctl.design.common import sup_times

    s = trajectory.evaluate(sup_times(trajectory, n_eval))
    for name, vals, box, eta in (("q", s.q, region.q, eta_q), ("qd", s.qd, region.qd, eta_qd),
                                 ("qdd", s.qdd, region.qdd, eta_qdd)):
        eta = np.broadcast_to(np.asarray(eta, float), (region.n,))
        lo_need = vals.min(axis=0) - eta
        hi_need = vals.max(axis=0) + eta
        for i in range(region.n):
            if not (np.isfinite(eta[i]) and lo_need[i] >= box[i, 0] and hi_need[i] <= box[i, 1]):
                return False, (f"{name}_{i + 1}: desired range +- eta = [{lo_need[i]:.4g}, {hi_need[i]:.4g}] "
                               f"leaves the region [{box[i, 0]:.4g}, {box[i, 1]:.4g}]")
    return True, ""


def scale_gears(robot, scale: float):
    """The robot with every gear ratio multiplied by ``scale`` (> 0)."""
    if not (math.isfinite(scale) and scale > 0):
        raise ConfigError(f"gear scale: must be finite and > 0 (got {scale})")
    joints = tuple(replace(j, motor=replace(j.motor, gear_ratio=j.motor.gear_ratio * scale)) for j in robot.joints)
    return replace(robot, joints=joints, name=robot.name if scale == 1.0 else f"{robot.name}@gear x{scale:.4g}")


def _region(robot, trajectory, payload_range, region_kind: str):
    from manipctl.decomposition import region_from_limits, region_from_trajectory

    if region_kind == "trajectory":
        return region_from_trajectory(robot, trajectory, payload_range=payload_range)
    if region_kind == "limits":
        return region_from_limits(robot, payload_range=payload_range)
    raise ConfigError(f"region: must be 'trajectory' or 'limits' (got {region_kind!r})")


def _bounds(model, region, trajectory, bounds_method: str, samples: int, seed: int):
    """(decomposition, enclosure) for the bounds method."""
    from manipctl.decomposition import decompose
    from manipctl.decomposition.enclosure import sampled_enclosure

    if bounds_method == "sampled":
        dec = decompose(model, region, samples=samples, seed=seed, trajectory=trajectory)
        return dec, sampled_enclosure(model, region, seed=seed)
    if bounds_method == "interval":
        from manipctl.decomposition.interval import decompose_interval

        dec = decompose_interval(model, region)
        enc = getattr(dec, "enclosure", None)
        if enc is None:
            from manipctl.decomposition.interval import enclose

            enc = enclose(model, region)
        return dec, enc
    raise ConfigError(f"--bounds-method: must be one of {BOUNDS_METHODS} (got {bounds_method!r})")


def certify(robot, options, *, certificate: str = "lmi", bounds_method: str = "interval",
            payload_range: tuple[float, float] | None = None, control_period: float | None = None,
            trajectory=None, region: str = "trajectory", samples: int = 20000, seed: int = 0,
            structures: tuple[str, ...] = ("auto",), initial_error=None,
            margins: tuple[float, float, float] | None = None, continuous_time: bool = False,
            form: str = "region", tube_feedback_voltage: float = TUBE_FEEDBACK_VOLTAGE,
            tube_segments: int | None = None, sector: str | None = None,
            workers: int | None = 1, objective: str | None = None) -> CertifyReport:
    """Design ``options`` on ``robot`` and certify it (see the module docstring).

    Parameters
    ----------
    robot : Robot, catalog name or path
    options : DesignOptions or controller name
        The design; its ``control_period_s`` is the period certified unless ``control_period`` is given
        (``control_period`` then also becomes the design's period).
    certificate : {'lmi', 'thesis'}
    bounds_method : {'interval', 'sampled'}
    payload_range : (lo, hi), optional
        Default: the robot file's.
    structures : tuple of {'block', 'full'}, or ``('auto',)``
        LMI structures to solve; the first decides ``holds``. ``('auto',)`` (default): the block P, and the
        full P (a separate, weaker result) only when the block P does not hold.
    initial_error : (3N,) array, optional
        Initial tracking error for the reaching time (default: zero).
    margins : (q, qd, qdd), optional
        Error margins of the certificate's region around the desired motion (default
        :data:`~manipctl.decomposition.region.CERTIFICATE_MARGINS`).
    continuous_time : bool
        Certify the continuous-time loop (``control_period`` 0 in the LMI: the zero-order hold is not
        covered, and the report says so) instead of the digital controller at its period.
    form : {'region', 'tube'}
        How the LMI certificate encloses the error dynamics: over boxes of the whole region (``region``), or
        along the desired motion in the mean-value form (``tube``, :mod:`manipctl.design.tube`;
        sampled bounds, or interval bounds of the digital controller, :mod:`manipctl.design.tube_interval`), with
        ``margins`` as the tube's half-widths.
    tube_feedback_voltage : float
        The feedback voltage range (V) the sampled tube's Jacobian assumes; the certificate must show it (the
        interval tube keeps the feedback voltage out of its Jacobian and assumes none).
    tube_segments : int
        Time segments of the tube (one box of the LMIs each; more segments, narrower boxes, a larger SDP);
        default :data:`TUBE_SEGMENTS` of the bounds method.
    sector : {'cube', 'layer'}, optional
        How the robust laws' sector gain is covered (:mod:`manipctl.design.lmi`): every vertex of the cube,
        or theta = 1 on an ellipsoid proven to lie inside the boundary layer. Default
        :func:`default_sector` (layer for the tube form, cube for the region form).
    workers : int or None
        Worker processes that solve the certificate's SDPs (one per candidate decay rate and LMI structure)
        side by side; None: every available core; 1 (default): in this process, one after the other. The
        certificate is the same either way.
    objective : {'worst', 'eta'}, optional
        What the SDP minimises among the invariant ellipsoids (:data:`manipctl.design.lmi.OBJECTIVES`); default
        :func:`default_objective` (``eta`` for the tube form, ``worst`` for the region form).

    Returns
    -------
    CertifyReport
    """
    from manipctl.description import load_robot
    from manipctl.design.api import design
    from manipctl.trajectory import robot_default_trajectory
    from manipctl.design.options import DesignOptions
    from manipctl.decomposition.region import CERTIFICATE_MARGINS
    from manipctl.dynamics.integrated import build_model

    t0 = time.perf_counter()
    margins = CERTIFICATE_MARGINS if margins is None else tuple(float(m) for m in margins)
    if certificate not in CERTIFICATES:
        raise ConfigError(f"--certificate: must be one of {CERTIFICATES} (got {certificate!r})")
    if bounds_method not in BOUNDS_METHODS:
        raise ConfigError(f"--bounds-method: must be one of {BOUNDS_METHODS} (got {bounds_method!r})")
    robot = load_robot(robot)
    if bounds_method == "interval":  # before the minutes of decomposition
        from manipctl.decomposition.interval import require_dh

        require_dh(robot)
    if isinstance(options, str):
        options = DesignOptions(controller=options)
    if options.controller not in CERTIFIABLE:
        raise ConfigError(f"--controller: certify supports {', '.join(CERTIFIABLE)} (got {options.controller!r})")
    if control_period is not None:
        if not (math.isfinite(control_period) and control_period > 0):
            raise ConfigError(f"--control-period: must be a finite period > 0 s (got {control_period})")
        options = options.with_changes(control_period_s=float(control_period))
    traj = robot_default_trajectory(robot) if trajectory is None else trajectory
    pr = tuple(robot.payload.mass_range) if payload_range is None else tuple(float(v) for v in payload_range)
    model = build_model(robot)
    reg = _region(robot, traj, pr, region)
    T = float(options.control_period_s)
    if certificate == "thesis":
        dec, enc = _bounds(model, reg, traj, bounds_method, samples, seed)
        d = design(dec, options, traj, model=model)
        rigorous = bool(getattr(enc, "rigorous", False)) and bounds_method == "interval"
        rep = _thesis_report(robot, d, dec, reg, traj, bounds_method, rigorous, pr, T)
    else:
        # the gains come from the usual (sampled) decomposition; the certificate needs only an enclosure of
        # the true model over a region that holds the desired motion plus the errors it certifies
        from manipctl.decomposition import decompose
        from manipctl.decomposition.region import region_for_certificate

        dec = decompose(model, reg, samples=samples, seed=seed, trajectory=traj)
        d = design(dec, options, traj, model=model)
        creg = region_for_certificate(robot, traj, margins=margins, payload_range=pr)
        rep = certify_design(model, d, creg, traj, bounds_method=bounds_method, structures=structures,
                             initial_error=initial_error, seed=seed,
                             control_period=0.0 if continuous_time else None, form=form, margins=margins,
                             tube_feedback_voltage=tube_feedback_voltage, tube_segments=tube_segments,
                             sector=sector, workers=workers, objective=objective)
        rep = replace(rep, decomposition=dec)
    return replace(rep, time_s=time.perf_counter() - t0)


def certify_design(model, design, region, trajectory, *, bounds_method: str = "interval", enclosure=None,
                   structures: tuple[str, ...] = ("block",), initial_error=None, seed: int = 0,
                   control_period: float | None = None, form: str = "region", margins=None,
                   tube_feedback_voltage: float = TUBE_FEEDBACK_VOLTAGE, rates=None,
                   tube_segments: int | None = None, sector: str | None = None,
                   workers: int | None = 1, objective: str | None = None) -> CertifyReport:
    """The LMI certificate of an existing ``design`` over ``region`` (the study runner's entry).

    The design's gains may come from any decomposition: the certificate needs only an enclosure of the
    true model over ``region`` (computed here unless ``enclosure`` is given). ``form='tube'`` encloses the
    error dynamics along the desired motion instead (``margins``: the tube's half-widths; sampled
    or interval bounds). ``workers``: processes that solve the SDPs side by side (None: every available core;
    1: here, one after the other; the results are the same). ``objective``: what the SDP minimises
    (:data:`manipctl.design.lmi.OBJECTIVES`; default :func:`default_objective` of the form).
    """
    from manipctl.decomposition.enclosure import sampled_enclosure
    from manipctl.decomposition.region import CERTIFICATE_MARGINS

    from manipctl.design.lmi import OBJECTIVES, SECTOR_FORMS

    t0 = time.perf_counter()
    if form not in LMI_FORMS:
        raise ConfigError(f"--lmi-form: must be one of {LMI_FORMS} (got {form!r})")
    sector = default_sector(form) if sector is None else sector
    if sector not in SECTOR_FORMS:
        raise ConfigError(f"--sector: must be one of {SECTOR_FORMS} (got {sector!r})")
    objective = default_objective(form) if objective is None else objective
    if objective not in OBJECTIVES:
        raise ConfigError(f"--objective: must be one of {OBJECTIVES} (got {objective!r})")
    if form == "tube" and enclosure is None:
        if not (math.isfinite(tube_feedback_voltage) and tube_feedback_voltage > 0):
            raise ConfigError(f"--tube-feedback-voltage: must be a finite voltage > 0 (got {tube_feedback_voltage})")
        if tube_segments is None:
            tube_segments = TUBE_SEGMENTS.get(bounds_method, 16)
        if isinstance(tube_segments, bool) or not isinstance(tube_segments, int) or not 1 <= tube_segments <= 512:
            raise ConfigError(f"--tube-segments: must be an integer from 1 to 512 (got {tube_segments!r})")
        Tt = float(design.options.control_period_s)
        tube_margins = CERTIFICATE_MARGINS if margins is None else margins
        if bounds_method == "interval":
            from manipctl.decomposition.trajectory_interval import COVERED_PROFILES
            from manipctl.design.tube_interval import interval_tube_enclosure

            if trajectory.profile not in COVERED_PROFILES:
                raise ConfigError(f"--lmi-form tube --bounds-method interval: the desired trajectory's profile "
                                  f"{trajectory.profile!r} has no interval enclosure (use one of "
                                  f"{', '.join(COVERED_PROFILES)}, or --bounds-method sampled)")
            if control_period == 0.0:
                raise ConfigError("--lmi-form tube --bounds-method interval: encloses the digital controller's "
                                  "held feed-forward; --continuous-time is not supported with it")
            enclosure = interval_tube_enclosure(model, design, trajectory, region, tube_margins, control_period=Tt,
                                                segments=tube_segments)
        elif bounds_method == "sampled":
            from manipctl.design.tube import tube_enclosure

            enclosure = tube_enclosure(model, design, trajectory, region, tube_margins, control_period=Tt,
                                       u_feedback=tube_feedback_voltage, seed=seed, segments=tube_segments)
        else:
            raise ConfigError(f"bounds_method: must be one of {BOUNDS_METHODS} (got {bounds_method!r})")
    if enclosure is None:
        if bounds_method == "interval":
            from manipctl.decomposition.interval import enclose

            enclosure = enclose(model, region)
        elif bounds_method == "sampled":
            enclosure = sampled_enclosure(model, region, seed=seed)
        else:
            raise ConfigError(f"bounds_method: must be one of {BOUNDS_METHODS} (got {bounds_method!r})")
    rigorous = bool(enclosure.rigorous)
    T = float(design.options.control_period_s if control_period is None else control_period)
    rep = _lmi_report(model.robot, model, design, None, enclosure, region, trajectory, enclosure.method, rigorous,
                      tuple(region.payload), T, structures, initial_error, rates, sector, workers, objective)
    return replace(rep, time_s=time.perf_counter() - t0)


def default_objective(form: str) -> str:
    """What the SDP minimises unless asked: ``eta`` (the certified angle radii, every extent kept inside) for
    the tube form, whose certificates hold and are read for their radii; ``worst`` (the largest normalised
    extent) for the region form, whose answer on a realistic arm is how far the ellipsoid is from fitting."""
    return "eta" if form == "tube" else "worst"


def default_sector(form: str) -> str:
    """The sector form used unless one is asked for: ``layer`` for the tube form (a certificate around the
    desired motion, where a working robust law stays inside its boundary layer), ``cube`` for the region
    form (errors anywhere in the region, where the term may saturate)."""
    return "layer" if form == "tube" else "cube"


def _thesis_report(robot, d, dec, reg, traj, bounds_method, rigorous, pr, T) -> CertifyReport:
    c = d.certificate
    n = robot.n
    w = d.options.error_scaling or 1.0
    eta = None if c.eta is None or not math.isfinite(c.eta) else float(c.eta)
    notes = ["thesis test: continuous-time; the zero-order hold of the digital controller is not covered"]
    if eta is not None:
        eq, eqd, eqdd = np.full(n, eta), np.full(n, eta * w), np.full(n, eta * w * w)
        inside, why = ball_inside_region(reg, traj, eq, eqd, eqdd)
    else:
        eq = eqd = eqdd = None
        inside, why = False, "no radius (the test matrix is not positive definite)"
    holds = bool(c.holds) and inside
    failure = ""
    if not c.holds:
        failure = (f"{c.name}: lambda_min = {c.test_matrix_min_eig:.4g} <= 0"
                   if c.test_matrix_min_eig is not None else "the thesis test does not hold")
        if c.rho_system_ok is False:
            failure += f"; the rho M-matrix test fails (spectral radius {c.spectral_radius:.4g})"
    elif not inside:
        failure = f"certified ball leaves the region: {why}"
    return CertifyReport(
        robot=robot.name, controller=d.controller, certificate="thesis", bounds_method=bounds_method,
        bounds_rigorous=rigorous, holds=holds, decay_rate=None, eta=eq, eta_velocity=eqd, eta_acceleration=eqdd,
        u_bound=None, region_contains_ball=inside, control_period=T, payload_range=pr, solver="none",
        time_s=0.0, failure=failure, detail=c.to_dict(), design=d, decomposition=dec, notes=tuple(notes))


def _lmi_report(robot, model, d, dec, enc, reg, traj, bounds_method, rigorous, pr, T, structures,
                initial_error, rates=None, sector: str = "cube", workers: int | None = 1,
                objective: str = "worst") -> CertifyReport:
    from concurrent.futures import ThreadPoolExecutor

    from manipctl.design.lmi import certify_lmi, default_rates
    from manipctl.design.sdp_pool import sdp_pool

    def one(st, pool):
        return certify_lmi(model, d, enc, structure=st, control_period=T, trajectory=traj,
                           initial_error=initial_error, rates=rates, sector=sector, pool=pool, objective=objective)

    # 'auto': the block P, and the full P only where the block P fails (a block-diagonal P is a full P, so
    # where the block P holds the full one holds too and would only add its several times dearer SDPs)
    auto = tuple(structures) == ("auto",)
    solve = ("block",) if auto else tuple(structures)
    # every (structure, rate) SDP is independent: the structures on threads that hand their rates' SDPs to
    # one pool of worker processes (the same results as one after the other, sooner on several cores)
    n_rates = len(default_rates(getattr(enc, "form", "region") == "tube") if rates is None else rates)
    with sdp_pool(workers, len(solve) * n_rates) as pool:
        if pool is None or len(solve) < 2:
            certs = {st: one(st, pool) for st in solve}
        else:
            with ThreadPoolExecutor(len(solve)) as threads:
                futures = {st: threads.submit(one, st, pool) for st in solve}
                certs = {st: f.result() for st, f in futures.items()}
        if auto and not certs["block"].holds:
            certs["full"] = one("full", pool)
    main = certs[solve[0]]
    full = certs.get("full") if solve[0] != "full" else None
    inside = bool(main.region_contains_ball)
    holds = bool(main.holds) and inside
    failure = main.failure or ("" if inside else "certified ball leaves the region")
    notes = [f"{solve[0]} P: {'holds' if main.holds else 'does not hold'}"]
    if full is not None:
        notes.append(f"full P (weaker: not decentralized): {'holds' if full.holds else 'does not hold'}")
    elif auto:
        notes.append("full P not solved: the block P holds, and a block-diagonal P is a full P")
    if getattr(enc, "form", "region") == "tube":
        notes.append("tube form: the error dynamics enclosed along the desired motion (mean-value Jacobian and "
                     "the feed-forward's residual at the desired state, per time segment)")
    if not rigorous:
        notes.append("bounds are sampled estimates: the certificate is not a proof")
    return CertifyReport(
        robot=robot.name, controller=d.controller, certificate="lmi", bounds_method=bounds_method,
        bounds_rigorous=rigorous and bool(main.bounds_rigorous), holds=holds, decay_rate=float(main.decay_rate),
        eta=np.asarray(main.eta, float), eta_velocity=np.asarray(main.eta_velocity, float),
        eta_acceleration=np.asarray(main.eta_acceleration, float), u_bound=np.asarray(main.u_bound, float),
        region_contains_ball=inside, control_period=T, payload_range=pr, solver=str(main.solver), time_s=0.0,
        failure=failure, reach_time_s=main.reach_time_s, detail=main.to_dict(),
        full=None if full is None else full.to_dict(), design=d, decomposition=dec, enclosure=enc,
        notes=tuple(notes))


# -------------------------------------------------------------------------------------------------
def _bisect(holds_at, good: float, bad: float, tol: float, max_iter: int = 12):
    """Bisection between a value where the certificate holds and one where it does not."""
    tried = []
    for _ in range(max_iter):
        if abs(bad - good) <= tol:
            break
        mid = 0.5 * (good + bad)
        ok, rep = holds_at(mid)
        tried.append((mid, ok, rep))
        if ok:
            good = mid
        else:
            bad = mid
    return good, bad, tried


def _row(value, rep) -> dict:
    return {"value": float(value), "holds": bool(rep.holds),
            "eta": None if rep.eta is None else np.asarray(rep.eta).tolist(),
            "decay_rate": rep.decay_rate, "failure": rep.failure}


def _block_for_envelopes(kw: dict) -> None:
    """An envelope's evaluations solve the block P (it decides ``holds``) unless another structure is asked:
    the full P would only add time, and ``auto`` would add it exactly where the bisection fails."""
    if tuple(kw.get("structures", ("auto",))) == ("auto",):
        kw["structures"] = ("block",)


def payload_envelope(robot, options, *, lo: float | None = None, hi: float | None = None, tol: float | None = None,
                     on_evaluation=None, **kw) -> dict:
    """The largest payload range [lo, h] (h <= ``hi``) on which the certificate holds, by bisection on h.

    Assumes the answer is monotone in h (a larger range contains a smaller one, so its bounds are wider).
    Returns a dict with ``kind='payload'``, ``lo``, ``hi`` (the largest certified upper end, None if even
    [lo, lo + tol] fails), ``searched`` ([lo, hi]) and ``rows`` (every evaluation). ``on_evaluation(h)``, if
    given, is called before each certificate (progress).
    """
    from manipctl.description import load_robot

    robot = load_robot(robot)
    _block_for_envelopes(kw)
    r_lo, r_hi = robot.payload.mass_range
    lo = float(r_lo if lo is None else lo)
    hi = float(r_hi if hi is None else hi)
    tol = max(0.01 * (hi - lo), 0.02) if tol is None else tol
    rows = []

    def holds_at(h):
        if on_evaluation is not None:
            on_evaluation(h)
        rep = certify(robot, options, payload_range=(lo, h), **kw)
        rows.append(_row(h, rep))
        return rep.holds, rep

    ok_hi, _ = holds_at(hi)
    if ok_hi:
        return {"kind": "payload", "lo": lo, "hi": hi, "searched": [lo, hi], "limited": False, "rows": rows}
    # the narrowest range the search resolves, [lo, lo + tol]: a zero-width range is a degenerate SDP (the
    # disturbance bound vanishes with the feed-forward's payload error, and puma3's linear tube certificate
    # is infeasible on [0, 0] while it holds on [0, 0.5] and [0, 2.5])
    first = min(lo + tol, hi)
    ok_lo, _ = holds_at(first)
    if not ok_lo:
        return {"kind": "payload", "lo": lo, "hi": None, "searched": [lo, hi], "limited": True, "rows": rows}
    good, _, _ = _bisect(holds_at, first, hi, tol)
    return {"kind": "payload", "lo": lo, "hi": good, "searched": [lo, hi], "limited": True, "rows": rows}


def gear_envelope(robot, options, *, lo: float = 0.25, hi: float = 4.0, tol: float = 0.02, **kw) -> dict:
    """The smallest uniform gear scale s in [lo, hi] (all gear ratios times s) for which the certificate
    holds, by bisection (assumes monotonicity: a larger reduction decouples the joints).

    Returns a dict with ``kind='gear'``, ``scale`` (None if even ``hi`` fails), ``searched`` and ``rows``.
    """
    from manipctl.description import load_robot

    robot = load_robot(robot)
    _block_for_envelopes(kw)
    rows = []

    def holds_at(s):
        rep = certify(scale_gears(robot, s), options, **kw)
        rows.append(_row(s, rep))
        return rep.holds, rep

    ok1, _ = holds_at(1.0)
    if ok1:
        ok_lo, _ = holds_at(lo)
        if ok_lo:
            return {"kind": "gear", "scale": lo, "searched": [lo, hi], "limited": False, "rows": rows}
        good, _, _ = _bisect(holds_at, 1.0, lo, tol)
    else:
        ok_hi, _ = holds_at(hi)
        if not ok_hi:
            return {"kind": "gear", "scale": None, "searched": [lo, hi], "limited": True, "rows": rows}
        good, _, _ = _bisect(holds_at, hi, 1.0, tol)
    return {"kind": "gear", "scale": good, "searched": [lo, hi], "limited": True, "rows": rows}
