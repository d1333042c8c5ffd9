"""Reports: plots (matplotlib with the Agg backend, imported lazily, never shown) and HTML / Markdown reports.

Import the submodules directly (``manipctl.report.campaign_report``); this package imports nothing.
"""
