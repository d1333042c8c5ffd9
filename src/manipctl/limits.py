"""The stated finite range of every numeric input (command-line options, robot, study and campaign files).

Anything outside is bad input (exit 2, one line naming the field and the value), found before any
computation. The ranges are wide enough for every real arm and run manipctl is for, and narrow enough
that nothing overflows, exhausts the memory or runs for hours by accident (docs/cli.md, "Ranges").
"""

from __future__ import annotations

import math
from typing import Any

from manipctl.errors import ConfigError

__all__ = [
    "MAX_CAMPAIGN_SCENARIOS",
    "MAX_DURATION_S",
    "MAX_GRID_POINTS",
    "MAX_INPUT_BYTES",
    "MAX_JOINTS",
    "MAX_PAYLOAD_KG",
    "MAX_REGION_SAMPLES",
    "MAX_RK4_STEPS",
    "MAX_RUN_SAMPLES",
    "MAX_SEED",
    "MAX_YAML_DEPTH",
    "check_int",
    "check_real",
]

#: Input files (robot, study, campaign) are small: larger is refused unread (also endless input: a FIFO,
#: /dev/zero), naming the file.
MAX_INPUT_BYTES = 1 << 20
#: Deepest nesting of mappings / lists in an input file (the real files nest 4 levels).
MAX_YAML_DEPTH = 64
#: Joints of a robot. The design's cost grows steeply with N: the decomposition samples a 3N+1-dimensional
#: region and polishes the extremes of N^2 couplings by local optimisation; the certificates solve N coupled
#: LMIs. Measured (linear design, 200 region samples, a loaded 2-core machine): 6 joints 211 s, 12 joints
#: not finished in 600 s; a 50-joint file never finishes. Manipulators have <= 7 joints; 12 leaves room
#: for redundant arms and refuses what cannot be a manipulator.
MAX_JOINTS = 12
#: Seeds are numpy seeds: integers in [0, 2^63).
MAX_SEED = 2**63 - 1
#: Region samples of a decomposition (20 000 by default; 10^6 take minutes and ~0.5 GiB).
MAX_REGION_SAMPLES = 1_000_000
#: Largest run: duration (s), stored control samples (duration / control period) and RK4 steps.
MAX_DURATION_S = 3600.0
MAX_RUN_SAMPLES = 2_000_000
MAX_RK4_STEPS = 200_000_000
#: Payload masses, kg (industrial arms carry up to ~2.3 t).
MAX_PAYLOAD_KG = 1.0e4
#: Scenarios of a campaign, and values of one grid (linspace) axis.
MAX_CAMPAIGN_SCENARIOS = 10_000_000
MAX_GRID_POINTS = 100_000


def check_real(value: Any, name: str, *, lo: float | None = None, hi: float | None = None,
               lo_open: bool = False, hi_open: bool = False) -> float:
    """``value`` as a finite float within [lo, hi] (open ends where asked); ConfigError naming ``name``."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}: must be a number (got {value!r})") from None
    if not math.isfinite(x):
        raise ConfigError(f"{name}: must be a finite number (got {value!r})")
    lo_bad = lo is not None and (x <= lo if lo_open else x < lo)
    hi_bad = hi is not None and (x >= hi if hi_open else x > hi)
    if lo_bad or hi_bad:
        raise ConfigError(f"{name}: must be in {_range_text(lo, hi, lo_open, hi_open)} (got {value!r})")
    return x


def check_int(value: Any, name: str, *, lo: int | None = None, hi: int | None = None) -> int:
    """``value`` as an int within [lo, hi]; ConfigError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"{name}: must be an integer (got {value!r})")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise ConfigError(f"{name}: must be an integer in {_range_text(lo, hi, False, False)} (got {value!r})")
    return int(value)


def _num(x) -> str:
    return str(x) if isinstance(x, int) else f"{x:g}"


def _range_text(lo, hi, lo_open, hi_open) -> str:
    a = "(-inf" if lo is None else ("(" if lo_open else "[") + _num(lo)
    b = "inf)" if hi is None else _num(hi) + (")" if hi_open else "]")
    return f"{a}, {b}"
