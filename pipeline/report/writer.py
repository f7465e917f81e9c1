"""The validation report: one HTML page and the PDF typeset from it, byte-reproducible.

:func:`write_report` takes a plain ``ctx`` dict (built by
:func:`pipeline.stages.report.context`) and writes

- ``report.html``: one self-contained page from the Jinja2 template
  ``templates/run_report.html`` (autoescaped): line figures as SVG, camera
  frames as PNG, all embedded, no script and no external link;
- ``report.pdf``: the same page typeset by WeasyPrint with the print
  stylesheet of ``templates/base.html`` (:mod:`pipeline.report.document`):
  the same sections, tables, figures and verdict in the same order.

Determinism: a fixed matplotlib style (:func:`figures.report_style`), SVG and
PNG without dates or software stamps, no timestamps or paths in the page, a
PDF creation date only from ``SOURCE_DATE_EPOCH``. Both files are written
atomically (temporary file + rename).

``ctx`` keys: ``run`` (name, description, synthetic), ``provenance``
(package_version, inputs [{file, sha256, bytes}], config_text, stages),
``entry_state`` (note, measured, published), ``comparison`` (the content of
comparison.json), ``sim`` (DataFrame), ``mc`` (band dict or None),
``track_underwater`` (DataFrame or None), ``onshore_cg`` (dict x_m, y_m or
None), ``onshore_samples`` and ``regression`` (the on-shore samples and the
fitted state, or None), ``accel`` (DataFrame or None), ``accel_cfc``,
``ref_peak`` (value_g, time_s or None), ``frames`` (camera -> RGB uint8
array), ``calibrations`` (rows or empty), ``model`` (the [simulation] settings
the run was simulated with: wetted, entry_model, base_term), ``assumptions``
(list of str).
"""

from __future__ import annotations

import math
import os

from pipeline.ioutil import write_text
from pipeline.report import document as D
from pipeline.report import figures as F

# The model's assumptions and the corrections to the paper, as the report states them.
ASSUMPTIONS = [
    "Planar motion of a rigid, axisymmetric slender body in the vertical plane of the "
    "trajectory; body axes at the CG, x toward the nose. Slope angle below the horizontal "
    "direction of travel, nose down positive; angle of attack = slope - path angle; pitch "
    "rate positive when it increases the slope (docs/model.md).",
    "Measured mass, CG station and pitch inertia of the run are used as given; the uniform-body "
    "values of the paper's Eqs. 2, 3 and 20 are not (Eq. 20 needs the body density, not the "
    "water's).",
    "Added masses lambda22, lambda26, lambda66 by strips over the wetted part (sectional value "
    "pi rho R^2), taken about the CG (Eq. 13 corrected); their rates from the sectional value at "
    "the waterline station times the immersion rate (Eq. 14 corrected); the added-mass "
    "accelerations sit in the mass matrix, solved at every step.",
    "Buoyancy is rho g times the wetted volume, acting at its centroid; its moment is r x F "
    "(the paper's Eq. 6/19 sign pitches the nose the wrong way), and gravity and buoyancy are "
    "projected on body axes for the slope convention.",
    "Viscous loads: slender-body crossflow (Allen-Perkins) integrated by strips with the local "
    "normal velocity, plus an axial drag, scaled by the wetted part; they hold viscous parts "
    "only, so the potential (Munk) lift and moment of the added-mass terms are not counted "
    "twice.",
    "Wetted length: where the body axis crosses the undisturbed flat free surface (geometric), "
    "or the paper's dx_a = u dt when [simulation] wetted = \"axial\".",
    "Entry model: [simulation] entry_model = \"geometric\" (default) wets the nose where its "
    "axis crosses the undisturbed surface; \"wagner\" wets it up to 4/pi times faster (Wagner's "
    "pile-up of a cone), the gain falling to 1 at the shoulder. [simulation] base_term = true "
    "keeps the slender-body base term of the truncated stern after full immersion "
    "(docs/model.md).",
    "Not modelled: free-surface deformation, splash and slamming (but for the pile-up of the "
    "Wagner entry model), the cavity and its closure, structural flexibility (the paper lists "
    "the same limits). Most of the remaining slope error is built before the first Table 1 "
    "sample (0.02 s).",
    "Integration: classic RK4 at the run's fixed step; the numerical uncertainty is estimated "
    "from a second run at twice the step.",
    "Loads are the specific force at the accelerometer station in body axes, in g "
    "(9.80665 m/s^2); with no [accelerometer] section the station is the CG.",
    "Other corrections to the paper (Eq. 1 ogive radius, dimensional coefficients of Eq. 15, "
    "the wetted area of Eq. 17, the sign conventions of the two result sections) are listed in "
    "docs/model.md.",
]

ENTRY_ROWS = (("vx_ms", "horizontal velocity", "m/s"), ("vy_ms", "vertical velocity (down)", "m/s"),
              ("omega_degs", "pitch rate", "deg/s"), ("theta_deg", "slope angle", "deg"),
              ("alpha_deg", "angle of attack", "deg"), ("t_in_s", "entry time (camera clock)", "s"))
METRIC_ROWS = (("slope_rms_deg", "slope RMS error", "deg"), ("slope_max_deg", "slope max error", "deg"),
               ("slope_change_rms_deg", "slope-change RMS error", "deg"),
               ("cg_rms_mm", "CG displacement RMS error", "mm"),
               ("cg_max_mm", "CG displacement max error", "mm"), ("n", "samples", ""),
               ("t_first_s", "first sample (origin)", "s"))


def fmt(v, nd: int = 3) -> str:
    """Fixed formatting of a number for the report ('-' for None/NaN)."""
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    v = float(v)
    if not math.isfinite(v):
        return "-"
    return f"{v:.{nd}f}"


# ---------------------------------------------------------------- figures

CAPTIONS = {
    "regression": "The on-shore camera's samples of the CG and the slope with the fitted "
                  "ballistic flight (Eqs. 23-25: constant velocity and gravity for the CG, a "
                  "constant pitch rate for the slope), and the residuals below. Read the "
                  "residuals: a pattern (a curve rather than scatter) says the flight was not "
                  "ballistic over the window; the dashed line is the fitted entry.",
    "trajectory": "CG trajectory in the simulation's frame (x along the travel, y up, origin at "
                  "the CG at entry; the dashed line is the free surface). Measured series are "
                  "displacements from their first sample, placed on the simulated position at that "
                  "time. Thin lines: Monte Carlo paths over the entry-state uncertainty.",
    "histories": "Slope angle, CG x and CG y against time, as the paper's Figs. 13-15: the "
                 "simulation from the measured entry state with its 95 % Monte Carlo band, the "
                 "reference table and the under-water camera track. Read where the data leave "
                 "the band, and whether they do so from the start or later.",
    "slope": "Slope angle below the direction of travel against time from water entry, with the "
             "95 % band of the Monte Carlo over the entry-state uncertainty.",
    "slope_error": "Measured minus simulated slope against time. A level offset that is "
                   "already there at the first sample was built in the first milliseconds of "
                   "the entry (the impact the model leaves out); a drift after that is the "
                   "later dynamics. The shaded half-width of the band is what the entry-state "
                   "uncertainty alone explains.",
    "loads": "Specific force at the accelerometer station in body axes, simulated (with its band) "
             "and measured (CFC filtered); the triangle marks the reference peak.",
    "accel_raw": "The accelerometer's raw samples and the same after the CFC filter named in "
                 "the legend: the filter removes the structural ringing and the noise; compare "
                 "the filtered peak with the raw envelope to see that it does not clip the load.",
    "frames": "One sampled frame from each camera with the detected head, tail and CG drawn.",
}


def build_figures(ctx: dict) -> dict:
    """Draw the report's figures; returns name -> Figure in the page's order."""
    comp = ctx["comparison"]
    traj = comp.get("trajectory") or {}
    figs = {}
    if ctx.get("regression") is not None and ctx.get("onshore_samples") is not None:
        figs["regression"] = F.regression_figure(ctx["onshore_samples"], ctx["regression"])
    figs["trajectory"] = F.trajectory_figure(ctx["sim"], traj, ctx.get("mc"),
                                             ctx.get("onshore_cg"), ctx.get("sim_published"))
    figs["histories"] = F.history_panels_figure(ctx["sim"], traj, ctx.get("mc"))
    figs["slope"] = F.slope_figure(ctx["sim"], traj, ctx.get("mc"), ctx.get("track_underwater"),
                                   ctx.get("sim_published"))
    if traj:
        figs["slope_error"] = F.slope_error_figure(traj, ctx.get("mc"))
    figs["loads"] = F.loads_figure(ctx["sim"], ctx.get("mc"), ctx.get("accel"),
                                   ctx.get("ref_peak"))
    if ctx.get("accel") is not None and "axial_raw_g" in ctx["accel"]:
        figs["accel_raw"] = F.accel_raw_figure(ctx["accel"], ctx.get("accel_cfc"))
    if ctx.get("frames"):
        figs["frames"] = F.frame_figure(ctx["frames"])
    return figs


def figure_entries(ctx: dict, figs: dict) -> dict:
    """name -> {number, alt, caption, src} for the template, numbered in page order."""
    out = {}
    for n, (name, fig) in enumerate(figs.items(), start=1):
        cap = CAPTIONS[name]
        if name == "loads" and ctx.get("accel_note"):
            cap += " " + ctx["accel_note"]
        src = D.png_uri(fig) if name == "frames" else D.svg_uri(fig)
        out[name] = D.figure_entry(n, name, cap, src)
    return out


# ---------------------------------------------------------------- HTML

def entry_rows(ctx: dict) -> list[list[str]]:
    es = ctx["entry_state"]
    meas = es.get("measured") or {}
    pub = es.get("published") or {}
    cmp_ = ((ctx["comparison"].get("entry_state") or {}).get("keys")) or {}
    rows = []
    for key, label, unit in ENTRY_ROWS:
        if key not in meas and key not in pub:
            continue
        m = meas.get(key)
        s = meas.get(f"{key}_std")
        z = (cmp_.get(key) or {}).get("z")
        rows.append([f"{label} [{unit}]",
                     "-" if m is None else f"{fmt(m, 4)} ± {fmt(s, 4)}",
                     fmt(pub.get(key), 4), fmt(z, 2)])
    return rows


def comparison_rows(comp: dict) -> tuple[list[str], list[list[str]]]:
    """Trajectory metrics per data source; then, for information, the same from a
    simulation started at the published entry state."""
    traj = dict(comp.get("trajectory") or {})
    header = ["metric"] + [F.SOURCE_LABEL.get(s, s) for s in traj]
    pub = comp.get("from_published_entry_state") or {}
    for s in list(traj):
        if s in pub:
            traj[f"{s}:published"] = pub[s]
            header.append(f"{F.SOURCE_LABEL.get(s, s)} (from the published entry state)")
    rows = []
    for key, label, unit in METRIC_ROWS:
        rows.append([f"{label}" + (f" [{unit}]" if unit else "")]
                    + [fmt(traj[s].get(key), 4 if key == "t_first_s" else 2) for s in traj])
    return header, rows


def peak_rows(comp: dict) -> list[list[str]]:
    rows = []
    sp = comp.get("simulated_peaks") or {}
    for chan in ("radial", "axial"):
        if chan in sp:
            rows.append([f"{chan}: simulation", fmt(sp[chan]["value_g"], 2),
                         fmt(sp[chan]["time_s"], 4), "-", "-", "-"])
    for src, res in (comp.get("peaks") or {}).items():
        for chan, p in res.items():
            rows.append([f"{chan}: {src}", fmt(p["data_g"], 2), fmt(p["data_time_s"], 4),
                         fmt(p["error_g"], 2), fmt(p["rel_error"], 3), fmt(p["time_error_s"], 4)])
    return rows


def check_rows(comp: dict) -> list[list]:
    rows = []
    for c in (comp.get("verdict") or {}).get("checks", []):
        rows.append([c["name"], c["tolerance_key"], fmt(c["value"], 3), fmt(c["tolerance"], 3),
                     ("pass", "pass") if c["passed"] else ("FAIL", "fail")])
    return rows


def vv20_rows(comp: dict) -> list[list[str]]:
    rows = []
    for name, r in (comp.get("vv20") or {}).items():
        if "E_rms" in r:
            rows.append([name + " (RMS over samples)", fmt(r["E_rms"], 3),
                         fmt(_rms(r["u_num"]), 4), fmt(_rms(r["u_input"]), 3), fmt(_rms(r["u_D"]), 3),
                         fmt(r["u_val_rms"], 3), f"{100 * r['fraction_within']:.0f} % of samples"])
        else:
            rows.append([name, fmt(r["E"], 3), fmt(r["u_num"], 4), fmt(r["u_input"], 3),
                         fmt(r["u_D"], 3), fmt(r["u_val"], 3), "yes" if r["within"] else "no"])
    return rows


def _rms(a) -> float:
    a = [float(x) for x in a]
    return math.sqrt(sum(x * x for x in a) / len(a)) if a else float("nan")


def truth_rows(comp: dict) -> list[list[str]]:
    """Pipeline measurements against a synthetic run's exact truth (empty for real runs)."""
    t = comp.get("truth") or {}
    rows = []
    for k, r in ((t.get("entry_state") or {}).get("keys") or {}).items():
        rows.append([f"entry state {k}", fmt(r["measured"], 4), fmt(r["published"], 4),
                     fmt(r["difference"], 4), f"z = {fmt(r['z'], 2)}"])
    for cam in ("onshore", "underwater"):
        r = t.get(f"track_{cam}")
        if r:
            rows.append([f"{cam} track: head / tail RMS [px]",
                         f"{fmt(r.get('head_rms_px'), 2)} / {fmt(r.get('tail_rms_px'), 2)}", "0", "-",
                         f"{r['frames_full_view']} frames in full view"])
            rows.append([f"{cam} track: slope RMS [deg]", fmt(r.get("slope_rms_deg"), 3), "0",
                         "-", f"ok on {100 * r['ok_fraction_full_view']:.0f} % of them"])
            if r.get("partial_rows"):
                rows.append([f"{cam} track, partly visible: CG / slope RMS [mm / deg]",
                             f"{fmt(r['partial_cg_rms_mm'], 1)} / "
                             f"{fmt(r['partial_slope_rms_deg'], 3)}", "0", "-",
                             f"{r['partial_rows']} rows, CG from one end + length"])
    for chan, p in ((t.get("accel") or {}).items()):
        rows.append([f"accelerometer {chan} peak [g]", fmt(p["sim_g"], 2), fmt(p["data_g"], 2),
                     fmt(p["error_g"], 2), f"time error {fmt(p['time_error_s'], 4)} s"])
    return rows


def verdict_text(comp: dict) -> tuple[str, str]:
    v = comp.get("verdict") or {}
    checks = v.get("checks", [])
    if not checks:
        return "no tolerance could be evaluated", "fail"
    n_fail = sum(1 for c in checks if not c["passed"])
    if n_fail == 0:
        return f"PASS: all {len(checks)} tolerance checks within the run's [tolerances]", "pass"
    return f"FAIL: {n_fail} of {len(checks)} tolerance checks outside the run's [tolerances]", "fail"


def model_used(model: dict, coefficients: dict | None = None) -> str:
    """The assumption line naming the model a run used: ``model`` the [simulation]
    settings its simulations ran with (wetted, entry_model, base_term) and
    ``coefficients`` the named coefficients of its [model] coefficients
    (provenance's model_coefficients: file, values)."""
    line = (f"Model used for this run: {model['wetted']} wetted length, "
            f"{model['entry_model']} entry model, base term "
            f"{'on' if model['base_term'] else 'off'}.")
    if coefficients:
        vals = coefficients.get("values") or {}
        used = ", ".join(f"{k} = {v:.4g}" for k, v in vals.items()) or "none identifiable"
        line += (f" Named coefficients fitted on runs ({coefficients.get('file', '')}, "
                 f"[model] coefficients): {used}; the others at their defaults.")
    return line


def render_html(ctx: dict, figs: dict) -> str:
    """The report page (``templates/run_report.html``)."""
    run = ctx["run"]
    comp = ctx["comparison"]
    vtext, vclass = verdict_text(comp)
    header, rows = comparison_rows(comp)
    prov = ctx["provenance"]
    return D.render(
        "run_report.html", title="Water-entry validation report",
        short_title=f"Water-entry validation report: {run['name']}",
        page_label=run["name"], run=run, verdict_text=vtext, verdict_class=vclass,
        entry_note=ctx["entry_state"].get("note", ""), entry_rows=entry_rows(ctx),
        truth_rows=truth_rows(comp), figs=figure_entries(ctx, figs),
        comparison_header=header, comparison_rows=rows, peak_rows=peak_rows(comp),
        check_rows=check_rows(comp),
        not_evaluated=(comp.get("verdict") or {}).get("not_evaluated") or [],
        mc=comp.get("mc") or {}, vv20_rows=vv20_rows(comp),
        assumptions=[model_used(ctx["model"], prov.get("model_coefficients")),
                     *ctx["assumptions"]],
        provenance=prov,
        provenance_rows=[[i["file"], (i["sha256"], "mono"), str(i["bytes"])]
                         for i in prov["inputs"]],
        calibrations=ctx.get("calibrations") or [])


def _readable(path) -> None:
    """Temporary files are created private (0600); a report is meant to be shared."""
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(path, 0o666 & ~mask)


def write_report(ctx: dict, html_path, pdf_path) -> None:
    """Write report.html and report.pdf (typeset from the same page) atomically."""
    import matplotlib.pyplot as plt

    with F.report_style():
        figs = build_figures(ctx)
        try:
            text = render_html(ctx, figs)
        finally:
            for f in figs.values():
                plt.close(f)
    D.write_pdf(text, pdf_path)
    write_text(html_path, text)
    _readable(pdf_path)
    _readable(html_path)
