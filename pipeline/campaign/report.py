"""The campaign's page and PDF: a row per run, the model error against the
entry state, every slope history with its simulation."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from pipeline.report import document as D
from pipeline.report import figures as F
from pipeline.report.writer import fmt

COLUMNS = ["run", "speed [m/s]", "θ [°]", "α [°]", "ω [°/s]", "verdict",
           "slope RMS ref / track [°]", "slope-change RMS ref / track [°]",
           "CG RMS ref / track [mm]", "radial peak error (accel)"]
ERROR_KEYS = (("slope_rms_deg", "slope RMS error [deg]"), ("cg_rms_mm", "CG RMS error [mm]"))
ENTRY_KEYS = (("alpha_deg", "entry angle of attack α [deg]"),
              ("omega_degs", "entry pitch rate ω [deg/s]"), ("speed_ms", "entry speed [m/s]"))


def _pair(m: dict, key: str, nd=2) -> str:
    return f"{fmt(m.get(f'reference.{key}'), nd)} / {fmt(m.get(f'track.{key}'), nd)}"


def rows(outcomes: list[dict], out_dir: Path) -> list[dict]:
    out = []
    for o in outcomes:
        if o["error"]:
            continue
        e, m = o["entry"], o["metrics"]
        verdict = (("pass", "pass") if o["passed"]
                   else (f"FAIL ({o['n_failed']} of {o['n_checks']})", "fail"))
        link = os.path.relpath(o["report_html"], out_dir) if o["report_html"] else ""
        out.append({"name": o["run"], "link": Path(link).as_posix(), "cells": [
            fmt(e.get("speed_ms"), 2), fmt(e.get("theta_deg"), 2), fmt(e.get("alpha_deg"), 2),
            fmt(e.get("omega_degs"), 2), verdict, _pair(m, "slope_rms_deg"),
            _pair(m, "slope_change_rms_deg"), _pair(m, "cg_rms_mm", 1),
            fmt(m.get("accel.radial.rel_error"), 3)]})
    return out


def error_figure(outcomes: list[dict]):
    """Slope and CG RMS errors (reference table and track) against α, ω and speed."""
    import matplotlib.pyplot as plt

    ok = [o for o in outcomes if not o["error"]]
    fig, axes = plt.subplots(len(ERROR_KEYS), len(ENTRY_KEYS), figsize=(7.5, 5.0),
                             sharey="row", squeeze=False)
    for i, (mk, mlabel) in enumerate(ERROR_KEYS):
        for j, (ek, elabel) in enumerate(ENTRY_KEYS):
            ax = axes[i, j]
            for src, mark in (("reference", "s"), ("track", "o")):
                pts = [(o["entry"].get(ek), o["metrics"].get(f"{src}.{mk}")) for o in ok]
                pts = [(x, y) for x, y in pts if x is not None and y is not None]
                if pts:
                    x, y = np.array(pts).T
                    ax.plot(x, y, mark, mfc="none", ms=5, label=F.SOURCE_LABEL.get(src, src))
            if i == len(ERROR_KEYS) - 1:
                ax.set_xlabel(elabel, fontsize=7)
            if j == 0:
                ax.set_ylabel(mlabel, fontsize=7)
    axes[0, 0].legend(fontsize=6.5)
    fig.suptitle("Model error against the entry state, one point per run", fontsize=9)
    fig.tight_layout()
    return fig


def histories_figure(outcomes: list[dict]):
    """Every run's simulated slope (line) and measured slopes (markers), one colour a run."""
    import matplotlib.pyplot as plt
    from matplotlib import colormaps

    ok = [o for o in outcomes if not o["error"] and o["history"]]
    fig, ax = plt.subplots(figsize=(7.5, 4.6))
    cmap = colormaps["tab10"]
    for k, o in enumerate(ok):
        c = cmap(k % 10)
        h = o["history"]
        ax.plot(h["t_s"], h["theta_deg"], color=c, lw=1.3, label=o["run"])
        for src, mark in (("reference", "s"), ("track", "o")):
            d = h["data"].get(src)
            if d:
                ax.plot(d["t_s"], d["slope_deg"], mark, mfc="none", color=c, ms=3.5)
    ax.set_xlabel("time from water entry [s]")
    ax.set_ylabel("slope angle below the travel [deg]")
    ax.set_title("Slope: simulations (lines) and measurements (squares: table, circles: track)")
    ax.legend(fontsize=6.5, ncols=2)
    fig.tight_layout()
    return fig


CAPTIONS = {
    "errors": "Slope and CG RMS errors of each run against its entry angle of attack, pitch "
              "rate and speed (squares: against the reference table, circles: against the "
              "under-water track). A trend across the runs is a model error that depends on the "
              "entry state; scatter without a trend is the runs' own noise.",
    "histories": "Every run's simulated slope angle from its measured entry state (lines) with "
                 "the measured slopes in the same colour. Runs whose markers leave their line "
                 "early share the impact error; runs that drift later share the later dynamics.",
}


def campaign_pages(summary: dict, out_dir: Path) -> tuple[str, bytes]:
    """The text of ``campaign.html`` (its links relative to ``out_dir``) and the bytes
    of ``campaign.pdf`` typeset from it; writes nothing under ``out_dir`` (a Dask
    task: the worker that makes them need not see it)."""
    import tempfile

    import matplotlib.pyplot as plt

    outcomes = summary["runs"]
    figs = {}
    with F.report_style():
        if any(not o["error"] for o in outcomes):
            figs = {"errors": error_figure(outcomes), "histories": histories_figure(outcomes)}
        entries = {name: D.figure_entry(n, name, CAPTIONS[name], D.svg_uri(fig))
                   for n, (name, fig) in enumerate(figs.items(), start=1)}
        for fig in figs.values():
            plt.close(fig)
    ok = [o for o in outcomes if not o["error"]]
    html = D.render("campaign_report.html", title="Water-entry test campaign",
                    page_label=f"{summary['n_runs']} runs", n_runs=summary["n_runs"],
                    n_ok=len(ok), n_pass=sum(1 for o in ok if o["passed"]),
                    n_failed=summary["n_failed"], cluster=summary["cluster"],
                    failures=[[o["run"], o["error"]] for o in outcomes if o["error"]],
                    header=COLUMNS, rows=rows(outcomes, out_dir), figs=entries)
    with tempfile.TemporaryDirectory() as tmp:
        pdf = Path(tmp) / "campaign.pdf"
        D.write_pdf(html, pdf)
        return html, pdf.read_bytes()
