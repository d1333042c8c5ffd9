"""The 17 packaged thesis studies load, validate, plan in both modes and cover their thesis figures."""

from __future__ import annotations

import re

import pytest

from manipctl.studies.runner import Runner
from manipctl.studies.spec import load_thesis_studies, thesis_study_files

#: methods §9.2: study id -> thesis figure range (first, last) of its figure group.
SPEC_FIGURES = {1: ("4.2", "4.4"), 2: ("4.5", "4.6"), 3: ("4.7", "4.11"), 4: ("4.12", "4.19"),
                5: ("4.20", "4.25"), 6: ("4.26", "4.29"), 7: ("5.2", "5.7"), 8: ("5.8", "5.15"),
                9: ("5.16", "5.21"), 10: ("5.22", "5.25"), 11: ("5.26", "5.31"), 12: ("6.5", "6.9"),
                13: ("6.10", "6.14"), 14: ("6.15", "6.24"), 15: ("6.25", "6.30"), 16: ("6.31", "6.48"),
                17: ("6.49", "6.51")}


@pytest.fixture(scope="module")
def studies():
    return load_thesis_studies()


@pytest.fixture(scope="module")
def runner():
    return Runner()


def test_seventeen_studies_with_matching_file_names(studies):
    assert [s.id for s in studies] == list(range(1, 18))
    names = [f.name for f in thesis_study_files()]
    assert names == sorted(f"{s.slug}.yaml" for s in studies)


def test_every_study_states_section_figures_and_claims(studies):
    for s in studies:
        assert s.section and s.figure_numbers and s.title, s.slug
        assert s.claims, f"study {s.id} has no claim"
        assert s.figures, f"study {s.id} has no figure"
        for c in s.claims:
            assert c.expect in ("holds", "fails", "none")
            assert c.source, f"claim {c.id} names no source"


def test_figure_group_of_spec_9_2_is_covered_and_named_after_the_thesis(studies):
    for s in studies:
        first, last = SPEC_FIGURES[s.id]
        assert s.figure_numbers == f"{first}-{last}"
        chap = int(first.split(".")[0])
        want = {f"{chap}.{k}" for k in range(int(first.split(".")[1]), int(last.split(".")[1]) + 1)}
        have = {f.thesis for f in s.figures if f.thesis}
        assert have == want, f"study {s.id}: missing {sorted(want - have)}, extra {sorted(have - want)}"
        for f in s.figures:
            if f.thesis:
                c, k = f.thesis.split(".")
                assert f.file.startswith(f"fig{c}_{int(k):02d}_"), f.file
            else:  # extras carry a letter after the number of the figure they extend
                assert re.match(r"^fig\d_\d\d[a-z]_", f.file), f.file


def test_every_claim_and_figure_can_be_evaluated_in_both_modes(studies, runner):
    for s in studies:
        for quick in (False, True):
            planned = runner.plan(s, quick)  # raises ConfigError listing what cannot be evaluated
            assert planned


def test_quick_mode_drops_loads_but_keeps_the_verdicts_inputs(studies, runner):
    full = {s.id: runner.plan(s, False) for s in studies}
    quick = {s.id: runner.plan(s, True) for s in studies}
    for sid in full:
        assert len(quick[sid]) <= len(full[sid])
    # the payload studies 2, 4, 8, 14 run 0, 2.5 (the PUMA's rated payload), 10 and 20 kg in full; 4, 8, 14 keep
    # 0 and 20 kg in quick mode, study 2 keeps all four
    for sid in (2, 4, 8, 14):
        loads = {p.params.get("payload") for p in full[sid] if p.kind == "simulation"}
        assert loads == {0.0, 2.5, 10.0, 20.0}, sid
    for sid in (4, 8, 14):
        loads = {p.params.get("payload") for p in quick[sid] if p.kind == "simulation"}
        assert loads == {0.0, 20.0}, sid
    assert {p.params["payload"] for p in quick[2]} == {0.0, 2.5, 10.0, 20.0}
    assert all(p.scenario.step == 2e-4 for s in quick.values() for p in s if p.scenario is not None)
    assert all(p.scenario.step == 1e-4 for s in full.values() for p in s if p.scenario is not None)


def test_the_documented_configuration_is_what_the_behaviour_section_names(studies):
    s4 = next(s for s in studies if s.id == 4)
    local = s4.case("local")
    assert local.options["bounds"] == "ratio" and local.options["error_scaling"] == 100.0
    assert local.options["boundary_layer"] == "sampled" and not local.options.get("feedforward", False)
    assert s4.scenario["voltage_limit"] == 40
    literal = s4.case("literal")
    assert literal.options["bounds"] == "element" and literal.options["error_scaling"] is None
    assert literal.options["boundary_layer"] == "constant"
    assert all(s.payload_range == (0.0, 20.0) for s in studies if s.robot == "puma3" and s.id > 1)


def test_runs_shared_between_studies_are_planned_once(studies, runner):
    keys = [p.run_key for s in studies for p in runner.plan(s, False) if p.run_key]
    # the linear baseline at 10/20 kg is used by studies 2, 3, 4, 8, 12, 13, 14, 15, 17
    assert len(set(keys)) < len(keys)
    # ~105, 28 of study 17's payload sweep (0, 2.5, 5, 15 kg) and its 12 runs of the model-based baselines
    # (pd-gravity and computed torque at 0, 2.5, 5, 10, 15, 20 kg), and the rated 2.5 kg of the payload studies 2, 4,
    # 8, 14 (most shared with study 17), and study 15's linear + ff and matched-gain baselines on the perturbed
    # plants S0-S3 (8 runs; the unperturbed ones of studies 12-14 are shared with studies 4 and 17): 161 runs with
    # the encoder, and 64 of the ideal-sensing twins of the cases the 21 ideal lines select (shared between
    # studies as the encoder runs are): 225 planned today
    assert 210 <= len(set(keys)) <= 240


def test_claims_accounting_in_the_packaged_studies():
    """Sub-items name a claim that exists; a claim whose outcome can be 'no measurable difference' states no
    expectation (the runner's agreement reads holds / does not hold); the identities of the eta formula are
    checks, not findings."""
    from manipctl.studies.spec import load_packaged_studies

    claims = {c.id: c for s in load_packaged_studies() for c in s.claims}
    for c in claims.values():
        if c.rule.part_of is not None:
            assert c.rule.part_of in claims and claims[c.rule.part_of].rule.part_of is None, c.id
        if c.rule.resolution is not None:
            assert c.expect == "none", c.id
    assert {k for k, c in claims.items() if c.rule.counts == "check"} >= {"9a", "10a"}
    assert {k for k, c in claims.items() if c.rule.part_of == "3e"} == {"9b", "10d", "12c", "13c"}
    assert claims["8e"].rule.part_of == "4e"
    assert all(claims[k].rule.resolution == 0.01 for k in ("5c", "6b", "7b", "10c"))
