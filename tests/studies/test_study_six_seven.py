"""Study 21 (beyond the thesis: six and seven joints): the packaged file parses and plans in both modes (three
arms, their payloads, supplies and laws), and a reduced copy runs end to end on a six-joint arm with its
table, figure, certificates and claims."""

from __future__ import annotations

import numpy as np
import pytest

from manipctl.report.reproduce import run_studies
from manipctl.studies.runner import check_plan, plan_study
from manipctl.studies.spec import beyond_study_files, load_packaged_studies, load_study, study_from_dict

ARMS = {"puma560": ((0.0, 20.0), 40.0, {0.0, 2.5, 10.0, 20.0}),
        "ur5": ((0.0, 5.0), 48.0, {0.0, 2.5, 5.0}),
        "panda": ((0.0, 3.0), 48.0, {0.0, 1.5, 3.0})}
LAWS = {"linear": "linear", "matched": "matched-linear", "local": "local", "global": "global", "hier2": "hier2"}


def _packaged():
    (f,) = [f for f in beyond_study_files() if f.name.startswith("s21_")]
    return load_study(f)


def test_the_packaged_study_is_registered_with_the_next_id():
    s = _packaged()
    assert (s.id, s.slug) == (21, "s21_six_seven")
    ids = [st.id for st in load_packaged_studies()]
    assert 21 in ids and ids == sorted(ids) and ids[-1] == 21


@pytest.mark.parametrize("quick", [False, True])
def test_plans_every_law_on_every_arm(quick):
    s = _packaged()
    planned = plan_study(s, quick=quick)
    assert check_plan(s, planned) == []
    assert all(p.kind == "simulation" for p in planned)
    # ordinary cases: no varied parameter besides the payload, so the summary figures A and B draw them
    assert all(set(p.params) == {"payload"} for p in planned)
    seen = {}
    for p in planned:
        arm, law = p.case.split("_", 1)
        assert p.robot_ref == arm and p.options.controller == LAWS[law]
        rng, supply, loads = ARMS[arm]
        assert p.scenario.voltage_limit == supply and p.options.control_period_s == 1e-3
        assert p.params["payload"] in loads
        assert p.options.feedforward == (law != "linear")
        if law != "linear":
            assert (p.options.bounds, p.options.error_scaling, p.options.boundary_layer) == ("ratio", 100.0, "sampled")
        seen.setdefault(arm, set()).add(p.params["payload"])
    if quick:
        # 0 kg and the rated payload of each arm, the larger step and the shorter horizon
        assert seen == {"puma560": {0.0, 20.0}, "ur5": {0.0, 5.0}, "panda": {0.0, 3.0}}
        assert len(planned) == 3 * 5 * 2
        assert all(p.scenario.step == 2e-4 and p.scenario.duration == 2.5 for p in planned)
    else:
        assert seen == {arm: v[2] for arm, v in ARMS.items()}
        assert len(planned) == 5 * (4 + 3 + 3)
        assert all(p.scenario.step == 1e-4 and p.scenario.duration == 3.0 for p in planned)


def test_claims_state_no_expectation():
    s = _packaged()
    assert [c.id for c in s.claims] == [f"21{k}" for k in "abcdefgh"]
    assert all(c.expect == "none" for c in s.claims)


@pytest.fixture(scope="module")
def reduced(tmp_path_factory):
    """The packaged study cut to puma560's five laws at 0 kg, 0.4 s (the runner machinery, not its numbers)."""
    import yaml

    f = [f for f in beyond_study_files() if f.name.startswith("s21_")][0]
    data = yaml.safe_load(f.read_text(encoding="utf-8"))
    data["cases"] = {k: dict(v, loads=[0]) for k, v in data["cases"].items() if k.startswith("puma560_")}
    data["horizon"], data["step"] = 0.4, 2.0e-4
    data["tables"] = [dict(data["tables"][0], columns=data["tables"][0]["columns"][:1]),
                      dict(data["tables"][1], columns=data["tables"][1]["columns"][:1])]
    data["figures"] = [dict(data["figures"][2], select={"case": sorted(data["cases"]), "payload": 0})]
    keep = {"21b", "21d", "21f", "21g"}
    claims = []
    for c in data["claims"]:
        if c["id"] not in keep:
            continue
        rule = dict(c["rule"])
        if "pairs" in rule:
            rule["pairs"] = [p for p in rule["pairs"] if p[0].startswith("puma560_")]
        if "select" in rule:
            rule["select"] = dict(rule["select"], case=[k for k in rule["select"]["case"] if k.startswith("puma560_")])
        claims.append(dict(c, rule=rule))
    data["claims"] = claims
    study = study_from_dict(data, source="s21 reduced")
    out = tmp_path_factory.mktemp("s21") / "out"
    return run_studies([study], out, samples=500, figure_workers=0, store_timeseries=False), out


def test_reduced_study_runs_end_to_end(reduced):
    res, out = reduced
    (sr,) = res.results
    recs = {r.planned.case: r for r in sr.records}
    assert set(recs) == {f"puma560_{k}" for k in LAWS}
    assert all(r.status == "ok" and len(r.metrics["max_e_q"]) == 6 for r in recs.values())
    # the thesis certificate of every robust design is recorded, and it does not hold on puma560
    for k in ("local", "global", "hier2"):
        assert recs[f"puma560_{k}"].certificate["holds"] is False
    claims = {c.claim.id: c for c in sr.claims}
    assert claims["21b"].holds
    ratio = np.array(recs["puma560_local"].metrics["max_e_q"]) / np.array(recs["puma560_matched"].metrics["max_e_q"])
    assert claims["21d"].holds == bool(np.all(np.abs(ratio - 1.0) <= 0.01))
    table = (out / "six_seven.md").read_text(encoding="utf-8")
    assert "local + ff" in table and "linear baseline" in table
    assert (out / "six_seven_certificates.md").is_file()
    assert (out / "figures" / "fig21_03_puma560_max_error_by_joint.png").stat().st_size > 5_000
