"""Tracking corpus (``waterentry synth --look random``): truth, families, codecs.

Oracles: the drawn silhouette itself (its coverage, filled at 4x and
area-averaged, reaches the truth's head and tail along the axis and covers the
body's planform area when the whole body is in view), the world-frame contract
of docs/formats.md (x_mm = (u - u0) mm_per_px, y_mm = (v0 - v) mm_per_px), the
frame count of the decoded video. No test here asserts the tracker's accuracy.
"""

from __future__ import annotations

import hashlib
import math
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

from pipeline.cli import main
from pipeline.synth.corpus import TRUTH_COLUMNS, make_clip, truth_rows
from pipeline.synth.corpus_run import write_corpus_run
from pipeline.synth.looks import ClipRenderer, fill_coverage
from pipeline.synth.names import CODECS, FAMILIES

SEEDS = (3, 11)


def _hashes(folder: Path) -> dict:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _clip_at(fps, **kw):
    seed = next(s for s in range(100) if make_clip(s, "normal", small=True).fps == fps)
    return seed, make_clip(seed, "normal", small=True, **kw)


@pytest.mark.parametrize("codec", list(CODECS))
@pytest.mark.parametrize("fps", [1000.0, 2000.0])
def test_same_seed_gives_identical_files_and_frames_read_back(tmp_path, codec, fps):
    # 2000 fps: FFmpeg's AVI muxer once kept 26 of 80 frames at that rate
    seed, clip = _clip_at(fps, codec=codec)
    a = write_corpus_run(tmp_path / "a", [clip], "test")
    write_corpus_run(tmp_path / "b", [make_clip(seed, "normal", small=True, codec=codec)], "test")
    assert _hashes(tmp_path / "a") == _hashes(tmp_path / "b")
    assert f"underwater{CODECS[codec]}" in a and "truth/underwater.csv" in a
    cap = cv2.VideoCapture(str(tmp_path / "a" / clip.video_name))
    frames = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        frames.append(img)
    truth = pd.read_csv(tmp_path / "a" / "truth" / "underwater.csv")
    assert len(frames) == clip.n_frames == len(truth)
    assert frames[0].shape == (clip.height, clip.width, 3)
    ren = ClipRenderer(clip)
    diff = [float(np.abs(f.astype(int) - ren.render(i).astype(int)).mean())
            for i, f in enumerate(frames)]
    if codec == "ffv1":   # lossless: the decoded frames are the rendered ones
        assert max(diff) == 0.0
    else:                 # lossy, but frame i is the rendered frame i
        assert max(diff) < 6.0


def test_different_seeds_differ():
    a, b = make_clip(1, small=True), make_clip(2, small=True)
    ra, rb = ClipRenderer(a).render(0), ClipRenderer(b).render(0)
    assert ra.shape != rb.shape or np.abs(ra.astype(int) - rb.astype(int)).mean() > 1.0


def _coverage_full(clip, ren, frame):
    """Coverage of the silhouette in the picture, on the camera's side of the surface."""
    cov, (u0, u1, v0, v1) = ren.coverage(frame, box=(0, clip.width, 0, clip.height))
    return cov * ren.side[v0:v1]


@pytest.mark.parametrize("family", list(FAMILIES))
@pytest.mark.parametrize("seed", SEEDS)
def test_every_family_renders_with_its_geometry(family, seed):
    clip = make_clip(seed, family, small=True)
    rows = pd.DataFrame(truth_rows(clip), columns=TRUTH_COLUMNS)
    assert len(rows) == clip.n_frames
    fv = rows["full_view"].to_numpy()
    ren = ClipRenderer(clip)
    for f in (0, clip.n_frames // 2, clip.n_frames - 1):
        img = ren.render(f)
        assert img.shape == (clip.height, clip.width, 3) and img.dtype == np.uint8
    slope = rows["slope_deg"].to_numpy()
    if family in ("normal", "pitchover"):
        assert fv.mean() >= 0.9
    if family == "pitchover":
        assert slope.min() < 90.0 < slope.max() and slope.max() >= 100.0
    if family == "closeup":
        assert 0.6 <= clip.length_px / clip.width <= 0.9
        assert fv[0] == 1 and fv[-1] == 0
    if family == "border":
        assert clip.border in ("top", "bottom", "left", "right")
        first, last = (fv[0], fv[-1]) if clip.direction == "enter" else (fv[-1], fv[0])
        assert first == 0 and last == 1
        # out of view past the named border at the far end
        f = 0 if clip.direction == "enter" else clip.n_frames - 1
        p = clip.outline(f)
        past = {"top": p[:, 1] < -0.5, "bottom": p[:, 1] > clip.height - 0.5,
                "left": p[:, 0] < -0.5, "right": p[:, 0] > clip.width - 0.5}[clip.border]
        assert past.all()
    if family == "surface":
        assert 0 < clip.v_water < clip.height
        assert fv[0] == 0 and fv[-1] == 1
        assert rows["visible"].iloc[0] == 0.0
        hv = rows["head_v_px"].to_numpy()
        assert hv[0] < clip.v_water < hv[-1]   # the nose comes in through the surface


@pytest.mark.parametrize("family", ["normal", "closeup", "border", "surface"])
def test_truth_pixel_columns_are_the_drawn_silhouette(family):
    clip = make_clip(7, family, small=True)
    ren = ClipRenderer(clip)
    rows = truth_rows(clip)
    area_px = clip.shape.planform_area_m2 * (1000.0 / clip.mm_per_px) ** 2
    x = np.linspace(0.0, clip.length_m, 200001)
    r2 = clip.shape.radius(x)
    s_c = float((r2 * x).sum() / r2.sum()) * 1000.0 / clip.mm_per_px
    checked = 0
    for r in rows[::3]:
        f = r["frame"]
        cov = _coverage_full(clip, ren, f)
        if r["full_view"]:
            # the whole planform is drawn in view: the outline filled at 16 x 16
            # samples a pixel has the body's area (polygon of the outline: 0.3 %),
            # the renderer's 4 x 4 fill within its sampling error
            fine = fill_coverage(clip.outline(f), clip.width, clip.height, ss=16)
            assert fine.sum() == pytest.approx(area_px, rel=3e-3)
            assert cov.sum() == pytest.approx(area_px, rel=1e-2)
            # the drawn body reaches the truth's head and tail along its axis
            (au, av), _ = clip.axis(math.radians(r["slope_deg"]))
            vv, uu = np.mgrid[0:clip.height, 0:clip.width]
            s = (uu - r["tail_u_px"]) * au + (vv - r["tail_v_px"]) * av
            m = cov > 0.05
            L = math.hypot(r["head_u_px"] - r["tail_u_px"], r["head_v_px"] - r["tail_v_px"])
            assert L == pytest.approx(clip.length_px, abs=1e-6)
            assert L - 1.5 < s[m].max() < L + 0.75 and -0.75 < s[m].min() < 1.5
            # first moments of the drawn outline, filled at 16 x 16 samples a pixel
            # (sampling error well below 0.02 px): its centroid lies on the truth's
            # axis at the planform's centroid station (int 2R x dx / int 2R dx)
            n = (uu - r["tail_u_px"]) * -av + (vv - r["tail_v_px"]) * au
            assert float((fine * s).sum() / fine.sum()) == pytest.approx(s_c, abs=0.02)
            assert abs(float((fine * n).sum() / fine.sum())) < 0.02
            checked += 1
        else:
            # not wholly in view: some of the planform is cut by a border or the surface
            assert cov.sum() < area_px * (1 - 1e-4) or r["visible"] < 1.0
        # world frame contract
        u0, v0 = clip.origin_px
        assert r["head_x_mm"] == pytest.approx((r["head_u_px"] - u0) * clip.mm_per_px)
        assert r["tail_y_mm"] == pytest.approx((v0 - r["tail_v_px"]) * clip.mm_per_px)
    assert checked >= 2


def test_full_view_at_the_water_line_and_a_border():
    clip = make_clip(7, "surface", small=True)
    rows = truth_rows(clip)
    for r in rows:
        p = clip.outline(r["frame"])
        below = p[:, 1] > clip.v_water
        inside = ((p[:, 0] >= -0.5) & (p[:, 0] <= clip.width - 0.5)
                  & (p[:, 1] >= -0.5) & (p[:, 1] <= clip.height - 0.5))
        assert r["full_view"] == int(np.all(below & inside))
    # the first frame wholly under water comes after the nose has crossed
    fv = np.array([r["full_view"] for r in rows])
    k = int(np.argmax(fv))
    assert k > 0 and fv[k - 1] == 0
    assert np.all(fv[k:] == 1)


def test_table_body_is_written_and_read_by_the_run(tmp_path):
    from pipeline.adapter import vision_camera
    from pipeline.config import load_run

    seed = next(s for s in range(40) if make_clip(s, "normal", small=True).shape_kind != "paper")
    clip = make_clip(seed, "normal", small=True)
    write_corpus_run(tmp_path, [clip], "test")
    cfg = load_run(tmp_path)
    assert cfg.vehicle.shape_csv is not None
    shape = vision_camera(cfg, "underwater").shape
    x = np.linspace(0, clip.length_m, 97)
    assert np.allclose(shape.radius(x), clip.shape.radius(x), atol=1e-6)
    cam = cfg.camera("underwater")
    assert cam.mm_per_px == clip.mm_per_px and cam.travel == clip.travel


def test_run_folder_goes_through_track(tmp_path):
    out = tmp_path / "run"
    assert main(["synth", str(out), "--look", "random", "--seed", "4", "--family", "normal",
                 "--small", "--quiet"]) == 0
    r = subprocess.run([sys.executable, "-m", "pipeline", "track", str(out / "underwater.mp4")
                        if (out / "underwater.mp4").exists() else
                        str(next(out.glob("underwater.*"))), "--run", str(out / "run.toml"),
                        "--camera", "underwater", "--every", "1", "--out",
                        str(tmp_path / "t.csv"), "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    t = pd.read_csv(tmp_path / "t.csv")
    truth = pd.read_csv(out / "truth" / "underwater.csv")
    assert list(t["frame"]) == list(truth["frame"])


def test_both_cameras_share_one_body(tmp_path):
    assert main(["synth", str(tmp_path), "--look", "random", "--seed", "9", "--camera", "both",
                 "--small", "--quiet"]) == 0
    from pipeline.config import load_run

    cfg = load_run(tmp_path)
    assert set(cfg.cameras) == {"underwater", "onshore"}
    on = pd.read_csv(tmp_path / "truth" / "onshore.csv")
    assert on["full_view"].isin([0, 1]).all() and len(on) > 0


@pytest.mark.parametrize("args, needle", [
    (["--look", "random", "--family", "nope"], "--family: unknown family 'nope'"),
    (["--look", "random", "--scenario", "paper"], "--scenario cannot be combined"),
    (["--family", "normal"], "--family and --codec need --look random"),
    (["--look", "random", "--scale", "0.5"], "--scale cannot be combined"),
])
def test_cli_bad_corpus_options_one_line_error(tmp_path, capsys, args, needle):
    out = tmp_path / "x"
    assert main(["synth", str(out), *args, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize("family", ["surface", "border"])
def test_on_shore_clips_leave_through_the_water_or_a_border(family):
    clip = make_clip(3, family, "onshore", small=True)
    rows = truth_rows(clip)
    fv = np.array([r["full_view"] for r in rows])
    assert clip.v_water < clip.height and fv.any()
    if family == "surface":   # into the water, out of the on-shore view
        assert fv[0] == 1 and fv[-1] == 0
        assert rows[-1]["head_v_px"] > clip.v_water and rows[-1]["visible"] < 1.0
    else:                     # never through the bottom: that is water on shore
        assert clip.border in ("top", "left", "right")
    img = ClipRenderer(clip).render(clip.n_frames - 1)
    assert img.shape == (clip.height, clip.width, 3)


def _harness():
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "track_corpus.py"
    spec = importlib.util.spec_from_file_location("track_corpus", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_harness_scores_a_perfect_a_swapped_and_a_shifted_track():
    h = _harness()
    assert h.parse_seeds("1000-1003,1010") == [1000, 1001, 1002, 1003, 1010]
    clip = make_clip(7, "border", small=True)
    truth = pd.DataFrame(truth_rows(clip), columns=TRUTH_COLUMNS)
    track = truth[["frame", "head_u_px", "head_v_px", "tail_u_px", "tail_v_px",
                   "slope_deg"]].copy()
    track["ok"] = truth["full_view"]
    m = h.score(track, truth)
    assert m["full"] == int(truth.full_view.sum()) > 0 and m["ok_frac"] == 1.0
    assert m["head_rms_px"] == 0.0 and m["swaps"] == 0 and m["wrong_ok"] == 0
    assert h.passes(m)
    sw = track.copy()
    sw[["head_u_px", "head_v_px"]] = truth[["tail_u_px", "tail_v_px"]].to_numpy()
    sw[["tail_u_px", "tail_v_px"]] = truth[["head_u_px", "head_v_px"]].to_numpy()
    m = h.score(sw, truth)
    assert m["swaps"] == len(truth) and m["wrong_ok"] == m["full"] and not h.passes(m)
    sh = track.copy()
    sh["head_u_px"] += 2.0    # 2 px: over the 1 px target, not a wrong ok (> 3 px)
    m = h.score(sh, truth)
    assert m["head_rms_px"] == pytest.approx(2.0) and m["wrong_ok"] == 0 and not h.passes(m)
