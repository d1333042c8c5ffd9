"""Claim accounting: findings (each counted once, with its sub-items), checks of the implementation, and
expectations, counted apart.

A claim's rule says what it counts as (:mod:`manipctl.studies.rules`, "Accounting"): by default a
*finding*; ``counts: check`` marks a check of the implementation (an algebraic identity of the eta
formula, say), listed apart; ``part_of: <id>`` makes it a sub-item of that claim's finding (the same
result seen in another study). When the head claim of a finding is not in the report (a partial run),
the first of its sub-items that is stands for it. A verdict's *outcome* is ``holds``, ``does not hold``
or ``no measurable difference`` (the deciding number within the rule's stated resolution of its
threshold); an expectation agrees only with a decided outcome.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

__all__ = ["Accounting", "Finding", "account", "agrees", "counts_as", "outcome", "summary_line"]


def outcome(c) -> str:
    """``holds``, ``does not hold`` or ``no measurable difference``."""
    return getattr(c.verdict, "outcome", "") or ("holds" if c.holds else "does not hold")


def agrees(c) -> bool | None:
    """Whether the outcome agrees with the stated expectation (None without one; False when the outcome is
    'no measurable difference': the expectation is not confirmed)."""
    if c.claim.expect == "none":
        return None
    o = outcome(c)
    if o == "no measurable difference":
        return False
    return (o == "holds") == (c.claim.expect == "holds")


def counts_as(c) -> str:
    return getattr(c.claim.rule, "counts", "finding") or "finding"


@dataclass
class Finding:
    """A finding: its head claim (study id, ClaimResult) and the sub-items that report the same result."""

    study: int
    head: Any
    parts: list[tuple[int, Any]] = field(default_factory=list)

    @property
    def ids(self) -> list[str]:
        return [self.head.claim.id] + [c.claim.id for _, c in self.parts]


@dataclass
class Accounting:
    findings: list[Finding]
    checks: list[tuple[int, Any]]
    claims: int
    #: claim id -> the head id of the finding it is a sub-item of
    part_of: dict[str, str]

    def outcomes(self) -> dict[str, int]:
        out = {"holds": 0, "does not hold": 0, "no measurable difference": 0}
        for f in self.findings:
            out[outcome(f.head)] += 1
        return out

    def expectations(self, results: Sequence[Any]) -> tuple[int, int]:
        """(claims with a stated expectation, of them agreeing)."""
        a = [agrees(c) for r in results for c in r.claims]
        a = [x for x in a if x is not None]
        return len(a), sum(a)


def account(results: Sequence[Any]) -> Accounting:
    """The findings, checks and sub-items of the claims of ``results`` (in report order)."""
    all_claims = [(res.study.id, c) for res in results for c in res.claims]
    present = {c.claim.id for _, c in all_claims}
    findings: dict[str, Finding] = {}  # keyed by the head claim's id (or the absent head's)
    pending: dict[str, list[tuple[int, Any]]] = {}
    checks: list[tuple[int, Any]] = []
    for sid, c in all_claims:
        if counts_as(c) == "check":
            checks.append((sid, c))
            continue
        head = getattr(c.claim.rule, "part_of", None)
        key = head if head else c.claim.id
        if key in findings:
            findings[key].parts.append((sid, c))
        elif head and head != c.claim.id and head in present:
            pending.setdefault(key, []).append((sid, c))  # the head comes later in the report
        else:
            findings[key] = Finding(sid, c)
    pos = {id(c): k for k, (_, c) in enumerate(all_claims)}
    for key, parts in pending.items():
        findings[key].parts.extend(parts)
        findings[key].parts.sort(key=lambda p: pos[id(p[1])])  # in report order
    part_of = {c.claim.id: f.head.claim.id for f in findings.values() for _, c in f.parts}
    return Accounting(findings=list(findings.values()), checks=checks, claims=len(all_claims), part_of=part_of)


def summary_line(results: Sequence[Any]) -> str:
    """The one-line count: findings by outcome, sub-items, checks, expectations."""
    acc = account(results)
    o = acc.outcomes()
    n_sub = sum(len(f.parts) for f in acc.findings)
    n_checks_ok = sum(1 for _, c in acc.checks if outcome(c) == "holds")
    n_exp, n_agree = acc.expectations(results)
    nmd = o["no measurable difference"]
    return (f"{acc.claims} claims: {len(acc.findings)} findings ({o['holds']} hold, {o['does not hold']} do not hold"
            + (f", {nmd} no measurable difference" if nmd else "") + f"), {n_sub} sub-items of those findings, "
            + f"{len(acc.checks)} checks of the implementation ({n_checks_ok} pass); {n_exp} stated expectations, "
            + f"{n_agree} agree with the verdict.")
