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
def serial_reference(reference_cache):
    """``serial_reference(campaign)`` -> the table computed in-process without Dask (the reference)."""
    from manipctl.studies.campaign import compute_campaign

    def get(campaign):
        key = campaign.sha256
        if key not in reference_cache:
            reference_cache[key] = compute_campaign(campaign, parallel=False)
        return reference_cache[key]

    return get


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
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


