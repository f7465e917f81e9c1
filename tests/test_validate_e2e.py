"""End to end: render a small synthetic run, validate it, check the report against the truth.

The run is scenario ``paper`` (seed 0) at half image size with a shortened
under-water window; its truth is exact (truth/), so the numbers of the report
can be checked against it. Tolerances: the entry-state accuracy targets of the
entry-state issue (speed 0.5 %, slope 0.2 deg, pitch rate 2 deg/s) and the
accelerometer target (peak within 2 %) of the same issue.
"""

import io
import json
import math

import pytest
from pypdf import PdfReader

from conftest import PAPER_SMALL_MC
from pipeline.cli import main

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def run_dir(paper_small):
    return paper_small


@pytest.fixture(scope="module")
def validated(paper_small_validated, run_dir):
    rc, root = paper_small_validated
    proc = root / "data" / "processed" / run_dir.name
    return rc, root, proc, json.loads((proc / "comparison.json").read_text())


def test_exit_0_and_verdict(validated):
    rc, root, proc, comp = validated
    assert rc == 0
    assert comp["entry_state_source"] == "measured"
    assert comp["mc"]["n"] == PAPER_SMALL_MC
    for f in ("track_onshore.csv", "track_underwater.csv", "entry_state.json", "accel.csv",
              "accel_summary.json", "sim.csv", "mc_summary.json", "frame_onshore.png",
              "frame_underwater.png", "provenance.json"):
        assert (proc / f).is_file(), f


def test_entry_state_against_truth(validated, run_dir):
    _, _, proc, comp = validated
    truth = json.loads((run_dir / "truth" / "entry_state.json").read_text())
    es = json.loads((proc / "entry_state.json").read_text())
    speed = math.hypot(es["vx_ms"], es["vy_ms"])
    speed_true = math.hypot(truth["vx_ms"], truth["vy_ms"])
    assert abs(speed / speed_true - 1) < 0.005
    assert abs(es["theta_deg"] - truth["theta_deg"]) < 0.2
    assert abs(es["omega_degs"] - truth["omega_degs"]) < 2.0
    # the comparison's truth block holds the same differences
    tk = comp["truth"]["entry_state"]["keys"]
    assert tk["theta_deg"]["difference"] == pytest.approx(es["theta_deg"] - truth["theta_deg"])


def test_accelerometer_peak_against_truth(validated, run_dir):
    _, _, _, comp = validated
    truth = json.loads((run_dir / "truth" / "accel.json").read_text())
    p = comp["truth"]["accel"]["radial"]
    assert p["data_g"] == pytest.approx(truth["peak_radial_g"])
    assert abs(p["rel_error"]) < 0.02
    assert abs(p["time_error_s"]) < 0.002
    # the same measured peak is what the simulation is compared with
    assert comp["peaks"]["accel"]["radial"]["data_g"] == pytest.approx(p["sim_g"])


def test_report_shows_the_numbers(validated, run_dir):
    _, root, _, comp = validated
    html = (root / "reports" / run_dir.name / "report.html").read_text(encoding="utf-8")
    assert "Synthetic data" in html
    assert "Pipeline check against the synthetic truth" in html
    ref = comp["trajectory"]["reference"]
    assert f"{ref['slope_rms_deg']:.2f}" in html and f"{ref['cg_rms_mm']:.2f}" in html
    tk = comp["truth"]["entry_state"]["keys"]["vx_ms"]
    assert f"{tk['measured']:.4f}" in html
    pdf = (root / "reports" / run_dir.name / "report.pdf").read_bytes()
    assert pdf.startswith(b"%PDF")
    reader = PdfReader(io.BytesIO(pdf))
    assert len(reader.pages) >= 6
    text = "".join(p.extract_text() for p in reader.pages)
    assert f"{ref['slope_rms_deg']:.2f}" in text and "Pipeline check against the synthetic truth" in text


def test_reproducible_bytes(validated, run_dir, tmp_path):
    _, root, proc, _ = validated
    root2 = tmp_path / "again"
    assert main(["validate", str(run_dir), "--root", str(root2), "--mc", str(PAPER_SMALL_MC),
                 "--quiet"]) == 0
    for sub in (f"data/processed/{run_dir.name}", f"reports/{run_dir.name}"):
        a = sorted((root / sub).iterdir())
        b = sorted((root2 / sub).iterdir())
        assert [p.name for p in a] == [p.name for p in b]
        for pa, pb in zip(a, b):
            assert pa.read_bytes() == pb.read_bytes(), pa.name


# The commands call the stages' compute functions: each writes the validate
# stage's file, byte for byte, from the same inputs.

def _same_bytes(a, b):
    assert a.read_bytes() == b.read_bytes(), f"{a} differs from {b}"


def test_simulate_command_writes_the_stage_file(validated, run_dir, tmp_path):
    _, _, proc, _ = validated
    out = tmp_path / "sim.csv"
    assert main(["simulate", "--run", str(run_dir), "--state", str(proc / "entry_state.json"),
                 "--out", str(out)]) == 0
    _same_bytes(out, proc / "sim.csv")


@pytest.mark.parametrize("camera", ["onshore", "underwater"])
def test_track_command_writes_the_stage_file(validated, run_dir, tmp_path, camera):
    _, _, proc, _ = validated
    out = tmp_path / f"track_{camera}.csv"
    assert main(["track", str(run_dir / f"{camera}.mp4"), "--run", str(run_dir), "--camera",
                 camera, "--out", str(out), "--quiet"]) == 0
    _same_bytes(out, proc / f"track_{camera}.csv")


def test_entry_state_command_writes_the_stage_file(validated, run_dir, tmp_path):
    _, _, proc, _ = validated
    out = tmp_path / "entry_state.json"
    assert main(["entry-state", str(proc / "track_onshore.csv"), "--run", str(run_dir),
                 "--out", str(out), "--quiet"]) == 0
    _same_bytes(out, proc / "entry_state.json")


def test_accel_command_writes_the_stage_files(validated, run_dir, tmp_path, capsys):
    _, _, proc, _ = validated
    out = tmp_path / "accel.csv"
    assert main(["accel", str(run_dir / "accel.mcap"), "--run", str(run_dir), "--entry-state",
                 str(proc / "entry_state.json"), "--out", str(out)]) == 0
    _same_bytes(out, proc / "accel.csv")
    _same_bytes(tmp_path / "accel_summary.json", proc / "accel_summary.json")
