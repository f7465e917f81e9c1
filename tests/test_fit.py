"""`waterentry fit` on a real LocalCluster of two worker processes.

Oracle: synthetic runs whose under-water truth is the project's own model with
known coefficients (`synth --physics-truth`); rendered, tracked and fitted, the
fit must give those coefficients back (within 5 % and inside its 95 % interval).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from pipeline.cli import main
from pipeline.model import Body, EntryState, HydroModel, simulate
from pipeline.model.named import with_coefficients
from test_validate import make_run

TRUTH = {"crossflow_cd": 1.3, "added_mass_scale": 0.85}
SCENARIOS = ("steep", "murky", "bright", "shallow")
WINDOWS = ["--onshore-s", "0.1", "--underwater-s", "0.12"]


def _truth_arg(values: dict) -> str:
    return ",".join(f"{k}={v}" for k, v in values.items())


@pytest.fixture(scope="session")
def physics_runs(tmp_path_factory):
    """Four full-size runs (short windows) of four scenarios, under water the model with TRUTH."""
    base = tmp_path_factory.mktemp("fit")
    runs = [base / "runs" / sc for sc in SCENARIOS]
    procs = [subprocess.Popen([sys.executable, "-m", "pipeline", "synth", str(d), "--scenario",
                               sc, "--seed", "1", *WINDOWS, "--physics-truth", _truth_arg(TRUTH),
                               "--quiet"]) for d, sc in zip(runs, SCENARIOS)]
    assert [p.wait() for p in procs] == [0] * len(procs)
    return base, runs


@pytest.fixture(scope="session")
def recovery(physics_runs):
    base, runs = physics_runs
    out = base / "out"
    rc = main(["fit", *map(str, runs), "--params", "crossflow_cd,added_mass_scale", "--out",
               str(out), "--root", str(base), "--workers", "2", "--bootstrap", "8", "--quiet"])
    return rc, json.loads((out / "fit.json").read_text()), out


def test_physics_truth_is_the_model_with_those_coefficients(physics_runs):
    # oracle: simulate() of the model with TRUTH from the run's exact entry state
    _, runs = physics_runs
    run = runs[0]
    prov = json.loads((run / "truth" / "provenance.json").read_text())
    assert prov["options"]["physics_truth"] == TRUTH
    es = json.loads((run / "truth" / "entry_state.json").read_text())
    body = Body(2.0, 65.1, 1.08, 33.56)                     # scenario steep: the shipped vehicle
    th = math.radians(es["theta_deg"])
    start = EntryState(es["vx_ms"], es["vy_ms"], th, math.radians(es["omega_degs"]),
                       x_m=-0.92 * math.cos(th), y_m=0.92 * math.sin(th))
    sim = simulate(body, start, 0.13, 1e-4, with_coefficients(HydroModel(), TRUTH))
    truth = pd.read_csv(run / "truth" / "underwater.csv")
    t = truth["t_s"].to_numpy()
    assert np.max(np.abs(np.interp(t, sim["t_s"], sim["theta_deg"])
                         - truth["slope_deg"].to_numpy())) < 1e-6


def test_recovers_two_coefficients_from_four_runs(recovery):
    rc, doc, out = recovery
    assert rc == 0
    assert "LocalCluster, 2 worker processes" in doc["cluster"]
    for name, true in TRUTH.items():
        c = doc["coefficients"][name]
        assert c["identifiable"], c["reason"]
        assert abs(c["value"] - true) <= 0.05 * true, (name, c["value"])
        assert c["ci95"][0] <= true <= c["ci95"][1], (name, c["ci95"])
        assert 0 < c["std"] < 0.05 * true and c["bootstrap_std"] > 0
    corr = np.array(doc["correlation"])
    assert corr.shape == (2, 2) and corr[0, 0] == pytest.approx(1.0) and abs(corr[0, 1]) < 1
    for r in doc["runs"]:
        assert r["after"]["slope_rms_deg"] < r["before"]["slope_rms_deg"]
        assert r["loo"]["chi2"] >= r["after"]["chi2"] * 0.999   # a held-out run fits worse
        assert set(r["loo"]["values"]) == set(TRUTH)
    assert (out / "fit.html").is_file() and (out / "fit.pdf").read_bytes().startswith(b"%PDF")
    assert "crossflow_cd" in (out / "fit.html").read_text()


def test_the_errors_before_the_fit_are_the_comparisons_of_validate(physics_runs, recovery):
    # the same samples, aligned by the same function: with the default coefficients the
    # fit's errors are the track comparison validate writes (its simulate and compare
    # stages' functions, on the fit's cache of the track and entry state)
    from pipeline import adapter, compare
    from pipeline.config import load_run
    from pipeline.stages import catalog as C
    from pipeline.stages.data import data_sources
    from pipeline.stages.simulate import simulate_frame

    base, runs = physics_runs
    rows = {r["run"]: r for r in recovery[1]["runs"]}
    for run in runs:
        cfg = load_run(run)
        paths = C.Paths.for_run(cfg.root, base)
        es = C.read_entry_state(paths)
        sim = simulate_frame(cfg, adapter.entry_state(es, "entry state"))
        src = data_sources(cfg, es, paths)["track"]
        r = compare.compare_trajectory(sim["t_s"], sim["x_m"], sim["y_m"], sim["theta_deg"],
                                       src["t_s"], src["x_mm"], src["y_mm"], src["slope_deg"],
                                       travel=src["travel"], t_shift_s=src["shift"])
        row = rows[run.name]
        assert row["n_samples"] == r["n"]
        assert row["before"]["slope_rms_deg"] == pytest.approx(r["slope_rms_deg"], rel=1e-9)
        assert row["before"]["cg_rms_mm"] == pytest.approx(r["cg_rms_mm"], rel=1e-9)


def test_a_degenerate_pair_on_one_run_gets_no_number(tmp_path, capsys):
    # one short low-resolution run: the pile-up and the added-mass scale both set how fast the
    # added mass builds up at entry, and one run cannot tell them apart
    run = tmp_path / "steep"
    assert main(["synth", str(run), "--scenario", "steep", "--seed", "2", "--small", "--quiet",
                 "--physics-truth", "pileup=1.4,added_mass_scale=0.9"]) == 0
    out = tmp_path / "out"
    assert main(["fit", str(run), "--params", "added_mass_scale,pileup", "--out", str(out),
                 "--root", str(tmp_path), "--workers", "2", "--bootstrap", "0",
                 "--holdout", "none"]) == 0
    doc = json.loads((out / "fit.json").read_text())
    for name, other in (("added_mass_scale", "pileup"), ("pileup", "added_mass_scale")):
        c = doc["coefficients"][name]
        assert c["identifiable"] is False
        assert c["value"] is None and c["std"] is None and c["ci95"] is None
        assert f"degenerate with {other}" in c["reason"]
    assert "not identifiable" in capsys.readouterr().out


def test_bad_input_is_one_line(tmp_path, capsys):
    run = make_run(tmp_path, name="no-camera")            # a run without an under-water track
    out = tmp_path / "out"
    assert main(["fit", str(run), "--params", "crossflow_cd,drag", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "unknown model coefficient 'drag'" in err
    assert main(["fit", str(run), "--params", "crossflow_cd", "--out", str(out), "--root",
                 str(tmp_path), "--workers", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "run.toml" in err and "no under-water track" in err
    assert not out.exists()
    assert main(["fit", str(run), "--out", str(out)]) == 2
    assert "--params" in capsys.readouterr().err
    assert main(["synth", str(tmp_path / "s"), "--physics-truth", "drag=1.0"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--physics-truth" in err and "unknown model coefficient" in err
    assert not (tmp_path / "s").exists()


def test_validate_uses_the_fitted_values_and_says_so(recovery, tmp_path):
    rc, doc, out = recovery
    run = make_run(tmp_path, name="fitted")
    text = (run / "run.toml").read_text()
    (run / "run.toml").write_text(text + f'\n[model]\ncoefficients = "{out / "fit.json"}"\n')
    root = tmp_path / "root"
    assert main(["validate", str(run), "--root", str(root), "--mc", "0", "--quiet"]) == 0
    prov = json.loads((root / "data/processed/fitted/provenance.json").read_text())
    used = prov["model_coefficients"]["values"]
    assert used == {k: doc["coefficients"][k]["value"] for k in TRUTH}
    html = (root / "reports/fitted/report.html").read_text()
    assert "Named coefficients fitted on runs" in html and "crossflow_cd = " in html
    # the same run with the defaults simulates differently
    plain = make_run(tmp_path / "plain", name="fitted")
    assert main(["validate", str(plain), "--root", str(tmp_path / "root2"), "--mc", "0",
                 "--quiet"]) == 0
    a = pd.read_csv(root / "data/processed/fitted/sim.csv")
    b = pd.read_csv(tmp_path / "root2/data/processed/fitted/sim.csv")
    assert np.max(np.abs(a["theta_deg"] - b["theta_deg"])) > 0.1


def test_model_coefficients_that_are_not_a_fit_are_one_line(tmp_path, capsys):
    run = make_run(tmp_path, name="badfit")
    text = (run / "run.toml").read_text()
    (run / "run.toml").write_text(text + '\n[model]\ncoefficients = "fit.json"\n')
    assert main(["validate", str(run), "--root", str(tmp_path), "--mc", "0", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "fit.json" in err and "[model] coefficients" in err
    (run / "fit.json").write_text('{"coefficients": {"crossflow_cd": {"identifiable": true, '
                                  '"value": -1}}}')
    assert main(["validate", str(run), "--root", str(tmp_path), "--mc", "0", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "fit.json" in err and "crossflow_cd must be in" in err
