"""Figures, an HTML page and a PDF for the parametric studies (sweep, optimize).

The figures follow the paper's Figs. 16-27: the CG trajectory (horizontal
travel against depth), and the slope angle, angle of attack and pitch rate
against time, one curve per case. The HTML page is one self-contained file
(figures embedded as PNG data URIs, tables inline); the PDF holds the same
figures and tables. Both are byte-for-byte deterministic for the same inputs
and library versions: no timestamps, no software stamps, no absolute paths.

Every case handed to these functions is a mapping with the keys
``label`` (str) and ``t_s``, ``x_m``, ``depth_m``, ``slope_deg``,
``alpha_deg``, ``omega_degs`` (1-D arrays of equal length).
"""

from __future__ import annotations

import base64
import html
import io
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from pipeline.ioutil import atomic_path, write_bytes, write_text

PNG_META = {"Software": None}
PDF_META = {"Creator": None, "Producer": None, "CreationDate": None, "ModDate": None}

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
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata=PNG_META)
    return buf.getvalue()


def write_png(path: Path, fig) -> bytes:
    data = png_bytes(fig)
    write_bytes(path, data)
    return data


def _table_html(columns: Sequence[str], rows: Sequence[Sequence]) -> str:
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in columns)
    body = "\n".join("<tr>" + "".join(f"<td>{html.escape(_fmt(v))}</td>" for v in r) + "</tr>"
                     for r in rows)
    return f"<table>\n<thead><tr>{head}</tr></thead>\n<tbody>\n{body}\n</tbody>\n</table>"


def _fmt(v) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (float, np.floating)):
        if not np.isfinite(v):
            return "" if np.isnan(v) else str(v)
        return f"{v:.6g}" if abs(v) >= 1e-3 or v == 0 else f"{v:.3e}"
    return "" if v is None else str(v)


_CSS = """body{font-family:sans-serif;max-width:60em;margin:2em auto;line-height:1.4;color:#222}
table{border-collapse:collapse;margin:1em 0;font-size:90%}th,td{border:1px solid #bbb;padding:.2em .5em;text-align:right}
th{background:#eee}img{max-width:100%}.warn{color:#a40}code{background:#f4f4f4}"""


def write_html(path: Path, title: str, blocks: Sequence[tuple]) -> None:
    """Write one self-contained HTML page.

    blocks : sequence of ``("h2", text)``, ``("p", text)``, ``("warn", text)``,
             ``("table", columns, rows)``, ``("png", caption, bytes)``.
    """
    parts = [f"<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
             f"<title>{html.escape(title)}</title>\n<style>{_CSS}</style>\n</head>\n<body>\n"
             f"<h1>{html.escape(title)}</h1>"]
    for b in blocks:
        kind = b[0]
        if kind == "h2":
            parts.append(f"<h2>{html.escape(b[1])}</h2>")
        elif kind == "p":
            parts.append(f"<p>{html.escape(b[1])}</p>")
        elif kind == "warn":
            parts.append(f"<p class=\"warn\">{html.escape(b[1])}</p>")
        elif kind == "table":
            parts.append(_table_html(b[1], b[2]))
        elif kind == "png":
            data = base64.b64encode(b[2]).decode("ascii")
            parts.append(f"<figure><img alt=\"{html.escape(b[1])}\" src=\"data:image/png;base64,"
                         f"{data}\"><figcaption>{html.escape(b[1])}</figcaption></figure>")
        else:
            raise ValueError(f"unknown HTML block {kind!r}")
    parts.append("</body>\n</html>\n")
    write_text(path, "\n".join(parts))


def _text_page(title: str, blocks: Sequence[tuple]):
    """A PDF page with the title, paragraphs and tables of the study."""
    import matplotlib

    with matplotlib.rc_context(_rc()):
        fig = _new_figure(8.27, 11.69)
        y = 0.96
        fig.text(0.06, y, title, fontsize=13, weight="bold", va="top")
        y -= 0.04
        for b in blocks:
            if b[0] in ("p", "warn", "h2"):
                import textwrap

                txt = textwrap.fill(b[1], 100)
                nlines = txt.count("\n") + 1
                fig.text(0.06, y, txt, fontsize=10 if b[0] == "h2" else 8, va="top",
                         weight="bold" if b[0] == "h2" else "normal",
                         color="#a40" if b[0] == "warn" else "#222")
                y -= 0.016 * nlines + 0.01
            elif b[0] == "table":
                cols, rows = b[1], b[2]
                h = 0.018 * (len(rows) + 2)
                ax = fig.add_axes((0.06, y - h, 0.88, h))
                ax.axis("off")
                labels = [str(c).replace(" [", "\n[") for c in cols]
                tab = ax.table(cellText=[[_fmt(v) for v in r] for r in rows],
                               colLabels=labels, loc="upper center", cellLoc="right")
                tab.auto_set_font_size(False)
                tab.set_fontsize(6)
                for j in range(len(cols)):       # two-line header row
                    cell = tab[0, j]
                    cell.set_height(2.0 * cell.get_height())
                y -= h + 0.02
            if y < 0.05:
                break
    return fig


def write_pdf(path: Path, title: str, blocks: Sequence[tuple], figures: Sequence) -> None:
    """Write a PDF: one page of text and tables, then one page per figure."""
    from matplotlib.backends.backend_pdf import PdfPages

    text_blocks = [b for b in blocks if b[0] != "png"]
    with atomic_path(path) as tmp:
        with PdfPages(tmp, metadata=PDF_META) as pdf:
            pdf.savefig(_text_page(title, text_blocks))
            for fig in figures:
                pdf.savefig(fig)


def _pdf_job(path, title, blocks, make_figures):
    write_pdf(path, title, blocks, [f for _, f in make_figures()])


def write_pngs_and_pdf(out: Path, title: str, blocks: Sequence[tuple], make_figures,
                       parallel: bool = True) -> list[tuple[str, bytes]]:
    """Render the figures of ``make_figures() -> [(stem, Figure)]`` as PNGs and a PDF.

    The PDF (``out/report.pdf``) is drawn in a forked child process while this
    one draws the PNGs (``out/<stem>.png``): the two renderings are
    independent and each takes about as long as the other. Without ``fork``,
    or with ``parallel=False``, they are drawn one after the other. Returns
    ``[(stem, png bytes)]``. A failure of the child raises RuntimeError.
    """
    child = None
    pdf_path = out / "report.pdf"
    text_blocks = [b for b in blocks if b[0] != "png"]
    if parallel:
        import multiprocessing as mp

        try:
            ctx = mp.get_context("fork")
        except ValueError:
            ctx = None
        if ctx is not None:
            child = ctx.Process(target=_pdf_job, args=(pdf_path, title, text_blocks, make_figures))
            child.start()
    figs = make_figures()
    pngs = [(stem, write_png(out / f"{stem}.png", fig)) for stem, fig in figs]
    if child is None:
        write_pdf(pdf_path, title, text_blocks, [f for _, f in figs])
    else:
        child.join()
        if child.exitcode != 0:
            raise RuntimeError(f"{pdf_path.name}: the PDF renderer failed (exit {child.exitcode})")
    return pngs
