"""Figures of certificates: envelopes (certify --envelope) and eta against the simulated errors.

matplotlib with the Agg backend, imported lazily; nothing is ever shown.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["envelope_figure", "envelope_rows_figure", "eta_ratio_figure"]

DPI = 110


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def envelope_figure(envelope: dict, path: str | Path, *, title: str = "") -> Path:
    """Every evaluation of an envelope search: the certified position radius eta per joint (log axis,
    dots where the certificate holds, crosses where it does not) against the searched parameter."""
    plt = _plt()
    rows = sorted(envelope["rows"], key=lambda r: r["value"])
    kind = envelope["kind"]
    xlabel = "upper end of the payload range [kg]" if kind == "payload" else "uniform gear scale [-]"
    fig, ax = plt.subplots(figsize=(8, 4.2), layout="constrained")
    n = max((len(r["eta"]) for r in rows if r["eta"] is not None), default=0)
    for j in range(n):
        xs_ok = [r["value"] for r in rows if r["holds"] and r["eta"] is not None]
        ys_ok = [r["eta"][j] * 1e3 for r in rows if r["holds"] and r["eta"] is not None]
        line, = ax.plot(xs_ok, ys_ok, "o-", label=f"joint {j + 1}: eta where it holds")
        xs_no = [r["value"] for r in rows if not r["holds"] and r["eta"] is not None
                 and np.isfinite(r["eta"][j])]
        ys_no = [r["eta"][j] * 1e3 for r in rows if not r["holds"] and r["eta"] is not None
                 and np.isfinite(r["eta"][j])]
        if xs_no:
            ax.plot(xs_no, ys_no, "x", color=line.get_color(), label=f"joint {j + 1}: does not hold")
    for r in rows:
        if r["eta"] is None or not any(np.isfinite(r["eta"])):
            ax.axvline(r["value"], color="0.7", ls=":", lw=1)
    if kind == "payload" and envelope.get("hi") is not None:
        ax.axvline(envelope["hi"], color="k", ls="--", lw=1, label=f"certified up to {envelope['hi']:.3g} kg")
    if kind == "gear" and envelope.get("scale") is not None:
        ax.axvline(envelope["scale"], color="k", ls="--", lw=1, label=f"smallest scale {envelope['scale']:.3g}")
    if any(r["eta"] is not None for r in rows):
        ax.set_yscale("log")
        from matplotlib.ticker import FuncFormatter

        ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.set_xlabel(xlabel)
    ax.set_ylabel("certified position radius eta [mrad]")
    ax.set_title(title or f"{kind} envelope", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=2, fontsize=8, frameon=False)
    path = Path(path)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def eta_ratio_figure(rows: list[dict], path: str | Path, *, title: str = "") -> Path:
    """Dot plot of max_t |e_i(t)| / eta_i per design and joint (log axis; a ratio <= 1 is inside the
    certified ball). ``rows``: dicts with ``label`` and ``ratio`` (per joint)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 0.5 + 0.45 * max(len(rows), 2)), layout="constrained")
    markers = "osd^v<>"
    for k, r in enumerate(rows):
        for j, v in enumerate(r["ratio"]):
            if v is not None and np.isfinite(v) and v > 0:
                ax.plot([v], [k], markers[j % len(markers)], color=f"C{j}",
                        label=f"joint {j + 1}" if k == 0 else None)
    ax.axvline(1.0, color="k", ls="--", lw=1, label="eta (certified ball)")
    ax.axvline(0.1, color="0.5", ls=":", lw=1, label="eta / 10 (target: errors above it)")
    ax.set_yticks(range(len(rows)), [r["label"] for r in rows], fontsize=8)
    ax.set_xscale("log")
    from matplotlib.ticker import FuncFormatter

    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.set_xlabel("largest simulated |e_i| / eta_i")
    ax.set_title(title or "simulated error against the certified radius", fontsize=10)
    ax.grid(True, which="both", axis="x", alpha=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.25), ncol=3, fontsize=8, frameon=False)
    path = Path(path)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def envelope_rows_figure(records, plt, title: str):
    """A study's certified payload envelopes (records whose certificate carries ``envelope_*``): one row per
    law and arm, the certified range [lo, h] as a bar and every evaluation of the bisection as a dot (the
    certificate holds on [lo, value]) or a cross (it does not). Returns the figure (the caller saves it)."""
    rows, seen = [], set()
    for r in records:
        cert = r.certificate or {}
        if "envelope_searched" not in cert:
            continue
        key = (r.robot_name, r.planned.case_label)
        if key in seen:
            continue
        seen.add(key)
        rows.append((f"{r.robot_name}: {r.planned.case_label}", cert))
    fig, ax = plt.subplots(figsize=(8.6, 1.8 + 0.5 * max(len(rows), 2)), layout="constrained")
    top = 0.0
    for k, (label, cert) in enumerate(rows):
        lo, hi = cert["envelope_searched"]
        top = max(top, hi)
        ax.plot([lo, hi], [k, k], color="0.85", lw=6, solid_capstyle="butt",
                label="searched range" if k == 0 else None)
        if cert.get("envelope_hi") is not None:
            ax.plot([cert["envelope_lo"], cert["envelope_hi"]], [k, k], color="C2", lw=6, solid_capstyle="butt",
                    label="certified range [lo, h]" if k == 0 else None)
            ax.annotate(f"h = {cert['envelope_hi']:.3g} kg", (cert["envelope_hi"], k), xytext=(6, 6),
                        textcoords="offset points", fontsize=7)
        else:
            ax.annotate("not certified even at the lower end", (lo, k), xytext=(6, 6), textcoords="offset points",
                        fontsize=7, color="0.35")
        ok = [e["value"] for e in cert.get("envelope_rows") or [] if e["holds"]]
        no = [e["value"] for e in cert.get("envelope_rows") or [] if not e["holds"]]
        ax.plot(ok, [k] * len(ok), "o", color="C2", mec="k", ms=6, label="holds on [lo, value]" if k == 0 else None)
        ax.plot(no, [k] * len(no), "x", color="C3", ms=7, mew=2, label="does not hold" if k == 0 else None)
    ax.set_yticks(range(len(rows)), [lab for lab, _ in rows], fontsize=7)
    ax.set_ylim(-0.7, max(len(rows), 1) - 0.3)
    ax.set_xlim(-0.02 * max(top, 1.0), 1.12 * max(top, 1.0))
    ax.set_xlabel("upper end h of the design and certificate payload range [0, h] [kg]")
    ax.grid(True, axis="x", alpha=0.3)
    if rows:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.22), ncol=4, fontsize=7, frameon=False)
    fig.suptitle(title, x=0.01, ha="left")
    return fig
