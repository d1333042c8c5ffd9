"""Figures are readable on their own: title with robot, controller and load; axes with units; a legend."""

from __future__ import annotations

import textwrap

import pytest

from manipctl.studies.rules import select
from manipctl.studies.runner import Runner
from manipctl.studies.spec import study_from_text

STUDY = textwrap.dedent("""\
    id: 42
    name: plots
    title: plot check
    robot: puma3
    horizon: 0.4
    step: 2.0e-4
    scenario: {voltage_limit: 40}
    cases:
      linear: {controller: linear, label: linear baseline, loads: [0, 20]}
      local: {controller: local, preset: documented, label: local, loads: [20]}
    figures:
      - {file: fig9_03_err, thesis: "9.3", kind: timeseries, variable: e_q, select: {case: linear}}
      - {file: fig9_04_u, kind: timeseries, variable: u, select: {case: [linear, local], payload: 20},
         joints: [shoulder]}
      - {file: fig9_05_trend, kind: bar, metrics: [max_e_q], select: {case: [linear, local], payload: 20}}
    claims:
      - {id: p1, text: runs ok, rule: {type: status, select: {case: linear}}}
    """)


@pytest.fixture(scope="module")
def records():
    study = study_from_text(STUDY, "plots.yaml")
    res = Runner().run(study)
    return study, res.records


def _draw(spec, recs):
    """The matplotlib figure of a spec (not saved), to inspect its axes."""
    from manipctl.report import plots

    plt = plots._plt()
    fig = plots._timeseries(spec, recs, plt) if spec.kind == "timeseries" else plots._bar(spec, recs, plt)
    return fig, plt


def test_title_names_figure_robot_controller_load_and_supply(records):
    from manipctl.report.plots import figure_title

    study, recs = records
    spec = study.figures[0]
    title = figure_title(spec, select(recs, spec.select))
    assert title.startswith("Fig. 9.3 analogue: Position tracking error")
    assert "puma3 (designed for 0–20 kg)" in title and "linear baseline" in title
    assert "payload 0 / 20 kg" in title and "±40 V supply" in title


def test_error_panels_have_units_joint_names_and_a_legend(records):
    study, recs = records
    spec = study.figures[0]
    fig, plt = _draw(spec, select(recs, spec.select))
    axes = fig.axes
    assert len(axes) == 3
    assert [a.get_title(loc="left") for a in axes] == ["joint 1: waist", "joint 2: shoulder", "joint 3: elbow"]
    assert all(a.get_ylabel() == "position error [mrad]" for a in axes)
    assert axes[-1].get_xlabel() == "time t [s]"
    legend = [t.get_text() for t in axes[0].get_legend().get_texts()]
    assert "0 kg" in legend and "20 kg" in legend and "end of move" in legend
    # errors are drawn in mrad: the plotted data are 1e3 x the SI time series
    r0 = select(recs, spec.select)[0]
    y = axes[0].get_lines()[0].get_ydata()
    assert y == pytest.approx(r0.result.dataset["e_q"].values[:, 0] * 1e3)
    plt.close(fig)


def test_input_figure_in_volts_with_supply_limit_and_controller_legend(records):
    study, recs = records
    spec = study.figures[1]
    fig, plt = _draw(spec, select(recs, spec.select))
    (ax,) = fig.axes
    assert ax.get_ylabel() == "voltage u [V]"
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "linear baseline" in legend and "local" in legend and "supply limit" in legend
    plt.close(fig)


def test_png_is_written_with_its_caption(records, tmp_path):
    from manipctl.report.plots import DPI, render_figure

    study, recs = records
    spec = study.figures[2]
    info = render_figure(spec, select(recs, spec.select), tmp_path / "f.png")
    data = (tmp_path / "f.png").read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width = int.from_bytes(data[16:20], "big")
    assert width == pytest.approx(8.0 * DPI, abs=2)
    assert info["caption"].startswith("Metrics of the runs, grouped by joint. Designs made once")
    assert info["title"].startswith("Max |position error|\npuma3")
