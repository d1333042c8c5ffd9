"""Fixtures of the campaign tests. Helpers live in ``support.py``, loaded here under the unique module name
``campaign_support`` (the suite runs with ``--import-mode=importlib``: no test directory is on ``sys.path``)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest


def load_support():
    name = "campaign_support"
    if name not in sys.modules:
        path = Path(__file__).with_name("support.py")
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


S = load_support()


@pytest.fixture(scope="session")
def reference_cache():
    """Serial reference tables, keyed by campaign hash (a campaign is computed once per session)."""
    return {}


@pytest.fixture(scope="session")
def contexts_for():
    """``contexts_for(campaign)`` -> {design name: ChunkContext}; a design (robot, entry) is made once per
    session and re-attached to each campaign (the design does not depend on the scenario space)."""
    import json
    from dataclasses import replace

    from manipctl.description import robot_to_dict
    from manipctl.campaigns.engine import make_decomposition, make_design

    decs, designs = {}, {}

    def get(campaign):
        robot = json.dumps(robot_to_dict(campaign.robot), sort_keys=True)
        out = {}
        for e in campaign.designs:
            dkey = (robot, json.dumps(e.decomposition_key()))
            if dkey not in decs:
                decs[dkey] = make_decomposition(campaign, e)
            key = (dkey, json.dumps(e.to_dict(), sort_keys=True))
            if key not in designs:
                designs[key] = make_design(campaign, e, decs[dkey])
            out[e.name] = replace(designs[key], campaign=campaign, entry=e)
        return out

    return get


@pytest.fixture(scope="session")
def serial_reference(reference_cache, contexts_for):
    """``serial_reference(campaign)`` -> the table computed in-process without Dask (the reference)."""
    from manipctl.campaigns.engine import compute_campaign

    def get(campaign):
        key = campaign.sha256
        if key not in reference_cache:
            reference_cache[key] = compute_campaign(campaign, parallel=False, contexts=contexts_for(campaign))
        return reference_cache[key]

    return get


@pytest.fixture(scope="session")
def numba_warm(contexts_for):
    """Compile (or load) the simulation kernels in this process first, so that numba's on-disk cache is
    fresh before any worker process starts: workers then load it instead of compiling it again, all at
    once, on two cores (which matters while the simulation sources change)."""
    from manipctl.campaigns.engine import simulate_chunk
    from manipctl.campaigns.spec import campaign_from_dict

    c = campaign_from_dict(S.campaign_data())
    for ctx in contexts_for(c).values():
        simulate_chunk(ctx, [0])


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory, numba_warm):
    """A scheduler and two single-thread workers, shared by a test module (two workers are restored
    before each use)."""
    cl = S.DaskCluster(tmp_path_factory.mktemp("dask"), n_workers=2)
    try:
        yield cl
    finally:
        cl.close()


@pytest.fixture
def cluster(dask_cluster):
    dask_cluster.ensure_workers(2)
    return dask_cluster


