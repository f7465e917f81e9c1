"""Figures, an HTML page and a PDF for the parametric studies (sweep, optimize).

The figures follow the paper's Figs. 16-27: the CG trajectory (horizontal
travel against depth), and the slope angle, angle of attack and pitch rate
against time, one curve per case. The HTML page is one self-contained file
from the same Jinja2 base layout as the run report (figures embedded as SVG,
tables inline); the PDF is typeset from that page by WeasyPrint
(:mod:`pipeline.report.document`). The figures are also written as PNG
files. Both are byte-for-byte deterministic for the same inputs and library
versions: no timestamps, no software stamps, no absolute paths.

Every case handed to these functions is a mapping with the keys
``label`` (str) and ``t_s``, ``x_m``, ``depth_m``, ``slope_deg``,
``alpha_deg``, ``omega_degs`` (1-D arrays of equal length).
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from pipeline.ioutil import write_bytes, write_text
from pipeline.report import document as D

# (key, axis label, file stem, title)
TIME_SERIES = (
    ("slope_deg", "slope angle θ [deg] (nose-down +)", "slope", "Slope angle"),
    ("alpha_deg", "angle of attack α [deg] (nose below velocity +)", "alpha", "Angle of attack"),
    ("omega_degs", "pitch rate ω [deg/s] (slope increasing +)", "omega", "Pitch rate"),
)


def _rc() -> dict:
    return {"svg.hashsalt": "waterentry", "font.size": 9, "axes.grid": True,
            "grid.alpha": 0.3, "figure.dpi": 100, "savefig.dpi": 100}


def _new_figure(width_in: float = 6.4, height_in: float = 4.0):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    # fixed margins: a layout engine would cost more than the drawing itself
    fig = Figure(figsize=(width_in, height_in))
    fig.subplots_adjust(left=0.11, right=0.97, bottom=0.12, top=0.92)
    FigureCanvasAgg(fig)
    return fig


def _colours(n: int):
    from matplotlib import colormaps

    cmap = colormaps["viridis"] if n > 10 else colormaps["tab10"]
    if n > 10:
        return [cmap(i / max(n - 1, 1)) for i in range(n)]
    return [cmap(i) for i in range(n)]


def trajectory_figure(cases: Sequence[Mapping], title: str):
    """CG trajectories: horizontal travel [m] against depth [m] (depth down)."""
    import matplotlib

    with matplotlib.rc_context(_rc()):
        fig = _new_figure()
        ax = fig.add_subplot()
        for c, col in zip(cases, _colours(len(cases))):
            ax.plot(c["x_m"], c["depth_m"], color=col, lw=1.3, label=c["label"])
            if c.get("overturn_index") is not None:
                i = int(c["overturn_index"])
                ax.plot(c["x_m"][i], c["depth_m"][i], "x", color=col, ms=7)
        ax.invert_yaxis()
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("horizontal travel of the CG [m]")
        ax.set_ylabel("depth of the CG below the free surface [m]")
        ax.set_title(title)
        ax.legend(fontsize=7, ncols=2)
    return fig


def time_series_figure(cases: Sequence[Mapping], key: str, ylabel: str, title: str):
    """One quantity against time, one curve per case; overturns marked with x."""
    import matplotlib

    with matplotlib.rc_context(_rc()):
        fig = _new_figure()
        ax = fig.add_subplot()
        for c, col in zip(cases, _colours(len(cases))):
            ax.plot(c["t_s"], c[key], color=col, lw=1.3, label=c["label"])
            if c.get("overturn_index") is not None:
                i = int(c["overturn_index"])
                ax.plot(c["t_s"][i], c[key][i], "x", color=col, ms=7)
            if c.get("full_index") is not None:
                i = int(c["full_index"])
                ax.plot(c["t_s"][i], c[key][i], "o", color=col, ms=3.5, mfc="none")
        ax.set_xlabel("time since the nose touched the water [s]")
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.legend(fontsize=7, ncols=2)
    return fig


def objective_figure(grids: Sequence[Mapping], title: str):
    """Eq. 26 objective on the unimodality grid, one curve per entry case.

    Each grid: ``label``, ``omega_rads`` (grid), ``U_deg`` (objective), ``omega_opt_rads``.
    """
    import matplotlib

    with matplotlib.rc_context(_rc()):
        fig = _new_figure()
        ax = fig.add_subplot()
        for g, col in zip(grids, _colours(len(grids))):
            ax.plot(g["omega_rads"], g["U_deg"], ".-", color=col, lw=1.0, ms=3, label=g["label"])
            ax.axvline(g["omega_opt_rads"], color=col, lw=0.8, ls="--")
        ax.set_yscale("symlog", linthresh=1.0)
        ax.set_ylim(bottom=0.0)
        ax.set_xlabel("initial pitch rate ω0 [rad/s]")
        ax.set_ylabel("objective U(ω0) [deg]")
        ax.set_title(title)
        ax.legend(fontsize=7)
    return fig


CAPTIONS = {
    "trajectory": "CG trajectories (horizontal travel against depth)",
    "slope": "slope angle against time",
    "alpha": "angle of attack against time",
    "omega": "pitch rate against time",
    "objective": "Eq. 26 objective on the unimodality grid (dashed: the golden-section optimum)",
}


def caption(stem: str, first_paper_fig: int | None = None) -> str:
    """Caption of a study figure; ``first_paper_fig``: the paper's number of its trajectory figure."""
    text = CAPTIONS.get(stem, stem)
    order = ("trajectory", "slope", "alpha", "omega")
    if first_paper_fig is not None and stem in order:
        text += f" (as the paper's Fig. {first_paper_fig + order.index(stem)})"
    return text[0].upper() + text[1:]


def case_figures(cases: Sequence[Mapping], title_prefix: str) -> list[tuple[str, object]]:
    """The four figures of a study: ``[(stem, Figure), ...]``."""
    figs = [("trajectory", trajectory_figure(cases, f"{title_prefix}: CG trajectories"))]
    for key, ylabel, stem, title in TIME_SERIES:
        figs.append((stem, time_series_figure(cases, key, ylabel, f"{title_prefix}: {title}")))
    return figs


def png_bytes(fig) -> bytes:
    return D.png_bytes(fig)


def write_png(path: Path, fig) -> bytes:
    data = png_bytes(fig)
    write_bytes(path, data)
    return data


def _fmt(v) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (float, np.floating)):
        if not np.isfinite(v):
            return "" if np.isnan(v) else str(v)
        return f"{v:.6g}" if abs(v) >= 1e-3 or v == 0 else f"{v:.3e}"
    return "" if v is None else str(v)


def _page_blocks(blocks: Sequence[tuple]) -> list[dict]:
    out = []
    for b in blocks:
        kind = b[0]
        if kind in ("h2", "p", "warn"):
            out.append({"kind": kind, "text": b[1]})
        elif kind == "table":
            out.append({"kind": "table", "columns": list(b[1]),
                        "rows": [[_fmt(v) for v in r] for r in b[2]]})
        elif kind == "figure":
            out.append({"kind": "figure", "figure": b[1]})
        else:
            raise ValueError(f"unknown page block {kind!r}")
    return out


def write_study(out: Path, title: str, blocks: Sequence[tuple], make_figures,
                caption_of) -> list[tuple[str, bytes]]:
    """A study's figures as PNG files (``out/<stem>.png``), its page
    ``out/index.html`` (``templates/study_report.html``: the text blocks, then
    the figures as SVG with numbered captions) and ``out/report.pdf`` typeset
    from that page. ``make_figures() -> [(stem, Figure)]``; ``caption_of(stem)``.

    blocks : sequence of ``("h2", text)``, ``("p", text)``, ``("warn", text)``,
             ``("table", columns, rows)``. Returns ``[(stem, png bytes)]``."""
    figs = make_figures()
    pngs = [(stem, write_png(out / f"{stem}.png", fig)) for stem, fig in figs]
    entries = [("figure", D.figure_entry(n, stem, caption_of(stem), D.svg_uri(fig)))
               for n, (stem, fig) in enumerate(figs, start=1)]
    html = D.render("study_report.html", title=title, page_label="waterentry study",
                    blocks=_page_blocks(list(blocks) + entries))
    write_text(out / "index.html", html)
    D.write_pdf(html, out / "report.pdf")
    return pngs
