"""Synthetic runs (pipeline.synth): truth consistency, rendering, logs, CLI.

Oracles: the definitions of docs/formats.md (world frame, head/tail/CG, slope),
the paper's Eqs. 23-25 (exact ballistic flight on shore), the published entry
state and Table 1 (its scatter, about 0.3 deg and 18 mm, is given in the model
notes), finite differences of the truth positions for the specific force.
"""

from __future__ import annotations

import ast
import hashlib
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline.config import load_run
from pipeline.synth import (SCENARIOS, entry_state_json, make_scenario, render_frame, truth_row,
                            truth_rows, write_run)
from pipeline.ioutil import write_csv
from pipeline.synth.accel import ENTRY_LOG_TIME_NS, accel_signal, write_accel
from pipeline.synth.runfolder import TRUTH_COLUMNS
from pipeline.synth.scenarios import fit_paper_table, paper_fit

TABLE1 = Path(__file__).resolve().parents[1] / "data/raw/paper-30deg-0.7MPa/reference/table1.csv"
SMALL = dict(scale=0.25, onshore_s=0.04, underwater_s=0.03)


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "murky"
    files = write_run(out, make_scenario("murky", 5, **SMALL))
    return out, files


def _hashes(folder: Path) -> dict:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def test_same_seed_gives_identical_files(small_run, tmp_path):
    out, _ = small_run
    again = tmp_path / "again"
    write_run(again, make_scenario("murky", 5, **SMALL))
    assert _hashes(out) == _hashes(again)
    other = tmp_path / "other"
    write_run(other, make_scenario("murky", 6, **SMALL))
    assert _hashes(other)["onshore.mp4"] != _hashes(out)["onshore.mp4"]


def test_run_folder_is_complete_and_loads(small_run):
    out, files = small_run
    for name in ("run.toml", "onshore.mp4", "underwater.mp4", "accel.mcap", "truth/onshore.csv",
                 "truth/underwater.csv", "truth/entry_state.json", "truth/accel.json", "truth/provenance.json",
                 "reference/table.csv"):
        assert name in files and files[name] > 0, name
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary left
    cfg = load_run(out)
    assert cfg.synthetic
    assert set(cfg.cameras) == {"onshore", "underwater"}
    assert cfg.accelerometer.topic == "/accel"
    assert cfg.accelerometer.entry_log_time_ns == ENTRY_LOG_TIME_NS
    assert cfg.reference.entry_state["theta_deg"] == pytest.approx(
        json.loads((out / "truth/entry_state.json").read_text())["theta_deg"], abs=1e-12)


def test_videos_open_at_stated_fps_and_frame_count(small_run):
    import cv2

    out, _ = small_run
    cfg = load_run(out)
    for name, cam in cfg.cameras.items():
        cap = cv2.VideoCapture(str(cam.video))
        assert cap.isOpened()
        assert cap.get(cv2.CAP_PROP_FPS) == pytest.approx(cam.fps)
        n_truth = len(pd.read_csv(out / "truth" / f"{name}.csv"))
        n = 0
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            n += 1
        assert n == n_truth


def _check_rows(df: pd.DataFrame, travel: int, length_m: float, cg_m: float):
    hx, hy, tx, ty = (df[c].to_numpy() for c in ("head_x_mm", "head_y_mm", "tail_x_mm", "tail_y_mm"))
    # CG on the tail-head segment at cg/L (definition, docs/formats.md)
    f = cg_m / length_m
    assert np.allclose(df["cg_x_mm"], tx + f * (hx - tx), atol=1e-6)
    assert np.allclose(df["cg_y_mm"], ty + f * (hy - ty), atol=1e-6)
    assert np.allclose(np.hypot(hx - tx, hy - ty), 1000 * length_m, atol=1e-6)
    # slope below the direction of travel, unwrapped
    slope = np.degrees(np.unwrap(np.arctan2(-(hy - ty), travel * (hx - tx))))
    assert np.allclose(slope, df["slope_deg"], atol=1e-9)
    assert df["visible"].between(0, 1).all()


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_truth_rows_consistent(name):
    sc = make_scenario(name, 2)
    for cname, cam in sc.cameras.items():
        df = pd.DataFrame(truth_rows(sc, cname))
        assert len(df) == cam.n_frames
        assert np.allclose(df["t_s"], cam.t0_s + np.arange(cam.n_frames) / cam.fps, atol=1e-12)
        _check_rows(df, cam.travel, sc.length_m, sc.cg_from_tail_m)
        assert 2.0 <= cam.mm_per_px <= 8.0
        assert (cam.width, cam.height) in ((1024, 1024), (1280, 800))
    on = sc.cameras["onshore"]
    vis = pd.DataFrame(truth_rows(sc, "onshore"))["visible"].to_numpy()
    assert vis[0] == 1.0 and vis[-1] < 1.0  # whole in flight, partly hidden after entry
    uw = pd.DataFrame(truth_rows(sc, "underwater"))["visible"].to_numpy()
    assert uw[0] < 0.05 and uw.max() > 0.9  # nose only at entry, whole body later
    assert on.t0_s < 0 < on.frame_time(on.n_frames - 1)


def test_onshore_truth_is_exactly_ballistic():
    # Eqs. 23-25: X linear, Y quadratic with -g, slope linear, for every frame t <= 0
    sc = make_scenario("steep", 4)
    cam = sc.camera("onshore")
    df = pd.DataFrame(truth_rows(sc, "onshore"))
    air = df[df["t_s"] <= 0]
    t = air["t_s"].to_numpy()
    px = np.polyfit(t, air["cg_x_mm"], 1)
    py = np.polyfit(t, air["cg_y_mm"], 2)
    ps = np.polyfit(t, air["slope_deg"], 1)
    assert np.abs(np.polyval(px, t) - air["cg_x_mm"]).max() < 1e-6
    assert np.abs(np.polyval(py, t) - air["cg_y_mm"]).max() < 1e-6
    assert np.abs(np.polyval(ps, t) - air["slope_deg"]).max() < 1e-9
    assert 2 * py[0] == pytest.approx(-1000 * sc.g_ms2, rel=1e-9)
    assert cam.travel * px[0] == pytest.approx(1000 * sc.entry.vx_ms, rel=1e-9)
    assert np.polyval(np.polyder(py), 0.0) == pytest.approx(-1000 * sc.entry.vy_ms, rel=1e-9)
    assert ps[0] == pytest.approx(sc.entry.omega_degs, rel=1e-9)


@pytest.mark.parametrize("name", ["paper", "shallow"])
def test_water_path_continuous_with_flight(name):
    sc = make_scenario(name, 0)
    s = sc.truth.state(np.array([-1e-9, 1e-9]))
    # continuous in position, velocity, slope, pitch rate; also in acceleration (the water
    # loads build from the free-flight value instead of jumping at the entry)
    for key, tol in (("x", 1e-7), ("y", 1e-7), ("vx", 1e-5), ("vy", 1e-5), ("theta", 1e-8),
                     ("omega", 1e-5), ("ax", 1e-2), ("ay", 1e-2), ("omega_dot", 1e-1)):
        assert abs(s[key][1] - s[key][0]) < tol, key
    # the nose tip is on the water line at t = 0 (definition of the entry state)
    es = entry_state_json(sc)
    assert es["nose_y_mm"] == pytest.approx(sc.camera("onshore").water_line_y_mm, abs=1e-9)


def test_paper_entry_state_is_published():
    es = entry_state_json(make_scenario("paper", 0))
    assert (es["vx_ms"], es["vy_ms"], es["omega_degs"], es["theta_deg"]) == (21.7, 19.48, 25.43,
                                                                              59.93)
    # published alpha 18.02 is theta - atan(vy/vx) = 18.016 rounded to 0.01 deg
    assert es["alpha_deg"] == pytest.approx(18.02, abs=0.005)
    assert es["t_in_s"] == 0.0  # cameras' clock: t = t0_s + frame / fps from the entry


def test_paper_underwater_truth_passes_through_table1():
    # tolerance: Table 1's own scatter about a smooth fit, 0.3 deg and 18 mm (model notes),
    # with a margin of 2x for the slope and 1.4x for the CG
    sc = make_scenario("paper", 0)
    tab = pd.read_csv(TABLE1)
    frames = np.round(tab["t_s"].to_numpy() * 1000).astype(int)
    df = pd.DataFrame(truth_rows(sc, "underwater", frames))
    ds = df["slope_deg"].to_numpy() - tab["slope_deg"].to_numpy()
    dx = df["cg_x_mm"].to_numpy() - tab["x_mm"].to_numpy()
    dy = df["cg_y_mm"].to_numpy() - tab["y_mm"].to_numpy()
    assert math.sqrt(np.mean(ds**2)) < 0.6
    assert math.sqrt(np.mean(dx**2 + dy**2)) < 25.0
    assert sc.camera("underwater").travel == -1  # Table 1's X runs against the travel


def test_specific_force_matches_finite_differences():
    sc = make_scenario("paper", 0)
    tr = sc.truth
    station = sc.sensor_from_tail_m
    t = np.array([-0.05, 0.01, 0.03, 0.07, 0.12])
    h = 1e-5
    x0, y0 = tr.points(t, station)
    xp, yp = tr.points(t + h, station)
    xm, ym = tr.points(t - h, station)
    ax = (xp - 2 * x0 + xm) / h**2
    ay = (yp - 2 * y0 + ym) / h**2 + sc.g_ms2  # minus gravity (0, -g)
    th = tr.state(t)["theta"]
    along = ax * np.cos(th) - ay * np.sin(th)
    across = ax * np.sin(th) + ay * np.cos(th)
    fa, fr = tr.specific_force(t, station)
    assert np.allclose(fa, along, atol=2e-2)  # m/s^2; FD truncation ~h^2 * 4th derivative
    assert np.allclose(fr, across, atol=2e-2)
    # free flight: only the centripetal term -xi omega^2 along the axis remains
    xi = station - sc.cg_from_tail_m
    assert fa[0] == pytest.approx(-xi * math.radians(sc.entry.omega_degs) ** 2, abs=1e-9)
    assert fr[0] == pytest.approx(0.0, abs=1e-9)


def test_accel_json_peaks_are_the_clean_signal_extremes(small_run):
    out, _ = small_run
    peaks = json.loads((out / "truth/accel.json").read_text())
    sc = make_scenario("murky", 5, **SMALL)
    sig = accel_signal(sc)
    sel = (sig.t_s >= 0) & (sig.t_s <= 0.16)
    radial_g = sig.clean_ms2[sel, 1] / 9.80665
    i = np.argmax(np.abs(radial_g))
    assert peaks["peak_radial_g"] == pytest.approx(radial_g[i], abs=1e-6)
    assert peaks["peak_radial_time_s"] == pytest.approx(sig.t_s[sel][i], abs=1e-9)
    assert peaks["sample_rate_hz"] >= 10000
    assert all(3000 <= r["frequency_hz"] <= 5000 for r in peaks["ringing"])


@pytest.mark.parametrize("fmt", ["json", "ros2"])
def test_mcap_reads_back_through_pipeline_reader(tmp_path, fmt):
    from pipeline.sensors import read_accel_mcap

    sc = make_scenario("paper", 1)
    path = tmp_path / f"a_{fmt}.mcap"
    sig = write_accel(sc, path, fmt)
    log = read_accel_mcap(path, "/accel")
    assert log.encoding == fmt
    assert log.message_count == len(sig.t_s)
    assert log.sample_rate_hz == pytest.approx(sc.accel_rate_hz)
    # JSON stores 5 decimals of m/s^2; CDR stores float64
    tol = 1e-5 if fmt == "json" else 1e-12
    assert np.abs(log.ax_ms2 - sig.meas_ms2[:, 0]).max() <= tol
    assert np.abs(log.ay_ms2 - sig.meas_ms2[:, 1]).max() <= tol
    i0 = int(np.argmin(np.abs(sig.t_s)))
    assert log.t_s[i0] == pytest.approx(ENTRY_LOG_TIME_NS / 1e9, abs=1e-12)
    assert log.metadata["waterentry"]["entry_log_time_ns"] == str(ENTRY_LOG_TIME_NS)


def test_ringing_and_noise_are_removable():
    # the logged radial signal minus the clean truth is the added part: zero-mean and
    # carrying its power above 3 kHz after the entry
    sc = make_scenario("paper", 0)
    sig = accel_signal(sc)
    sel = (sig.t_s > 0) & (sig.t_s < 0.05)
    extra = sig.meas_ms2[sel, 1] - sig.clean_ms2[sel, 1]
    spec = np.abs(np.fft.rfft(extra)) ** 2
    f = np.fft.rfftfreq(extra.size, 1 / sc.accel_rate_hz)
    assert spec[(f >= 3000) & (f <= 5000)].sum() > 0.5 * spec.sum()


def test_render_frame_shows_body_where_truth_says():
    sc = make_scenario("paper", 0, scale=0.5)
    cam = sc.camera("onshore")
    i = 100
    img = render_frame(sc, "onshore", i)
    assert img.shape == (cam.height, cam.width, 3) and img.dtype == np.uint8
    assert np.array_equal(img, render_frame(sc, "onshore", i))  # random access, deterministic
    row = truth_row(sc, "onshore", i)
    u = row["cg_x_mm"] / cam.mm_per_px + cam.origin_px[0]
    v = cam.origin_px[1] - row["cg_y_mm"] / cam.mm_per_px
    gray = img.mean(axis=2)
    body = gray[int(round(v)) - 1:int(round(v)) + 2, int(round(u)) - 1:int(round(u)) + 2].mean()
    sky = gray[int(round(v)) - 40:int(round(v)) - 30, int(round(u)) - 5:int(round(u)) + 5].mean()
    assert body < sky - 40
    # anti-aliasing: the noise-free silhouette edge holds intermediate levels
    clean = render_frame(sc, "onshore", i, noise=False).mean(axis=2)
    patch = clean[int(v) - 20:int(v) + 20, int(u) - 20:int(u) + 20]
    assert np.mean((patch > body + 10) & (patch < sky - 10)) > 0.02


def test_underwater_frame_has_reflection_and_bubbles():
    sc = make_scenario("paper", 0, scale=0.5)
    cam = sc.camera("underwater")
    img = render_frame(sc, "underwater", 60, noise=False).mean(axis=2)
    empty = render_frame(sc, "underwater", 0, noise=False).mean(axis=2)
    below = img[int(cam.v_y0) + 2:]
    assert below.max() > empty[int(cam.v_y0) + 2:].max() + 40  # bright bubble cloud
    above = img[:int(cam.v_y0) - 2]
    assert np.abs(above - empty[:int(cam.v_y0) - 2]).max() > 20  # the reflection moves


def test_synth_does_not_use_the_simulator():
    # validation against the project's own dynamics would be circular (issue 3); the one
    # exception is physics.py, the truth of `synth --physics-truth` (issue 18: a fit needs
    # a truth made by the model), which the others import only inside a function
    pkg = Path(__file__).resolve().parents[1] / "pipeline" / "synth"
    for src in pkg.glob("*.py"):
        if src.name == "physics.py":
            continue
        tree = ast.parse(src.read_text())
        top = {id(n) for n in tree.body}
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module:
                mod = node.module
            elif isinstance(node, ast.Import):
                mod = node.names[0].name
            else:
                continue
            if mod == "pipeline.synth.physics":
                assert id(node) not in top, f"{src.name} imports physics at module level"
                continue
            if mod.startswith("pipeline.model") or mod.startswith("pipeline.simulat"):
                assert mod == "pipeline.model.geometry", f"{src.name} imports {mod}"


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "pipeline", "synth", *args],
                          capture_output=True, text=True)


def test_cli_unknown_scenario_one_line_error(tmp_path):
    out = _cli(str(tmp_path / "x"), "--scenario", "nope", "--quiet")
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "unknown scenario 'nope'" in lines[0] and "paper" in lines[0]
    assert not (tmp_path / "x").exists()


def _cli_inproc(capsys, *args):
    from pipeline.cli import main

    code = main(["synth", *args])
    return code, capsys.readouterr().err


def test_cli_unwritable_folder_one_line_error(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    code, err = _cli_inproc(capsys, str(blocker / "run"), "--scenario", "steep", "--small",
                            "--quiet")
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "cannot write the run folder" in lines[0]
    assert str(blocker / "run") in lines[0]


def test_cli_bad_scale_one_line_error(tmp_path, capsys):
    code, err = _cli_inproc(capsys, str(tmp_path / "x"), "--scale", "3", "--quiet")
    assert code == 2 and "--scale" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


def test_paper_run_keeps_published_reference(tmp_path):
    # the shipped run.toml's published sections must survive regeneration (issue 3)
    from pipeline.sensors import read_accel_mcap

    out = tmp_path / "paper"
    write_run(out, make_scenario("paper", 0, **SMALL), accel_format="ros2")
    cfg = load_run(out)
    shipped = load_run(TABLE1.parents[1])
    assert cfg.vehicle == shipped.vehicle and cfg.water == shipped.water
    assert cfg.simulation == shipped.simulation and cfg.tolerances == shipped.tolerances
    assert cfg.reference.entry_state == shipped.reference.entry_state
    assert (cfg.reference.peak_radial_g, cfg.reference.peak_time_s) == (-25.0, 0.07)
    assert (out / "reference/table1.csv").read_bytes() == TABLE1.read_bytes()
    assert "rendering of published data" in cfg.description.lower()
    assert "not a recording" in cfg.description.lower()
    log = read_accel_mcap(cfg.accelerometer.mcap, cfg.accelerometer.topic)
    assert log.encoding == "ros2"
    # a short on-shore window still leaves >= 5 sampled frames in the air
    on = cfg.camera("onshore")
    assert -on.t0_s * on.fps / on.sample_every >= 5


def test_shipped_run_truth_matches_generator(tmp_path):
    # the committed truth files are, byte for byte, what `waterentry synth
    # --scenario paper --seed 0` writes: the under-water path comes from the
    # stored Table 1 fit, not from a refit whose last digits follow the LAPACK
    run = TABLE1.parents[1]
    sc = make_scenario("paper", 0)
    for cname in ("onshore", "underwater"):
        df = pd.DataFrame(truth_rows(sc, cname), columns=TRUTH_COLUMNS)
        write_csv(tmp_path / f"{cname}.csv", df)
        assert (tmp_path / f"{cname}.csv").read_bytes() == (run / f"truth/{cname}.csv").read_bytes()
    es = json.loads((run / "truth/entry_state.json").read_text())
    assert es == json.loads(json.dumps(entry_state_json(sc)))
    cfg = load_run(run)
    assert cfg.synthetic and cfg.camera("onshore").sample_every == 50


@pytest.mark.parametrize("name,cam_name,frame", [("paper", "onshore", 120), ("steep", "onshore", 60),
                                                 ("shallow", "underwater", 80)])
def test_silhouette_area_and_centroid_are_exact(name, cam_name, frame):
    # oracle: the projected area 2 * integral R ds and its centroid on the axis (Eq. 1 body);
    # tolerance: edge pixels are sampled 4 x 4, about 1/16 px^2 per edge pixel at random
    from scipy.integrate import quad

    from pipeline.synth.render import _body_layer, _static

    sc = make_scenario(name, 0)
    cam = sc.camera(cam_name)
    t = float(cam.frame_time(frame))
    v0, v1, u0, u1, alpha, _ = _body_layer(sc, cam, _static(sc, cam), np.array([t]))
    L = sc.length_m
    area = 2 * quad(lambda x: float(sc.shape.radius(x)), 0, L, points=[0.225, 1.6268], limit=200)[0]
    moment = 2 * quad(lambda x: x * float(sc.shape.radius(x)), 0, L, points=[0.225, 1.6268],
                      limit=200)[0]
    px_m = cam.mm_per_px / 1000
    assert alpha.sum() * px_m**2 == pytest.approx(area, rel=2e-3)
    vv, uu = np.mgrid[v0:v1, u0:u1]
    uc, vc = (alpha * uu).sum() / alpha.sum(), (alpha * vv).sum() / alpha.sum()
    eu, ev = cam.to_px(*sc.truth.points(np.array([t]), moment / area))
    assert math.hypot(uc - eu[0], vc - ev[0]) < 0.05  # px


def test_cli_negative_seed_one_line_error(tmp_path, capsys):
    code, err = _cli_inproc(capsys, str(tmp_path / "x"), "--seed", "-1", "--quiet")
    assert code == 2 and "--seed" in err and len(err.strip().splitlines()) == 1


def test_cfc60_of_the_log_recovers_the_clean_signal():
    # issue 3: the ringing and noise are what a CFC filter removes; oracle: the same
    # CFC 60 filter (pipeline.sensors) applied to the clean truth; tolerance 0.2 g,
    # under 1 % of the -23 g radial peak, against ringing of several g before filtering
    from pipeline.sensors import cfc_filter

    sc = make_scenario("paper", 0)
    sig = accel_signal(sc)
    inner = (sig.t_s > -0.09) & (sig.t_s < 0.19)  # away from the record's ends
    for j in (0, 1):
        raw = np.abs(sig.meas_ms2[:, j] - sig.clean_ms2[:, j])[inner].max() / 9.80665
        fm = cfc_filter(sig.meas_ms2[:, j], sc.accel_rate_hz, 60)
        fc = cfc_filter(sig.clean_ms2[:, j], sc.accel_rate_hz, 60)
        assert raw > 2.0
        assert np.abs(fm - fc)[inner].max() / 9.80665 < 0.2


def test_failure_midway_leaves_no_partial_run(tmp_path, monkeypatch):
    import pipeline.synth.runfolder as rf

    real = rf.render_frame

    def failing(sc, cam, i):
        if cam == "underwater" and i == 3:
            raise RuntimeError("injected failure")
        return real(sc, cam, i)

    monkeypatch.setattr(rf, "render_frame", failing)
    out = tmp_path / "new"
    with pytest.raises(RuntimeError):
        rf.write_run(out, make_scenario("steep", 0, scale=0.25, onshore_s=0.03, underwater_s=0.02))
    assert not out.exists()
    existing = tmp_path / "old"
    existing.mkdir()
    (existing / "keep.txt").write_text("x")
    with pytest.raises(RuntimeError):
        rf.write_run(existing, make_scenario("steep", 0, scale=0.25, onshore_s=0.03,
                                             underwater_s=0.02))
    assert sorted(p.name for p in existing.iterdir()) == ["keep.txt"]


def test_provenance_hashes_match_the_files(small_run):
    out, _ = small_run
    prov = json.loads((out / "truth/provenance.json").read_text())
    assert prov["scenario"] == "murky" and prov["seed"] == 5
    assert prov["options"] == SMALL
    assert set(prov["sha256"]) == set(_hashes(out)) - {"truth/provenance.json"}
    for name, digest in prov["sha256"].items():
        assert hashlib.sha256((out / name).read_bytes()).hexdigest() == digest, name
    assert "/" not in prov["command"].split()[2]  # no machine path in the outputs


def test_silhouette_in_view_is_stricter_than_the_axis():
    # oracle: geometry. The whole outline in view implies the whole axis in
    # view; just after full immersion the axis is under water while the upper
    # corner of the stern face (r_face = R / 2 off the axis) is still above it
    from pipeline.synth.scenarios import silhouette_in_view

    sc = make_scenario("shallow", 0)
    cam = sc.camera("underwater")
    ks = np.arange(0, cam.n_frames, 2)
    sil = silhouette_in_view(sc, cam, cam.frame_time(ks))
    vis = pd.DataFrame(truth_rows(sc, "underwater", ks))["visible"].to_numpy()
    assert not np.any(sil & (vis < 1.0))
    first_axis = int(np.argmax(vis >= 1.0))
    assert not sil[first_axis] and sil[first_axis + 1:][vis[first_axis + 1:] >= 1.0].any()
    # that frame: the stern face's upper corner is above the free surface
    s = sc.truth.state(cam.frame_time(ks[first_axis:first_axis + 1]))
    th = float(s["theta"][0])
    r_face = float(sc.shape.radius(np.array([0.0]))[0])
    y_tail = float(s["y"][0]) + sc.cg_from_tail_m * math.sin(th)
    assert y_tail < 0.0 and y_tail + r_face * abs(math.cos(th)) > 0.0


def test_stored_paper_fit_is_the_table1_fit():
    # paper_path.json holds the result of fit_paper_table(); a refit agrees to
    # the conditioning of the penalised KKT solve (smoothing weights 1e-9:
    # relative differences of ~1e-11 between LAPACK builds were seen), far
    # below anything a camera resolves (1e-6 mm, 1e-9 deg)
    stored, fresh = paper_fit(), fit_paper_table()
    t = np.linspace(0.0, 0.2, 201)
    a, b = stored.truth.state(t), fresh.truth.state(t)
    assert np.max(np.abs(a["x"] - b["x"])) < 1e-9
    assert np.max(np.abs(a["y"] - b["y"])) < 1e-9
    assert np.max(np.abs(np.degrees(a["theta"] - b["theta"]))) < 1e-9
    assert abs(stored.x_offset_mm - fresh.x_offset_mm) < 1e-6
    assert abs(stored.y_offset_mm - fresh.y_offset_mm) < 1e-6
    assert abs(stored.slope_rms_deg - fresh.slope_rms_deg) < 1e-9


def test_videos_only_renders_the_videos_and_nothing_else(steep_small, tmp_path):
    run = tmp_path / "run"      # a copy of the session's `synth steep --seed 3 --small` run
    shutil.copytree(steep_small, run)
    cli = [sys.executable, "-m", "pipeline", "synth", str(run), "--scenario", "steep",
           "--seed", "3", "--small", "--quiet"]
    before = {p.relative_to(run): (p.read_bytes(), p.stat().st_mtime_ns)
              for p in run.rglob("*") if p.is_file()}
    for name in ("onshore.mp4", "underwater.mp4"):
        (run / name).unlink()
    r = subprocess.run(cli + ["--videos-only"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stderr == ""
    after = {p.relative_to(run): (p.read_bytes(), p.stat().st_mtime_ns)
             for p in run.rglob("*") if p.is_file()}
    assert after.keys() == before.keys()
    for rel, (data, mtime) in before.items():
        assert after[rel][0] == data, rel
        if rel.suffix != ".mp4":
            assert after[rel][1] == mtime, f"{rel} was rewritten"
    # a recorded hash that does not match is said, in one line per video
    prov = run / "truth/provenance.json"
    d = json.loads(prov.read_text())
    d["sha256"]["underwater.mp4"] = "0" * 64
    prov.write_text(json.dumps(d))
    r = subprocess.run(cli + ["--videos-only"], capture_output=True, text=True)
    assert r.returncode == 0
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "underwater.mp4" in lines[0] and "differ" in lines[0]


def test_videos_only_needs_a_run_folder(tmp_path):
    r = subprocess.run([sys.executable, "-m", "pipeline", "synth", str(tmp_path / "none"),
                        "--videos-only", "--quiet"], capture_output=True, text=True)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert "run.toml" in r.stderr
    assert not (tmp_path / "none").exists()
