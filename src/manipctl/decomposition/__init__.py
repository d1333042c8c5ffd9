"""Decomposition of model B into uncertain third-order subsystems, with bounds (methods §3)."""

from manipctl.decomposition.bounds import BOUNDS_MODES, Decomposition, Interval, SubsystemConstants, decompose
from manipctl.decomposition.interval import decompose_interval, enclose
from manipctl.decomposition.region import OperatingRegion, region_from_limits, region_from_trajectory

__all__ = ["BOUNDS_MODES", "Decomposition", "Interval", "SubsystemConstants", "decompose", "OperatingRegion",
           "region_from_limits", "region_from_trajectory", "enclose", "decompose_interval"]
