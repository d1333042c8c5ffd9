"""Reports: plots (matplotlib with the Agg backend, imported lazily, never shown) and HTML / Markdown reports.

Import the submodules directly (``manipctl.report.plots``); this package imports nothing. A campaign's
report is :mod:`manipctl.campaigns.report`.

``plots`` draws the case studies' figures; ``study_report`` writes their metrics, tables, verdicts,
``report.md`` and the self-contained ``report.html``; ``reproduce`` runs studies end to end (the
runner of :mod:`manipctl.studies`) and writes that report: :func:`~manipctl.report.reproduce.reproduce`
(all thesis studies) and :func:`~manipctl.report.reproduce.run_study_file` (one user study).
"""
