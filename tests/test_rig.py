"""A real rig end to end: footage through a distorted, tilted lens, calibrated from
its board images, tracked, regressed and validated.

The run is synthetic scenario steep (seed 0, half size) whose on-shore camera
is a pinhole with barrel distortion (k1 = -0.25, k2 = 0.08) turned 12 deg in
yaw, 5 deg in tilt and 2 deg in roll (`synth --camera-model onshore`); its
truth is in world millimetres of the trajectory plane. Targets of the rig
issue: world head/tail RMS below one pixel's worth of the local scale, slope
RMS < 0.3 deg, the entry state within the on-shore targets (speed 0.5 %,
theta 0.2 deg, omega 2 deg/s).
"""

from __future__ import annotations

import json
import math
import shlex
import shutil

import numpy as np
import pandas as pd
import pytest

from pipeline.adapter import rectified
from pipeline.cli import main
from pipeline.config import load_run


@pytest.fixture(scope="module")
def rig_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("rig") / "run"
    assert main(["synth", str(run), "--scenario", "steep", "--seed", "0", "--small",
                 "--camera-model", "onshore", "--quiet"]) == 0
    rig = json.loads((run / "truth" / "rig_onshore.json").read_text())
    # the command the synth wrote, its glob expanded and its paths taken from the run folder
    args = [a for a in shlex.split(rig["calibrate"])[2:] if not a.endswith("*.png")]
    args = [str(run / a) if a.startswith("calibration/") or a == "run.toml" else a for a in args]
    views = sorted((run / "calibration" / "onshore" / "views").glob("*.png"))
    assert main(["calibrate", *map(str, views), *args, "--quiet"]) == 0
    return run


def test_run_toml_names_the_calibration(rig_run):
    cfg = load_run(rig_run)
    cam = cfg.camera("onshore")
    assert cam.calibration == (rig_run / "calibration" / "onshore.json").resolve()
    assert cam.mm_per_px is None and cam.origin_px is None
    doc = json.loads(cam.calibration.read_text())
    assert doc["reprojection_rms_px"] < 0.2 and doc["n_views"] >= 8


def test_tracked_in_world_millimetres(rig_run, tmp_path):
    out = tmp_path / "t.csv"
    assert main(["track", str(rig_run / "onshore.mp4"), "--run", str(rig_run), "--camera",
                 "onshore", "--every", "1", "--out", str(out), "--quiet"]) == 0
    tr = pd.read_csv(out)
    truth = pd.read_csv(rig_run / "truth" / "onshore.csv")
    m = tr.merge(truth, on="frame", suffixes=("", "_t"))
    view = rectified(load_run(rig_run).camera("onshore").calibration)
    s = view.mm_per_px
    # frames whose whole body lies inside the rectified view (and above the water)
    u0, v0 = view.origin_px
    margin = 0.12 * 1000 / s + 3  # the body's radius and the blur, in px
    inside = np.ones(len(m), bool)
    for end in ("head", "tail"):
        u = u0 + m[f"{end}_x_mm_t"] / s
        v = v0 - m[f"{end}_y_mm_t"] / s
        inside &= (u > margin) & (u < view.width - 1 - margin) & (v > margin) \
            & (v < view.height - 1 - margin)
    full = m[inside & (m["visible_t"] >= 0.999)]
    assert len(full) >= 50
    ok = full[full["ok"] == 1]
    assert len(ok) / len(full) >= 0.98
    eh = np.hypot(ok.head_x_mm - ok.head_x_mm_t, ok.head_y_mm - ok.head_y_mm_t) / s
    et = np.hypot(ok.tail_x_mm - ok.tail_x_mm_t, ok.tail_y_mm - ok.tail_y_mm_t) / s
    assert np.sqrt(np.mean(eh ** 2)) < 1.0 and np.sqrt(np.mean(et ** 2)) < 1.0
    assert np.sqrt(np.mean((ok.slope_deg - ok.slope_deg_t) ** 2)) < 0.3
    # and no ok row is wrong by more than 3 px
    assert max(eh.max(), et.max()) < 3.0


def test_entry_state_and_validate(rig_run, tmp_path):
    root = tmp_path / "root"
    assert main(["validate", str(rig_run), "--root", str(root), "--mc", "8", "--quiet"]) == 0
    name = rig_run.name
    es = json.loads((root / "data/processed" / name / "entry_state.json").read_text())
    tru = json.loads((rig_run / "truth" / "entry_state.json").read_text())
    v, vt = math.hypot(es["vx_ms"], es["vy_ms"]), math.hypot(tru["vx_ms"], tru["vy_ms"])
    assert abs(v / vt - 1) < 0.005
    assert abs(es["theta_deg"] - tru["theta_deg"]) < 0.2
    assert abs(es["omega_degs"] - tru["omega_degs"]) < 2.0
    html = (root / "reports" / name / "report.html").read_text(encoding="utf-8")
    assert "Camera calibration" in html and "calibration/onshore.json" in html


def test_a_recalibration_into_the_same_file_reruns_the_camera_stages(rig_run, tmp_path):
    # the calibration file is an input of the tracking and frame stages: a changed file
    # (same name) changes their keys, the video and run.toml unchanged
    from pipeline.stages import Options
    from pipeline.stages import catalog as C
    from pipeline.stages import frames, track
    from pipeline.stages.runner import Runner

    run = tmp_path / "run"
    shutil.copytree(rig_run, run)
    cfg = load_run(run)
    paths = C.Paths.for_run(cfg.root, tmp_path)
    runner = Runner(paths.processed, paths.root, quiet=True)
    opts = Options(quiet=True)

    def keys():
        sts = [*track.stages(cfg, paths, opts), *frames.stages(cfg, paths, opts)]
        return {st.name: runner.key(st) for st in sts
                if st.name in ("track_onshore", "frame_onshore")}

    paths.p(C.track("onshore")).parent.mkdir(parents=True, exist_ok=True)
    paths.p(C.track("onshore")).write_text("frame\n")
    before = keys()
    assert set(before) == {"track_onshore", "frame_onshore"}
    doc = json.loads(cfg.camera("onshore").calibration.read_text())
    doc["reprojection_rms_px"] = float(doc["reprojection_rms_px"]) + 0.01
    cfg.camera("onshore").calibration.write_text(json.dumps(doc))
    runner = Runner(paths.processed, paths.root, quiet=True)    # no hash cached
    after = keys()
    assert all(after[k] != before[k] for k in before)
