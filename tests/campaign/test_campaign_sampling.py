"""The scenario space: draws keyed by (seed, scenario id, axis), independent of chunking; non-physical
draws resampled or rejected and counted; grids crossed exactly; draws mapped onto Scenarios."""

from __future__ import annotations

import zlib

import campaign_support as S
import numpy as np
import pandas as pd
import pytest

from manipctl.campaigns.engine import (
    compute_campaign,
    plan_chunks,
    scenario_for_draw,
    simulate_chunk,
)
from manipctl.campaigns.spec import campaign_from_dict, stream
from manipctl.errors import ConfigError

N_JOINTS = 3


def _campaign(**scen_changes):
    d = S.campaign_data()
    d["scenarios"] = dict(d["scenarios"], **scen_changes)
    d["scenarios"] = {k: v for k, v in d["scenarios"].items() if v is not None}
    if "control_period" in scen_changes:
        del d["simulation"]["control_period"]
    return campaign_from_dict(d)


def test_draws_come_from_the_documented_stream():
    """Independent reference: numpy default_rng([seed, id, crc32(axis name)]) drawn by hand."""
    c = _campaign()
    for sid in (0, 7, 19):
        d = c.space.draw(sid, N_JOINTS)
        rng = np.random.default_rng([7, sid, zlib.crc32(b"payload")])
        assert d.values["payload"][0] == rng.uniform(0.0, 20.0)
        rng = np.random.default_rng([7, sid, zlib.crc32(b"scale.motor.resistance")])
        np.testing.assert_array_equal(d.values["scale.motor.resistance"], rng.normal(1.0, 0.05, 3))
        rng = np.random.default_rng([7, sid, zlib.crc32(b"noise_seed")])
        assert d.noise_seed == rng.integers(0, 2**63)


@pytest.mark.parametrize("words", [(0, 0, 0), (7, 123, 2**32 - 1), (2**32, 5, 6), (2**63 - 1, 0, 1),
                                   (7, 2**32 + 3, zlib.crc32(b"payload"))])
def test_stream_is_default_rng_of_the_words(words):
    """spec.stream passes words below 2**32 as one uint32 array: the same stream as numpy's list form."""
    ref = np.random.default_rng(list(words))
    got = stream(*words)
    np.testing.assert_array_equal(got.random(8), ref.random(8))
    assert got.integers(0, 2**63) == ref.integers(0, 2**63)


def test_draws_with_a_seed_above_32_bits_come_from_the_documented_stream():
    c = _campaign(seed=2**40 + 5)
    d = c.space.draw(3, N_JOINTS)
    assert d.values["payload"][0] == np.random.default_rng([2**40 + 5, 3, zlib.crc32(b"payload")]).uniform(0.0, 20.0)


def test_draws_do_not_depend_on_order_or_on_other_axes():
    c = _campaign()
    forward = [c.space.draw(i, N_JOINTS) for i in range(20)]
    backward = [c.space.draw(i, N_JOINTS) for i in reversed(range(20))][::-1]
    for a, b in zip(forward, backward):
        for k in a.values:
            np.testing.assert_array_equal(a.values[k], b.values[k])
    # adding an axis (noise) leaves the payload and scale draws of every scenario unchanged
    c2 = _campaign(noise={"q": {"uniform": [0.0, 1e-4]}})
    for i in range(20):
        for k in forward[i].values:
            np.testing.assert_array_equal(c2.space.draw(i, N_JOINTS).values[k], forward[i].values[k])


def test_distributions_have_their_parameters():
    """4000 draws: uniform inside [lo, hi); normal mean and std within 5 standard errors (a false alarm
    has probability < 1e-6 per check)."""
    c = _campaign(samples=4000, payload={"uniform": [2.0, 12.0]},
                  scale={"link.mass": {"normal": [1.0, 0.05]}, "motor.inductance": {"lognormal": [0.0, 0.1]}})
    draws = [c.space.draw(i, N_JOINTS) for i in range(4000)]
    p = np.array([d.values["payload"][0] for d in draws])
    assert p.min() >= 2.0 and p.max() < 12.0
    assert abs(p.mean() - 7.0) < 5 * 10 / np.sqrt(12) / np.sqrt(4000)
    m = np.concatenate([d.values["scale.link.mass"] for d in draws])
    assert abs(m.mean() - 1.0) < 5 * 0.05 / np.sqrt(m.size)
    assert abs(m.std() - 0.05) < 5 * 0.05 / np.sqrt(2 * m.size)
    ln = np.log(np.concatenate([d.values["scale.motor.inductance"] for d in draws]))
    assert abs(ln.mean()) < 5 * 0.1 / np.sqrt(ln.size)
    assert all(d.resampled == 0 and d.valid for d in draws)  # no physical limit is near


def _first_draw_count(seed, sid, name, dist, size):
    """Independent recount of the resampling: redraw from the axis's own stream until all are > 0."""
    rng = np.random.default_rng([seed, sid, zlib.crc32(name.encode())])
    tries = 0
    v = rng.normal(*dist, size)
    while not np.all(v > 0):
        v = rng.normal(*dist, size)
        tries += 1
    return v, tries


def test_non_physical_draws_are_resampled_and_counted():
    """A scale of N(1, 0.6) is negative with probability 4.8 %: such draws (a negative link mass, a
    non-positive-definite inertia) are redrawn from the same stream and counted."""
    spread = (1.0, 0.6)
    c = _campaign(samples=300, scale={"link.mass": {"normal": list(spread)}, "link.inertia": {"normal": list(spread)}})
    total = 0
    for i in range(300):
        d = c.space.draw(i, N_JOINTS)
        assert d.valid
        assert np.all(d.values["scale.link.mass"] > 0) and np.all(d.values["scale.link.inertia"] > 0)
        expect = 0
        for name in ("scale.link.mass", "scale.link.inertia"):
            v, tries = _first_draw_count(7, i, name, spread, N_JOINTS)
            np.testing.assert_array_equal(d.values[name], v)
            expect += tries
        assert d.resampled == expect
        total += d.resampled
    # P(some of 3 negative) = 1 - (1 - 0.0478)^3 = 0.137 per axis: ~82 of 600 axis draws need a redraw
    assert 40 < total < 140


def test_rejected_draws_are_kept_with_their_reason(serial_reference):
    c = campaign_from_dict(S.campaign_data(
        designs=[{"name": "linear", "controller": "linear"}],
        scenarios={"samples": 30, "seed": 3, "invalid": "reject", "payload": {"normal": [2.0, 4.0]}}))
    table = serial_reference(c)
    expected = [i for i in range(30)
                if np.random.default_rng([3, i, zlib.crc32(b"payload")]).normal(2.0, 4.0) < 0]
    assert 0 < len(expected) < 30
    rej = table[table["status"] == "rejected"]
    assert rej["scenario"].tolist() == expected
    assert rej["message"].str.startswith("rejected: payload = [").all()
    assert rej["max_abs_error"].isna().all() and rej["max_abs_error[waist]"].isna().all()
    ok = table[table["status"] == "ok"]
    assert len(ok) == 30 - len(expected) and ok["max_abs_error"].notna().all()
    assert (table["resampled"] == 0).all()


def test_grid_axes_are_crossed_exactly():
    c = _campaign(samples=2, payload={"grid": [0.0, 10.0, 20.0]}, control_period={"grid": [0.001, 0.002]},
                  scale=None)
    assert c.n_scenarios == 12
    draws = [c.space.draw(i, N_JOINTS) for i in range(12)]
    combos = [(d.values["payload"][0], d.values["control_period"][0]) for d in draws]
    assert sorted(set(combos)) == sorted((p, t) for p in (0.0, 10.0, 20.0) for t in (0.001, 0.002))
    assert all(combos.count(x) == 2 for x in set(combos))
    assert [d.grid_point for d in draws] == [i // 2 for i in range(12)]
    # the plan never mixes control periods in a chunk (a batch shares one time grid)
    chunks = plan_chunks(c)
    for ch in chunks:
        periods = {c.space.draw(int(s), N_JOINTS).values["control_period"][0] for s in ch.scenario_ids()}
        assert periods == {ch.control_period}
    per_design = [sorted(np.concatenate([ch.scenario_ids() for ch in chunks if ch.design == d.name]))
                  for d in c.designs]
    assert all(ids == list(range(12)) for ids in per_design)


def test_scenario_for_draw_maps_every_axis():
    c = _campaign(perturbation={"uniform": [0.5, 1.0], "independent": True},
                  noise={"q": {"uniform": [0.0, 1e-4]}, "qd": 1e-3}, control_period={"choice": [0.001, 0.002]})
    d = c.space.draw(4, N_JOINTS)
    sc = scenario_for_draw(c, d)
    assert sc.payload == d.values["payload"][0]
    assert sc.control_period == d.values["control_period"][0]
    assert sc.parameter_scale.link_mass == tuple(d.values["scale.link.mass"])
    assert sc.parameter_scale.resistance == tuple(d.values["scale.motor.resistance"])
    E = np.array(sc.perturbation)
    np.testing.assert_array_equal(np.diag(E), 1.0)
    np.testing.assert_array_equal(E[~np.eye(3, dtype=bool)], d.values["perturbation"])
    assert sc.noise_q == tuple(d.values["noise.q"]) and sc.noise_qd == 1e-3
    assert sc.seed == d.noise_seed and sc.duration == 0.5 and sc.step == 0.001


def test_table_does_not_depend_on_chunking(serial_reference, contexts_for):
    """Same scenarios cut into chunks of 3 or of 50 (and the parallel kernel): the same table, bit for bit."""
    data = S.campaign_data(designs=[S.BASE_CAMPAIGN["designs"][0]])
    c3 = campaign_from_dict(dict(data, chunk_size=3))
    c50 = campaign_from_dict(dict(data, chunk_size=50))
    assert len(plan_chunks(c3)) == 7 and len(plan_chunks(c50)) == 1
    t3 = serial_reference(c3)
    t50 = compute_campaign(c50, parallel=True, contexts=contexts_for(c50))
    pd.testing.assert_frame_equal(t3, t50, check_exact=True)
    assert t3["scenario"].tolist() == list(range(20))
    # a chunk computed alone (ids in another order) gives the same rows
    ctx = contexts_for(c3)["local"]
    part = simulate_chunk(ctx, [13, 2, 7]).to_pandas()
    pd.testing.assert_frame_equal(part.set_index("scenario").sort_index(),
                                  t3[t3["scenario"].isin([2, 7, 13])].set_index("scenario"), check_exact=True)


def test_design_context_survives_cloudpickle(contexts_for):
    """What Dask ships between processes: the campaign, the model and the design, pickled by cloudpickle,
    give the same chunk, bit for bit."""
    import pickle

    import cloudpickle

    c = _campaign()
    ctx = contexts_for(c)["local"]
    blob = cloudpickle.dumps(ctx)
    back = pickle.loads(blob)
    ids = [0, 5, 11]
    pd.testing.assert_frame_equal(simulate_chunk(back, ids).to_pandas(), simulate_chunk(ctx, ids).to_pandas(),
                                  check_exact=True)  # (Arrow's Table.equals says NaN != NaN)


def test_the_simulation_block_sets_the_drives_current_limit(serial_reference):
    """``simulation.current_limit`` reaches every run of the campaign: the armature current saturates at it
    (a limit below the shoulder's holding current at 10-20 kg, about 3.9-4.9 A on puma3) and the metrics
    report it; without it (puma3's file has no rating) no run is limited."""
    base = dict(S.campaign_data(designs=[S.BASE_CAMPAIGN["designs"][1]]),
                scenarios={"samples": 4, "seed": 3, "payload": {"uniform": [10.0, 20.0]}},
                metrics=["peak_current", "frac_current_limited", "status"])
    free = serial_reference(campaign_from_dict(base))
    limited = serial_reference(campaign_from_dict(dict(base, simulation=dict(base["simulation"],
                                                                             current_limit=3.5))))
    assert (free["frac_current_limited"] == 0.0).all() and (free["peak_current[shoulder]"] > 3.5).all()
    ok = limited[limited["status"] == "ok"]  # measured: all four (0.5 s is too short for the sag to diverge)
    assert len(ok) > 0
    assert (limited["frac_current_limited[shoulder]"].fillna(1.0) > 0.0).all()
    assert (ok["peak_current"] <= 3.5 * (1 + 1e-12)).all()
    bad = S.campaign_data()
    bad["simulation"] = dict(bad["simulation"], current_limit=-1.0)
    with pytest.raises(ConfigError, match=r"simulation\.current_limit: "):
        campaign_from_dict(bad)
