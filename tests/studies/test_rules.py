"""The verdict rules on synthetic records: each rule type holds, fails, and behaves at its edge."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import pytest

from manipctl.errors import ConfigError
from manipctl.results.metrics import METRIC_NAMES
from manipctl.studies.rules import check_rule, evaluate_rule, parse_rule
from manipctl.studies.spec import TRAJECTORY_METRICS

JOINTS = ("waist", "shoulder", "elbow")
VALUE_NAMES = tuple(METRIC_NAMES) + TRAJECTORY_METRICS


@dataclass
class Rec:
    """A record with made-up metrics (SI) and certificate."""

    case: str
    params: dict
    metrics: dict
    certificate: dict = field(default_factory=dict)
    status: str = "ok"
    message: str = ""
    kind: str = "simulation"
    joints: tuple = JOINTS

    @property
    def label(self) -> str:
        return f"{self.case} {self.params}"


def rule(data: dict, cases=("a", "b", "lin")):
    problems: list[str] = []
    r = parse_rule(data, "rule", problems, list(cases), VALUE_NAMES)
    if problems:
        raise ConfigError("\n".join(problems))
    return r


def err(*mrad):
    return {"max_e_q": [v * 1e-3 for v in mrad]}


# -- bound ----------------------------------------------------------------------------------------
def test_bound_holds_fails_and_edge():
    recs = [Rec("a", {"payload": 0.0}, {"tv_u_per_s": [10.0, 50.0, 20.0]})]
    at_edge = evaluate_rule(rule({"type": "bound", "select": {"case": "a"}, "value": "tv_u_per_s", "op": "<=",
                                  "threshold": 50.0}), recs)
    assert at_edge.holds  # 50 <= 50
    assert at_edge.decisive.value == 50.0 and "shoulder" in at_edge.decisive.where
    strict = evaluate_rule(rule({"type": "bound", "select": {"case": "a"}, "value": "tv_u_per_s", "op": "<",
                                 "threshold": 50.0}), recs)
    assert not strict.holds
    below = evaluate_rule(rule({"type": "bound", "select": {"case": "a"}, "value": "tv_u_per_s", "op": "<=",
                                "threshold": 49.9}), recs)
    assert not below.holds and below.decisive.value == 50.0


def test_bound_any_quantifier_picks_the_best_item():
    recs = [Rec("a", {"payload": 0.0}, {"tv_u_per_s": [10.0, 60.0, 20.0]})]
    v = evaluate_rule(rule({"type": "bound", "select": {"case": "a"}, "value": "tv_u_per_s", "op": ">=",
                            "threshold": 55.0, "quantifier": "any"}), recs)
    assert v.holds and v.decisive.value == 60.0


def test_bound_over_several_values():
    recs = [Rec("a", {}, {"continuity_q": [1.0, 1.0, 1.0], "continuity_qd": [1.0, 7.0, 1.0]}, kind="trajectory")]
    v = evaluate_rule(rule({"type": "bound", "select": {"case": "a"}, "value": ["continuity_q", "continuity_qd"],
                            "op": "<=", "threshold": 1.001}), recs)
    assert not v.holds and v.decisive.value == 7.0 and "continuity_qd" in v.decisive.where
    assert len(v.items) == 6


def test_diverged_run_fails_a_bound_even_with_small_values():
    recs = [Rec("a", {"payload": 0.0}, {"tv_u_per_s": [1.0, 1.0, 1.0]}, status="diverged", message="boom")]
    v = evaluate_rule(rule({"type": "bound", "select": {"case": "a"}, "value": "tv_u_per_s", "op": "<=",
                            "threshold": 50.0}), recs)
    assert not v.holds and "diverged" in v.decisive.note


# -- ratio ----------------------------------------------------------------------------------------
def _pairs():
    return [Rec("a", {"payload": 0.0}, err(1.0, 2.0, 3.0)), Rec("a", {"payload": 20.0}, err(1.0, 4.0, 3.0)),
            Rec("lin", {"payload": 0.0}, err(10.0, 30.0, 30.0)), Rec("lin", {"payload": 20.0}, err(10.0, 40.0, 30.0))]


def test_ratio_pairs_by_payload_and_reports_the_worst_ratio():
    r = rule({"type": "ratio", "num": {"case": "a"}, "den": {"case": "lin"}, "value": "max_e_q", "op": "<=",
              "threshold": 0.1})
    v = evaluate_rule(r, _pairs())
    # a/lin: 0 kg 0.1, 0.0667, 0.1; 20 kg 0.1, 0.1, 0.1 -> holds at the edge (<= 0.1)
    assert v.holds
    assert v.decisive.value == pytest.approx(0.1)
    v2 = evaluate_rule(rule({"type": "ratio", "num": {"case": "a"}, "den": {"case": "lin"}, "value": "max_e_q",
                             "op": "<=", "threshold": 0.0999}), _pairs())
    assert not v2.holds


def test_ratio_pairing_uses_the_matching_payload_not_another():
    recs = _pairs()
    recs[3] = Rec("lin", {"payload": 20.0}, err(1.0, 1.0, 1.0))  # 20 kg baseline made tiny
    v = evaluate_rule(rule({"type": "ratio", "num": {"case": "a"}, "den": {"case": "lin"}, "value": "max_e_q",
                            "op": "<=", "threshold": 0.5}), recs)
    assert not v.holds
    assert v.decisive.value == pytest.approx(4.0) and "20.0" in v.decisive.where


def test_ratio_single_den_is_broadcast_and_any_quantifier():
    recs = [Rec("a", {"payload": 20.0}, {"tv_u_per_s": [10.0, 20.0, 16.0]}),
            Rec("a", {"payload": 0.0}, {"tv_u_per_s": [10.0, 10.0, 10.0]})]
    v = evaluate_rule(rule({"type": "ratio", "num": {"case": "a", "payload": 20}, "den": {"case": "a", "payload": 0},
                            "value": "tv_u_per_s", "op": ">=", "threshold": 1.5, "quantifier": "any"}), recs)
    assert v.holds and v.decisive.value == pytest.approx(2.0)
    v_all = evaluate_rule(rule({"type": "ratio", "num": {"case": "a", "payload": 20},
                                "den": {"case": "a", "payload": 0}, "value": "tv_u_per_s", "op": ">=",
                                "threshold": 1.5}), recs)
    assert not v_all.holds and v_all.decisive.value == pytest.approx(1.0)


def test_ratio_case_pairs():
    recs = [Rec("a", {"payload": 10.0}, err(1.0, 1.0, 1.0)), Rec("b", {"payload": 10.0}, err(2.0, 2.0, 2.0)),
            Rec("lin", {"payload": 10.0}, err(1.0, 1.0, 1.0))]
    v = evaluate_rule(rule({"type": "ratio", "pairs": [["a", "b"]], "value": "max_e_q", "op": "<=",
                            "threshold": 0.5}), recs)
    assert v.holds and v.decisive.value == pytest.approx(0.5) and "b" in v.decisive.where
    assert all("lin" not in i.where for i in v.items)


def test_ratio_within_a_resolution_of_one_decides_by_the_farthest_pair():
    """``op: within``: |ratio - 1| <= threshold (no measurable difference at that resolution)."""
    recs = [Rec("a", {"payload": 0.0}, err(1.0, 2.019, 3.0)), Rec("lin", {"payload": 0.0}, err(1.0, 2.0, 3.015))]
    r = rule({"type": "ratio", "num": {"case": "a"}, "den": {"case": "lin"}, "value": "max_e_q", "op": "within",
              "threshold": 0.01})
    v = evaluate_rule(r, recs)
    assert v.holds  # 1.0, 1.0095, 0.995
    assert v.decisive.value == pytest.approx(1.0095) and "shoulder" in v.decisive.where
    assert "within 1 ± 0.01" in r.describe()
    tight = evaluate_rule(rule({"type": "ratio", "num": {"case": "a"}, "den": {"case": "lin"}, "value": "max_e_q",
                                "op": "within", "threshold": 0.005}), recs)
    assert not tight.holds and tight.decisive.value == pytest.approx(1.0095)
    below = [Rec("a", {"payload": 0.0}, err(0.98, 2.0, 3.0)), Rec("lin", {"payload": 0.0}, err(1.0, 2.0, 3.0))]
    v_below = evaluate_rule(r, below)
    assert not v_below.holds and v_below.decisive.value == pytest.approx(0.98)  # two-sided


def test_ratio_with_a_diverged_den_fails():
    recs = _pairs()
    recs[2] = Rec("lin", {"payload": 0.0}, err(10.0, 30.0, 30.0), status="diverged")
    v = evaluate_rule(rule({"type": "ratio", "num": {"case": "a"}, "den": {"case": "lin"}, "value": "max_e_q",
                            "op": "<=", "threshold": 1.0}), recs)
    assert not v.holds


def test_ratio_plan_check_finds_unpaired_runs():
    recs = [Rec("a", {"payload": 10.0}, {}), Rec("lin", {"payload": 0.0}, {}), Rec("lin", {"payload": 20.0}, {})]
    probs = check_rule(rule({"type": "ratio", "num": {"case": "a"}, "den": {"case": "lin"}, "threshold": 1}), recs)
    assert probs and "no matching den run" in probs[0]


# -- spread, monotone -----------------------------------------------------------------------------
def test_spread_per_joint_edge():
    recs = _pairs()[:2]  # a at 0 / 20 kg: spread 0, 2, 0 mrad
    v = evaluate_rule(rule({"type": "spread", "select": {"case": "a"}, "over": "payload", "value": "max_e_q",
                            "op": "<=", "threshold": 2.0e-3}), recs)
    assert v.holds and v.decisive.value == pytest.approx(2.0e-3) and "shoulder" in v.decisive.where
    assert v.unit == "rad"
    v2 = evaluate_rule(rule({"type": "spread", "select": {"case": "a"}, "over": "payload", "value": "max_e_q",
                             "op": "<=", "threshold": 1.9e-3}), recs)
    assert not v2.holds


def test_spread_relative_to_a_reference():
    v = evaluate_rule(rule({"type": "spread", "select": {"case": "a"}, "reference": {"case": "lin"},
                            "over": "payload", "value": "max_e_q", "joints": ["shoulder"], "op": "<=",
                            "threshold": 0.2}), _pairs())
    assert v.holds and v.decisive.value == pytest.approx(0.2)  # 2 mrad / 10 mrad


def test_monotone_strict():
    recs = [Rec("a", {"payload": 20.0, "eps_scale": s}, err(e, e, e)) for s, e in
            ((1.0, 4.0), (0.1, 3.0), (0.01, 2.0), (0.001, 1.0))]
    inc = rule({"type": "monotone", "select": {"case": "a"}, "over": "eps_scale", "direction": "increasing",
                "value": "max_e_q"})
    v = evaluate_rule(inc, recs)
    assert v.holds and v.decisive.value == pytest.approx(4.0 / 3.0)
    recs[2] = Rec("a", {"payload": 20.0, "eps_scale": 0.01}, err(3.0, 2.0, 2.0))  # a tie on the waist
    v2 = evaluate_rule(inc, recs)
    assert not v2.holds and "waist" in v2.decisive.where and v2.decisive.value == pytest.approx(1.0)
    dec = rule({"type": "monotone", "select": {"case": "a"}, "over": "eps_scale", "direction": "decreasing",
                "value": "max_e_q"})
    assert not evaluate_rule(dec, recs).holds


def test_monotone_needs_two_points():
    recs = [Rec("a", {"payload": 20.0, "eps_scale": 1.0}, {})]
    probs = check_rule(rule({"type": "monotone", "select": {"case": "a"}, "over": "eps_scale",
                             "direction": "increasing"}), recs)
    assert probs and "needs at least 2" in probs[0]


# -- status, certificate, reference, inside_eta, proportional -------------------------------------
def test_status():
    recs = [Rec("a", {"payload": 0.0}, {}), Rec("a", {"payload": 20.0}, {}, status="diverged", message="t = 1 s")]
    v = evaluate_rule(rule({"type": "status", "select": {"case": "a"}}), recs)
    assert not v.holds and "1 of 2" in v.summary and "t = 1 s" in v.summary
    assert evaluate_rule(rule({"type": "status", "select": {"case": "a", "payload": 0}}), recs).holds


def test_certificate_requirements():
    c_bad = {"test_matrix_min_eig": -928.0, "comparison_m_matrix": False, "holds": False, "input_gain_kappa": None}
    c_good = {"test_matrix_min_eig": 0.2, "comparison_m_matrix": True, "holds": True, "input_gain_kappa": 0.93}
    recs = [Rec("a", {"payload": 0.0}, {}, c_bad), Rec("b", {"payload": 0.0}, {}, c_good)]
    req = [{"field": "test_matrix_min_eig", "op": ">", "value": 0}, {"field": "comparison_m_matrix", "value": True}]
    assert not evaluate_rule(rule({"type": "certificate", "select": {"case": "a"}, "require": req}), recs).holds
    assert evaluate_rule(rule({"type": "certificate", "select": {"case": "b"}, "require": req}), recs).holds
    kappa = rule({"type": "certificate", "select": {"case": ["a", "b"]},
                  "require": [{"field": "input_gain_kappa", "op": "<", "value": 1.0}]})
    v = evaluate_rule(kappa, recs)
    assert not v.holds and "not reported" in v.summary  # record a reports no kappa


def test_reference_tolerance():
    recs = [Rec("lin", {"payload": 0.0}, {"max_e_q": [0.0127, 0.0289, 0.0308], "final_e_q": [0.0, -0.00185, 0.0]})]
    ok = rule({"type": "reference", "tolerance": 0.05, "references": [
        {"select": {"case": "lin", "payload": 0}, "value": "max_e_q", "values": [0.0126, 0.0290, 0.0310]},
        {"select": {"case": "lin"}, "value": "final_e_q", "abs": True, "joints": ["shoulder"], "values": [0.00180]}]})
    v = evaluate_rule(ok, recs)
    assert v.holds and v.decisive.value == pytest.approx(abs(0.00185 - 0.0018) / 0.0018)
    tight = rule({"type": "reference", "tolerance": 0.01, "references": [
        {"select": {"case": "lin"}, "value": "final_e_q", "abs": True, "joints": ["shoulder"], "values": [0.00180]}]})
    assert not evaluate_rule(tight, recs).holds


def test_inside_eta():
    recs = [Rec("a", {"payload": 0.0}, err(0.1, 0.2, 0.3), {"eta": 0.003, "holds": True}),
            Rec("b", {"payload": 0.0}, err(0.1, 0.2, 0.3), {"eta": math.inf, "holds": False})]
    v = evaluate_rule(rule({"type": "inside_eta", "select": {"case": "a"}}), recs)
    assert v.holds and v.decisive.value == pytest.approx(0.1)  # worst joint 0.3 mrad / 3 mrad
    vb = evaluate_rule(rule({"type": "inside_eta", "select": {"case": "b"}}), recs)
    assert not vb.holds and "no finite certified radius" in vb.decisive.note


def test_proportional():
    eps_sets = [(0.25, 0.2, 0.54), (0.2, 0.15, 0.5), (0.6, 0.3, 0.7)]
    recs = [Rec("a", {"eps": e}, {}, {"eta": 4.9 * math.sqrt(sum(e))}, kind="design") for e in eps_sets]
    r = rule({"type": "proportional", "select": {"case": "a"}, "value": "cert.eta", "over": "eps",
              "transform": "sqrt_sum", "tolerance": 0.01})
    v = evaluate_rule(r, recs)
    assert v.holds and v.decisive.value == pytest.approx(0.0, abs=1e-12)
    recs[2].certificate["eta"] *= 1.02
    v2 = evaluate_rule(r, recs)
    assert not v2.holds and v2.decisive.value == pytest.approx(0.02)


# -- parsing --------------------------------------------------------------------------------------
@pytest.mark.parametrize("data, needle", [
    ({"type": "ratio", "den": {"case": "a"}, "threshold": 1}, "rule.num: missing"),
    ({"type": "bound", "select": {"case": "a"}}, "rule.threshold: missing"),
    ({"type": "bound", "select": {"case": "zz"}, "threshold": 1}, "unknown case 'zz'"),
    ({"type": "bound", "select": {"case": "a"}, "value": "max_error", "threshold": 1}, "unknown metric 'max_error'"),
    ({"type": "bound", "select": {"case": "a"}, "op": "=<", "threshold": 1}, "rule.op: must be one of"),
    ({"type": "monotone", "select": {"case": "a"}, "over": "payload"}, "rule.direction: missing"),
    ({"type": "certificate", "select": {"case": "a"}, "require": [{"field": "eta_max"}]}, "unknown certificate field"),
    ({"type": "magic"}, "rule.type: must be one of"),
    ({"type": "bound", "select": {"case": "a"}, "threshold": 1, "treshold": 2}, "rule.treshold: unknown field"),
])
def test_parse_errors_name_the_field(data, needle):
    with pytest.raises(ConfigError) as exc:
        rule(data)
    assert needle in str(exc.value)


# -- accounting: resolution, counts, part_of ------------------------------------------------------------
def test_resolution_turns_a_sub_resolution_decision_into_no_measurable_difference():
    recs = [Rec("a", {"payload": 0.0}, err(0.995, 1.0, 1.0)), Rec("b", {"payload": 0.0}, err(1.0, 2.0, 2.0))]
    base = {"type": "ratio", "num": {"case": "a"}, "den": {"case": "b"}, "op": "<", "threshold": 1.0}
    plain = evaluate_rule(rule(base), recs)
    assert plain.holds and plain.outcome == "holds"  # worst ratio 0.995 < 1
    coarse = evaluate_rule(rule(base | {"resolution": 0.01}), recs)
    assert coarse.holds and coarse.outcome == "no measurable difference"  # 0.5 % below 1 at a 1 % resolution
    assert "no measurable difference" in coarse.summary and "1 %" in coarse.rule_text
    fine = evaluate_rule(rule(base | {"resolution": 0.004}), recs)
    assert fine.outcome == "holds"  # 0.5 % is measured at a 0.4 % resolution
    recs[0] = Rec("a", {"payload": 0.0}, err(1.003, 1.0, 1.0))
    assert evaluate_rule(rule(base), recs).outcome == "does not hold"
    assert evaluate_rule(rule(base | {"resolution": 0.01}), recs).outcome == "no measurable difference"
    recs[0] = Rec("a", {"payload": 0.0}, err(1.05, 1.0, 1.0))
    assert evaluate_rule(rule(base | {"resolution": 0.01}), recs).outcome == "does not hold"  # 5 % is measured


def test_resolution_on_a_monotone_rule():
    recs = [Rec("a", {"q": q}, err(v, v, v)) for q, v in ((1, 6.536), (1.1, 6.518), (2, 6.372))]
    r = {"type": "monotone", "select": {"case": "a"}, "over": "q", "direction": "decreasing"}
    assert evaluate_rule(rule(r), recs).outcome == "holds"
    assert evaluate_rule(rule(r | {"resolution": 0.01}), recs).outcome == "no measurable difference"  # 0.3 % step


def test_counts_and_part_of_are_parsed_for_any_rule_type():
    r = rule({"type": "status", "select": {"case": "a"}, "part_of": "3e"})
    assert r.part_of == "3e" and r.counts == "finding"
    assert rule({"type": "monotone", "select": {"case": "a"}, "over": "q", "direction": "decreasing",
                 "counts": "check"}).counts == "check"


@pytest.mark.parametrize("data, needle", [
    ({"type": "status", "select": {"case": "a"}, "resolution": 0.01}, "resolution: only for"),
    ({"type": "ratio", "num": {"case": "a"}, "den": {"case": "b"}, "op": "within", "threshold": 0.01,
      "resolution": 0.01}, "states its resolution as its threshold"),
    ({"type": "bound", "select": {"case": "a"}, "threshold": 1.0, "resolution": 2}, "must lie in (0, 1)"),
    ({"type": "status", "select": {"case": "a"}, "counts": "finding-ish"}, "counts: must be one of"),
    ({"type": "status", "select": {"case": "a"}, "part_of": 3}, "part_of: must be a claim id"),
])
def test_accounting_parse_errors(data, needle):
    with pytest.raises(ConfigError) as exc:
        rule(data)
    assert needle in str(exc.value)


def test_accounting_counts_findings_sub_items_and_checks_apart():
    from types import SimpleNamespace as NS

    from manipctl.report.accounting import account, agrees, summary_line

    def claim(cid, holds, expect="none", **rk):
        v = evaluate_rule(rule({"type": "bound", "select": {"case": "a"}, "value": "tv_u_per_s", "op": "<=",
                                "threshold": 1.0 if holds else -1.0, **rk}),
                          [Rec("a", {"payload": 0.0}, {"tv_u_per_s": [0.0, 0.0, 0.0]})])
        c = NS(id=cid, text=cid, expect=expect, rule=rule({"type": "bound", "select": {"case": "a"},
                                                           "value": "tv_u_per_s", "threshold": 1.0, **rk}))
        return NS(claim=c, verdict=v, holds=v.holds)

    head, sub_early = claim("3e", False, "fails"), claim("2x", False, part_of="3e")
    results = [NS(study=NS(id=2), claims=[sub_early, claim("2y", True, counts="check")]),
               NS(study=NS(id=3), claims=[head, claim("3f", True, "holds")]),
               NS(study=NS(id=9), claims=[claim("9b", False, part_of="3e"), claim("9c", True, part_of="7z"),
                                          claim("9d", True, part_of="7z")])]
    acc = account(results)
    assert [f.head.claim.id for f in acc.findings] == ["3e", "3f", "9c"]  # 7z absent: 9c stands for it
    assert acc.findings[0].ids == ["3e", "2x", "9b"] and acc.findings[2].ids == ["9c", "9d"]
    assert [c.claim.id for _, c in acc.checks] == ["2y"]
    assert acc.part_of == {"2x": "3e", "9b": "3e", "9d": "9c"}
    assert agrees(head) is True and agrees(sub_early) is None
    assert summary_line(results) == ("7 claims: 3 findings (2 hold, 1 do not hold), 3 sub-items of those findings, "
                                     "1 checks of the implementation (1 pass); 2 stated expectations, 2 agree with "
                                     "the verdict.")


def test_an_empty_envelope_is_named_as_such():
    """An envelope search that certified nothing (envelope_hi None beside its searched range) fails a
    requirement on envelope_hi with that reason, not as a field the design does not report."""
    c = {"holds": False, "envelope_lo": 0.0, "envelope_hi": None, "envelope_searched": [0.0, 20.0]}
    r = rule({"type": "certificate", "select": {"case": "a"},
              "require": [{"field": "envelope_hi", "op": ">=", "value": 2.5}]})
    v = evaluate_rule(r, [Rec("a", {"payload": 0.0}, {}, c)])
    assert not v.holds and "no certified range" in v.summary and "not reported" not in v.summary
    c["envelope_hi"] = 3.0
    assert evaluate_rule(r, [Rec("a", {"payload": 0.0}, {}, c)]).holds
