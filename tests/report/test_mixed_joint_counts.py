"""The summary figures (A, B, C) and the study bar figure drawn from one report's records of a 3-, a 6- and a
7-joint arm (puma3, puma560, panda): every arm with its own joints, its data in its own panels.

The records are planned by the runner (real designs' keys, options and scenarios) with made-up metrics: what is
tested is the drawing, not a simulation (no run is made)."""

from __future__ import annotations

import textwrap
from types import SimpleNamespace

import numpy as np
import pytest

from manipctl.description import load_robot
from manipctl.report import plots
from manipctl.report import summary
from manipctl.studies.rules import select
from manipctl.studies.runner import Record, check_plan, plan_study
from manipctl.studies.spec import study_from_text

ARMS = {"puma3": [0, 20], "puma560": [0, 20], "panda": [0, 1.5, 3]}

STUDY = textwrap.dedent("""\
    id: 43
    name: mixed
    title: mixed joint counts
    robot: puma3
    horizon: 0.4
    step: 2.0e-4
    control_period: 1.0e-3
    scenario: {voltage_limit: 40}
    cases:
      puma3_linear: {controller: linear, label: linear baseline, loads: [0, 20]}
      puma3_local: {controller: local, preset: documented, label: local, loads: [0, 20], payload_range: [0, 20]}
      puma560_linear: {controller: linear, label: linear baseline, robot: puma560, loads: [0, 20]}
      puma560_local: {controller: local, preset: documented, label: local, robot: puma560, loads: [0, 20]}
      panda_linear: {controller: linear, label: linear baseline, robot: panda, scenario: {voltage_limit: 48},
                     loads: [0, 1.5, 3]}
      panda_local: {controller: local, preset: documented, label: local, robot: panda, scenario: {voltage_limit: 48},
                    loads: [0, 1.5, 3]}
    figures:
      - {file: fig43_01_all_arms, kind: bar, metrics: [max_e_q, rms_e_q], log_y: true,
         select: {case: [puma3_linear, puma3_local, puma560_linear, puma560_local, panda_linear, panda_local],
                  payload: 0}}
      - {file: fig43_02_panda, kind: bar, metrics: [max_e_q], select: {case: [panda_linear, panda_local]}}
    claims:
      - {id: m1, text: runs ok, rule: {type: status, select: {case: puma3_linear}}}
    """)


def _metric(arm: int, law: int, payload: float, n: int, scale: float) -> list[float]:
    """Distinct made-up values per arm, law, load and joint (so a value drawn in the wrong panel is seen)."""
    return [scale * (1 + arm) * (1 + law) * (1 + payload) * (1 + 0.1 * j) for j in range(n)]


@pytest.fixture(scope="module")
def mixed():
    study = study_from_text(STUDY, "mixed.yaml")
    planned = plan_study(study, samples=500)
    assert check_plan(study, planned) == []
    joints = {arm: tuple(load_robot(arm).joint_names) for arm in ARMS}
    recs = []
    for p in planned:
        arm, law = p.case.split("_")
        a, k, n = list(ARMS).index(arm), ("linear", "local").index(law), len(joints[arm])
        m = float(p.params["payload"])
        metrics = {"max_e_q": _metric(a, k, m, n, 1e-3), "rms_e_q": _metric(a, k, m, n, 3e-4),
                   "rms_u_linear": _metric(a, k, m, n, 1.0), "rms_u_robust": _metric(a, k, m, n, 0.1 * k),
                   "tv_feedback_per_s": _metric(a, k, m, n, 10.0)}
        cert = {} if law == "linear" else {"holds": arm == "puma3", "eta": 0.05 if arm == "puma3" else None,
                                           "eta_joints": [0.01, 0.02, 0.03] if arm == "puma3" else None,
                                           "test_matrix_min_eig": 1.0 if arm == "puma3" else -1.0}
        recs.append(Record(planned=p, robot_name=arm, joints=joints[arm], status="ok", message="", metrics=metrics,
                           certificate=cert, design_text=""))
    return study, recs, joints


def test_the_records_really_mix_three_six_and_seven_joints(mixed):
    _, recs, joints = mixed
    assert sorted({len(r.joints) for r in recs}) == [3, 6, 7]
    assert {len(v) for v in joints.values()} == {3, 6, 7}


def _draw_summary(recs, name):
    data = summary.summary_data([SimpleNamespace(study=SimpleNamespace(id=43), records=recs)])
    plt = plots._plt()
    make = dict(zip(summary.SUMMARY_FILES, (summary._fig_a, summary._fig_b, summary._fig_c)))[name]
    fig, info = make(data, plt)
    return fig, info, data, plt


def test_summary_a_gives_every_arm_its_own_joints(mixed):
    _, recs, joints = mixed
    fig, n_lines, data, plt = _draw_summary(recs, summary.SUMMARY_FILES[0])
    # every arm's groups carry its own joints
    assert {g["robot"]: len(g["joints"]) for g in data["groups"]} == {"puma3": 3, "puma560": 6, "panda": 7}
    drawn = [ax for ax in fig.axes if ax.axison]
    titles = [ax.get_title(loc="left") for ax in drawn]
    # one panel per joint of every arm, in the arms' order (by name), each titled with its own joint
    expect = [f"joint {j + 1}: {jn}" for arm in ("panda", "puma3", "puma3", "puma560") for j, jn in enumerate(joints[arm])]
    assert [t.split("\n")[-1] for t in titles] == expect
    assert len(drawn) == 7 + 3 + 3 + 6
    heads = [t.split("\n")[0] for t in titles if t.split("\n")[0]]
    # puma3's local law has its own design range (a row of its own); the others the robot files' (no range)
    assert heads == ["panda", "puma3", "puma3, designed for 0–20 kg", "puma560"]
    # the data of panda's joint 7 is its own (x: payloads, y: max |e| of that joint in mrad), per law
    panda7 = drawn[6]
    assert panda7.get_title(loc="left").endswith(f"joint 7: {joints['panda'][6]}")
    lines = {ln.get_label(): ln for ln in panda7.get_lines()}
    assert set(lines) == {"linear baseline", "local"}
    a = list(ARMS).index("panda")
    for k, law in enumerate(("linear baseline", "local")):
        np.testing.assert_allclose(lines[law].get_xdata(), [0, 1.5, 3])
        np.testing.assert_allclose(lines[law].get_ydata(), [_metric(a, k, m, 7, 1e-3)[6] * 1e3 for m in (0, 1.5, 3)])
    # puma560's sixth joint likewise
    p6 = drawn[7 + 3 + 3 + 5]
    assert p6.get_title(loc="left").endswith(f"joint 6: {joints['puma560'][5]}")
    a = list(ARMS).index("puma560")
    np.testing.assert_allclose(p6.get_lines()[0].get_ydata(), [_metric(a, 0, m, 6, 1e-3)[5] * 1e3 for m in (0, 20)])
    # puma3's local law: its line and its certified eta per joint (dotted, over the design range)
    p3 = drawn[7 + 3:7 + 3 + 3]
    for j, ax in enumerate(p3):
        (eta,) = [c for c in ax.collections if c.get_label().startswith("certified")]
        np.testing.assert_allclose(eta.get_segments()[0], [[0, (j + 1) * 10.0], [20, (j + 1) * 10.0]])
    # one legend per row: 2 laws on panda, puma3 (linear) and puma560, the local law and its eta on puma3 0-20 kg
    assert n_lines == 2 + 1 + 2 + 2
    plt.close(fig)


def test_summary_a_of_three_joint_arms_keeps_one_row_per_arm():
    assert summary._fig_a_layout([(("puma3", None), ["a", "b", "c"]), (("puma3-hd", None), ["a", "b", "c"])]) == \
        (3, [0, 1, 2])
    # a 7-joint arm wraps onto a second row of four, a 6-joint one too; a 3-joint arm keeps one row
    assert summary._fig_a_layout([(("a", None), list("abc")), (("b", None), list("abcdef")),
                                  (("c", None), list("abcdefg"))]) == (4, [0, 1, 3, 5])


def test_summary_b_and_c_draw_every_arm(mixed, tmp_path):
    _, recs, _ = mixed
    fig, n, data, plt = _draw_summary(recs, summary.SUMMARY_FILES[1])
    assert n == len(recs) == 2 * (2 + 2 + 3)
    plt.close(fig)
    fig, (n_hold, n_cells), data, plt = _draw_summary(recs, summary.SUMMARY_FILES[2])
    assert (n_hold, n_cells) == (1, 6)  # 2 laws x 3 arms; the local law's certificate holds on puma3 only
    plt.close(fig)
    # and the PNGs are written through the report's own entry point
    infos = summary.render_summary([SimpleNamespace(study=SimpleNamespace(id=43), records=recs)], tmp_path)
    assert [i["file"] for i in infos] == list(summary.SUMMARY_FILES)
    assert all((tmp_path / f).stat().st_size > 5_000 for f in summary.SUMMARY_FILES)
    assert all(i["text_outside_canvas"] == [] for i in infos)


def test_bar_figure_gets_one_row_per_joint_layout(mixed, tmp_path):
    study, recs, joints = mixed
    spec = study.figures[0]
    sel = select(recs, spec.select)
    plt = plots._plt()
    fig = plots._bar(spec, sel, plt)
    axes = fig.axes
    assert len(axes) == 3 * 2  # three layouts x two metrics
    order = list(dict.fromkeys(r.robot_name for r in sel))
    for i, arm in enumerate(order):
        for a in range(2):
            ax = axes[2 * i + a]
            assert [t.get_text() for t in ax.get_xticklabels()] == \
                [f"joint {j + 1}: {jn}" for j, jn in enumerate(joints[arm])]
            assert ax.get_title(loc="left") == f"{arm} ({len(joints[arm])} joints)"
        lines = axes[2 * i].get_lines()
        dots = [ln for ln in lines if ln.get_linestyle() == "None"]
        assert sorted(d.get_label() for d in dots) == ["linear baseline", "local"]  # this arm's two laws only
        for d in dots:
            k = ("linear baseline", "local").index(d.get_label())
            np.testing.assert_allclose(d.get_ydata(), np.array(_metric(list(ARMS).index(arm), k, 0.0,
                                                                       len(joints[arm]), 1e-3)) * 1e3)
    plt.close(fig)
    info = plots.render_figure(spec, sel, tmp_path / "bar.png")
    assert (tmp_path / "bar.png").stat().st_size > 5_000 and info["text_outside_canvas"] == []


def test_bar_figure_of_one_arm_is_one_row(mixed):
    study, recs, joints = mixed
    spec = study.figures[1]
    sel = select(recs, spec.select)
    plt = plots._plt()
    fig = plots._bar(spec, sel, plt)
    (ax,) = fig.axes
    assert len(ax.get_xticklabels()) == 7 and ax.get_title(loc="left") == ""
    assert len(ax.patches) == len(sel) * 7  # one bar per run and joint
    plt.close(fig)


def test_every_controller_has_a_summary_style_and_name():
    """Each law the designs know is drawn in its own colour and marker and named in the legends (a law
    without one was drawn as an unnamed black star)."""
    from manipctl.design.options import CONTROLLERS
    from manipctl.report import summary

    assert set(CONTROLLERS) <= set(summary._LAW_STYLE) and set(CONTROLLERS) <= set(summary._LAW_NAME)
    styles = [summary._LAW_STYLE[c] for c in CONTROLLERS]
    assert len(set(styles)) == len(styles)
