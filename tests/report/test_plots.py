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


# -- figure quality -------------------------------------------------------------------------------------
def _spec(text: str):
    """One figure spec of the plot-check study with ``text`` as its only figure."""
    head = STUDY.split("figures:")[0]
    study = study_from_text(head + "figures:\n  - " + text + "\nclaims:\n  - {id: p1, text: runs ok, "
                            "rule: {type: status, select: {case: linear}}}\n", "plots.yaml")
    return study.figures[0]


def test_a_log_axis_shows_dots_not_bars_with_plain_tick_labels(records, tmp_path):
    from matplotlib.patches import Rectangle

    from manipctl.report import plots

    _, recs = records
    spec = _spec("{file: fig9_06_log, kind: bar, metrics: [max_e_q], select: {case: [linear, local], payload: 20}, "
                 "log_y: true}")
    fig, plt = _draw(spec, select(recs, spec.select))
    fig.savefig(tmp_path / "x.png", dpi=plots.DPI)
    (ax,) = fig.axes
    assert ax.get_yscale() == "log"
    assert not [p for p in ax.patches if isinstance(p, Rectangle)]  # no bars
    assert len([ln for ln in ax.get_lines() if ln.get_marker() not in (None, "None", "")]) == 2  # one dot row per run
    labels = [t.get_text() for t in ax.get_yticklabels(which="both") if t.get_text()]
    assert labels and not any(c in lab for lab in labels for c in ("×", "^", "e", "$"))
    fig2, _ = _draw(_spec("{file: fig9_07_lin, kind: bar, metrics: [max_e_q], select: {case: [linear, local], "
                          "payload: 20}}"), select(recs, spec.select))
    bars = [p for p in fig2.axes[0].patches if isinstance(p, Rectangle)]
    assert len(bars) == 6  # on a linear axis the bars stay: 2 runs x 3 joints
    plt.close(fig)
    plt.close(fig2)


def test_plain_log_ticks_between_decades_read_as_numbers():
    from manipctl.report.plots import _plt, plain_log_axis

    plt = _plt()
    fig, ax = plt.subplots(layout="constrained")
    ax.plot([1, 1.1, 2, 5], [1, 2, 3, 4], marker="o")
    ax.set_xscale("log")
    plain_log_axis(ax.xaxis)
    fig.canvas.draw()
    labels = [t.get_text() for t in ax.get_xticklabels(which="both") if t.get_text()]
    assert "2" in labels and "1" in labels and not any("10^" in x or "×" in x or "$" in x for x in labels)
    plt.close(fig)


def test_coinciding_lines_carry_distinct_markers_and_a_dense_input_gets_a_zoom(records):
    _, recs = records
    spec = _spec("{file: fig9_08_two, kind: timeseries, variable: e_q, select: {case: [linear, local], payload: 20}}")
    fig, plt = _draw(spec, select(recs, spec.select))
    runs = [ln for ln in fig.axes[0].get_lines() if ln.get_label() in ("linear baseline", "local")]
    assert len({ln.get_marker() for ln in runs}) == 2 and all(ln.get_markevery() is not None for ln in runs)
    plt.close(fig)
    import numpy as np

    from manipctl.report import plots

    t = np.arange(0, 1.0, 1e-3)
    assert plots._dense(40.0 * np.sign(np.sin(2 * np.pi * 500 * t)) + 0.1 * t)  # a 1 kHz switching input
    assert not plots._dense(np.sin(2 * np.pi * t))
    fig, ax = plt.subplots(layout="constrained")
    ax.plot(t, np.sign(np.sin(2 * np.pi * 500 * t)))
    plots._zoom_inset(ax, t, np.sign(np.sin(2 * np.pi * 500 * t)), "C0")
    (ins,) = ax.child_axes
    lo, hi = ins.get_xlim()
    assert 0 < hi - lo <= 0.041  # 40 control samples
    plt.close(fig)


def test_the_clipping_check_finds_text_outside_the_canvas(tmp_path):
    from manipctl.report.plots import _plt, texts_outside

    plt = _plt()
    fig, ax = plt.subplots(layout="constrained")
    ax.set_title("inside")
    fig.savefig(tmp_path / "a.png")
    assert texts_outside(fig) == []
    fig.text(0.98, 0.5, "a long label that runs off the right edge of the canvas")
    fig.savefig(tmp_path / "b.png")
    assert texts_outside(fig) == ["a long label that runs off the right edge of the canvas"]
    plt.close(fig)


def test_captions_name_every_value_the_runs_take(records, tmp_path):
    from manipctl.report.plots import render_figure

    _, recs = records
    spec = _spec("{file: fig9_09_loads, kind: timeseries, variable: e_q, select: {case: linear}}")
    info = render_figure(spec, select(recs, spec.select), tmp_path / "c.png")
    assert "Settings of these runs: RK4 step 0.2 ms, control period 1 ms, horizon 0.4 s" in info["caption"]
    assert info["text_outside_canvas"] == []
