"""Studies run each design at the period it was made for: a case may vary the control period (study 19)."""

from __future__ import annotations

import pytest

from manipctl.studies.runner import plan_study
from manipctl.studies.spec import load_packaged_studies


@pytest.fixture(scope="module")
def studies():
    return {s.id: s for s in load_packaged_studies()}


@pytest.mark.parametrize("quick", [False, True])
def test_a_varied_control_period_is_the_period_of_the_design_and_of_its_runs(studies, quick):
    runs = [p for p in plan_study(studies[19], quick=quick)
            if p.kind == "simulation" and "control_period_s" in p.params]
    periods = set()
    for p in runs:
        assert p.scenario.control_period == p.options.control_period_s == p.params["control_period_s"]
        periods.add(p.params["control_period_s"])
        assert p.scenario.delay == p.case.endswith("_delay")
    assert periods == {1e-4, 1e-3, 2e-3, 5e-3}
    assert len(runs) == 6 * 4


@pytest.mark.parametrize("quick", [False, True])
def test_a_varied_measurement_delay_is_the_delay_of_the_runs_at_the_studys_period(studies, quick):
    """Study 19's measurement-delay cases: each run reads the plant state its varied delay old, at the study's
    1 ms control period, with the case's sensing (ideal, or the encoder and its default observer)."""
    runs = [p for p in plan_study(studies[19], quick=quick)
            if p.kind == "simulation" and "measurement_delay" in p.params]
    delays = {}
    for p in runs:
        assert p.scenario.measurement_delay == p.params["measurement_delay"]
        assert p.scenario.control_period == p.options.control_period_s == 1e-3 and not p.scenario.delay
        assert p.scenario.sensing == ("encoder" if p.case.endswith("_enc") else "ideal")
        delays.setdefault(p.case, set()).add(p.params["measurement_delay"])
    for case in ("local_md", "matched_md", "linear_md", "hier2_md"):
        assert delays[case] == {0.0, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3}
    for case in ("local_enc", "linear_enc"):
        assert delays[case] == {0.0, 5e-4, 1e-3, 2e-3}
    assert len(runs) == 4 * 6 + 2 * 4


def test_without_a_case_period_the_design_takes_the_studys(studies):
    for p in plan_study(studies[4], quick=True):
        if p.kind == "simulation":
            assert p.options.control_period_s == studies[4].control_period == p.scenario.control_period
