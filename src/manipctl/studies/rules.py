"""The verdict rules of a study: a small declarative language over the records of its runs.

A *record* is one run (or one design, or the desired trajectory) of a study, with the parameters
that produced it (``case``, ``payload`` and the case's varied parameter), its status, its per-joint
metrics (:data:`manipctl.results.metrics.METRIC_NAMES`) and its design's certificate. A rule selects
records and decides a claim from their values; its result is a :class:`Verdict` that says whether
the claim holds, the number that decides it (the worst case over everything the rule checks), and
every item it checked.

Values
------
``value`` names a per-joint metric (``max_e_q``, ``tv_u_per_s``, ... in SI units; the effort split's
``rms_u_robust``, ``tv_feedback_per_s``, ``hf_feedback_fraction``, ... of :mod:`manipctl.results.effort`; or a trajectory
metric of a ``trajectory`` case: ``peak_qd``, ``continuity_q``, ...; the pick-up metrics
``max_e_q_after_change``, ``recovery_time``, ``recovery_tol`` of :mod:`manipctl.results.pickup` for a run
whose scenario has a ``payload_change``) or a certificate field
``cert.<field>`` (``cert.eta``, ``cert.test_matrix_min_eig``, ``cert.input_gain_kappa``, ...).
``abs: true`` takes absolute values (for the signed ``final_e_q``). ``joints`` is ``all`` (every
joint is its own item; the default), ``worst`` (the largest value over the joints) or a list of
joint names.

Rule types
----------
==============  =========================================================================================
``bound``       ``value op threshold`` for every selected record (and joint).
``ratio``       ``value(num) / value(den) op threshold``; each ``num`` record is paired with the ``den``
                record of equal parameters (``match``: the parameter names to compare; default all
                parameters the two share except ``case``; a single ``den`` record pairs with all).
``spread``      ``max - min`` of the value across the ``over`` parameter (default ``payload``), per group
                of records that agree on every other parameter; ``op threshold``. With ``reference``
                (a selection) the spread is divided by the reference's spread.
``monotone``    along ``over`` (ascending), the value is strictly ``increasing`` or ``decreasing``;
                the deciding number is the worst ratio of consecutive values.
``status``      every selected run has status ``expect_status`` (default ``ok``).
``certificate`` every ``require`` entry ``{field, op, value}`` holds for every selected design.
``reference``   ``|value - reference| / |reference| <= tolerance`` for each listed reference.
``inside_eta``  the run's error (default worst-joint ``max_e_q``) divided by its design's certified
                radius eta is ``<= threshold`` (default 1), and the certificate holds.
``proportional``  ``value / f(over)`` is the same for every record within ``tolerance`` (relative
                spread max/min - 1), ``f`` = ``sqrt_sum`` (square root of the sum of a vector
                parameter, e.g. eta proportional to sqrt(sum eps)), ``sqrt`` or ``identity``.
==============  =========================================================================================

``op`` is one of ``<=``, ``<``, ``>=``, ``>`` or ``within`` (``|value - 1| <= threshold``: e.g. a ratio with
no measurable difference from 1 at the resolution ``threshold``).

Accounting (any rule type)
--------------------------
``counts: check`` marks a claim that checks the implementation (e.g. an algebraic identity of the eta
formula) rather than stating a finding: the report lists it apart from the findings. ``part_of: <claim
id>`` makes a claim a sub-item of another claim's finding (the same result seen in another study): the
report counts the finding once. ``resolution`` (ratio, monotone and bound rules with ``<``, ``<=``, ``>``,
``>=``) is the smallest relative difference that counts as measured: when the deciding number lies within
``threshold x (1 ± resolution)`` the outcome is *no measurable difference* instead of holds / does not hold
(e.g. ``resolution: 0.01`` for a strict ``< 1`` ratio decided by 0.3 %).

``quantifier`` (``all`` by default, or ``any``) says whether every item or at least one must pass.
A run that diverged fails every item it is part of, except in ``status`` rules and where the rule
says ``include_diverged: true``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np

from manipctl.checks import boolean, choice, number

__all__ = [
    "COUNTS",
    "OPS",
    "OUTCOMES",
    "RULE_TYPES",
    "Item",
    "RecordLike",
    "Rule",
    "Selection",
    "Verdict",
    "check_rule",
    "evaluate_rule",
    "param_equal",
    "parse_rule",
    "parse_selection",
    "rename_cases",
    "rule_selections",
    "select",
    "unmeasurable",
]

RULE_TYPES = ("bound", "ratio", "spread", "monotone", "status", "certificate", "reference", "inside_eta",
              "proportional")
OPS = ("<=", "<", ">=", ">", "==", "!=")
#: The comparisons of bound, ratio and spread rules; ``within`` is ``|value - 1| <= threshold`` (a ratio with
#: no measurable difference from 1 at the stated resolution).
RULE_OPS = OPS[:4] + ("within",)
_QUANTIFIERS = ("all", "any")
_DIRECTIONS = ("increasing", "decreasing")
_TRANSFORMS = ("sqrt_sum", "sqrt", "identity", "sum")
_CERT_FIELDS = ("test_matrix_min_eig", "effective_min_eig", "eta", "eta_original", "holds", "comparison_m_matrix",
                "rho_system_ok", "input_gain_kappa", "kappa", "R", "spectral_radius",
                # the LMI certificate of a case with ``certify`` (eta is then the largest joint's radius)
                "decay_rate", "region_contains_ball", "bounds_rigorous", "u_bound_max", "thesis_holds",
                "thesis_eta",
                # its certified payload envelope (``certify.envelope``)
                "envelope_lo", "envelope_hi", "envelope_limited")
#: Parameters whose single value is a vector (a flat list in a selection is one value).
VECTOR_PARAMS = ("eps", "poles", "beta", "lyapunov_q", "perturbation")
#: Relative tolerance of parameter equality in selections (payloads, eps values, periods).
PARAM_RTOL = 1e-9


class RecordLike(Protocol):
    """What a rule reads from a record."""

    case: str
    kind: str
    label: str
    params: Mapping[str, Any]
    status: str
    message: str
    joints: Sequence[str]
    metrics: Mapping[str, Any]
    certificate: Mapping[str, Any]


# ------------------------------------------------------------------------------------------------
# selections
# ------------------------------------------------------------------------------------------------
def param_equal(a: Any, b: Any) -> bool:
    """Parameter equality: numbers within :data:`PARAM_RTOL`, sequences element-wise, else ``==``."""
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b or a == b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        fa, fb = float(a), float(b)
        return fa == fb or abs(fa - fb) <= PARAM_RTOL * max(abs(fa), abs(fb))
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(param_equal(x, y) for x, y in zip(a, b))
    return a == b


@dataclass(frozen=True)
class Selection:
    """Which records a rule, figure or table uses.

    ``cases`` (None: every case) and ``where``: pairs (parameter, allowed values); a record is selected
    when its case is listed and each named parameter equals one of the allowed values.
    """

    cases: tuple[str, ...] | None = None
    where: tuple[tuple[str, tuple[Any, ...]], ...] = ()

    def matches(self, record: RecordLike) -> bool:
        if self.cases is not None and record.case not in self.cases:
            return False
        for key, allowed in self.where:
            if key not in record.params:
                return False
            if not any(param_equal(record.params[key], v) for v in allowed):
                return False
        return True

    def describe(self) -> str:
        parts = []
        if self.cases is not None:
            parts.append("+".join(self.cases))
        for key, allowed in self.where:
            parts.append(f"{key}=" + "|".join(_fmt_param(v) for v in allowed))
        return ", ".join(parts) if parts else "all runs"


def select(records: Sequence[RecordLike], selection: Selection) -> list[RecordLike]:
    """The records matching ``selection``, in their order."""
    return [r for r in records if selection.matches(r)]


def _fmt_param(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, (list, tuple)):
        return "(" + ", ".join(_fmt_param(x) for x in v) + ")"
    return str(v)


def _freeze(v: Any) -> Any:
    if isinstance(v, list):
        return tuple(_freeze(x) for x in v)
    return v


def parse_selection(data: Any, path: str, problems: list[str], case_names: Sequence[str] | None = None) -> Selection:
    """Parse ``{case: NAME or [NAMES], PARAM: VALUE or [VALUES], ...}`` (a bare string is a case name)."""
    if data is None:
        return Selection()
    if isinstance(data, str):
        data = {"case": data}
    if not isinstance(data, Mapping):
        problems.append(f"{path}: must be a mapping like {{case: NAME, payload: 20}} (got {data!r})")
        return Selection()
    cases = None
    where = []
    for key, val in data.items():
        key = str(key)
        if key == "case":
            names = [val] if isinstance(val, str) else val
            if not isinstance(names, list) or not names or not all(isinstance(x, str) for x in names):
                problems.append(f"{path}.case: must be a case name or a list of case names (got {val!r})")
                continue
            if case_names is not None:
                for nm in names:
                    if nm not in case_names:
                        problems.append(f"{path}.case: unknown case {nm!r} (cases: {', '.join(case_names)})")
            cases = tuple(names)
        else:
            if key in VECTOR_PARAMS:
                # a flat list of numbers is ONE vector value; a list of lists is several
                vals = val if (isinstance(val, list) and val and isinstance(val[0], (list, str))) else [val]
            else:
                vals = val if isinstance(val, list) else [val]
            if not vals:
                problems.append(f"{path}.{key}: needs at least one value")
                continue
            where.append((key, tuple(_freeze(v) for v in vals)))
    return Selection(cases=cases, where=tuple(where))


# ------------------------------------------------------------------------------------------------
# rules
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Rule:
    """One parsed verdict rule (see the module docstring for the types and their fields)."""

    type: str
    select: Selection = field(default_factory=Selection)
    value: str = "max_e_q"
    values: tuple[str, ...] = ()
    pairs: tuple[tuple[str, str], ...] | None = None
    abs: bool = False
    joints: Any = "all"  # "all" | "worst" | tuple of joint names
    op: str = "<="
    threshold: float = 0.0
    quantifier: str = "all"
    num: Selection | None = None
    den: Selection | None = None
    match: tuple[str, ...] | None = None
    over: str = "payload"
    direction: str = "decreasing"
    reference: Selection | None = None
    expect_status: str = "ok"
    require: tuple[tuple[str, str, Any], ...] = ()
    references: tuple[tuple[Selection, str, bool, Any, tuple[float, ...]], ...] = ()
    tolerance: float = 0.0
    transform: str = "identity"
    include_diverged: bool = False
    counts: str = "finding"
    part_of: str | None = None
    resolution: float | None = None

    # -- description ----------------------------------------------------------------------------
    def describe(self) -> str:
        """A one-line human-readable statement of what the rule checks."""
        text = self._describe()
        if self.resolution is not None:
            text += f"; a difference below {self.resolution * 100:.3g} % of the threshold is not measurable"
        return text

    def _describe(self) -> str:
        v = ", ".join(_value_name(x, self.abs) for x in (self.values or (self.value,)))
        j = _joints_text(self.joints)
        q = "" if self.quantifier == "all" else " (at least one)"
        t = self.type
        if t == "bound":
            return f"{v} {self.op} {_num(self.threshold)} for {self.select.describe()}{j}{q}"
        if t == "ratio":
            m = f" (paired by {', '.join(self.match)})" if self.match else " (paired by equal parameters)"
            if self.pairs:
                m = " (cases paired " + ", ".join(f"{a}/{b}" for a, b in self.pairs) + "; equal parameters)"
            cmp = (f"within 1 ± {_num(self.threshold)}" if self.op == "within"
                   else f"{self.op} {_num(self.threshold)}")
            return f"{v} of [{self.num.describe()}] / [{self.den.describe()}]{m} {cmp}{j}{q}"
        if t == "spread":
            ref = f" divided by the spread of [{self.reference.describe()}]" if self.reference else ""
            return (f"spread (max - min) of {v} over {self.over} for [{self.select.describe()}]{ref} "
                    f"{self.op} {_num(self.threshold)}{j}{q}")
        if t == "monotone":
            return f"{v} strictly {self.direction} in {self.over} for [{self.select.describe()}]{j}{q}"
        if t == "status":
            return f"every run of [{self.select.describe()}] ends with status '{self.expect_status}'"
        if t == "certificate":
            reqs = "; ".join(f"{f} {op} {_num(val)}" for f, op, val in self.require)
            return f"certificate of [{self.select.describe()}]: {reqs}"
        if t == "reference":
            return (f"relative deviation of {v} from the reference values <= {_num(self.tolerance)} "
                    f"({len(self.references)} references)")
        if t == "inside_eta":
            return (f"{v} / eta of the design {self.op} {_num(self.threshold)} for [{self.select.describe()}]"
                    f"{j}, with a certificate that holds")
        if t == "proportional":
            return (f"{v} / {self.transform}({self.over}) equal within a relative spread of "
                    f"{_num(self.tolerance)} for [{self.select.describe()}]")
        return t  # pragma: no cover


def _num(x: Any) -> str:
    if isinstance(x, bool):
        return str(x).lower()
    if isinstance(x, (int, float)):
        return f"{x:.4g}"
    return str(x)


def _value_name(value: str, absolute: bool) -> str:
    return f"|{value}|" if absolute else value


def _joints_text(joints: Any) -> str:
    if joints == "all":
        return ", every joint"
    if joints == "worst":
        return ", worst joint"
    return ", joint " + "/".join(joints)


#: Outcomes of a verdict (:attr:`Verdict.outcome`).
OUTCOMES = ("holds", "does not hold", "no measurable difference")
#: What a claim counts as in the report (the rule's ``counts``).
COUNTS = ("finding", "check")
_ACCOUNT_KEYS = {"counts", "part_of", "resolution"}
_RESOLUTION_TYPES = ("ratio", "monotone", "bound")

_RULE_KEYS = {
    "bound": {"select", "value", "abs", "joints", "op", "threshold", "quantifier", "include_diverged"},
    "ratio": {"num", "den", "match", "pairs", "value", "abs", "joints", "op", "threshold", "quantifier", "include_diverged"},
    "spread": {"select", "value", "abs", "joints", "op", "threshold", "quantifier", "over", "reference",
               "include_diverged"},
    "monotone": {"select", "value", "abs", "joints", "over", "direction", "quantifier", "include_diverged"},
    "status": {"select", "expect_status"},
    "certificate": {"select", "require", "quantifier"},
    "reference": {"references", "tolerance", "quantifier", "include_diverged"},
    "inside_eta": {"select", "value", "abs", "joints", "op", "threshold", "quantifier", "include_diverged"},
    "proportional": {"select", "value", "over", "transform", "tolerance", "include_diverged"},
}


def _number(v: Any, path: str, problems: list[str], *, nonneg: bool = False) -> float:
    x = number(v, path, problems, nonneg=nonneg)
    return 0.0 if x is None else x


def _value_spec(v: Any, path: str, problems: list[str], value_names: Sequence[str]) -> str:
    if not isinstance(v, str):
        problems.append(f"{path}: must be a metric name or cert.<field> (got {v!r})")
        return "max_e_q"
    if v.startswith("cert."):
        if v[5:] not in _CERT_FIELDS:
            problems.append(f"{path}: unknown certificate field {v[5:]!r} (one of {', '.join(_CERT_FIELDS)})")
        return v
    if v not in value_names:
        problems.append(f"{path}: unknown metric {v!r} (one of {', '.join(value_names)}, or cert.<field>)")
    return v


def parse_rule(data: Any, path: str, problems: list[str], case_names: Sequence[str],
               value_names: Sequence[str]) -> Rule | None:
    """Parse and validate a rule mapping; problems are appended as ``path.field: message`` lines."""
    if not isinstance(data, Mapping):
        problems.append(f"{path}: must be a mapping with a 'type' (one of {', '.join(RULE_TYPES)})")
        return None
    t = data.get("type")
    if t not in RULE_TYPES:
        problems.append(f"{path}.type: must be one of {', '.join(RULE_TYPES)} (got {t!r})")
        return None
    allowed = _RULE_KEYS[t] | {"type"} | _ACCOUNT_KEYS
    for key in data:
        if key not in allowed:
            problems.append(f"{path}.{key}: unknown field for a '{t}' rule (allowed: {', '.join(sorted(allowed))})")
    kw: dict[str, Any] = {"type": t}
    if "counts" in data:
        kw["counts"] = choice(data["counts"], COUNTS, f"{path}.counts", problems)
    if "part_of" in data:
        if not isinstance(data["part_of"], str) or not data["part_of"]:
            problems.append(f"{path}.part_of: must be a claim id, e.g. 3e (got {data['part_of']!r})")
        else:
            kw["part_of"] = data["part_of"]
    if "resolution" in data:
        if t not in _RESOLUTION_TYPES:
            problems.append(f"{path}.resolution: only for {', '.join(_RESOLUTION_TYPES)} rules")
        elif data.get("op") == "within":
            problems.append(f"{path}.resolution: an 'op: within' rule states its resolution as its threshold")
        else:
            r = _number(data["resolution"], f"{path}.resolution", problems, nonneg=True)
            if not 0 < r < 1:
                problems.append(f"{path}.resolution: must lie in (0, 1), a relative difference (got {r!r})")
            kw["resolution"] = r
    sel = lambda key: parse_selection(data.get(key), f"{path}.{key}", problems, case_names)
    if "select" in _RULE_KEYS[t]:
        kw["select"] = sel("select")
    if "value" in data:
        raw = data["value"]
        if isinstance(raw, list) and t in ("bound", "ratio", "inside_eta"):
            if not raw:
                problems.append(f"{path}.value: an empty list")
            vals = tuple(_value_spec(x, f"{path}.value[{k}]", problems, value_names) for k, x in enumerate(raw))
            kw["values"] = vals
            kw["value"] = vals[0] if vals else "max_e_q"
        else:
            kw["value"] = _value_spec(raw, f"{path}.value", problems, value_names)
    elif t in ("proportional",):
        kw["value"] = "cert.eta"
    if "abs" in data:
        kw["abs"] = boolean(data["abs"], f"{path}.abs", problems, default=bool(data["abs"]))
    if "include_diverged" in data:
        kw["include_diverged"] = bool(data["include_diverged"])
    j = data.get("joints", "worst" if t == "inside_eta" else "all")
    if isinstance(j, str) and j in ("all", "worst"):
        kw["joints"] = j
    elif isinstance(j, list) and j and all(isinstance(x, str) for x in j):
        kw["joints"] = tuple(j)
    else:
        problems.append(f"{path}.joints: must be 'all', 'worst' or a list of joint names (got {j!r})")
    if "op" in data:
        kw["op"] = choice(data["op"], RULE_OPS, f"{path}.op", problems)
    if "threshold" in data:
        kw["threshold"] = _number(data["threshold"], f"{path}.threshold", problems)
    elif t in ("bound", "ratio", "spread"):
        problems.append(f"{path}.threshold: missing (a '{t}' rule compares with a threshold)")
    elif t == "inside_eta":
        kw["threshold"] = 1.0
    if "quantifier" in data:
        kw["quantifier"] = choice(data["quantifier"], _QUANTIFIERS, f"{path}.quantifier", problems)
    if t == "ratio":
        pairs = data.get("pairs")
        if pairs is not None:
            if (not isinstance(pairs, list) or not pairs
                    or not all(isinstance(x, list) and len(x) == 2 and all(isinstance(y, str) for y in x) for x in pairs)):
                problems.append(f"{path}.pairs: must be a list of [num_case, den_case] pairs (got {pairs!r})")
                pairs = None
            else:
                for a, b in pairs:
                    for nm in (a, b):
                        if nm not in case_names:
                            problems.append(f"{path}.pairs: unknown case {nm!r} (cases: {', '.join(case_names)})")
                kw["pairs"] = tuple((a, b) for a, b in pairs)
        for key in ("num", "den"):
            if key not in data and pairs is None:
                problems.append(f"{path}.{key}: missing (a ratio rule needs num and den selections, or pairs)")
            kw[key] = sel(key)
        if pairs is not None:
            kw["num"] = _restrict(kw["num"], tuple(a for a, _ in pairs))
            kw["den"] = _restrict(kw["den"], tuple(b for _, b in pairs))
        if "match" in data:
            m = data["match"]
            if not isinstance(m, list) or not all(isinstance(x, str) for x in m):
                problems.append(f"{path}.match: must be a list of parameter names (got {m!r})")
            else:
                kw["match"] = tuple(m)
    if t in ("spread", "monotone", "proportional"):
        over = data.get("over", "payload")
        if not isinstance(over, str):
            problems.append(f"{path}.over: must be a parameter name (got {over!r})")
        else:
            kw["over"] = over
    if t == "spread" and "reference" in data:
        kw["reference"] = sel("reference")
    if t == "monotone":
        if "direction" not in data:
            problems.append(f"{path}.direction: missing (increasing or decreasing)")
        kw["direction"] = choice(data.get("direction", "decreasing"), _DIRECTIONS, f"{path}.direction", problems)
    if t == "status":
        kw["expect_status"] = choice(data.get("expect_status", "ok"), ("ok", "diverged"),
                                      f"{path}.expect_status", problems)
    if t == "certificate":
        req = data.get("require")
        out = []
        if not isinstance(req, list) or not req:
            problems.append(f"{path}.require: must be a non-empty list of {{field, op, value}}")
        else:
            for k, r in enumerate(req):
                p = f"{path}.require[{k}]"
                if not isinstance(r, Mapping) or set(r) - {"field", "op", "value"} or "field" not in r:
                    problems.append(f"{p}: must be a mapping {{field, op, value}} (got {r!r})")
                    continue
                f = r["field"]
                if f not in _CERT_FIELDS:
                    problems.append(f"{p}.field: unknown certificate field {f!r} (one of {', '.join(_CERT_FIELDS)})")
                op = choice(r.get("op", "=="), OPS, f"{p}.op", problems)
                val = r.get("value", True)
                if not isinstance(val, (bool, int, float)):
                    problems.append(f"{p}.value: must be a number or true/false (got {val!r})")
                out.append((f, op, val))
        kw["require"] = tuple(out)
    if t == "reference":
        refs = data.get("references")
        out = []
        if not isinstance(refs, list) or not refs:
            problems.append(f"{path}.references: must be a non-empty list of {{select, value, values}}")
        else:
            for k, r in enumerate(refs):
                p = f"{path}.references[{k}]"
                if not isinstance(r, Mapping):
                    problems.append(f"{p}: must be a mapping {{select, value, joints, values, abs}}")
                    continue
                bad = set(r) - {"select", "value", "joints", "values", "abs"}
                if bad:
                    problems.append(f"{p}: unknown field(s) {', '.join(sorted(bad))}")
                s = parse_selection(r.get("select"), f"{p}.select", problems, case_names)
                v = _value_spec(r.get("value", "max_e_q"), f"{p}.value", problems, value_names)
                jj = r.get("joints", "all")
                if not (jj == "all" or (isinstance(jj, list) and all(isinstance(x, str) for x in jj))):
                    problems.append(f"{p}.joints: must be 'all' or a list of joint names (got {jj!r})")
                    jj = "all"
                vals = r.get("values")
                if not isinstance(vals, list) or not vals:
                    problems.append(f"{p}.values: must be a non-empty list of numbers")
                    vals = []
                nums = tuple(_number(x, f"{p}.values[{i}]", problems) for i, x in enumerate(vals))
                if jj != "all" and len(nums) != len(jj):
                    problems.append(f"{p}.values: {len(nums)} values for {len(jj)} joints")
                out.append((s, v, bool(r.get("abs", False)), jj if jj == "all" else tuple(jj), nums))
        kw["references"] = tuple(out)
        kw["tolerance"] = _number(data.get("tolerance", 0.05), f"{path}.tolerance", problems, nonneg=True)
    if t == "proportional":
        kw["transform"] = choice(data.get("transform", "identity"), _TRANSFORMS, f"{path}.transform", problems)
        kw["tolerance"] = _number(data.get("tolerance", 0.01), f"{path}.tolerance", problems, nonneg=True)
    return Rule(**kw)


def rule_selections(rule: Rule) -> list[Selection]:
    """Every selection ``rule`` reads: its two sides (ratio rules) or its selection, any reference and the
    ``references`` of an inside-eta rule."""
    if rule.num is not None or rule.den is not None:
        sels = [rule.num, rule.den, rule.reference]
    else:
        sels = [rule.select, rule.reference]
    return [s for s in sels + [r[0] for r in rule.references] if s is not None]


def rename_cases(rule: Rule, names: Mapping[str, str]) -> Rule:
    """``rule`` with every case its selections and ``pairs`` name replaced by ``names[case]`` (cases not in
    ``names`` kept)."""

    def sel(s: Selection | None) -> Selection | None:
        if s is None or s.cases is None:
            return s
        return replace(s, cases=tuple(names.get(c, c) for c in s.cases))

    pairs = None if rule.pairs is None else tuple((names.get(a, a), names.get(b, b)) for a, b in rule.pairs)
    return replace(rule, select=sel(rule.select), num=sel(rule.num), den=sel(rule.den),
                   reference=sel(rule.reference), pairs=pairs,
                   references=tuple((sel(r[0]), *r[1:]) for r in rule.references))


def _restrict(sel: Selection, cases: tuple[str, ...]) -> Selection:
    keep = tuple(dict.fromkeys(cases)) if sel.cases is None else tuple(c for c in sel.cases if c in cases)
    return Selection(cases=keep, where=sel.where)


# ------------------------------------------------------------------------------------------------
# plan-time check (records with parameters, no results yet)
# ------------------------------------------------------------------------------------------------
def check_rule(rule: Rule, records: Sequence[RecordLike]) -> list[str]:
    """Problems that make ``rule`` impossible to evaluate on ``records`` (checked before any run)."""
    out = []
    t = rule.type
    if t == "ratio":
        nums, dens = select(records, rule.num), select(records, rule.den)
        if not nums:
            out.append(f"num selects no run ({rule.num.describe()})")
        if not dens:
            out.append(f"den selects no run ({rule.den.describe()})")
        if nums and dens:
            for r in nums:
                if _partner(r, _paired(r, dens, rule), rule.match) is None:
                    out.append(f"num run '{r.label}' has no matching den run ({rule.den.describe()})")
        return out
    if t == "reference":
        for k, (s, *_rest) in enumerate(rule.references):
            n = len(select(records, s))
            if n != 1:
                out.append(f"references[{k}] selects {n} runs ({s.describe()}); it must select exactly one")
        return out
    recs = select(records, rule.select)
    if not recs:
        out.append(f"select matches no run ({rule.select.describe()})")
        return out
    if t in ("spread", "monotone", "proportional"):
        missing = [r.label for r in recs if rule.over not in r.params]
        if missing:
            out.append(f"runs without parameter '{rule.over}': {', '.join(missing)}")
            return out
        if t in ("spread", "monotone"):
            for key, grp in _groups(recs, rule.over).items():
                if len(grp) < 2:
                    out.append(f"group {dict(key)} has {len(grp)} value(s) of '{rule.over}'; needs at least 2")
        elif len(recs) < 2:
            out.append(f"needs at least 2 records (got {len(recs)})")
        if t == "spread" and rule.reference is not None and not select(records, rule.reference):
            out.append(f"reference selects no run ({rule.reference.describe()})")
    return out


def _groups(recs: Sequence[RecordLike], over: str) -> dict[tuple, list[RecordLike]]:
    groups: dict[tuple, list[RecordLike]] = {}
    for r in recs:
        key = (("case", r.case),) + tuple(sorted((k, _hashable(v)) for k, v in r.params.items() if k != over))
        groups.setdefault(key, []).append(r)
    return groups


def _hashable(v: Any) -> Any:
    if isinstance(v, (list, tuple)):
        return tuple(_hashable(x) for x in v)
    if isinstance(v, float):
        return round(v, 12)
    return v


def _paired(r: RecordLike, dens: Sequence[RecordLike], rule: Rule) -> list[RecordLike]:
    if not rule.pairs:
        return list(dens)
    allowed = {b for a, b in rule.pairs if a == r.case}
    return [d for d in dens if d.case in allowed]


def _partner(r: RecordLike, dens: Sequence[RecordLike], match: tuple[str, ...] | None) -> RecordLike | None:
    if len(dens) == 1:
        return dens[0]
    keys = match if match is not None else tuple(k for k in r.params if k != "case")
    found = []
    for d in dens:
        shared = [k for k in keys if k in d.params] if match is None else list(keys)
        if match is not None and any(k not in d.params or k not in r.params for k in keys):
            continue
        if not shared:
            continue
        if all(param_equal(r.params[k], d.params[k]) for k in shared):
            found.append(d)
    return found[0] if len(found) == 1 else None


# ------------------------------------------------------------------------------------------------
# evaluation
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Item:
    """One checked item: where (runs, joint), the value compared, and whether it passes."""

    where: str
    value: float | None
    ok: bool
    note: str = ""

    def to_dict(self) -> dict:
        return {"where": self.where, "value": _json_float(self.value), "ok": self.ok, "note": self.note}


@dataclass(frozen=True)
class Verdict:
    """The result of a rule: ``holds`` and the deciding item (worst case under ``all``, best under ``any``)."""

    holds: bool
    rule_text: str
    quantity: str
    decisive: Item | None
    threshold: float | None
    op: str | None
    items: tuple[Item, ...]
    summary: str
    unit: str = ""
    #: ``holds``, ``does not hold`` or ``no measurable difference`` (the deciding number within the rule's
    #: resolution of its threshold); ``holds`` is then the comparison's raw result.
    outcome: str = ""

    def __post_init__(self):
        if not self.outcome:
            object.__setattr__(self, "outcome", "holds" if self.holds else "does not hold")

    def to_dict(self) -> dict:
        return {"holds": self.holds, "outcome": self.outcome, "rule": self.rule_text, "quantity": self.quantity, "unit": self.unit,
                "decisive": None if self.decisive is None else self.decisive.to_dict(),
                "threshold": _json_float(self.threshold), "op": self.op, "summary": self.summary,
                "items": [i.to_dict() for i in self.items]}


def _json_float(v: Any) -> Any:
    if isinstance(v, bool) or v is None:
        return v
    if isinstance(v, (int, float)):
        f = float(v)
        return f if math.isfinite(f) else ("inf" if f > 0 else ("-inf" if f < 0 else None))
    return v


def _compare(a: float, op: str, b: float) -> bool:
    if a is None or (isinstance(a, float) and math.isnan(a)):
        return False
    if op == "within":
        return abs(a - 1.0) <= b
    return {"<=": a <= b, "<": a < b, ">=": a >= b, ">": a > b, "==": a == b, "!=": a != b}[op]


def _values(rec: RecordLike, value: str, absolute: bool) -> tuple[list[str], np.ndarray]:
    """(labels, values): per joint for a metric, a single entry for a certificate field."""
    if value.startswith("cert."):
        v = rec.certificate.get(value[5:]) if rec.certificate else None
        arr = np.array([np.nan if v is None else float(v)])
        labels = [""]
    else:
        raw = rec.metrics.get(value) if rec.metrics else None
        if raw is None:
            raw = [None] * len(rec.joints)
        arr = np.array([np.nan if x is None else float(x) for x in raw])
        labels = list(rec.joints)
    if absolute:
        arr = np.abs(arr)
    return labels, arr


def _pick(labels: list[str], arr: np.ndarray, joints: Any) -> list[tuple[str, float]]:
    if labels == [""]:
        return [("", float(arr[0]))]
    if joints == "worst":
        if np.all(np.isnan(arr)):
            return [("worst joint", math.nan)]
        k = int(np.nanargmax(arr))
        return [(f"worst joint ({labels[k]})", float(arr[k]))]
    if joints == "all":
        return [(lab, float(v)) for lab, v in zip(labels, arr)]
    out = []
    for j in joints:
        if j not in labels:
            out.append((j, math.nan))
        else:
            out.append((j, float(arr[labels.index(j)])))
    return out


def _diverged(rec: RecordLike) -> bool:
    return rec.kind == "simulation" and rec.status != "ok"


def _join(*parts: str) -> str:
    return ", ".join(p for p in parts if p)


def _decide(items: list[Item], quantifier: str, op: str | None, larger_is_worse: bool | None) -> tuple[bool, Item | None]:
    if not items:
        return False, None
    if quantifier == "all":
        holds = all(i.ok for i in items)
        failing = [i for i in items if not i.ok]
        pool = failing if failing else items
    else:
        holds = any(i.ok for i in items)
        passing = [i for i in items if i.ok]
        pool = passing if passing else items
    finite = [i for i in pool if i.value is not None and not (isinstance(i.value, float) and math.isnan(i.value))]
    if not finite:
        return holds, pool[0]
    if op == "within":  # the deciding item is the farthest from 1 (under all), the closest (under any)
        dist = (lambda i: abs(i.value - 1.0)) if quantifier == "all" else (lambda i: -abs(i.value - 1.0))
        return holds, max(finite, key=dist)
    if larger_is_worse is None:
        return holds, finite[0]
    worst_first = (quantifier == "all") == larger_is_worse
    key = (lambda i: i.value) if worst_first else (lambda i: -i.value)
    return holds, max(finite, key=key)


def _larger_worse(op: str) -> bool | None:
    return True if op in ("<=", "<") else False if op in (">=", ">") else None


def evaluate_rule(rule: Rule, records: Sequence[RecordLike]) -> Verdict:
    """Evaluate ``rule`` on ``records`` (the study's records, with results)."""
    t = rule.type
    items: list[Item] = []
    vname = "/".join(_value_name(x, rule.abs) for x in (rule.values or (rule.value,)))
    quantity = vname
    op, thr = rule.op, rule.threshold
    larger_worse = _larger_worse(op)

    names = rule.values or (rule.value,)
    many = len(names) > 1
    if t == "bound":
        for r in select(records, rule.select):
            for name in names:
                labels, arr = _values(r, name, rule.abs)
                for j, v in _pick(labels, arr, rule.joints):
                    where = _join(r.label, _value_name(name, rule.abs) if many else "", j)
                    if _diverged(r) and not rule.include_diverged:
                        items.append(Item(where, v, False, f"run diverged: {r.message}"))
                    else:
                        items.append(Item(where, v, _compare(v, op, thr)))
    elif t == "ratio":
        quantity = f"ratio of {vname}"
        dens = select(records, rule.den)
        for r in select(records, rule.num):
            d = _partner(r, _paired(r, dens, rule), rule.match)
            if d is None:
                items.append(Item(r.label, None, False, "no matching den run"))
                continue
            for name in names:
                ln, an = _values(r, name, rule.abs)
                ld, ad = _values(d, name, rule.abs)
                pn, pd = _pick(ln, an, rule.joints), _pick(ld, ad, rule.joints)
                for (jn, vn), (_jd, vd) in zip(pn, pd):
                    ratio = vn / vd if vd not in (0.0,) and not math.isnan(vd) else math.nan
                    where = _join(f"{r.label} / {d.label}", _value_name(name, rule.abs) if many else "", jn)
                    if (_diverged(r) or _diverged(d)) and not rule.include_diverged:
                        items.append(Item(where, ratio, False, "a run diverged"))
                    else:
                        items.append(Item(where, ratio, _compare(ratio, op, thr),
                                          f"{vn:.4g} / {vd:.4g}"))
    elif t == "spread":
        quantity = f"spread of {vname} over {rule.over}" + (" (relative to reference)" if rule.reference else "")
        recs = select(records, rule.select)
        ref_spread = None
        if rule.reference is not None:
            ref_groups = _groups(select(records, rule.reference), rule.over)
            ref_spread = [_spread(g, rule) for g in ref_groups.values()]
        for key, grp in _groups(recs, rule.over).items():
            labels, spreads, bad = _spread(grp, rule)
            name = grp[0].case + " over " + "/".join(_fmt_param(g.params[rule.over]) for g in grp)
            for k, (j, s) in enumerate(zip(labels, spreads)):
                if ref_spread:
                    rs = ref_spread[0][1][k]
                    val = s / rs if rs else math.nan
                else:
                    val = s
                if bad and not rule.include_diverged:
                    items.append(Item(_join(name, j), val, False, "a run diverged"))
                else:
                    items.append(Item(_join(name, j), val, _compare(val, op, thr)))
    elif t == "monotone":
        quantity = f"consecutive ratio of {vname} along {rule.over}"
        recs = select(records, rule.select)
        larger_worse = rule.direction == "decreasing"
        for key, grp in _groups(recs, rule.over).items():
            grp = sorted(grp, key=lambda g: _sort_key(g.params[rule.over]))
            name = grp[0].case + f" along {rule.over} = " + " -> ".join(_fmt_param(g.params[rule.over]) for g in grp)
            per = [_pick(*_values(g, rule.value, rule.abs), rule.joints) for g in grp]
            bad = any(_diverged(g) for g in grp) and not rule.include_diverged
            for k in range(len(per[0])):
                ys = [p[k][1] for p in per]
                j = per[0][k][0]
                steps = [(b / a) if a else (math.inf if b > 0 else -math.inf if b < 0 else 1.0)
                         for a, b in zip(ys[:-1], ys[1:])]
                if rule.direction == "increasing":
                    ok = all(b > a for a, b in zip(ys[:-1], ys[1:]))
                    val = min(steps)
                else:
                    ok = all(b < a for a, b in zip(ys[:-1], ys[1:]))
                    val = max(steps)
                vals = " -> ".join(f"{y:.4g}" for y in ys)
                items.append(Item(_join(name, j), val, ok and not bad,
                                  ("a run diverged; " if bad else "") + f"values {vals}"))
        op, thr = (">", 1.0) if rule.direction == "increasing" else ("<", 1.0)
    elif t == "status":
        quantity = "run status"
        for r in select(records, rule.select):
            ok = r.status == rule.expect_status
            items.append(Item(r.label, 1.0 if ok else 0.0, ok, r.message or r.status))
        n_bad = sum(not i.ok for i in items)
        holds = bool(items) and n_bad == 0
        bad = [i for i in items if not i.ok]
        dec = bad[0] if bad else (items[0] if items else None)
        summary = (f"all {len(items)} runs ended '{rule.expect_status}'" if holds else
                   f"{n_bad} of {len(items)} runs did not end '{rule.expect_status}': "
                   + "; ".join(f"{i.where}: {i.note}" for i in bad[:3]))
        return Verdict(holds, rule.describe(), quantity, dec, None, None, tuple(items), summary)
    elif t == "certificate":
        quantity = "certificate"
        seen = set()
        for r in select(records, rule.select):
            dkey = getattr(r, "design_key", None) or r.label
            if dkey in seen:
                continue
            seen.add(dkey)
            for f, fop, val in rule.require:
                got = r.certificate.get(f) if r.certificate else None
                if got is None:
                    note = ("no certified range: not even [lo, lo + tol] holds" if f == "envelope_hi" and r.certificate
                            and "envelope_searched" in r.certificate else "not reported by the design")
                    items.append(Item(_join(r.label, f), None, False, note))
                    continue
                if isinstance(val, bool) or isinstance(got, bool):
                    ok = _compare(bool(got), fop, bool(val)) if fop in ("==", "!=") else False
                    items.append(Item(_join(r.label, f), float(bool(got)), ok, f"{f} = {str(bool(got)).lower()}"))
                else:
                    items.append(Item(_join(r.label, f), float(got), _compare(float(got), fop, float(val)),
                                      f"{f} = {float(got):.4g} (needs {fop} {_num(val)})"))
        holds, dec = _decide(items, rule.quantifier, None, None)
        bad = [i for i in items if not i.ok]
        dec = bad[0] if (bad and rule.quantifier == "all") else dec
        summary = "; ".join(f"{i.where}: {i.note}" for i in (bad or items)[:4])
        return Verdict(holds, rule.describe(), quantity, dec, None, None, tuple(items), summary)
    elif t == "reference":
        quantity = "relative deviation from the reference"
        op, thr = "<=", rule.tolerance
        larger_worse = True
        for s, value, absolute, jj, nums in rule.references:
            recs = select(records, s)
            if len(recs) != 1:
                items.append(Item(s.describe(), None, False, f"selects {len(recs)} runs"))
                continue
            r = recs[0]
            labels, arr = _values(r, value, absolute)
            pairs = list(zip(labels, arr)) if jj == "all" else [(j, arr[labels.index(j)] if j in labels else math.nan)
                                                                for j in jj]
            for (j, v), ref in zip(pairs, nums):
                dev = abs(v - ref) / abs(ref) if ref else math.nan
                bad = _diverged(r) and not rule.include_diverged
                items.append(Item(_join(r.label, _value_name(value, absolute), j), dev, (not bad) and _compare(dev, "<=", thr),
                                  f"measured {v:.5g}, reference {ref:.5g}"))
    elif t == "inside_eta":
        quantity = f"{vname} / eta"
        for r in select(records, rule.select):
            labels, arr = _values(r, rule.value, rule.abs)
            eta_all = r.certificate.get("eta") if r.certificate else None
            per_joint = r.certificate.get("eta_joints") if r.certificate else None
            holds_c = bool(r.certificate.get("holds")) if r.certificate else False
            etas = {}
            if per_joint is not None and len(per_joint) == len(labels) and all(e is not None for e in per_joint):
                # an LMI certificate: each joint has its own radius, so "worst" is the worst ratio
                eta_arr = np.asarray(per_joint, float)
                ratio_arr = np.asarray(arr, float) / eta_arr
                picked = _pick(labels, ratio_arr, rule.joints)
                pairs = []
                for j, _ in picked:
                    lab = j[len("worst joint ("):-1] if j.startswith("worst joint (") else j
                    k = labels.index(lab) if lab in labels else None
                    pairs.append((j, math.nan if k is None else float(arr[k])))
                    etas[j] = None if k is None else float(eta_arr[k])
            else:
                pairs = _pick(labels, arr, rule.joints)
            for j, v in pairs:
                eta = etas.get(j, eta_all)
                if eta is None or not math.isfinite(float(eta)) or eta <= 0:
                    items.append(Item(_join(r.label, j), None, False, f"no finite certified radius (eta = {eta})"))
                    continue
                ratio = v / float(eta)
                note = f"error {v:.4g}, eta {float(eta):.4g}" + ("" if holds_c else "; certificate does not hold")
                ok = _compare(ratio, op, thr) and holds_c and (not _diverged(r) or rule.include_diverged)
                items.append(Item(_join(r.label, j), ratio, ok, note))
    elif t == "proportional":
        quantity = f"{vname} / {rule.transform}({rule.over})"
        recs = select(records, rule.select)
        ratios = []
        for r in recs:
            _, arr = _values(r, rule.value, rule.abs)
            v = float(arr[0]) if rule.value.startswith("cert.") else float(np.nanmax(arr))
            x = _transform(r.params.get(rule.over), rule.transform)
            ratios.append((r, v / x if x else math.nan))
        vals = np.array([q for _, q in ratios], float)
        finite = np.isfinite(vals) & (vals > 0)
        if len(vals) >= 2 and finite.all():
            spread = float(vals.max() / vals.min() - 1.0)
        else:
            spread = math.nan
        for r, q in ratios:
            items.append(Item(r.label, q, bool(np.isfinite(q)), ""))
        holds = bool(math.isfinite(spread) and spread <= rule.tolerance)
        dec = Item(f"{len(ratios)} records", spread, holds,
                   "ratios " + ", ".join(f"{q:.5g}" for _, q in ratios))
        summary = (f"relative spread of {quantity} = {_fmt_val(spread)} "
                   f"({'<=' if holds else 'not <='} {rule.tolerance:g})")
        return Verdict(holds, rule.describe(), f"relative spread of {quantity}", dec, rule.tolerance, "<=",
                       tuple(items), summary)
    holds, dec = _decide(items, rule.quantifier, op, larger_worse)
    summary = _summary(quantity, dec, op, thr, holds, len(items), rule.quantifier)
    unit = _unit(rule.value) if t in ("bound", "spread") and not rule.values else ""
    outcome = ""
    if rule.resolution is not None and unmeasurable(dec, thr, rule.resolution):
        outcome = "no measurable difference"
        summary += (f"; within {rule.resolution:.2g} (relative) of {thr:g}: no measurable difference at that "
                    "resolution")
    return Verdict(holds, rule.describe(), quantity, dec, thr, op, tuple(items), summary, unit, outcome)


def unmeasurable(dec: Item | None, threshold: float | None, resolution: float) -> bool:
    """True when the deciding number lies within ``threshold x (1 ± resolution)`` (strictly inside)."""
    if dec is None or threshold is None or dec.value is None or not threshold:
        return False
    v = float(dec.value)
    return math.isfinite(v) and abs(v / float(threshold) - 1.0) < resolution


def _unit(value: str) -> str:
    """SI unit of a value name ('' for certificate fields and trajectory metrics without one)."""
    if value.startswith("cert."):
        return "rad" if value in ("cert.eta", "cert.eta_original") else ""
    from manipctl.results.metrics import METRIC_UNITS

    traj = {"peak_qd": "rad/s", "peak_qdd": "rad/s^2", "peak_qddd": "rad/s^3", "final_qd": "rad/s",
            "final_qdd": "rad/s^2", "travel": "rad"}
    u = METRIC_UNITS.get(value, traj.get(value, ""))
    return "" if u == "1" else u


def _spread(grp: Sequence[RecordLike], rule: Rule) -> tuple[list[str], list[float], bool]:
    per = [_pick(*_values(g, rule.value, rule.abs), rule.joints) for g in grp]
    labels = [p[0] for p in per[0]]
    spreads = []
    for k in range(len(labels)):
        ys = np.array([p[k][1] for p in per])
        spreads.append(float(np.max(ys) - np.min(ys)) if np.all(np.isfinite(ys)) else math.nan)
    bad = any(_diverged(g) for g in grp)
    return labels, spreads, bad


def _sort_key(v: Any) -> Any:
    if isinstance(v, (int, float)):
        return float(v)
    if isinstance(v, (list, tuple)):
        return float(np.sum(np.asarray(v, float)))
    return str(v)


def _transform(x: Any, how: str) -> float:
    if x is None:
        return math.nan
    a = np.asarray(x, dtype=float)
    if how == "sqrt_sum":
        return float(np.sqrt(a.sum()))
    if how == "sum":
        return float(a.sum())
    if how == "sqrt":
        return float(np.sqrt(a)) if a.ndim == 0 else math.nan
    return float(a) if a.ndim == 0 else math.nan


def _fmt_val(v: Any) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, float) and math.isnan(v):
        return "nan"
    return f"{v:.4g}"


def _summary(quantity: str, dec: Item | None, op: str, thr: float, holds: bool, n: int, quantifier: str) -> str:
    if dec is None:
        return "nothing to check"
    which = "worst" if quantifier == "all" else "best"
    rel = op if holds else {"<=": ">", "<": ">=", ">=": "<", ">": "<="}.get(op, "not " + op)
    target = f"1 ± {thr:g}" if op == "within" else f"{thr:g}"
    note = f" [{dec.note}]" if dec.note else ""
    return f"{which} {quantity} = {_fmt_val(dec.value)} ({dec.where}) {rel} {target}; {n} items checked{note}"
