"""Studies: thesis case studies as data, parameter sweeps and robustness campaigns (Monte Carlo on Dask).

Import the submodules directly (``manipctl.studies.campaign``); this package imports nothing, so that
``import manipctl.studies`` stays cheap and free of side effects.
"""
