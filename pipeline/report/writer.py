"""HTML and PDF writers of the validation report, byte-reproducible.

:func:`write_report` takes a plain ``ctx`` dict (built by
:func:`pipeline.stages.report.context`) and writes

- ``report.html``: one self-contained file; figures are embedded as base64
  PNG, styles inline, no script and no external link;
- ``report.pdf``: several pages through matplotlib's ``PdfPages`` (summary,
  figures, comparison tables, assumptions, provenance) with fixed metadata.

Determinism: a fixed matplotlib style (:func:`figures.report_style`), PNG
metadata without the software version, PDF ``CreationDate`` from
``SOURCE_DATE_EPOCH`` when set and omitted otherwise, no timestamps or paths.
Both files are written atomically (temporary file + rename).

``ctx`` keys: ``run`` (name, description, synthetic), ``provenance``
(package_version, inputs [{file, sha256, bytes}], config_text, stages),
``entry_state`` (source, measured, published), ``comparison`` (the content of
comparison.json), ``sim`` (DataFrame), ``mc`` (band dict or None),
``track_underwater`` (DataFrame or None), ``onshore_cg`` (dict x_m, y_m or
None), ``accel`` (DataFrame or None), ``ref_peak`` (value_g, time_s or None),
``frames`` (camera -> RGB uint8 array), ``assumptions`` (list of str).
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import io
import math
import os
from importlib import resources
from string import Template

from pipeline.ioutil import atomic_path, write_text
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
    "Not modelled: free-surface deformation, splash, the cavity and its closure, slamming, "
    "structural flexibility (the paper lists the same limits). Most of the remaining slope "
    "error is expected in the first milliseconds after entry.",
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


def _esc(s) -> str:
    return html.escape(str(s), quote=True)


# ---------------------------------------------------------------- figures

def build_figures(ctx: dict) -> dict:
    """Draw the report's figures; returns name -> Figure (caller closes them)."""
    comp = ctx["comparison"]
    traj = comp.get("trajectory") or {}
    figs = {
        "trajectory": F.trajectory_figure(ctx["sim"], traj, ctx.get("mc"), ctx.get("onshore_cg"),
                                          ctx.get("sim_published")),
        "slope": F.slope_figure(ctx["sim"], traj, ctx.get("mc"), ctx.get("track_underwater"),
                                ctx.get("sim_published")),
        "loads": F.loads_figure(ctx["sim"], ctx.get("mc"), ctx.get("accel"), ctx.get("ref_peak")),
    }
    if ctx.get("frames"):
        figs["frames"] = F.frame_figure(ctx["frames"])
    return figs


def _png_b64(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    return base64.b64encode(buf.getvalue()).decode("ascii")


CAPTIONS = {
    "trajectory": "CG trajectory in the simulation's frame (x along the travel, y up, origin at "
                  "the CG at entry; the dashed line is the free surface). Measured series are "
                  "displacements from their first sample, placed on the simulated position at that "
                  "time. Thin lines: Monte Carlo paths over the entry-state uncertainty.",
    "slope": "Slope angle below the direction of travel against time from water entry, with the "
             "95 % band of the Monte Carlo over the entry-state uncertainty.",
    "loads": "Specific force at the accelerometer station in body axes, simulated (with its band) "
             "and measured (CFC filtered); the triangle marks the reference peak.",
    "frames": "One sampled frame from each camera with the detected head, tail, CG and axis drawn.",
}


# ---------------------------------------------------------------- HTML

def _table(header, rows, left_cols=1) -> str:
    out = ["<table>", "<tr>" + "".join(
        f'<th class="l">{_esc(h)}</th>' if i < left_cols else f"<th>{_esc(h)}</th>"
        for i, h in enumerate(header)) + "</tr>"]
    for r in rows:
        cells = []
        for i, c in enumerate(r):
            cls = ' class="l"' if i < left_cols else ""
            if isinstance(c, tuple):  # (text, css class)
                cells.append(f'<td class="{c[1]}">{_esc(c[0])}</td>')
            else:
                cells.append(f"<td{cls}>{_esc(c)}</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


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


def render_html(ctx: dict, figs: dict) -> str:
    run = ctx["run"]
    comp = ctx["comparison"]
    tpl = Template(resources.files("pipeline.report").joinpath("template.html")
                   .read_text(encoding="utf-8"))

    def fig_html(name):
        if name not in figs:
            return "<p>No camera frame is available for this run (no video stage).</p>"
        cap = CAPTIONS[name]
        if name == "loads" and ctx.get("accel_note"):
            cap += " " + ctx["accel_note"]
        return (f'<figure><img alt="{name}" src="data:image/png;base64,{_png_b64(figs[name])}">'
                f"<figcaption>{_esc(cap)}</figcaption></figure>")

    synthetic = ""
    if run.get("synthetic"):
        synthetic = ('<p class="note"><b>Synthetic data.</b> The footage and the accelerometer log '
                     "of this run are a rendering, not a recording (see the run's description "
                     "above for what was rendered). The comparison checks the pipeline and the "
                     "model against that rendering.</p>")
    vtext, vclass = verdict_text(comp)
    es = ctx["entry_state"]
    ch, crow = comparison_rows(comp)
    tables = [_table(ch, crow)]
    prow = peak_rows(comp)
    if prow:
        tables.append(_table(["peak", "value [g]", "time [s]", "S - D [g]", "(S - D)/|D|",
                              "t_S - t_D [s]"], prow))
    checks = check_rows(comp)
    not_eval = (comp.get("verdict") or {}).get("not_evaluated") or []
    checks_html = _table(["check", "tolerance key", "value", "tolerance", "result"], checks)
    if not_eval:
        checks_html += f"<p>Not evaluated (no data for them): {_esc(', '.join(not_eval))}.</p>"
    mc = comp.get("mc") or {}
    vv_text = (f"<p>Comparison error E = S - D per quantity; validation uncertainty "
               f"u_val = sqrt(u_num² + u_input² + u_D²). u_input from a Monte Carlo of "
               f"{_esc(mc.get('n', 0))} simulations over the entry-state covariance "
               f"(seed {_esc(mc.get('seed', '-'))}); u_num from a run at twice the time step "
               f"(Richardson, RK4); u_D from the data's scatter about a cubic fit in time. "
               f"Last column: |E| &lt;= 2 u_val (model error within the validation noise)."
               + (f" {_esc(mc['n_overturned'])} of the {_esc(mc['n'])} Monte Carlo cases "
                  f"overturned." if "n_overturned" in mc else "")
               + "</p>")
    prov = ctx["provenance"]
    prov_rows = [[i["file"], i["sha256"], str(i["bytes"])] for i in prov["inputs"]]
    prov_html = (f"<p>waterentry {_esc(prov['package_version'])}; code version "
                 f"{_esc(prov.get('code_version', '-'))}.</p>"
                 + _table(["input file", "SHA-256", "bytes"], prov_rows)
                 + "<p>Run configuration (run.toml):</p><pre>" + _esc(prov["config_text"]) + "</pre>")
    assumptions = "<ul>" + "".join(f"<li>{_esc(a)}</li>" for a in ctx["assumptions"]) + "</ul>"
    trows = truth_rows(comp)
    truth_html = ""
    if trows:
        truth_html = ("<h3>Pipeline check against the synthetic truth</h3><p>The run is "
                      "synthetic: its exact truth tells how well the tracking, the regression and "
                      "the filter recovered it.</p>"
                      + _table(["quantity", "measured", "truth", "difference", "note"], trows))
    return tpl.substitute(
        truth_section=truth_html,
        run_name=_esc(run["name"]), run_description=_esc(run.get("description", "")),
        synthetic_note=synthetic, verdict_class=vclass, verdict_text=_esc(vtext),
        entry_source=_esc(es.get("note", "")),
        entry_table=_table(["quantity", "measured ± std", "published", "z = (m - p)/std"],
                           entry_rows(ctx)),
        fig_trajectory=fig_html("trajectory"), fig_slope=fig_html("slope"),
        fig_loads=fig_html("loads"), fig_frames=fig_html("frames"),
        comparison_tables="\n".join(tables), checks_table=checks_html,
        vv20_text=vv_text,
        vv20_table=_table(["quantity", "E", "u_num", "u_input", "u_D", "u_val", "|E| <= 2 u_val"],
                          vv20_rows(comp)),
        assumptions=assumptions, provenance=prov_html)


# ---------------------------------------------------------------- PDF

def pdf_metadata(run_name: str, version: str) -> dict:
    """Fixed PDF metadata; CreationDate from SOURCE_DATE_EPOCH when set, else omitted."""
    md = {"Title": f"Water-entry validation report: {run_name}", "Author": "waterentry",
          "Subject": "validation of the water-entry model against an experiment run",
          "Creator": f"waterentry {version}", "Producer": f"waterentry {version}",
          "CreationDate": None, "ModDate": None}
    sde = os.environ.get("SOURCE_DATE_EPOCH")
    if sde and sde.strip().isdigit():
        md["CreationDate"] = _dt.datetime.fromtimestamp(int(sde), tz=_dt.timezone.utc)
    return md


def _lines_table(header, rows, widths=None) -> list[str]:
    cols = list(zip(header, *rows)) if rows else [(h,) for h in header]
    w = widths or [max(len(str(c)) for c in col) for col in cols]
    out = ["  ".join(str(h).ljust(w[i]) for i, h in enumerate(header)),
           "  ".join("-" * w[i] for i in range(len(header)))]
    for r in rows:
        out.append("  ".join((r[i][0] if isinstance(r[i], tuple) else str(r[i])).ljust(w[i])
                             for i in range(len(header))))
    return out


def write_pdf(path, ctx: dict, figs: dict) -> None:
    from matplotlib.backends.backend_pdf import PdfPages
    import matplotlib.pyplot as plt

    run = ctx["run"]
    comp = ctx["comparison"]
    vtext, _ = verdict_text(comp)
    summary = [f"Run: {run['name']}", run.get("description", ""), ""]
    if run.get("synthetic"):
        summary += ["SYNTHETIC DATA: the footage and the accelerometer log are a rendering,",
                    "not a recording.", ""]
    summary += [f"Verdict: {vtext}", "", ctx["entry_state"].get("note", ""), ""]
    if ctx.get("accel_note"):
        summary += [ctx["accel_note"], ""]
    summary += _lines_table(["quantity", "measured ± std", "published", "z"], entry_rows(ctx))
    trows = truth_rows(comp)
    if trows:
        summary += ["", "Pipeline check against the synthetic truth:"]
        summary += _lines_table(["quantity", "measured", "truth", "diff", "note"], trows)
    ch, crow = comparison_rows(comp)
    tables = _lines_table(ch, crow) + [""]
    prow = peak_rows(comp)
    if prow:
        tables += _lines_table(["peak", "value g", "time s", "S-D g", "rel", "dt s"], prow) + [""]
    tables += _lines_table(["check", "key", "value", "tol", "result"], check_rows(comp)) + [""]
    tables += ["V&V 20: E, u_num, u_input (Monte Carlo), u_D, u_val, |E| <= 2 u_val"]
    tables += _lines_table(["quantity", "E", "u_num", "u_in", "u_D", "u_val", "within"],
                           vv20_rows(comp))
    prov = ctx["provenance"]
    prov_lines = [f"waterentry {prov['package_version']}, code {prov.get('code_version', '-')}", ""]
    for i in prov["inputs"]:
        prov_lines += [i["file"], f"  sha256 {i['sha256']}  ({i['bytes']} bytes)"]
    prov_lines += ["", "run.toml:"] + prov["config_text"].splitlines()
    with atomic_path(path) as tmp:
        with PdfPages(tmp, metadata=pdf_metadata(run["name"], prov["package_version"])) as pdf:
            pages = [F.text_page("Water-entry validation report", summary, mono=True)]
            pages += [figs[k] for k in ("trajectory", "slope", "loads", "frames") if k in figs]
            pages += [F.text_page("Comparison, verdict and V&V 20 uncertainty", tables, mono=True),
                      F.text_page("Model assumptions and corrections to the paper",
                                  _wrap(ctx["assumptions"])),
                      F.text_page("Provenance", prov_lines, mono=True)]
            for fig in pages:
                pdf.savefig(fig)
            for fig in pages:
                if fig not in figs.values():
                    plt.close(fig)


def _wrap(items, width=100) -> list[str]:
    import textwrap
    out = []
    for it in items:
        w = textwrap.wrap(it, width)
        out += ["- " + w[0]] + ["  " + s for s in w[1:]] if w else []
    return out


def _readable(path) -> None:
    """Temporary files are created private (0600); a report is meant to be shared."""
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(path, 0o666 & ~mask)


def write_report(ctx: dict, html_path, pdf_path) -> None:
    """Write report.html and report.pdf atomically (figures drawn once)."""
    import matplotlib.pyplot as plt

    with F.report_style():
        figs = build_figures(ctx)
        try:
            text = render_html(ctx, figs)
            write_pdf(pdf_path, ctx, figs)
            write_text(html_path, text)
        finally:
            for f in figs.values():
                plt.close(f)
    _readable(pdf_path)
    _readable(html_path)
