"""Documents: HTML pages from Jinja2 templates, the PDF typeset from the same page.

One base layout (``templates/base.html``) serves the run report and the
studies' reports: the screen styles, and a print stylesheet that WeasyPrint
applies to typeset the PDF (A4, the title and the run in the top margin,
page numbers at the bottom, table rows never split, headings kept with what
follows, figures at the text width). Figures are embedded in the page as
SVG (vector: line plots) or PNG (camera frames) data URIs, so the HTML is one
self-contained file and the PDF carries the same figures.

Reproducibility: the templates are rendered with autoescaping on and a fixed
order; SVGs carry no date and fixed ids (``svg.hashsalt``), PNGs no software
stamp; WeasyPrint writes no creation date unless ``SOURCE_DATE_EPOCH`` is set
(then it is the document's ``dcterms.created``), and the same page gives the
same PDF bytes with the pinned versions.
"""

from __future__ import annotations

import base64
import contextlib
import datetime as _dt
import io
import logging
import os

from jinja2 import Environment, PackageLoader, StrictUndefined, select_autoescape

from pipeline import __version__
from pipeline.ioutil import atomic_path

_ENV = Environment(loader=PackageLoader("pipeline.report", "templates"),
                   autoescape=select_autoescape(["html"]), undefined=StrictUndefined,
                   trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True)


def render(template: str, **ctx) -> str:
    """A page from ``templates/<template>`` (``title``, ``short_title`` and
    ``page_label`` for the print margins; ``version`` is filled in)."""
    ctx.setdefault("version", __version__)
    ctx.setdefault("short_title", ctx.get("title", ""))
    ctx.setdefault("page_label", "")
    created = source_date()
    ctx.setdefault("created", created.strftime("%Y-%m-%dT%H:%M:%SZ") if created else None)
    return _ENV.get_template(template).render(**ctx)


def source_date() -> _dt.datetime | None:
    """``SOURCE_DATE_EPOCH`` as a UTC time, or None (then no date is written)."""
    sde = os.environ.get("SOURCE_DATE_EPOCH", "").strip()
    if sde.isdigit():
        return _dt.datetime.fromtimestamp(int(sde), tz=_dt.timezone.utc)
    return None


def svg_uri(fig) -> str:
    """A matplotlib figure as an SVG data URI (vector; no date, fixed ids)."""
    import matplotlib

    buf = io.BytesIO()
    with matplotlib.rc_context({"svg.hashsalt": "waterentry", "svg.fonttype": "none"}):
        fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": None})
    return "data:image/svg+xml;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def png_bytes(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    return buf.getvalue()


def png_uri(data_or_fig) -> str:
    """A PNG (bytes, or a figure to draw) as a data URI."""
    data = data_or_fig if isinstance(data_or_fig, bytes) else png_bytes(data_or_fig)
    return "data:image/png;base64," + base64.b64encode(data).decode("ascii")


def figure_entry(number: int, alt: str, caption: str, src: str) -> dict:
    """What the templates' ``figure`` macro draws."""
    return {"number": number, "alt": alt, "caption": caption, "src": src}


@contextlib.contextmanager
def _fixed_font_time():
    """The embedded font subsets carry a 'modified' time (fontTools stamps the
    time of writing unless SOURCE_DATE_EPOCH is set): fix it for the write."""
    old = os.environ.get("SOURCE_DATE_EPOCH")
    os.environ["SOURCE_DATE_EPOCH"] = old if old and old.strip().isdigit() else "0"
    try:
        yield
    finally:
        if old is None:
            del os.environ["SOURCE_DATE_EPOCH"]
        else:
            os.environ["SOURCE_DATE_EPOCH"] = old


def write_pdf(html: str, path) -> None:
    """Typeset ``html`` (print stylesheet) into ``path`` with WeasyPrint, atomically."""
    from weasyprint import HTML  # heavy: imported when a PDF is written

    logging.getLogger("weasyprint").setLevel(logging.ERROR)  # font-subsetter notices
    with atomic_path(path) as tmp, _fixed_font_time():
        HTML(string=html, base_url=None).write_pdf(str(tmp))
