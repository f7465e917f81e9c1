"""Report writers: a self-contained HTML page, the PDF typeset from it, byte-identical output.

The context is a hand-made fixture (analytic curves), so the writers are
tested without the rest of the pipeline; the end-to-end test is in
tests/test_validate_e2e.py.
"""

import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from jinja2 import UndefinedError
from pypdf import PdfReader

from pipeline import compare
from pipeline.report import figures, writer

T = np.linspace(0.0, 0.15, 301)


def _ctx(synthetic=True, frames=True):
    sim = pd.DataFrame({"t_s": T, "x_m": 20 * T, "y_m": -15 * T, "theta_deg": 60 + 200 * T,
                        "alpha_deg": 18 - 50 * T, "omega_degs": 200.0 + 0 * T, "u_ms": 25 + 0 * T,
                        "w_ms": 0 * T, "immersed_m": np.minimum(25 * T, 2.0),
                        "axial_g": -5 * np.exp(-((T - 0.05) / 0.02) ** 2),
                        "radial_g": -25 * np.exp(-((T - 0.065) / 0.015) ** 2)})
    td = np.arange(0.02, 0.105, 0.005)
    ref = compare.compare_trajectory(T, sim.x_m, sim.y_m, sim.theta_deg, td,
                                     1600 - 20000 * (td - 0.02), 1500 - 15000 * (td - 0.02) + 5 * (td > 0.05),
                                     60 + 200 * td + 2.0, travel=-1)
    comp = {
        "trajectory": {"reference": ref},
        "peaks": {"reference": {"radial": compare.compare_peak(-25.0, 0.065, -25.0, 0.07)}},
        "simulated_peaks": {"radial": {"value_g": -25.0, "time_s": 0.065}},
        "entry_state": compare.compare_entry_state({"vx_ms": 21.6, "vx_ms_std": 0.1},
                                                   {"vx_ms": 21.7}),
        "vv20": {"reference.radial_peak_g": {"E": 0.0, "u_num": 0.001, "u_input": 0.5, "u_D": 0.0,
                                             "u_val": 0.5, "within": True}},
        "mc": {"n": 3, "seed": 1},
    }
    comp["verdict"] = compare.evaluate_tolerances(comp, {"slope_rms_deg": 4.0, "cg_rms_mm": 1.0})
    mc = {"t_s": T}
    for c in ("x_m", "y_m", "theta_deg", "axial_g", "radial_g"):
        mc[f"{c}_lo"] = sim[c] - 1
        mc[f"{c}_hi"] = sim[c] + 1
    mc["paths_x_m"] = np.stack([sim.x_m * s for s in (0.98, 1.02)])
    mc["paths_y_m"] = np.stack([sim.y_m * s for s in (0.98, 1.02)])
    img = np.zeros((40, 60, 3), np.uint8)
    img[10:30, 20:40] = 200
    return {
        "run": {"name": "fixture-run", "description": "hand-made context", "synthetic": synthetic},
        "provenance": {"package_version": "0.1.0", "code_version": "abc",
                       "inputs": [{"file": "run.toml", "sha256": "0" * 64, "bytes": 10}],
                       "config_text": "[run]\nname = \"fixture-run\"\n"},
        "entry_state": {"note": "measured from the on-shore track", "measured":
                        {"vx_ms": 21.6, "vx_ms_std": 0.1}, "published": {"vx_ms": 21.7}},
        "comparison": comp, "sim": sim, "mc": mc, "track_underwater": None, "onshore_cg": None,
        "accel": None, "ref_peak": {"value_g": -25.0, "time_s": 0.07},
        "frames": {"onshore": img, "underwater": img} if frames else {},
        "model": {"wetted": "geometric", "entry_model": "geometric", "base_term": False},
        "assumptions": ["Planar rigid body.", "Added mass by strips."],
    }


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    d = tmp_path_factory.mktemp("report")
    mp = pytest.MonkeyPatch()
    mp.delenv("SOURCE_DATE_EPOCH", raising=False)
    writer.write_report(_ctx(), d / "r.html", d / "r.pdf")
    mp.undo()
    return d


def test_html_self_contained_and_contents(written):
    text = (written / "r.html").read_text(encoding="utf-8")
    # no external resources or scripts: every src is inline data, no link/script tags
    assert "<script" not in text.lower()
    assert "<link" not in text.lower()
    assert not re.search(r"(src|href)\s*=\s*\"(?!data:)", text)
    assert "http" not in text
    # vector line figures, the camera frames as PNG
    assert text.count("data:image/svg+xml;base64,") == 5  # trajectory, histories, slope, error, loads
    assert text.count("data:image/png;base64,") == 1
    for s in ("fixture-run", "Synthetic data", "Verdict: FAIL", "21.6000 ± 0.1000", "V&amp;V 20",
              "Added mass by strips.", "reference.cg_rms_mm", "Figure 6."):
        assert s in text, s


def test_autoescaping():
    ctx = _ctx()
    ctx["run"]["description"] = "<b>not markup</b> & more"
    with figures.report_style():
        text = writer.render_html(ctx, {})
    assert "&lt;b&gt;not markup&lt;/b&gt; &amp; more" in text and "<b>not markup" not in text


class _Cells(HTMLParser):
    """Table rows of a page: [[cell text, ...], ...] (header rows included)."""

    def __init__(self):
        super().__init__()
        self.rows, self._row, self._cell = [], None, None

    def handle_starttag(self, tag, attrs):
        if tag == "tr":
            self._row = []
        elif tag in ("td", "th") and self._row is not None:
            self._cell = ""

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self._row.append(self._cell.strip())
            self._cell = None
        elif tag == "tr" and self._row is not None:
            self.rows.append(self._row)
            self._row = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell += data


def _squash(s: str) -> str:
    return re.sub(r"\s+", "", s)


def test_pdf_is_the_same_document(written):
    """As a reader would check it: every table value of the HTML is in the PDF's
    text, no table row is split across two pages, the fonts are embedded and
    the figures are there with their captions."""
    pdf = PdfReader(str(written / "r.pdf"))
    pages = [_squash(p.extract_text()) for p in pdf.pages]
    everything = "".join(pages)
    parser = _Cells()
    parser.feed((written / "r.html").read_text(encoding="utf-8"))
    assert len(parser.rows) >= 15
    for row in parser.rows:
        cells = [_squash(c) for c in row if _squash(c)]
        for c in cells:
            assert c in everything, c
        assert any(all(c in p for c in cells) for p in pages), f"row split across pages: {row}"
    html = (written / "r.html").read_text(encoding="utf-8")
    n_fig = len(re.findall(r"<b>Figure \d+\.</b>", html))
    for k in range(1, n_fig + 1):
        assert f"Figure{k}." in everything
    images = forms = 0
    for p in pdf.pages:
        for _, ref in (p["/Resources"].get("/XObject") or {}).items():
            sub = ref.get_object().get("/Subtype")
            images += sub == "/Image"
            forms += sub == "/Form"
        for _, ref in (p["/Resources"].get("/Font") or {}).items():
            font = ref.get_object()
            desc = font.get("/FontDescriptor")
            if desc is None and "/DescendantFonts" in font:
                desc = font["/DescendantFonts"][0].get_object().get("/FontDescriptor")
            desc = desc.get_object()
            assert any(k in desc for k in ("/FontFile", "/FontFile2", "/FontFile3")), font
    assert images >= 1 and forms >= 1    # the frames (PNG) and the vector figures
    assert pdf.metadata["/Title"] == "Water-entry validation report"
    assert "/CreationDate" not in pdf.metadata


def test_pdf_creation_date_from_source_date_epoch(tmp_path, monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")
    writer.write_report(_ctx(frames=False), tmp_path / "r.html", tmp_path / "r.pdf")
    md = PdfReader(str(tmp_path / "r.pdf")).metadata
    assert md["/CreationDate"].startswith("D:20231114221320")


def test_byte_identical_twice(written, tmp_path, monkeypatch):
    monkeypatch.delenv("SOURCE_DATE_EPOCH", raising=False)
    writer.write_report(_ctx(), tmp_path / "report.html", tmp_path / "report.pdf")
    assert (tmp_path / "report.html").read_bytes() == (written / "r.html").read_bytes()
    assert (tmp_path / "report.pdf").read_bytes() == (written / "r.pdf").read_bytes()


def test_no_synthetic_note_and_no_frames():
    ctx = _ctx(synthetic=False, frames=False)
    with figures.report_style():
        text = writer.render_html(ctx, {})
    assert "Synthetic data" not in text
    assert "No camera frame" in text


def test_failed_write_leaves_previous_report(written, tmp_path):
    import shutil
    for n in ("r.html", "r.pdf"):
        shutil.copy(written / n, tmp_path / n)
    before = (tmp_path / "r.html").read_bytes(), (tmp_path / "r.pdf").read_bytes()
    bad = _ctx()
    del bad["provenance"]["config_text"]  # the HTML rendering fails half-way
    with pytest.raises(UndefinedError):
        writer.write_report(bad, tmp_path / "r.html", tmp_path / "r.pdf")
    assert ((tmp_path / "r.html").read_bytes(), (tmp_path / "r.pdf").read_bytes()) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.html", "r.pdf"]


def test_fmt():
    assert writer.fmt(None) == "-" and writer.fmt(float("nan")) == "-"
    assert writer.fmt(3.14159, 2) == "3.14" and writer.fmt(7) == "7"


def test_assumptions_name_the_model_used(tmp_path):
    # the line names the [simulation] settings the simulate stages ran with
    from pipeline.config import load_run
    from pipeline.report.writer import model_used
    from pipeline.stages.report import model_settings

    shipped = Path(__file__).resolve().parents[1] / "data" / "raw" / "paper-30deg-0.7MPa"
    assert model_used(model_settings(load_run(shipped))) == (
        "Model used for this run: geometric wetted length, geometric entry model, base term off.")
    text = (shipped / "run.toml").read_text().replace(
        'wetted = "geometric"', 'wetted = "axial"\nentry_model = "wagner"\nbase_term = true')
    (tmp_path / "run.toml").write_text(text)
    for f in ("accel.mcap", "reference"):
        (tmp_path / f).symlink_to(shipped / f)
    assert model_used(model_settings(load_run(tmp_path))) == (
        "Model used for this run: axial wetted length, wagner entry model, base term on.")
