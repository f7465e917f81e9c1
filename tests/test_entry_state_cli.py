"""`waterentry entry-state` end to end on synthetic tracks written as CSV.

Oracle: exact ballistic kinematics (the paper's published entry state) with
seeded noise on the points; bad inputs must give one line on stderr, exit 2
and no output file.
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pandas as pd
import pytest

from conftest import camera_section, run_toml
from pipeline.cli import main
from pipeline.kinematics import STATE_KEYS, ballistic_pose, cg_and_slope, state_at_entry

L_M, CG_M, G = 2.0, 1.08, 9.81
def make_run(tmp_path, travel=1, wl=-250.0):
    p = tmp_path / "run.toml"
    p.write_text(run_toml("cli-test", {"water": {"g_ms2": 9.81}, "camera.onshore": camera_section(
        "onshore.mp4", 1000.0, 50, 4.0, [100.0, 900.0], wl, -0.5, travel=travel)},
        synthetic=True))
    return p


def make_track(tmp_path, seed=0, travel=1, wl=-250.0, t0=-0.525, t1=0.05, sigma_mm=2.0,
               name="track.csv"):
    """A dense track (every frame) of the paper's entry state, nose at the line at t = 0.

    Frames every 1 ms from t0 = -0.525 s: the paper's samples (every 50 frames) fall
    at -0.525, ..., -0.025 s (11 in the air) and +0.025 s (in the water)."""
    rng = np.random.default_rng(seed)
    th = math.radians(59.93)
    e = np.array([travel * math.cos(th), -math.sin(th)])
    cg = np.array([1.2, wl * 1e-3]) - (L_M - CG_M) * e
    p = np.array([cg[0], 21.7, cg[1], 19.48, th, math.radians(25.43), L_M])
    frame = np.arange(int(round((t1 - t0) * 1000)) + 1)
    t = t0 + frame / 1000.0
    h, tl, _, _ = ballistic_pose(p, t, CG_M / L_M, travel, G)
    h = h * 1e3 + rng.normal(0, sigma_mm, h.shape)
    tl = tl * 1e3 + rng.normal(0, sigma_mm, tl.shape)
    c, s = cg_and_slope(h, tl, CG_M / L_M, travel)
    df = pd.DataFrame({"t_s": t, "frame": frame, "head_x_mm": h[:, 0], "head_y_mm": h[:, 1],
                       "tail_x_mm": tl[:, 0], "tail_y_mm": tl[:, 1], "cg_x_mm": c[:, 0],
                       "cg_y_mm": c[:, 1], "slope_deg": s, "ok": 1, "reason": "",
                       "visible": 1.0})
    path = tmp_path / name
    df.to_csv(path, index=False)
    truth = state_at_entry(p, wl * 1e-3, CG_M / L_M, travel, G, -0.1, 0.1)
    return path, df, truth


@pytest.mark.parametrize("travel", [1, -1])
def test_cli_writes_the_state(tmp_path, capsys, travel):
    run = make_run(tmp_path, travel)
    track, _, truth = make_track(tmp_path, travel=travel)
    out = tmp_path / "out" / "entry_state.json"
    assert main(["entry-state", str(track), "--run", str(run), "--out", str(out)]) == 0
    es = json.loads(out.read_text())
    for k in STATE_KEYS:
        assert k in es and f"{k}_std" in es
    assert es["sampling"] == "paper" and es["sample_every"] == 50 and es["n_samples"] == 11
    # issue targets (paper sampling): speed 0.5 %, theta 0.2 deg, omega 2 deg/s, t_in 1 ms
    i = {k: j for j, k in enumerate(STATE_KEYS)}
    v, vt = math.hypot(es["vx_ms"], es["vy_ms"]), math.hypot(truth[i["vx_ms"]], truth[i["vy_ms"]])
    assert abs(v - vt) / vt < 0.005
    assert es["theta_deg"] == pytest.approx(truth[i["theta_deg"]], abs=0.2)
    assert es["omega_degs"] == pytest.approx(truth[i["omega_degs"]], abs=2.0)
    assert es["t_in_s"] == pytest.approx(0.0, abs=1e-3)
    assert es["source"] == "measured"
    prov = json.loads((out.parent / "entry_state_provenance.json").read_text())
    assert prov["track"] == "track.csv" and prov["camera"] == "onshore"
    for f in (out, out.parent / "entry_state_provenance.json"):
        assert str(tmp_path) not in f.read_text()  # no machine paths in outputs
    printed = json.loads(capsys.readouterr().out)
    assert printed["theta_deg"] == es["theta_deg"]


def test_cli_all_frames(tmp_path):
    run = make_run(tmp_path)
    track, _, _ = make_track(tmp_path)
    out = tmp_path / "es.json"
    assert main(["entry-state", str(track), "--run", str(run), "--all-frames", "--out",
                 str(out), "--quiet"]) == 0
    es = json.loads(out.read_text())
    assert es["sampling"] == "all_frames" and es["n_samples"] == 525


def _fails(tmp_path, capsys, track, pattern, run=None):
    run = run or make_run(tmp_path)
    out = tmp_path / "bad.json"
    rc = main(["entry-state", str(track), "--run", str(run), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    assert re.search(pattern, err), err
    assert not out.exists()
    assert not list(tmp_path.glob(".bad.*"))  # no temporary left behind


def test_cli_bad_inputs(tmp_path, capsys):
    _fails(tmp_path, capsys, tmp_path / "missing.csv", r"missing\.csv: track not found")
    (tmp_path / "empty.csv").write_text("")
    _fails(tmp_path, capsys, tmp_path / "empty.csv", r"empty\.csv: track is empty")
    _, df, _ = make_track(tmp_path)
    df.rename(columns={"head_x_mm": "head_x_px", "head_y_mm": "head_y_px"}).to_csv(
        tmp_path / "px.csv", index=False)
    _fails(tmp_path, capsys, tmp_path / "px.csv",
           r"px\.csv: unknown track columns: missing head_x_mm, head_y_mm .*pixels")
    d = df.copy()
    d.loc[100, "tail_y_mm"] = np.nan
    d.to_csv(tmp_path / "nan.csv", index=False)
    _fails(tmp_path, capsys, tmp_path / "nan.csv", r"nan\.csv: 1 ok rows hold NaN .*frame 100")
    d = df.copy().astype({"t_s": object})
    d.loc[7, "t_s"] = "abc"
    d.to_csv(tmp_path / "txt.csv", index=False)
    _fails(tmp_path, capsys, tmp_path / "txt.csv", r"txt\.csv: column t_s is not numeric")
    d = df.copy()
    d["ok"] = 0
    d.loc[::50, "ok"] = 1
    d.loc[100:, "ok"] = 0
    d.to_csv(tmp_path / "few.csv", index=False)
    _fails(tmp_path, capsys, tmp_path / "few.csv",
           r"few\.csv: 2 usable samples .*need at least 3")
    # every sample below the water line
    _fails(tmp_path, capsys, make_track(tmp_path, name="wet.csv")[0],
           r"wet\.csv: all 12 selected samples .* below the water line y = 20000 mm",
           run=make_run(tmp_path, wl=20000.0))
    # nowhere near the water line: no crossing within reach
    _fails(tmp_path, capsys, make_track(tmp_path, name="far.csv")[0],
           r"far\.csv: the fitted head does not reach the water line y = -5000 mm within reach",
           run=make_run(tmp_path, wl=-5000.0))
