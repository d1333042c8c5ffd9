"""One way to check a configuration file: the problems of a study, campaign or scenario file, each one line.

The parsers of study files (:mod:`manipctl.studies.spec`, :mod:`manipctl.studies.rules`) and campaign files
(:mod:`manipctl.campaigns.spec`) collect every problem of a file before they stop, and write each as

    <source>: <field path>: <rule> (got <value>)

(``designs[1].controller: must be one of linear, ... (got 'lqr')``), the value shown by :func:`show`, as the
robot files' pydantic schema does (:mod:`manipctl.description.schema`). :class:`Problems` collects them; the
field checks below append to it and return the value they accept (or None). A :class:`Scenario
<manipctl.simulation.scenario.Scenario>` (built from a study's or campaign's scenario fields, the command
line's flags or Python) runs the same checks and stops at its first problem (:func:`first_problem`), raised
as the field's :class:`~manipctl.errors.ScenarioFieldError`; the parsers relay it under their own path.
"""

from __future__ import annotations

import math
import numbers
import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from manipctl.errors import ConfigError

__all__ = ["NOTHING", "Problems", "boolean", "choice", "first_problem", "integer", "line", "number", "show", "string",
           "unknown"]

#: ``value`` of a problem that names no value (a missing field, a conflict between two fields).
NOTHING = object()
#: The longest value shown in a message, characters.
SHOW_CHARS = 60


def show(v: Any) -> str:
    """``repr(v)`` on one line (an array's line breaks as spaces), cut to :data:`SHOW_CHARS` characters."""
    t = repr(v).replace("\n", " ")
    return t if len(t) <= SHOW_CHARS else t[:SHOW_CHARS - 3] + "..."


def line(path: str, rule: str, value: Any = NOTHING) -> str:
    """``<path>: <rule> (got <value>)`` (without the value when it is :data:`NOTHING`; ``path`` empty: the
    file itself)."""
    head = f"{path}: " if path else ""
    return head + rule + ("" if value is NOTHING else f" (got {show(value)})")


class Problems(list):
    """The problems of one file, in the order found: lines ``<field path>: <rule> (got <value>)``; the source
    is prefixed when they are raised."""

    def add(self, path: str, rule: str, value: Any = NOTHING) -> None:
        self.append(line(path, rule, value))

    def raise_for(self, source: str) -> None:
        """A :class:`~manipctl.errors.ConfigError` with every problem, one per line, each prefixed by
        ``source``; nothing when there is none."""
        if self:
            raise ConfigError("\n".join(f"{source}: {p}" for p in self))


def unknown(data: Mapping, allowed: Sequence[str], path: str, problems: list[str]) -> None:
    """One problem per key of ``data`` that ``allowed`` does not list."""
    for key in data:
        if key not in allowed:
            where = f"{path}.{key}" if path else str(key)
            problems.append(line(where, f"unknown field (allowed: {', '.join(allowed)})"))


def number(v: Any, path: str, problems: list[str], *, positive: bool = False, nonneg: bool = False,
           hi: float | None = None) -> float | None:
    """A finite real number (not a bool), optionally > 0, >= 0 and <= ``hi``; None if it is not a number or
    above ``hi``."""
    t = type(v)
    real = t is float or t is int or (t is not bool and isinstance(v, numbers.Real))  # float, int: no ABC check
    if not real or not math.isfinite(float(v)):
        problems.append(line(path, "must be a finite number", v))
        return None
    x = float(v)
    if positive and x <= 0:
        problems.append(line(path, "must be > 0", v))
    if nonneg and x < 0:
        problems.append(line(path, "must be >= 0", v))
    if hi is not None and x > hi:
        problems.append(line(path, f"must be <= {hi:g}", v))
        return None
    return x


def integer(v: Any, path: str, problems: list[str], lo: int, hi: int | None = None, default: Any = None) -> Any:
    """An integer (not a bool) in [lo, hi] (hi None: no upper bound); ``default`` if it is not one."""
    if not isinstance(v, numbers.Integral) or isinstance(v, bool) or v < lo:
        problems.append(line(path, f"must be an integer >= {lo}", v))
        return default
    if hi is not None and v > hi:
        problems.append(line(path, f"must be an integer <= {hi}", v))
        return default
    return int(v)


def choice(v: Any, allowed: Sequence[str], path: str, problems: list[str], default: Any = None) -> Any:
    """``v`` if ``allowed`` lists it, else ``default`` (None: the first allowed value)."""
    if v not in allowed:
        problems.append(line(path, f"must be one of {', '.join(map(str, allowed))}", v))
        return allowed[0] if default is None else default
    return v


def boolean(v: Any, path: str, problems: list[str], default: Any = None) -> Any:
    """``v`` if it is true or false (a numpy bool too), as a Python bool; else ``default``."""
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    problems.append(line(path, "must be true or false", v))
    return default


def first_problem(check, value: Any, **kwargs: Any) -> tuple[Any, str | None]:
    """``check(value, path="", problems=..., **kwargs)`` (one of the checks above, its other arguments by
    name) for a caller that stops at the first problem: ``(its result, the first problem's rule and value, or
    None)``."""
    problems: list[str] = []
    out = check(value, path="", problems=problems, **kwargs)
    return out, (problems[0] if problems else None)


def string(v: Any, path: str, problems: list[str], *, required: bool = True, pattern: re.Pattern | None = None) -> str:
    """A non-empty string (``required`` False: None gives ''), optionally of letters, digits, '_', '-', '.'
    (``pattern``); '' if it is not one."""
    if v is None and not required:
        return ""
    if not isinstance(v, str) or (required and not v.strip()):
        problems.append(line(path, "must be a non-empty string", v))
        return ""
    if pattern is not None and not pattern.match(v):
        problems.append(line(path, "must use letters, digits, '_', '-', '.' only", v))
    return v
