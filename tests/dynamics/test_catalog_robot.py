"""``catalog_robot`` (the dynamics tests' loader of catalog robots) fails on a broken entry, never skips."""

from __future__ import annotations

import pytest

import manipctl.description.loader as loader
from manipctl.errors import RobotFileError

from dynamics_factories import CATALOG, catalog_robot


@pytest.mark.parametrize("name", CATALOG)
def test_every_cross_checked_catalog_robot_loads(name):
    assert catalog_robot(name).name == name


def test_a_robot_that_does_not_load_fails_the_test(monkeypatch):
    def broken(name):
        raise RobotFileError(f"{name}.yaml", ["joints[0].link.mass: must be > 0 (got -1)"])

    monkeypatch.setattr(loader, "load_robot", broken)
    try:
        catalog_robot("puma3")
    except RobotFileError:
        return
    except pytest.skip.Exception as exc:  # a skip would hide the broken robot: that is the failure
        pytest.fail(f"catalog_robot skipped instead of failing: {exc}")
    pytest.fail("catalog_robot returned a robot although the loader failed")
