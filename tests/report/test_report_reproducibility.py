"""The report's reproducibility block, its Parameters section and its number formatting.

Two quick runs of a tiny study (three 0.3 s runs each, 2,000 region samples: a few seconds) check the block in
the manifest and both reports, that the configuration hash is the same for the same configuration, and that
``manipctl report DIR`` writes every table, report and figure again byte for byte; a Runner-level run checks
the parameter tables against the robot file and the designs the runner built.
"""

from __future__ import annotations

import json
import re
from types import SimpleNamespace

import pytest

from manipctl import __version__
from manipctl.description import load_robot, robot_to_dict
from manipctl.report import numbers
from manipctl.report.numbers import column_scale, fmt, fmt_matrix, fmt_scaled, fmt_small, fmt_vector, physical_status
from manipctl.report.parameters import collect_parameters, parameter_tables
from manipctl.report.provenance import code_identity, config_data, config_hash, package_versions
from manipctl.report.reproduce import run_studies
from manipctl.report.study_report import _joined, shared_warnings, status_text
from manipctl.studies.runner import Runner
from manipctl.studies.spec import load_study

SAMPLES = 2000

#: Full settings differ from the quick ones (step, horizon), so the block must say which ran.
TINY = """\
id: 42
name: tiny_repro
title: Reproducibility block of a tiny study
robot: puma3
payload_range: [0, 20]
horizon: 0.5
step: 2.0e-4
control_period: 1.0e-3
scenario: {voltage_limit: 40}
quick: {step: 5.0e-4, horizon: 0.3}
cases:
  linear: {controller: linear, label: linear baseline, loads: [10]}
  hier: {controller: hier2, preset: documented, label: hier2, loads: [0, 10], options: {coordinator_period_s: 0.02}}
figures:
  - {file: fig9_01_tiny_repro_error, kind: timeseries, variable: e_q, select: {case: [linear, hier]}}
claims:
  - id: r1
    text: the hierarchical law beats the linear baseline
    expect: none
    rule: {type: ratio, num: {case: hier}, den: {case: linear}, value: max_e_q, op: "<=", threshold: 1}
"""


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    f = tmp_path_factory.mktemp("repro_study") / "tiny.yaml"
    f.write_text(TINY, encoding="utf-8")
    return load_study(f)


@pytest.fixture(scope="module")
def two_runs(study, tmp_path_factory):
    base = tmp_path_factory.mktemp("repro_runs")
    outs = []
    for k in range(2):
        out = base / f"out{k}"
        # the second run keeps its time series (the figures can be drawn again from them)
        run_studies([study], out, quick=True, samples=SAMPLES, figure_workers=0, store_timeseries=k == 1,
                    command=f"manipctl study tiny.yaml --quick --out out{k}")
        outs.append(out)
    return outs


def _manifest(out):
    return json.loads((out / "manifest.json").read_text(encoding="utf-8"))


def test_block_fields_in_the_manifest(two_runs):
    block = _manifest(two_runs[0])["reproducibility"]
    assert block["command"] == "manipctl study tiny.yaml --quick --out out0"
    assert block["mode"] == "quick"
    code = block["code"]
    assert code["version"] == __version__
    assert code["git_commit"] is None or re.fullmatch(r"[0-9a-f]{40}", code["git_commit"])
    if code["git_commit"] is not None:
        assert isinstance(code["git_dirty"], bool)
    for name in ("python", "manipctl", "numpy", "numba", "scipy"):
        assert block["versions"][name], name
    assert block["platform"]["cpu"] and block["platform"]["cpus"] >= 1
    assert re.fullmatch(r"[0-9a-f]{64}", block["config_hash"])
    (st,) = block["studies"]
    assert st["id"] == 42 and st["mode"] == "quick" and st["runs"] == 3
    assert st["step_s"] == [5e-4] and st["horizon_s"] == [0.3]  # the quick values, not the full ones
    assert st["control_period_s"] == [1e-3]
    assert st["coordinator_period_s"] == [pytest.approx(0.02)]


def test_block_in_both_reports(two_runs):
    out = two_runs[0]
    block = _manifest(out)["reproducibility"]
    md = (out / "report.md").read_text(encoding="utf-8")
    html = (out / "report.html").read_text(encoding="utf-8")
    assert md.index("## Reproducibility") < md.index("## Verdicts")
    assert html.index('id="reproducibility"') < html.index('id="verdicts"')
    ident = block["code"]["git_commit"] or f"manipctl {__version__}"
    for text in (md, html):
        assert ident in text and block["config_hash"] in text
        assert "numba " + block["versions"]["numba"] in text
        assert "manipctl study tiny.yaml --quick --out out0" in text
    assert "| 42 | quick | 3 | 0.0005 | 0.001 | 0.02 | 0.3 |" in md
    verdicts = json.loads((out / "verdicts.json").read_text(encoding="utf-8"))
    assert verdicts["meta"]["reproducibility"]["config_hash"] == block["config_hash"]


def test_config_hash_is_stable_and_sensitive(two_runs, study):
    h0, h1 = (_manifest(o)["reproducibility"]["config_hash"] for o in two_runs)
    assert h0 == h1  # same configuration, other output folder and command
    runner = Runner(samples=SAMPLES)
    quick = config_data([(study, runner.plan(study, True))], quick=True, samples=SAMPLES, seed=0)
    assert config_hash(quick) == h0
    full = config_data([(study, runner.plan(study, False))], quick=False, samples=SAMPLES, seed=0)
    assert config_hash(full) != h0
    other_seed = config_data([(study, runner.plan(study, True))], quick=True, samples=SAMPLES, seed=1)
    assert config_hash(other_seed) != h0


def test_code_identity_outside_a_git_checkout(tmp_path):
    ident = code_identity(tmp_path)
    assert ident["git_commit"] is None and ident["version"] == __version__
    assert package_versions(("numpy", "surely_not_a_package_xyz")).keys() == {"python", "manipctl", "numpy"}


# ------------------------------------------------------------------------------------------------
# parameters
# ------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def runner_result(study):
    runner = Runner(samples=SAMPLES)
    res = runner.run(study, quick=True)
    params = collect_parameters([res], runner.robots.robot, runner._designs.__getitem__)
    return runner, res, params


def _table(tables, title):
    return next(t for t in tables if t["title"] == title)


def test_robot_parameters_equal_the_robot_file(runner_result):
    _, _, params = runner_result
    robot = load_robot("puma3")
    ref = robot_to_dict(robot)
    got = params["robots"]["puma3"]
    assert got["joints"] == ref["joints"] and got["payload"] == ref["payload"]
    assert got["content_hash"] == robot.content_hash()
    tables = parameter_tables(params)
    motors = _table(tables, "Robot puma3: motors and gears")
    for row, j in zip(motors["rows"], robot.joints):
        m = j.motor
        assert row == [j.name, fmt(m.resistance), fmt(m.inductance), fmt(m.torque_constant),
                       fmt(m.back_emf_constant), fmt(m.rotor_inertia), fmt(m.viscous_friction), fmt(m.gear_ratio),
                       fmt(m.voltage_limit), fmt(m.torque_rating)]
    links = _table(tables, "Robot puma3: links (standard D-H)")
    for row, j in zip(links["rows"], robot.joints):
        assert row[1:6] == [fmt(j.dh.a), fmt(j.dh.alpha), fmt(j.dh.d), fmt(j.dh.offset), fmt(j.link.mass)]
        assert row[7] == ", ".join(fmt(j.link.inertia[k, k]) for k in range(3))
    assert "payload 0 .. 20 kg" in links["note"]


def test_payloads_against_the_arms_ratings(runner_result):
    """The ratings table: one row per payload of the study (0 and 10 kg), its peak motor torques the largest of the
    finished runs' own peak_torque metrics, and 10 kg beyond puma3's rated 2.5 kg (while the shoulder motor, at a
    measured 0.78 N m peak, stays within its 0.9 N m rating: the torque verdict comes from the runs)."""
    _, res, params = runner_result
    rows = {d["payload"]: d for d in params["ratings"]}
    assert sorted(rows) == [0.0, 10.0]
    for payload, d in rows.items():
        recs = {r.planned.run_key: r for r in res.records if r.kind == "simulation" and r.planned.scenario.payload
                == payload}
        assert d["runs"] == len(recs) and d["rated_payload"] == 2.5 and d["rating"] == [0.9, 0.9, 0.9]
        ok = [r for r in recs.values() if r.status == "ok"]
        assert d["runs_ok"] == len(ok) > 0
        for k in range(3):
            assert d["peak_torque"][k] == max(r.metrics["peak_torque"][k] for r in ok)
        beyond = sum(any(t > 0.9 * (1 + 1e-9) for t in r.metrics["peak_torque"]) for r in ok)
        assert d["runs_beyond"] == beyond
    table = _table(parameter_tables(params), "Payloads against the arm's ratings")
    verdicts = {row[1]: row[-1] for row in table["rows"]}
    assert verdicts["10"].startswith("beyond the rated payload 2.5 kg")
    assert not verdicts["0"].startswith("beyond the rated payload")


def test_design_parameters_equal_the_designs(runner_result):
    runner, res, params = runner_result
    keys = list(dict.fromkeys(r.planned.design_key for r in res.records))
    assert [d["id"] for d in params["designs"]] == ["D1", "D2"]
    tables = parameter_tables(params)
    per_joint = _table(tables, "Designs: per joint")
    k = 0
    for entry, key in zip(params["designs"], keys):
        d = runner._designs[key].to_dict()
        assert entry["controller"] == d["controller"] and entry["bounds_mode"] == d["bounds_mode"]
        assert entry["options"] == d["options"]
        assert entry["region"] == d["decomposition"]["region"]
        assert entry["studies"] == [42]
        for s, s_ref in zip(entry["subsystems"], d["subsystems"]):
            for f in ("b_min", "b_max", "K", "P", "eps", "rho1", "layer_gain"):
                assert s[f] == s_ref[f], f
            row = per_joint["rows"][k]
            k += 1
            assert row[:5] == [entry["id"], s_ref["name"], fmt(s_ref["b_min"]), fmt(s_ref["b_max"]),
                               fmt(s_ref["b_nominal"])]
            assert row[5] == ", ".join(fmt(x) for x in s_ref["K"])
            assert row[7] == fmt(s_ref["eps"])
    assert params["designs"][1]["options"]["coordinator_period_s"] == 0.02
    assert "Gamma" in params["designs"][1]["extras"]  # hier2's coordinator gain, listed generically


def test_scenario_table(runner_result):
    _, _, params = runner_result
    rows = _table(parameter_tables(params), "Scenarios")["rows"]
    assert len(rows) == 1  # one scenario apart from the payload
    (row,) = rows
    assert row[:9] == ["42", "linear, hier", "D1, D2", "0, 10", "0.0005", "0.001", "design's", "0.3", "40"]
    assert row[9:12] == ["none", "no", "none"]


# ------------------------------------------------------------------------------------------------
# number formatting
# ------------------------------------------------------------------------------------------------
def test_fmt_significant_digits_and_special_values():
    assert fmt(3.14159265) == "3.142"
    assert fmt(123456.0) == "1.235e+05"
    assert fmt(-0.0) == "0" and fmt(0) == "0"
    assert fmt(None) == "–" and fmt(True) == "yes" and fmt(float("nan")) == "nan"
    assert fmt(float("inf")) == "∞" and fmt(-float("inf")) == "−∞"
    assert fmt("text") == "text"


def test_round_off_against_the_column_scale():
    col = [0.33, -6.661e-16, 0.09]
    s = column_scale(col)
    assert s == 0.33
    assert [fmt_scaled(v, s) for v in col] == ["0.33", "0", "0.09"]
    assert fmt_scaled(1e-6, s) == "1e-06"  # small but not round-off
    assert column_scale([[1, -5], [None, float("nan")], 2]) == 5
    assert fmt_vector([1.0, 1e-12, -2.0]) == "1, 0, -2"
    assert fmt_vector([1.0, 1e-12], scale=0.0) == "1, 1e-12"
    assert fmt_matrix([[1.0, 1e-13], [2.0, 3.0]]) == "[1, 0; 2, 3]"
    assert fmt_matrix([[1.0, 1e-13]], roundoff=False) == "[1, 1e-13]"
    # the metrics table: a final error of 7e-13 mrad beside 0.33 mrad prints as 0
    assert _joined([6.661e-16, 3.303e-4], 1e3, column_scale=3.303e-4) == "0 / 0.3303"
    assert _joined([6.661e-16, 3.303e-4], 1e3) == "6.661e-13 / 0.3303"


def test_small_against_a_reference():
    assert fmt_small(2.22e-16, 0.01) == "< 1e-11"
    assert fmt_small(0.0, 0.01) == "0"
    assert fmt_small(0.004, 0.01) == "0.004"
    assert fmt_small(2.22e-16, None) == "2.22e-16"


def test_physical_status():
    ratings = dict(voltage_limit=[40.0, 40.0], resistance=[1.6, 1.6], joints=["a", "b"])
    assert physical_status([39.9, 40.0], [30.0, 20.0], **ratings) is None  # within the margin
    why = physical_status([4.7e5, 10.0], [18943.1, 2.0], **ratings)
    assert "|u|[a] = 4.7e+05 V > 2 x the voltage rating 40 V" in why
    assert "|i_a|[a] = 1.894e+04 A > 2 x the stall current 25 A" in why
    assert physical_status([1e9], None, voltage_limit=[None], resistance=[1.6], joints=["a"]) is None
    assert numbers.NONPHYSICAL_FACTOR == 2.0


def _record(status, message, run_key="k"):
    return SimpleNamespace(status=status, message=message, planned=SimpleNamespace(run_key=run_key))


def test_status_labels_non_physical_runs():
    r = _record("diverged", "diverged at t = 0.0022 s: |i_a[waist]| = 18943.1 A > 500 A (sanity limit)")
    assert status_text(r) == "diverged at t = 0.0022 s: |i_a[waist]| = 18943.1 A > 500 A (sanity limit)"
    phys = {"k": {"nonphysical": "peak |i_a|[waist] = 1.894e+04 A > 2 x the stall current 25 A"}}
    assert status_text(r, phys).startswith("non-physical (diverged at t = 0.0022 s")
    assert status_text(_record("ok", ""), phys).startswith("non-physical (ok): peak |i_a|")
    assert status_text(_record("ok", "")) == "ok"


def test_a_warning_of_several_studies_is_listed_once():
    def res(i, notes):
        return SimpleNamespace(study=SimpleNamespace(id=i, notes=()), notes=notes)

    results = [res(1, ["TrajectoryWarning: jerk", "only here"]), res(2, ["TrajectoryWarning: jerk"]),
               res(3, ["TrajectoryWarning: jerk"])]
    assert shared_warnings(results) == [("W1", "TrajectoryWarning: jerk", [1, 2, 3])]


def test_parameters_section_in_the_report(two_runs):
    md = (two_runs[0] / "report.md").read_text(encoding="utf-8")
    assert "## Parameters" in md and "### Designs: per joint" in md
    assert "Designs of this study (see Parameters): D1, D2." in md


# ------------------------------------------------------------------------------------------------
# manipctl report DIR
# ------------------------------------------------------------------------------------------------
def _files(folder):
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _refresh_manifest(folder):
    from manipctl.results.folders import finish_manifest, read_manifest

    m = read_manifest(folder)
    finish_manifest(folder, "study", {k: v for k, v in m.items() if k not in ("sha256", "kind")})


@pytest.mark.parametrize("k", [0, 1])
def test_report_command_regenerates_every_file_byte_for_byte(two_runs, tmp_path, k):
    """Run 0 has no time series (its figure is kept), run 1 has them (its figure is drawn again)."""
    import argparse
    import shutil

    from manipctl.cli.studies import add_study_parsers

    folder = tmp_path / "copy"
    shutil.copytree(two_runs[k], folder)
    before = _files(folder)
    assert "records.json" in before and "studies/s42_tiny_repro.yaml" in before
    # parameters.json and records.json are what the report is regenerated from; the rest is written again
    stale = ["metrics.csv", "metrics.md", "report.md", "report.html", "verdicts.json"]
    if k == 1:
        stale.append("figures/fig9_01_tiny_repro_error.png")
    for name in stale:  # regenerated, not left in place
        (folder / name).write_bytes(b"stale")
    _refresh_manifest(folder)
    p = argparse.ArgumentParser(prog="manipctl")
    add_study_parsers(p.add_subparsers(dest="command", required=True))
    args = p.parse_args(["report", str(folder)])
    assert args.func(args) == 0
    after = _files(folder)
    assert after.keys() == before.keys()
    assert [name for name in before if before[name] != after[name]] == []  # manifest.json included


def test_deleted_figures_are_drawn_again_from_the_stored_series(two_runs, tmp_path):
    """A reader deletes the figures of a folder (the manifest still lists them) and regenerates: with the time
    series stored they come back byte for byte; without them the command says which cannot be drawn."""
    import shutil

    from manipctl.errors import ConfigError
    from manipctl.report.regenerate import regenerate_report

    for k in (1, 0):
        folder = tmp_path / f"copy{k}"
        shutil.copytree(two_runs[k], folder)
        before = _files(folder)
        for png in (folder / "figures").glob("fig*.png"):
            png.unlink()
        if k == 1:
            assert regenerate_report(folder)["figures_redrawn"] is True
            after = _files(folder)
            assert [n for n in before if before[n] != after.get(n)] == []
        else:
            with pytest.raises(ConfigError, match="missing and cannot be drawn again"):
                regenerate_report(folder)


def test_report_command_refuses_a_folder_without_records(two_runs, tmp_path):
    import shutil

    from manipctl.errors import ConfigError
    from manipctl.report.regenerate import regenerate_report

    with pytest.raises(ConfigError, match="not a study folder"):
        regenerate_report(tmp_path)
    folder = tmp_path / "copy"
    shutil.copytree(two_runs[0], folder)
    (folder / "records.json").unlink()
    _refresh_manifest(folder)
    with pytest.raises(ConfigError, match="no records.json"):
        regenerate_report(folder)
