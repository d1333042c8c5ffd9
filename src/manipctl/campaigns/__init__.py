"""Robustness campaigns: Monte Carlo over scenario distributions on a Dask cluster, resumable and bit-identical.

Import the submodules directly (``manipctl.campaigns.engine``); this package imports nothing.

``spec``
    The campaign file (format, validation, the scenario draws).
``engine``
    Runs a campaign: designs once, chunks of scenarios on Dask workers (or here), the table.
``store``
    The campaign folder's chunk files (atomic, verified, recomputed when corrupt).
``report``
    The campaign report (statistics, figures) from a finished folder.
``worker``
    What the local cluster's worker processes load at start (a Dask preload): they exit without finalising.

The ``campaign`` and ``campaign-report`` sub-commands are :mod:`manipctl.cli.campaigns`; docs/campaigns.md
describes the files and the guarantees.
"""
