"""Package attributes loaded on first access (PEP 562), for the packages whose public names are lazy.

Importing ``manipctl``, ``manipctl.description``, ``manipctl.design`` or ``manipctl.results`` stays cheap: a
name is imported from its module when it is first read, then kept in the package's namespace (later reads
skip the hook). A Dask worker that only unpickles a design and runs the simulator therefore loads neither
pydantic (the robot files' schema) nor xarray (run folders).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["lazy_attributes"]


def lazy_attributes(package: str, namespace: dict[str, Any],
                    table: Mapping[str, str | tuple[str, str]]) -> tuple[Callable[[str], Any], Callable[[], list]]:
    """``(__getattr__, __dir__)`` for ``package``, whose globals are ``namespace``.

    ``table`` maps a public name to the module that defines it (the attribute of the same name, or the module
    itself when its last dotted part is the name: a lazy subpackage) or to ``(module, attribute)``.
    """

    def __getattr__(name: str) -> Any:
        target = table.get(name)
        if target is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        if isinstance(target, str):
            module = importlib.import_module(target)
            value = module if target.rsplit(".", 1)[-1] == name else getattr(module, name)
        else:
            value = getattr(importlib.import_module(target[0]), target[1])
        namespace[name] = value
        return value

    def __dir__() -> list:
        return sorted(set(namespace) | set(namespace.get("__all__", ())))

    return __getattr__, __dir__
