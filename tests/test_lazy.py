"""Lazy package attributes (manipctl._lazy): names load on first access, unknown names fail as attributes,
and the robot dataclasses import without the robot-file schema."""

from __future__ import annotations

import subprocess
import sys
import types

import pytest

from manipctl._lazy import lazy_attributes


def test_names_load_on_first_access_and_stay():
    ns = {"__all__": ["sqrt", "json", "dumps_it"]}
    getattr_, dir_ = lazy_attributes("pkg", ns, {"sqrt": "math", "json": "json", "dumps_it": ("json", "dumps")})
    import json
    import math

    assert getattr_("sqrt") is math.sqrt and ns["sqrt"] is math.sqrt
    assert getattr_("json") is json  # a module whose last dotted part is the name is the module itself
    assert getattr_("dumps_it") is json.dumps
    assert dir_() == sorted({"__all__", "sqrt", "json", "dumps_it"})
    with pytest.raises(AttributeError, match="module 'pkg' has no attribute 'nope'"):
        getattr_("nope")


@pytest.mark.parametrize("package", ["manipctl", "manipctl.description", "manipctl.design", "manipctl.results"])
def test_every_public_name_of_a_lazy_package_resolves(package):
    mod = __import__(package, fromlist=["__all__"])
    assert isinstance(mod, types.ModuleType)
    for name in mod.__all__:
        assert getattr(mod, name) is not None, name
    with pytest.raises(AttributeError, match=f"module '{package}' has no attribute 'no_such_name'"):
        getattr(mod, "no_such_name")


def test_robots_unpickle_without_the_robot_file_schema(tmp_path):
    import pickle

    from manipctl.description import load_robot

    path = tmp_path / "robot.pickle"
    path.write_bytes(pickle.dumps(load_robot("puma3")))
    code = f"""
import pickle, sys
robot = pickle.loads(open({str(path)!r}, "rb").read())
print(robot.n, "pydantic" in sys.modules)
import manipctl.description as d
d.load_robot
print("pydantic" in sys.modules)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["3", "False", "True"], out
