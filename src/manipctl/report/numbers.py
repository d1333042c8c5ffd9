"""Number formatting of the reports: meaningful precision, round-off shown as zero, non-physical runs.

* :func:`fmt` prints a number with :data:`DIGITS` significant digits (``-0`` as ``0``; NaN, infinities and
  None as ``nan``, ``∞``, ``–``).
* :func:`fmt_scaled` prints values that are round-off against a scale (``|x| < ROUNDOFF * scale``) as ``0``;
  :func:`column_scale` is the scale of a table column (the largest finite |value| in it), so a final error
  of 7e-13 mrad beside errors of 0.3 mrad prints as 0.
* :func:`fmt_small` prints a quantity that is zero up to round-off against a reference (a relative spread of
  2e-16 against a 0.01 bar) as ``< 1e-9`` times that reference.
* :func:`physical_status` labels a run whose peak voltage or current lies far beyond the robot file's drive
  ratings (:data:`NONPHYSICAL_FACTOR` times the voltage limit, or times the stall current
  ``voltage_limit / resistance``, the ratings :func:`manipctl.results.flags.physical_flags` checks)
  ``non-physical``: such a run says nothing about a real arm, whatever its status.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

__all__ = ["DIGITS", "NONPHYSICAL_FACTOR", "ROUNDOFF", "column_scale", "fmt", "fmt_matrix", "fmt_scaled",
           "fmt_small", "fmt_vector", "physical_status"]

#: Significant digits of every number in the reports.
DIGITS = 4
#: A value below ROUNDOFF times its column's (or vector's) scale is round-off and printed as 0.
ROUNDOFF = 1e-9
#: A run is non-physical when its peak |u| or |i_a| exceeds this factor times the drive's rating.
NONPHYSICAL_FACTOR = 2.0


def _num(v: Any) -> float | None:
    if v is None or isinstance(v, bool):
        return None
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x


def fmt(v: Any, digits: int = DIGITS) -> str:
    """``v`` with ``digits`` significant digits; ``-0`` prints as ``0``; booleans as yes / no."""
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    x = _num(v)
    if x is None:
        return str(v)
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "∞" if x > 0 else "−∞"
    if x == 0:
        return "0"
    s = f"{x:.{digits}g}"
    return "0" if s.lstrip("-") in ("0", "0.0") else s


def column_scale(values: Iterable[Any]) -> float:
    """The largest finite |value| of ``values`` (nested lists allowed); 0 when there is none."""
    best = 0.0
    for v in values:
        if isinstance(v, (list, tuple)):
            best = max(best, column_scale(v))
            continue
        x = _num(v)
        if x is not None and math.isfinite(x):
            best = max(best, abs(x))
    return best


def fmt_scaled(v: Any, scale: float, digits: int = DIGITS, roundoff: float = ROUNDOFF) -> str:
    """:func:`fmt`, with ``|v| < roundoff * scale`` (round-off against the column's scale) printed as 0."""
    x = _num(v)
    if x is not None and math.isfinite(x) and scale > 0 and abs(x) < roundoff * scale:
        return "0"
    return fmt(v, digits)


def fmt_small(v: Any, reference: float | None, digits: int = DIGITS, roundoff: float = ROUNDOFF) -> str:
    """:func:`fmt`, with ``0 < |v| < roundoff * |reference|`` printed as ``< 1e-11`` (that bound)."""
    x = _num(v)
    ref = _num(reference)
    if (x is not None and ref is not None and math.isfinite(x) and math.isfinite(ref) and ref != 0
            and abs(x) < roundoff * abs(ref)):
        return "0" if x == 0 else f"< {roundoff * abs(ref):.0e}".replace("e-0", "e-").replace("e+0", "e+")
    return fmt(v, digits)


def fmt_vector(vals: Sequence[Any] | None, digits: int = DIGITS, sep: str = ", ", scale: float | None = None) -> str:
    """Entries with :func:`fmt_scaled` against the vector's own scale (or ``scale``)."""
    if vals is None:
        return "–"
    vals = list(vals)
    s = column_scale(vals) if scale is None else scale
    return sep.join(fmt_scaled(v, s, digits) for v in vals)


def fmt_matrix(rows: Sequence[Sequence[Any]] | None, digits: int = DIGITS, roundoff: bool = True) -> str:
    """``[a, b; c, d]`` with every entry against the matrix's scale (``roundoff=False``: every entry as it is,
    for a matrix whose entries carry different units, such as a Lyapunov matrix over (e, e', e''))."""
    if rows is None:
        return "–"
    s = column_scale(rows) if roundoff else 0.0
    return "[" + "; ".join(fmt_vector(r, digits, ", ", s) for r in rows) + "]"


def physical_status(max_u: Sequence[Any] | None, max_i: Sequence[Any] | None, voltage_limit: Sequence[Any] | None,
                    resistance: Sequence[Any] | None, joints: Sequence[str],
                    factor: float = NONPHYSICAL_FACTOR) -> str | None:
    """Why a run is non-physical (peak |u| or |i_a| above ``factor`` x the drive's voltage limit or stall
    current), or None when it is within that margin (or the robot file has no ratings)."""
    out = []
    vl = list(voltage_limit or [])
    res = list(resistance or [])
    for name, values, limit_of, unit, what in (
            ("|u|", max_u, lambda k: _num(vl[k]) if k < len(vl) else None, "V", "voltage rating"),
            ("|i_a|", max_i, lambda k: (_num(vl[k]) / _num(res[k]) if k < len(vl) and k < len(res)
                                         and _num(vl[k]) is not None and _num(res[k]) else None), "A",
             "stall current")):
        worst = None
        for k, v in enumerate(values or []):
            x, lim = _num(v), limit_of(k)
            if x is None or lim is None or not lim > 0:
                continue
            if not math.isfinite(x) or x > factor * lim:
                if worst is None or not math.isfinite(x) or x / lim > worst[0]:
                    worst = (x / lim if math.isfinite(x) else math.inf, k, x, lim)
        if worst is not None:
            _, k, x, lim = worst
            j = joints[k] if k < len(joints) else f"joint {k + 1}"
            out.append(f"peak {name}[{j}] = {fmt(x)} {unit} > {factor:g} x the {what} {fmt(lim)} {unit}")
    return "; ".join(out) or None
