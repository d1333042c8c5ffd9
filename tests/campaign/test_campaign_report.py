"""Campaign reports: statistics checked against hand-computed values and against the table, a
self-contained HTML file, and the worst case replayed as a full run whose metrics equal the table's."""

from __future__ import annotations

import json
import re

import campaign_support as S
import numpy as np
import pandas as pd
import pytest

from manipctl import cli
from manipctl.campaigns.report import REPLAY_RTOL, campaign_statistics, write_campaign_report
from manipctl.results.store import read_run
from manipctl.campaigns.engine import (
    result_columns,
    run_campaign,
)
from manipctl.campaigns.spec import campaign_from_dict, load_campaign


def _manifest_for(campaign) -> dict:
    return {"campaign": campaign.to_dict(), "n_scenarios": campaign.n_scenarios,
            "metrics": [{"name": m.name, "metric": m.metric} for m in campaign.metrics],
            "columns": [{"name": n, "type": t} for n, t in result_columns(campaign)],
            "designs": {d.name: {"certificate_holds": None, "eta": None} for d in campaign.designs}}


def test_statistics_of_a_known_table():
    """Ten hand-made runs of one design: the numbers follow from the definitions by hand."""
    c = campaign_from_dict(S.campaign_data(designs=[{"name": "lin", "controller": "linear"}],
                                           scenarios={"samples": 10, "seed": 1, "payload": {"uniform": [0, 20]}}))
    err = [0.001, 0.002, 0.003, 0.004, 0.02, 0.03, 0.5, np.nan, 1.2, 0.005]
    status = ["ok"] * 6 + ["diverged", "rejected", "diverged", "ok"]
    rows = []
    for i in range(10):
        r = {n: np.nan for n, _ in result_columns(c)}
        r.update(scenario=i, design="lin", controller="linear", payload=2.0 * i, status=status[i],
                 message="", resampled=i % 2, max_abs_error=err[i])
        rows.append(r)
    table = pd.DataFrame(rows)
    s = campaign_statistics(table, _manifest_for(c), tolerance=0.01)["designs"]["lin"]
    assert (s["runs"], s["ok"], s["diverged"], s["rejected"], s["evaluated"]) == (10, 7, 2, 1, 9)
    assert s["fraction_diverged"] == 2 / 9
    ok_err = np.array([0.001, 0.002, 0.003, 0.004, 0.02, 0.03, 0.005])
    assert s["max_error_quantiles"]["0.5"] == 0.004  # the middle of 7 sorted values
    assert s["max_error_quantiles"]["1.0"] == 0.03
    assert s["max_error_quantiles"]["0.9"] == float(np.quantile(ok_err, 0.9))  # linear interpolation
    assert s["fraction_within_tolerance"] == 5 / 9  # five ok runs <= 10 mrad, diverged ones count as outside
    assert s["worst"]["scenario"] == 8 and s["worst"]["status"] == "diverged" and s["worst"]["max_error"] == 1.2
    assert s["worst"]["values"]["payload"] == 16.0
    assert s["resampled"] == 5


@pytest.fixture(scope="module")
def reported(dask_cluster, tmp_path_factory):
    """A finished campaign with a divergence limit the linear design breaks on its heavier payloads, and
    its report (through the CLI)."""
    dask_cluster.ensure_workers(2)
    tmp = tmp_path_factory.mktemp("report")
    sim = {"duration": 0.5, "control_period": 0.001, "step": 0.001, "divergence_error": 0.018}
    path = S.write_campaign(tmp, simulation=sim, chunk_size=10)
    out = tmp / "out"
    assert run_campaign(load_campaign(path), out, scheduler=dask_cluster.address).complete
    return load_campaign(path), out


def test_report_statistics_equal_the_table(reported, capsys):
    _, out = reported
    code = cli.main(["campaign-report", str(out), "--tolerance", "0.002", "--json"])
    printed, err = capsys.readouterr()
    assert code == 0, err
    summary = json.loads(printed)
    assert summary == json.loads((out / "report" / "summary.json").read_text())
    from manipctl.campaigns.engine import read_results

    table = read_results(out)
    for name in ("local", "linear"):
        sub = table[table["design"] == name]
        s = summary["designs"][name]
        ok = sub[sub["status"] == "ok"]
        n_eval = int((sub["status"] != "rejected").sum())
        assert s["ok"] == len(ok) and s["diverged"] == int((sub["status"] == "diverged").sum())
        for q in ("0.5", "0.95", "1.0"):
            assert s["max_error_quantiles"][q] == float(np.quantile(ok["max_abs_error"], float(q)))
        assert s["fraction_within_tolerance"] == float((ok["max_abs_error"] <= 0.002).sum()) / n_eval
        worst = sub.iloc[int(np.argmax(sub["max_abs_error"].to_numpy()))]
        assert s["worst"]["scenario"] == int(worst["scenario"])
    # the local design tracks within 2 mrad everywhere; the linear baseline exceeds 18 mrad on some runs
    assert summary["designs"]["local"]["fraction_within_tolerance"] == 1.0
    assert summary["designs"]["local"]["diverged"] == 0
    assert 0 < summary["designs"]["linear"]["diverged"] < 20
    assert summary["designs"]["linear"]["worst"]["status"] == "diverged"


def test_report_html_is_self_contained_and_worst_cases_replay(reported):
    c, out = reported
    rep = write_campaign_report(out, tolerance=0.002)
    text = rep.html.read_text()
    srcs = re.findall(r'src="([^"]*)"', text) + re.findall(r"href=\"([^\"]*)\"", text)
    assert srcs and all(s.startswith("data:image/png;base64,") for s in srcs)
    assert {"error_vs_payload", "hist_max_error", "metric_hists", "worst_local", "worst_linear"} <= set(rep.figures)
    for p in rep.figures.values():
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from manipctl.campaigns.engine import read_results

    table = read_results(out)
    for name in ("local", "linear"):
        info = rep.summary["replays"][name]
        assert info["matches_table"] is True
        run = read_run(info["folder"])
        w = rep.summary["designs"][name]["worst"]
        row = table[(table["design"] == name) & (table["scenario"] == w["scenario"])].iloc[0]
        assert run.status == row["status"]
        m = run.metrics()
        # the full, logged replay (a single run) reproduces the lane batch's metrics to round-off
        # (REPLAY_RTOL; tests/simulation/test_lanes.py shows why not bit for bit)
        np.testing.assert_allclose(m["max_e_q"], [row[f"max_abs_error[{j}]"] for j in c.joint_names], rtol=REPLAY_RTOL)
        np.testing.assert_allclose(m["max_u"], [row[f"max_abs_voltage[{j}]"] for j in c.joint_names], rtol=REPLAY_RTOL)
        assert run.scenario["payload"] == row["payload"]


def test_report_of_an_unfinished_campaign(reported, tmp_path, capsys):
    _, out = reported
    m = json.loads((out / "manifest.json").read_text())
    m["chunks"][0]["state"] = "pending"
    part = tmp_path / "part"
    part.mkdir()
    (part / "chunks").mkdir()
    for e in m["chunks"]:
        (part / e["file"]).write_bytes((out / e["file"]).read_bytes())
    (part / "manifest.json").write_text(json.dumps(m))
    code = cli.main(["campaign-report", str(part)])
    _, err = capsys.readouterr()
    assert code == 2 and "incomplete (3 of 4 chunks done)" in err
    rep = write_campaign_report(part, allow_partial=True, replay=False)
    assert rep.summary["designs"]["local"]["runs"] == 10 and rep.summary["designs"]["linear"]["runs"] == 20
    assert rep.replays == {}
