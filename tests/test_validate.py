"""`waterentry validate` on a run without cameras: exit codes, caching, messages, bytes.

The run is the shipped run's vehicle, published entry state (with stds added so
that the Monte Carlo runs) and Table 1, at dt = 1e-3 s (model-notes: agrees
with 1e-5 s to 1e-4 deg) to keep the test short.
"""

import json
import shutil
from pathlib import Path

import pytest

from conftest import WATER, run_toml
from pipeline import compare
from pipeline.cli import main

ROOT = Path(__file__).resolve().parents[1]
TABLE1 = ROOT / "data" / "raw" / "paper-30deg-0.7MPa" / "reference" / "table1.csv"

def mini_toml(slope_tol) -> str:
    """The run without cameras: published entry state with stds, Table 1, tolerances."""
    es = {"vx_ms": 21.7, "vy_ms": 19.48, "omega_degs": 25.43, "theta_deg": 59.93,
          "alpha_deg": 18.02, "vx_ms_std": 0.1, "vy_ms_std": 0.1, "omega_degs_std": 1.0,
          "theta_deg_std": 0.2}
    return run_toml("mini", {
        "water": WATER, "simulation": {"dt_s": 1e-3, "t_end_s": 0.12, "wetted": "geometric"},
        "reference": {"table": "reference/table1.csv", "peak_radial_g": -25.0,
                      "peak_time_s": 0.07},
        "reference.entry_state": es,
        "tolerances": {"slope_rms_deg": slope_tol, "cg_rms_mm": 120.0, "peak_radial_rel": 0.25}},
        description="published entry state of the shipped run, no cameras", synthetic=False)


def make_run(tmp_path, slope_tol=4.0, name="mini"):
    run = tmp_path / name
    (run / "reference").mkdir(parents=True)
    shutil.copy(TABLE1, run / "reference" / "table1.csv")
    (run / "run.toml").write_text(mini_toml(slope_tol))
    return run


def validate(run, root, *extra):
    return main(["validate", str(run), "--root", str(root), "--mc", "8", "--quiet", *extra])


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    """One validated run (shared: the report takes a few seconds)."""
    tmp = tmp_path_factory.mktemp("val")
    run = make_run(tmp)
    root = tmp / "root"
    rc = validate(run, root)
    return run, root, rc


def test_writes_everything_and_exit_0(done, capsys):
    run, root, rc = done
    assert rc == 0
    proc = root / "data" / "processed" / "mini"
    for f in ("entry_state.json", "sim.csv", "sim_2dt.csv", "mc_band.csv", "mc_paths.csv",
              "mc_summary.json", "comparison.json", "provenance.json", "manifest.json"):
        assert (proc / f).is_file(), f
    rep = root / "reports" / "mini"
    assert (rep / "report.html").is_file() and (rep / "report.pdf").is_file()
    comp = json.loads((proc / "comparison.json").read_text())
    assert comp["entry_state_source"] == "published"
    assert comp["mc"]["n"] == 8
    html = (rep / "report.html").read_text(encoding="utf-8")
    assert "Published: the run has no on-shore camera" in html
    # no machine paths leak into the processed files or the report
    for p in list(proc.iterdir()) + [rep / "report.html", rep / "report.pdf"]:
        text = p.read_text(encoding="latin-1")
        assert str(root) not in text and str(run) not in text, p.name


def test_comparison_matches_an_independent_computation(done):
    """Table-1 metrics in comparison.json equal compare_trajectory on sim.csv + Table 1."""
    import pandas as pd
    run, root, _ = done
    proc = root / "data" / "processed" / "mini"
    sim = pd.read_csv(proc / "sim.csv")
    ref = pd.read_csv(TABLE1)
    # Table 1's X runs against the travel (model-notes, Conventions)
    r = compare.compare_trajectory(sim.t_s, sim.x_m, sim.y_m, sim.theta_deg, ref.t_s, ref.x_mm,
                                   ref.y_mm, ref.slope_deg, travel=-1)
    got = json.loads((proc / "comparison.json").read_text())["trajectory"]["reference"]
    assert got["travel"] == -1
    for k in ("slope_rms_deg", "slope_change_rms_deg", "cg_rms_mm", "cg_max_mm"):
        assert got[k] == pytest.approx(r[k], rel=1e-12), k
    html = (root / "reports" / "mini" / "report.html").read_text(encoding="utf-8")
    assert f"{r['slope_rms_deg']:.2f}" in html and f"{r['cg_rms_mm']:.2f}" in html


def test_second_run_is_cached_and_prints_verdict(done, capsys):
    run, root, _ = done
    rep = root / "reports" / "mini" / "report.pdf"
    before = rep.read_bytes()
    assert validate(run, root) == 0
    out = capsys.readouterr().out
    assert "stages run: none" in out
    assert "verdict: PASS" in out
    assert rep.read_bytes() == before


def test_two_fresh_runs_identical_bytes(done, tmp_path):
    run, root, _ = done
    root2 = tmp_path / "root2"
    assert validate(run, root2) == 0
    for sub in ("data/processed/mini", "reports/mini"):
        a = sorted((root / sub).iterdir())
        b = sorted((root2 / sub).iterdir())
        assert [p.name for p in a] == [p.name for p in b]
        for pa, pb in zip(a, b):
            assert pa.read_bytes() == pb.read_bytes(), pa.name


def test_strict_exit_3_on_failed_tolerance(tmp_path, capsys):
    run = make_run(tmp_path, slope_tol=0.5)  # the model's Table-1 slope RMS is about 3 deg
    assert validate(run, tmp_path / "root", "--mc", "0") == 0
    assert "verdict: FAIL" in capsys.readouterr().out
    assert validate(run, tmp_path / "root", "--mc", "0", "--strict") == 3
    assert (tmp_path / "root" / "reports" / "mini" / "report.html").is_file()


def test_bad_input_exit_2_one_line(tmp_path, capsys):
    assert validate(tmp_path / "nowhere", tmp_path) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "run configuration not found" in err
    run = make_run(tmp_path)
    assert main(["validate", str(run), "--root", str(tmp_path), "--mc", "1"]) == 2
    assert "--mc must be 0 (off) or at least 2" in capsys.readouterr().err


def test_missing_video_names_stage_and_file(tmp_path, capsys):
    run = make_run(tmp_path)
    with open(run / "run.toml", "a") as f:
        f.write('\n[camera.onshore]\nvideo = "onshore.mp4"\nfps = 1000.0\nsample_every = 50\n'
                'mm_per_px = 8.0\norigin_px = [0.0, 500.0]\ntravel = 1\nwater_line_y_mm = 0.0\n'
                't0_s = -0.3\n')
    assert validate(run, tmp_path / "root") == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "stage track_onshore" in err and "onshore.mp4" in err and "not found" in err
    assert not (tmp_path / "root" / "reports").exists()


def test_failing_stage_keeps_previous_report(tmp_path, capsys):
    run = make_run(tmp_path)
    root = tmp_path / "root"
    assert validate(run, root, "--mc", "0") == 0
    rep = root / "reports" / "mini"
    before = {p.name: p.read_bytes() for p in rep.iterdir()}
    comp_before = (root / "data" / "processed" / "mini" / "comparison.json").read_bytes()
    (run / "reference" / "table1.csv").write_text("t_s,slope_deg\n0.02,63.9\n")
    assert validate(run, root, "--mc", "0") == 2
    err = capsys.readouterr().err
    assert "stage compare" in err and "table1.csv" in err and "x_mm" in err
    assert {p.name: p.read_bytes() for p in rep.iterdir()} == before
    assert (root / "data" / "processed" / "mini" / "comparison.json").read_bytes() == comp_before


def test_missing_video_of_synthetic_run_says_how_to_regenerate(tmp_path, capsys, monkeypatch):
    run = make_run(tmp_path)
    text = (run / "run.toml").read_text().replace("synthetic = false", "synthetic = true")
    text += ('\n[camera.underwater]\nvideo = "underwater.mp4"\nfps = 1000.0\nsample_every = 5\n'
             'mm_per_px = 3.0\norigin_px = [0.0, 500.0]\ntravel = -1\nwater_line_y_mm = 1000.0\n'
             't0_s = 0.0\n\n[truth]\nscenario = "paper"\nseed = 0\n')
    (run / "run.toml").write_text(text)
    monkeypatch.chdir(tmp_path)
    assert validate(run, tmp_path / "root") == 2
    err = capsys.readouterr().err.strip()
    assert "stage track_underwater" in err and "underwater.mp4" in err
    assert "waterentry synth mini --scenario paper --seed 0" in err


def test_run_with_nothing_to_compare_says_so(tmp_path, capsys):
    run = make_run(tmp_path)
    text = (run / "run.toml").read_text()
    text = text.replace('table = "reference/table1.csv"\n', "").replace("peak_radial_g = -25.0\n", "")
    (run / "run.toml").write_text(text.replace("peak_time_s = 0.07\n", ""))
    assert validate(run, tmp_path / "root", "--mc", "0", "--strict") == 0
    assert "verdict: none (no tolerance of the run could be evaluated)" in capsys.readouterr().out
    html = (tmp_path / "root" / "reports" / "mini" / "report.html").read_text(encoding="utf-8")
    assert "no tolerance could be evaluated" in html


def test_reference_outside_the_simulated_span_names_the_file(tmp_path, capsys):
    run = make_run(tmp_path)
    (run / "reference" / "table1.csv").write_text("t_s,slope_deg,x_mm,y_mm\n0.5,80,0,0\n0.6,85,1,1\n")
    assert validate(run, tmp_path / "root", "--mc", "0") == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith("table1.csv: no data sample falls inside the simulated time span")
    assert "stage compare" in err
