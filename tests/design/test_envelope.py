"""The envelope searches of ``manipctl.design.certify`` (``certify --envelope``): the bisection finds the
boundary of a monotone verdict to its tolerance, records every evaluation, solves the block P only, and says
when the whole searched range holds or nothing does.

``certify`` itself is replaced by a verdict with a known boundary (a real certificate takes tens of seconds
per evaluation and is tested in test_lmi*.py); what is tested here is the search around it."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import manipctl.design.certify as certify_mod


def _fake_certify(holds, calls):
    def fake(robot, options, **kw):
        calls.append(kw)
        ok = holds(kw)
        return SimpleNamespace(holds=ok, eta=np.full(robot.n, 1e-3) if ok else None, decay_rate=10.0 if ok else None,
                               failure="" if ok else "the invariance LMIs are infeasible")
    return fake


@pytest.mark.parametrize("boundary", [0.1, 3.7, 12.25])
def test_payload_envelope_finds_the_boundary(monkeypatch, boundary):
    calls = []
    monkeypatch.setattr(certify_mod, "certify", _fake_certify(lambda kw: kw["payload_range"][1] <= boundary, calls))
    env = certify_mod.payload_envelope("puma3", "linear", lo=0.0, hi=20.0, tol=0.1, bounds_method="sampled")
    assert env["kind"] == "payload" and env["searched"] == [0.0, 20.0] and env["limited"] is True
    assert env["hi"] <= boundary < env["hi"] + 0.1 + 1e-12  # the largest certified end, within the tolerance
    # every evaluation is a row, with the verdict the certificate gave there; all start at lo
    assert len(env["rows"]) == len(calls) >= 3
    assert [r["holds"] for r in env["rows"]] == [c["payload_range"][1] <= boundary for c in calls]
    assert all(c["payload_range"][0] == 0.0 for c in calls)
    # the block P decides the verdict: the envelope does not pay for the full P; other settings pass through
    assert all(c["structures"] == ("block",) and c["bounds_method"] == "sampled" for c in calls)


def test_payload_envelope_whole_range_and_nothing(monkeypatch):
    calls = []
    monkeypatch.setattr(certify_mod, "certify", _fake_certify(lambda kw: True, calls))
    env = certify_mod.payload_envelope("puma3", "linear", lo=0.0, hi=2.5)
    assert (env["hi"], env["limited"], len(calls)) == (2.5, False, 1)
    calls.clear()
    monkeypatch.setattr(certify_mod, "certify", _fake_certify(lambda kw: False, calls))
    env = certify_mod.payload_envelope("puma3", "linear", lo=1.0, hi=2.5, tol=0.25)
    assert env["hi"] is None and env["limited"] is True
    # the narrowest range resolved is [lo, lo + tol] (a zero-width range is a degenerate SDP)
    assert [c["payload_range"] for c in calls] == [(1.0, 2.5), (1.0, 1.25)]


def test_payload_envelope_keeps_an_asked_structure(monkeypatch):
    calls = []
    monkeypatch.setattr(certify_mod, "certify", _fake_certify(lambda kw: True, calls))
    certify_mod.payload_envelope("puma3", "linear", lo=0.0, hi=2.5, structures=("block", "full"))
    assert calls[0]["structures"] == ("block", "full")
    # 'auto' (the CLI's default) would solve the full P at every failing evaluation: block P instead
    calls.clear()
    certify_mod.payload_envelope("puma3", "linear", lo=0.0, hi=2.5, structures=("auto",))
    assert calls[0]["structures"] == ("block",)


@pytest.mark.parametrize("block_holds", [True, False])
def test_auto_structures_solve_the_full_p_only_where_the_block_p_fails(monkeypatch, block_holds):
    """``structures=('auto',)``: the block P decides; the full P (the weaker result) is solved only when the
    block P does not hold, since a block-diagonal P is a full P."""
    import manipctl.design.lmi as lmi_mod

    solved = []

    def fake_lmi(model, d, enc, *, structure, **kw):
        solved.append(structure)
        ok = block_holds or structure == "full"
        return SimpleNamespace(holds=ok, region_contains_ball=True, failure="" if ok else "infeasible",
                               bounds_rigorous=False, decay_rate=10.0 if ok else float("nan"),
                               eta=np.full(3, 1e-3), eta_velocity=np.full(3, 1e-2), eta_acceleration=np.ones(3),
                               u_bound=np.ones(3), solver="fake", reach_time_s=0.1,
                               to_dict=lambda: {"structure": structure, "holds": ok})

    monkeypatch.setattr(lmi_mod, "certify_lmi", fake_lmi)
    robot = SimpleNamespace(name="fake")
    rep = certify_mod._lmi_report(robot, None, SimpleNamespace(controller="linear"), None,
                                  SimpleNamespace(form="tube"), None, None, "sampled", False, (0.0, 2.5), 1e-3,
                                  ("auto",), None, rates=(10.0,))
    assert rep.holds is block_holds  # the block P's verdict, whatever the full P says
    if block_holds:
        assert solved == ["block"] and rep.full is None
        assert any("full P not solved" in n for n in rep.notes)
    else:
        assert solved == ["block", "full"] and rep.full == {"structure": "full", "holds": True}


@pytest.mark.parametrize("smallest", [0.6, 1.0, 2.9])
def test_gear_envelope_finds_the_smallest_scale(monkeypatch, smallest):
    gears = []

    def fake(robot, options, **kw):
        g = robot.joints[0].motor.gear_ratio
        gears.append(g)
        ok = g >= smallest * base - 1e-9
        return SimpleNamespace(holds=ok, eta=None, decay_rate=None, failure="" if ok else "no")

    from manipctl.description import load_robot

    base = load_robot("puma3").joints[0].motor.gear_ratio
    monkeypatch.setattr(certify_mod, "certify", fake)
    env = certify_mod.gear_envelope("puma3", "linear", lo=0.25, hi=4.0, tol=0.02)
    assert env["kind"] == "gear" and env["limited"] is True
    assert env["scale"] >= smallest - 1e-9 and env["scale"] - 0.02 - 1e-9 <= smallest
    assert len(env["rows"]) == len(gears)
    assert [r["value"] for r in env["rows"]] == pytest.approx([g / base for g in gears])
