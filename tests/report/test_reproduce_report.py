"""One end-to-end ``reproduce --quick --only 1,3,9,16`` run: files, verdicts against metrics, and the HTML
report rendered in headless Chromium with every figure loaded and the verdict table present."""

from __future__ import annotations

import argparse
import csv
import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from manipctl.studies.spec import load_thesis_studies
from manipctl.cli.studies import add_study_parsers, cmd_reproduce

ONLY = (1, 3, 9, 16)
CHROMIUM = "/usr/bin/chromium"
#: Chromium's own start-up plus decoding ~40 embedded PNGs takes 1-3 s here; generous for a loaded machine.
CHROMIUM_TIMEOUT_S = 180
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync")


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce") / "out"
    p = argparse.ArgumentParser(prog="manipctl")
    add_study_parsers(p.add_subparsers(dest="command", required=True))
    args = p.parse_args(["reproduce", "--quick", "--only", ",".join(map(str, ONLY)), "--out", str(out),
                         "--no-progress"])
    rc = cmd_reproduce(args)
    return rc, out


def _studies():
    return {s.id: s for s in load_thesis_studies() if s.id in ONLY}


def test_exit_code_and_every_file(demo):
    rc, out = demo
    assert rc == 0  # every verdict of these studies agrees with its stated expectation
    from manipctl.report.summary import SUMMARY_FILES

    expected_figs = {f"{f.file}.png" for s in _studies().values() for f in s.figures if f.quick}
    assert {p.name for p in (out / "figures").iterdir()} == expected_figs | set(SUMMARY_FILES)
    for name in ("report.html", "report.md", "metrics.csv", "metrics.md", "verdicts.json", "table5_1.md",
                 "table5_1.csv"):
        assert (out / name).is_file(), name
    runs = list((out / "runs").iterdir())
    # study 3: 5 runs and the ideal-sensing twins of its local and linear cases (3b, 3c); study 9: 9 (design-only
    # cases have none) and the 4 twins of its eps scan (9c); study 16: 6
    assert len(runs) == 7 + 13 + 6
    records = json.loads((out / "records.json").read_text(encoding="utf-8"))
    plotted = {rd["run_folder"] for st in records["studies"] for rd in st["records"] if rd["run_folder"]} & {
        f"runs/{r.name}" for r in runs if (r / "timeseries.nc").is_file()}
    assert plotted  # quick mode keeps the time series of the runs its figures plot
    for r in runs:
        names = {p.name for p in r.iterdir()}
        assert names in ({"manifest.json", "metrics.json"}, {"manifest.json", "metrics.json", "timeseries.nc"})
        man = json.loads((r / "manifest.json").read_text(encoding="utf-8"))
        assert man["scenario"]["step"] == 2e-4 and man["scenario"]["duration"] == 2.5  # quick horizon
        assert ("timeseries.nc" in names) == ("timeseries.nc" in man["files"])
    import xarray as xr

    ts = next(r / "timeseries.nc" for r in runs if (r / "timeseries.nc").is_file())
    with xr.open_dataset(ts, engine="h5netcdf") as ds:
        assert ds["e_q"].encoding.get("zlib") is True and ds["e_q"].dtype == "float64"  # compressed, full precision


def test_verdicts_match_the_metrics_in_the_same_report(demo):
    _, out = demo
    rows = list(csv.DictReader((out / "metrics.csv").open(encoding="utf-8")))
    verdicts = {c["id"]: c for c in json.loads((out / "verdicts.json").read_text(encoding="utf-8"))["claims"]}
    assert set(verdicts) == {c.id for s in _studies().values() for c in s.claims}

    def err(case, tc):
        r = next(r for r in rows if r["study"] == "16" and r["case"] == case and f"coordinator_period_s={tc}"
                 in r["varied"])
        return [float(r[f"max_e_q[{j}]"]) for j in ("waist", "shoulder", "elbow")]

    ratios = [a / b for a, b in zip(err("hier1", 0.1), err("hier1", 0.01))]
    v = verdicts["16a"]
    assert v["holds"] is (min(ratios) >= 1.5) and v["decisive"]["value"] == pytest.approx(min(ratios), rel=1e-12)
    ratios2 = [a / b for a, b in zip(err("hier2", 0.1), err("hier2", 0.01))]
    assert verdicts["16b"]["decisive"]["value"] == pytest.approx(max(ratios2), rel=1e-12)
    # the literal local law diverges at 10 kg and its verdict says so
    lit = [r for r in rows if r["study"] == "3" and r["case"].startswith("literal")]
    assert lit and all(r["status"] == "diverged" for r in lit)
    assert verdicts["3f"]["holds"] is False and verdicts["3f"]["agrees_with_expectation"] is True
    assert verdicts["3e"]["holds"] is False  # negative test-matrix eigenvalue, M-matrix tests fail


def test_table_5_1_lists_every_eps_set(demo):
    _, out = demo
    rows = list(csv.DictReader((out / "table5_1.csv").open(encoding="utf-8")))
    assert len(rows) == 5
    hd = [float(r["puma3-hd 0-2.5 kg, §13.3 bounds: eta"]) for r in rows]
    assert all(0 < x < 100 for x in hd)
    assert all(r["puma3 0-20 kg, §13.3 bounds: holds"] == "False" for r in rows)


def _chromium_dom(html: Path, tmp: Path) -> str:
    if not Path(CHROMIUM).is_file():
        pytest.fail(f"{CHROMIUM} is missing: install Debian's chromium (make chromium / apt-get install chromium) "
                    "to run the report rendering test")
    profile = tmp / "chromium-profile"
    if profile.exists():
        shutil.rmtree(profile)
    proc = subprocess.run([CHROMIUM, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", "--virtual-time-budget=15000",
                           "--dump-dom", html.resolve().as_uri()], capture_output=True, text=True,
                          timeout=CHROMIUM_TIMEOUT_S, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout


def _figure_check(dom: str) -> dict:
    m = re.search(r'<p[^>]*id="figure-check"[^>]*>', dom)
    assert m, "the page's figure check did not run"
    return dict(re.findall(r'data-(\w+)="([^"]*)"', m.group(0)))


@pytest.fixture(scope="module")
def dom(demo, tmp_path_factory):
    """The report's DOM after headless Chromium loaded it (rendered once for the tests below)."""
    _, out = demo
    return _chromium_dom(out / "report.html", tmp_path_factory.mktemp("chromium"))


def test_report_renders_in_chromium_with_every_figure_and_the_verdict_table(demo, dom):
    _, out = demo
    check = _figure_check(dom)
    n_png = len(list((out / "figures").iterdir()))
    assert int(check["total"]) == n_png > 0
    assert int(check["loaded"]) == n_png, check
    assert check["failed"] == ""
    table = re.search(r'<table id="verdict-table">(.*?)</table>', dom, re.DOTALL)
    assert table, "verdict table missing"
    n_claims = sum(len(s.claims) for s in _studies().values())
    assert table.group(1).count("<tr>") == n_claims + 1  # header + one row per claim
    assert "HOLDS" in table.group(1) and "DOES NOT HOLD" in table.group(1)


def test_the_figure_check_catches_a_broken_image(demo, tmp_path):
    _, out = demo
    html = (out / "report.html").read_text(encoding="utf-8")
    broken = re.sub(r'(alt="fig4_02_desired_position.png" src="data:image/png;base64,)[A-Za-z0-9+/]{40}',
                    r"\1" + "A" * 40, html, count=1)
    assert broken != html
    page = tmp_path / "broken.html"
    page.write_text(broken, encoding="utf-8")
    check = _figure_check(_chromium_dom(page, tmp_path))
    assert int(check["loaded"]) == int(check["total"]) - 1
    assert check["failed"] == "fig4_02_desired_position.png"


def test_cli_main_maps_bad_input_to_exit_2_when_wired(tmp_path, capsys):
    from manipctl.cli import main
    from manipctl.cli.main import build_parser

    try:
        build_parser().parse_args(["reproduce", "--out", str(tmp_path)])
    except Exception:  # noqa: BLE001 - not wired into manipctl.cli yet
        pytest.skip("manipctl.cli does not register 'reproduce' yet (the lead wires add_study_parsers)")
    assert main(["reproduce", "--only", "2,x", "--out", str(tmp_path)]) == 2
    assert "--only" in capsys.readouterr().err


def test_report_command_rewrites_the_reproduction_byte_for_byte(demo, tmp_path):
    """``manipctl report DIR`` on a copy of the reproduction: every table, the verdicts and both reports are
    written again from the stored records (no simulation) with the same bytes."""
    from manipctl.report.regenerate import regenerate_report
    from manipctl.results.folders import finish_manifest, read_manifest

    _, out = demo
    folder = tmp_path / "copy"
    shutil.copytree(out, folder)
    before = {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}
    written = ["metrics.csv", "metrics.md", "table5_1.md", "table5_1.csv", "verdicts.json", "report.md",
               "report.html"]
    for name in written:
        (folder / name).write_bytes(b"stale")
    for png in (folder / "figures").iterdir():  # figures are drawn again from the stored time series
        png.unlink()
    m = read_manifest(folder)
    finish_manifest(folder, "study", {k: v for k, v in m.items() if k not in ("sha256", "kind")})
    res = regenerate_report(folder)
    assert res["figures_redrawn"] is True
    after = {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}
    assert after.keys() == before.keys()
    assert [n for n in before if before[n] != after[n]] == []


def test_every_figure_the_report_references_exists_and_every_table_renders(demo, dom):
    """Each figure named in report.html and report.md is a PNG of the folder (and each PNG is named once);
    each table of the rendered page has a header and at least one row, every row as wide as its header,
    and each Markdown table likewise."""
    _, out = demo
    pngs = {p.name for p in (out / "figures").iterdir()}
    html = (out / "report.html").read_text(encoding="utf-8")
    in_html = re.findall(r'<img class="figure" alt="([^"]+)"', html)
    assert sorted(in_html) == sorted(pngs)
    md = (out / "report.md").read_text(encoding="utf-8")
    in_md = re.findall(r"!\[[^\]]*\]\(figures/([^)]+)\)", md)
    assert sorted(in_md) == sorted(pngs)
    tables = re.findall(r"<table[^>]*>(.*?)</table>", dom, re.DOTALL)
    assert len(tables) >= 10
    for t in tables:
        head = re.search(r"<thead><tr>(.*?)</tr></thead>", t, re.DOTALL)
        assert head, t[:200]
        width = head.group(1).count("<th>")
        rows = re.findall(r"<tr>(.*?)</tr>", t.split("</thead>")[1], re.DOTALL)
        assert width >= 2 and rows, t[:200]
        assert all(len(re.findall(r"<td[ >]", r)) == width for r in rows), t[:300]
    md_tables = re.findall(r"((?:^\|.*\|\n)+)", md, re.MULTILINE)
    assert len(md_tables) >= 10
    for t in md_tables:
        lines = t.strip("\n").split("\n")
        assert re.fullmatch(r"\|(---\|)+", lines[1]), lines[:2]
        n = lines[1].count("---")
        assert all(len(re.findall(r"(?<!\\)\|", ln)) == n + 1 for ln in lines), lines[0]


def test_the_summary_comes_first_and_no_figure_text_leaves_its_canvas(demo):
    """The summary figures open both reports; every figure (study figures and summary) was drawn with every
    title, label, legend and tick label inside its canvas."""
    from manipctl.report.summary import SUMMARY_FILES

    _, out = demo
    html = (out / "report.html").read_text(encoding="utf-8")
    assert html.index('id="summary"') < html.index('id="reproducibility"') < html.index('id="verdicts"')
    assert [html.index(f'alt="{f}"') for f in SUMMARY_FILES] == sorted(html.index(f'alt="{f}"') for f in SUMMARY_FILES)
    records = json.loads((out / "records.json").read_text(encoding="utf-8"))
    infos = [fi for st in records["studies"] for fi in st["figures"]] + records["meta"]["summary_figures"]
    assert {fi["file"] for fi in infos} == {p.name for p in (out / "figures").iterdir()}
    clipped = {fi["file"]: fi["text_outside_canvas"] for fi in infos if fi["text_outside_canvas"]}
    assert clipped == {}


def test_captions_follow_the_runs_settings(demo):
    """Study 16 sweeps T_c: its error figures' captions name every period, not the first run's."""
    _, out = demo
    records = json.loads((out / "records.json").read_text(encoding="utf-8"))
    caps = {fi["file"]: fi["caption"] for st in records["studies"] for fi in st["figures"]}
    cap = caps["fig6_31_hier1_error_joint1_Tc.png"]
    assert "T_c = 0.01 s / T_c = 0.05 s / T_c = 0.1 s" in cap and "horizon 2.5 s" in cap
    assert "RK4 step 0.2 ms" in cap


def test_verdicts_count_findings_checks_and_expectations_apart(demo):
    _, out = demo
    v = json.loads((out / "verdicts.json").read_text(encoding="utf-8"))
    s = v["summary"]
    by_id = {c["id"]: c for c in v["claims"]}
    assert by_id["9a"]["counts_as"] == "check" and by_id["9b"]["part_of"] == "3e"
    assert {f["id"] for f in v["findings"]} & {"9a", "9b"} == set()
    assert s["findings"] + s["sub_items"] + s["checks"] == s["claims"] == len(v["claims"])
    assert s["findings"] == s["findings_hold"] + s["findings_do_not_hold"] + s["findings_no_measurable_difference"]
    html = (out / "report.html").read_text(encoding="utf-8")
    assert s["line"] in html and 'id="findings-table"' in html and 'id="checks-table"' in html
