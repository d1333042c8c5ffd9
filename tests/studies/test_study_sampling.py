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
    runs = [p for p in plan_study(studies[19], quick=quick) if p.kind == "simulation"]
    periods = set()
    for p in runs:
        assert p.scenario.control_period == p.options.control_period_s == p.params["control_period_s"]
        periods.add(p.params["control_period_s"])
        assert p.scenario.delay == p.case.endswith("_delay")
    assert periods == {1e-4, 1e-3, 2e-3, 5e-3}
    assert len(runs) == 6 * 4


def test_without_a_case_period_the_design_takes_the_studys(studies):
    for p in plan_study(studies[4], quick=True):
        if p.kind == "simulation":
            assert p.options.control_period_s == studies[4].control_period == p.scenario.control_period
