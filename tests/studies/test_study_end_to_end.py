"""A tiny user study (two short runs) end to end through the ``study`` command function."""

from __future__ import annotations

import argparse
import csv
import json

import pytest

from manipctl.errors import ConfigError
from manipctl.cli.studies import add_study_parsers, cmd_study
from manipctl.report.reproduce import run_study_file

#: Two 0.6 s runs at 10 kg (the move is only a third done: enough to exercise every output).
TINY = """\
id: 41
name: tiny_e2e
title: Local law against the linear baseline, short horizon
robot: puma3
payload_range: [0, 20]
horizon: 0.6
step: 2.0e-4
scenario: {voltage_limit: 40}
cases:
  linear: {controller: linear, label: linear baseline, loads: [10]}
  local: {controller: local, preset: documented, label: local, loads: [10]}
figures:
  - {file: fig9_01_tiny_error, kind: timeseries, variable: e_q, select: {case: [linear, local]}}
  - {file: fig9_02_tiny_input, kind: timeseries, variable: u, select: {case: local}, joints: [shoulder]}
claims:
  - id: t1
    text: the local law beats the linear baseline ten times
    rule: {type: ratio, num: {case: local}, den: {case: linear}, value: max_e_q, op: "<=", threshold: 0.1}
  - id: t2
    text: the local law's error is below one micro-radian (it is not)
    expect: fails
    rule: {type: bound, select: {case: local}, value: max_e_q, op: "<=", threshold: 1.0e-6}
"""


def _parser():
    p = argparse.ArgumentParser(prog="manipctl")
    sub = p.add_subparsers(dest="command", required=True)
    add_study_parsers(sub)
    return p


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("tiny")
    f = d / "tiny.yaml"
    f.write_text(TINY, encoding="utf-8")
    out = d / "out"
    args = _parser().parse_args(["study", str(f), "--out", str(out), "--no-progress"])
    rc = cmd_study(args)
    return rc, out, f


def test_exit_code_and_files(tiny_run):
    rc, out, _ = tiny_run
    assert rc == 0  # t1 holds (expected), t2 fails (expected): every verdict agrees with its expectation
    for name in ("report.html", "report.md", "metrics.csv", "metrics.md", "verdicts.json"):
        assert (out / name).is_file(), name
    from manipctl.report.summary import SUMMARY_FILES

    names = {p.name for p in (out / "figures").iterdir()}
    assert names - set(SUMMARY_FILES) == {"fig9_01_tiny_error.png", "fig9_02_tiny_input.png"}
    assert SUMMARY_FILES[0] in names and SUMMARY_FILES[1] in names  # the tiny study's runs are its summary
    runs = sorted((out / "runs").iterdir())
    assert len(runs) == 2
    for r in runs:  # full mode keeps the time series
        assert {p.name for p in r.iterdir()} >= {"manifest.json", "metrics.json", "timeseries.nc"}


def test_verdicts_agree_with_the_metrics_table(tiny_run):
    _, out, _ = tiny_run
    rows = list(csv.DictReader((out / "metrics.csv").open(encoding="utf-8")))
    by_case = {r["case"]: r for r in rows}
    assert set(by_case) == {"linear", "local"}
    verdicts = json.loads((out / "verdicts.json").read_text(encoding="utf-8"))
    t1 = next(c for c in verdicts["claims"] if c["id"] == "t1")
    ratios = [float(by_case["local"][f"max_e_q[{j}]"]) / float(by_case["linear"][f"max_e_q[{j}]"])
              for j in ("waist", "shoulder", "elbow")]
    assert t1["holds"] is (max(ratios) <= 0.1)
    assert t1["decisive"]["value"] == pytest.approx(max(ratios), rel=1e-12)
    t2 = next(c for c in verdicts["claims"] if c["id"] == "t2")
    assert t2["holds"] is False and t2["agrees_with_expectation"] is True
    worst = max(float(by_case["local"][f"max_e_q[{j}]"]) for j in ("waist", "shoulder", "elbow"))
    assert t2["decisive"]["value"] == pytest.approx(worst, rel=1e-12)
    summary = dict(verdicts["summary"])
    line = summary.pop("line")
    assert summary == {"claims": 2, "hold": 1, "do_not_hold": 1, "with_expectation": 2, "agree": 2, "disagree": 0,
                       "findings": 2, "findings_hold": 1, "findings_do_not_hold": 1,
                       "findings_no_measurable_difference": 0, "sub_items": 0, "checks": 0, "checks_pass": 0}
    assert line.startswith("2 claims: 2 findings (1 hold, 1 do not hold)")


def test_report_contains_the_study_pieces(tiny_run):
    _, out, _ = tiny_run
    md = (out / "report.md").read_text(encoding="utf-8")
    assert "## Study 41: Local law against the linear baseline, short horizon" in md
    assert "![fig9_01_tiny_error.png](figures/fig9_01_tiny_error.png)" in md
    assert "W_L" in md and "DOES NOT HOLD" in md and "HOLDS" in md
    html = (out / "report.html").read_text(encoding="utf-8")
    n_png = len(list((out / "figures").iterdir()))  # the study's two figures and the summary figures
    assert html.count('<img class="figure"') == n_png > 2 and "data:image/png;base64," in html
    assert 'id="verdict-table"' in html and "http://" not in html and "https://" not in html


def test_same_study_twice_gives_the_same_numbers(tiny_run, tmp_path):
    _, out, f = tiny_run
    again = run_study_file(f, tmp_path / "again", figure_workers=0, store_timeseries=False)
    first = json.loads((out / "verdicts.json").read_text(encoding="utf-8"))
    second = json.loads((tmp_path / "again" / "verdicts.json").read_text(encoding="utf-8"))
    assert [c["decisive"] for c in first["claims"]] == [c["decisive"] for c in second["claims"]]
    assert (out / "figures" / "fig9_01_tiny_error.png").read_bytes() == \
        (tmp_path / "again" / "figures" / "fig9_01_tiny_error.png").read_bytes()  # worker process vs inline
    light = sorted((tmp_path / "again" / "runs").iterdir())[0]
    assert {p.name for p in light.iterdir()} == {"manifest.json", "metrics.json"}
    assert again.all_agree


def test_a_verdict_against_its_expectation_gives_exit_code_1(tmp_path):
    f = tmp_path / "tiny.yaml"
    f.write_text(TINY.replace("    expect: fails\n", ""), encoding="utf-8")  # t2 now expected to hold
    args = _parser().parse_args(["study", str(f), "--out", str(tmp_path / "o"), "--no-progress"])
    assert cmd_study(args) == 1
    assert (tmp_path / "o" / "report.html").is_file()


def test_bad_only_option_is_a_config_error():
    from manipctl.report.reproduce import parse_only, reproduce

    with pytest.raises(ConfigError, match="--only"):
        parse_only("2,x")
    with pytest.raises(ConfigError, match="no case study 99"):
        reproduce("/nonexistent/never-written", only=(99,))
