"""Studies: thesis case studies as data and parameter sweeps (the robustness campaigns are
:mod:`manipctl.campaigns`).

Import the submodules directly (``manipctl.studies.runner``); this package imports nothing, so that
``import manipctl.studies`` stays cheap and free of side effects.

Case studies (docs/reproduce.md)
--------------------------------
``spec``
    The study-file schema: :func:`~manipctl.studies.spec.load_study`, the 17 packaged thesis studies
    (``thesis/*.yaml``, :func:`~manipctl.studies.spec.load_thesis_studies`).
``rules``
    The declarative verdict rules (ratio, bound, spread, monotone, status, certificate, reference,
    inside_eta, proportional).
``runner``
    Plans a study, builds each decomposition / design / run once, decides its claims.
``presets``
    Design-option presets (``literal``, ``documented``) and the structural perturbations S0..S4.

Running the studies and writing their report is :mod:`manipctl.report.reproduce` (it needs the report);
the ``study`` and ``reproduce`` sub-commands are :mod:`manipctl.cli.studies`.
"""
