"""The page and PDF of ``waterentry fit``: estimates, correlations, each run's error."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.ioutil import write_text
from pipeline.report import document as D
from pipeline.report import figures as F

CAPTION = ("Slope RMS error of each run's simulation against its under-water track: with the "
           "model's defaults, with the fitted coefficients, and (leave one run out) predicted "
           "by the fit made without that run. A held-out error far above the fitted one is a "
           "fit that does not carry to new runs.")


def _f(v, nd=3) -> str:
    return "-" if v is None or not np.isfinite(v) else f"{v:.{nd}g}"


def _coef_rows(doc: dict) -> tuple[list, list, list]:
    boot = doc.get("bootstrap")
    header = ["coefficient", "default", "value", "std", "95 % interval"]
    if boot:
        header += ["bootstrap std", "bootstrap 95 %"]
    rows, unknown = [], []
    for name, c in doc["coefficients"].items():
        if not c["identifiable"]:
            unknown.append([name, c["reason"], _f(c["estimate_if_forced"])])
        ci = c["ci95"]
        row = [name, _f(c["default"], 4), _f(c["value"], 4), _f(c["std"]),
               "-" if ci is None else f"[{_f(ci[0], 4)}, {_f(ci[1], 4)}]"]
        if boot:
            b = c.get("bootstrap_ci95") or [None, None]
            row += [_f(c.get("bootstrap_std")), f"[{_f(b[0], 4)}, {_f(b[1], 4)}]"]
        rows.append(row)
    return header, rows, unknown


def _run_rows(doc: dict) -> tuple[list, list]:
    loo = doc["holdout"] == "loo"
    header = ["run", "samples", "slope RMS defaults / fitted", "CG RMS defaults / fitted"]
    if loo:
        header += ["slope RMS held out", "CG RMS held out"]
    rows = []
    for r in doc["runs"]:
        b, a = r["before"], r["after"]
        row = [r["run"], r["n_samples"], f"{_f(b['slope_rms_deg'])} / {_f(a['slope_rms_deg'])}",
               f"{_f(b['cg_rms_mm'])} / {_f(a['cg_rms_mm'])}"]
        if loo and "loo" in r:
            row += [_f(r["loo"]["slope_rms_deg"]), _f(r["loo"]["cg_rms_mm"])]
        rows.append(row)
    return header, rows


def errors_figure(doc: dict):
    import matplotlib.pyplot as plt

    runs = doc["runs"]
    keys = [("before", "defaults"), ("after", "fitted")]
    if doc["holdout"] == "loo" and all("loo" in r for r in runs):
        keys.append(("loo", "held out"))
    fig, ax = plt.subplots(figsize=(7.5, 3.4))
    x = np.arange(len(runs))
    wdt = 0.8 / len(keys)
    for k, (key, label) in enumerate(keys):
        ax.bar(x + (k - (len(keys) - 1) / 2) * wdt, [r[key]["slope_rms_deg"] for r in runs],
               wdt, label=label)
    ax.set_xticks(x, [r["run"] for r in runs], fontsize=7, rotation=15)
    ax.set_ylabel("slope RMS error [deg]")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def write_fit_report(doc: dict, out_dir: Path) -> tuple[Path, Path]:
    """``out_dir/fit.html`` and ``fit.pdf`` (typeset from the same page)."""
    import matplotlib.pyplot as plt

    with F.report_style():
        fig = errors_figure(doc)
        figs = {"errors": D.figure_entry(1, "errors", CAPTION, D.svg_uri(fig))}
        plt.close(fig)
    coef_header, coef_rows, unknown = _coef_rows(doc)
    run_header, run_rows = _run_rows(doc)
    names = doc["params"]
    corr = [[n, *[_f(v, 3) for v in row]] for n, row in zip(names, doc["correlation"])]
    ls = doc["least_squares"]
    html = D.render(
        "fit_report.html", title="Model calibration on runs", page_label=f"{len(doc['runs'])} runs",
        n_runs=len(doc["runs"]), params=names, weights=doc["weights"], cluster=doc["cluster"],
        ls_message=f"least_squares: {ls['message']} ({ls['nfev']} evaluations).",
        reduced_chi2=_f(doc["reduced_chi2"]), dof=doc["dof"],
        n_boot=(doc.get("bootstrap") or {}).get("n"), coef_header=coef_header,
        coef_rows=coef_rows, unidentified=unknown, corr_header=["", *names], corr_rows=corr,
        singular_values=", ".join(_f(v) for v in doc["singular_values"]),
        condition=_f(doc["condition"]), holdout=doc["holdout"], run_header=run_header,
        run_rows=run_rows, figs=figs,
        model=", ".join(f"{k} = {v:g}" for k, v in doc["model"].items()) or "-")
    html_path, pdf_path = out_dir / "fit.html", out_dir / "fit.pdf"
    D.write_pdf(html, pdf_path)
    write_text(html_path, html)
    return html_path, pdf_path
