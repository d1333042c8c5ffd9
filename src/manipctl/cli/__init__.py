"""The ``manipctl`` command line (``manipctl ...`` or ``python -m manipctl.cli ...``).

Modules, one per pipeline stage, each registering its sub-commands and running them (parse, call the
library, print; no numerics):

``main``
    :func:`main`, the parser assembly and the one mapping of errors to exit codes.
``common``
    Exit codes, the parser class, option values (vectors, ranges, the design options), JSON, console.
``model``
    ``robots``, ``describe``, ``dynamics``.
``design``
    ``design``, ``eta-table``, ``certify``, ``check-certificate``.
``simulate``
    ``simulate``.
``studies``
    ``study``, ``reproduce``.
``campaigns``
    ``campaign``, ``campaign-report``.

The function :func:`main` is bound here as ``manipctl.cli.main`` (the console script's
``manipctl.cli:main``); it hides the submodule of the same name as an attribute of this package, so
reach that module with ``from manipctl.cli.main import build_parser`` or ``sys.modules``.
"""

from __future__ import annotations

from manipctl.cli.main import main

__all__ = ["main"]
