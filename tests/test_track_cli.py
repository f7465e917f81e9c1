"""``waterentry track``: frame-exact sampling, columns, fps check, bad input.

Videos are written here with OpenCV (mp4v) from silhouettes rendered with
``Shape.radius`` (tests/test_vision.py renderer); the oracle of the times is
``t = t0_s + frame / fps`` and of the positions the rendered pose.
"""

from __future__ import annotations

import functools
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline.vision import COLUMNS

sys.path.insert(0, str(Path(__file__).resolve().parent))
from conftest import camera_section, run_toml  # noqa: E402
from test_vision import render_body  # noqa: E402

MPP = 12.0
SIZE = (320, 480)
N_FRAMES = 30


def _pose(k):
    ang = np.radians(25.0 + 0.5 * k)
    c = np.array([110.0 + 9.0 * k, 140.0 + 1.5 * k])
    return c - 1000.0 / MPP * np.array([np.cos(ang), np.sin(ang)]), ang


@functools.lru_cache(maxsize=None)
def _frames(n: int, body: bool):
    """Grey frames of the test video (rendered once per session) and head positions."""
    rng = np.random.default_rng(0)
    vv, uu = np.mgrid[0:SIZE[0], 0:SIZE[1]]
    bg = 150.0 + 40.0 * uu / SIZE[1]
    frames, heads = [], []
    for k in range(n):
        tail, ang = _pose(k)
        if body:
            cov, head = render_body(tail, ang, MPP, size=SIZE, bg=0.0, body=1.0, ss=2)
            img = bg * (1 - cov) + 50.0 * cov
        else:
            img, head = bg.copy(), np.array([np.nan, np.nan])
        img = img + rng.normal(0, 1.5, img.shape)
        frames.append(np.clip(img + 0.5, 0, 255).astype(np.uint8))
        heads.append(head)
    return frames, np.array(heads)


def write_video(path: Path, n=N_FRAMES, fps=1000.0, body=True, fourcc="mp4v"):
    import cv2

    frames, heads = _frames(n, body)
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), fps, (SIZE[1], SIZE[0]))
    for g in frames:
        w.write(cv2.cvtColor(g, cv2.COLOR_GRAY2BGR))
    w.release()
    return heads


def write_run(folder: Path, fps=1000.0, every=5, video="onshore.mp4"):
    (folder / "run.toml").write_text(run_toml("t", {"camera.onshore": camera_section(
        video, fps, every, MPP, [0.0, 320.0], -100.0, -0.5)}))
    return folder / "run.toml"


def track(*args):
    """Run ``waterentry track ARGS`` in this process; returns (returncode, stderr)."""
    import contextlib
    import io
    import types
    import warnings

    from pipeline.cli import main

    err = io.StringIO()
    old = warnings.showwarning
    try:
        with warnings.catch_warnings(), contextlib.redirect_stderr(err):
            warnings.simplefilter("always")
            code = main(["track", *map(str, args)])
    except SystemExit as exc:  # argparse errors
        code = exc.code
    finally:
        warnings.showwarning = old
    return types.SimpleNamespace(returncode=code, stderr=err.getvalue())


def test_console_script_runs(run_dir, tmp_path):
    d, _ = run_dir
    r = subprocess.run([sys.executable, "-m", "pipeline", "track", str(d / "nope.mp4"), "--run",
                        str(d / "run.toml"), "--camera", "onshore", "--out",
                        str(tmp_path / "t.csv")], capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.strip().endswith("nope.mp4: video file not found")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("trk")
    heads = write_video(d / "onshore.mp4")
    write_run(d)
    return d, heads


def test_columns_times_and_sampling(run_dir):
    d, heads = run_dir
    out = d / "track.csv"
    r = track(d / "onshore.mp4", "--run", d / "run.toml", "--camera", "onshore", "--out", out,
              "--quiet")
    assert r.returncode == 0, r.stderr
    df = pd.read_csv(out)
    assert list(df.columns[:10]) == COLUMNS
    assert df["frame"].tolist() == list(range(0, N_FRAMES, 5))    # sample_every = 5
    # oracle: t = t0_s + frame / fps
    np.testing.assert_allclose(df["t_s"], -0.5 + df["frame"] / 1000.0, atol=1e-12)
    assert (df["ok"] == 1).all()
    # head position (oracle: rendered pose), world frame y = (v0 - v) mpp
    hx = heads[df["frame"], 0] * MPP
    hy = (320.0 - heads[df["frame"], 1]) * MPP
    # tolerance: the 1 px (mp4v compression adds a few tenths of a pixel)
    assert np.max(np.hypot(df["head_x_mm"] - hx, df["head_y_mm"] - hy)) < 1.0 * MPP
    # CG on the segment at cg_from_tail / length (Eq. 21)
    f = 1.08 / 2.0
    np.testing.assert_allclose(df["cg_x_mm"], df["tail_x_mm"] + f * (df["head_x_mm"]
                                                                     - df["tail_x_mm"]))
    # slope of the rendered pose: the axis angle in (u, v) is below +x (v down)
    np.testing.assert_allclose(df["slope_deg"], 25.0 + 0.5 * df["frame"], atol=0.2)


def test_every_one_counts_decoded_frames(run_dir, tmp_path):
    d, _ = run_dir
    out = tmp_path / "t1.csv"
    r = track(d / "onshore.mp4", "--run", d / "run.toml", "--camera", "onshore", "--out", out,
              "--every", 1, "--quiet", "--overlay", tmp_path / "ov")
    assert r.returncode == 0, r.stderr
    df = pd.read_csv(out)
    assert df["frame"].tolist() == list(range(N_FRAMES))
    assert len(list((tmp_path / "ov").glob("frame_*.png"))) == N_FRAMES


def test_fps_disagreement_is_reported(tmp_path):
    write_video(tmp_path / "onshore.mp4", fps=30.0)
    write_run(tmp_path, fps=1000.0, every=4)
    r = track(tmp_path / "onshore.mp4", "--run", tmp_path / "run.toml", "--camera", "onshore",
              "--out", tmp_path / "t.csv", "--quiet")
    assert r.returncode == 0, r.stderr
    assert "frame rate 30 fps disagrees with the configured 1000 fps" in r.stderr
    df = pd.read_csv(tmp_path / "t.csv")
    np.testing.assert_allclose(df["t_s"], -0.5 + df["frame"] / 1000.0)


def test_missing_and_unreadable_video(tmp_path):
    write_run(tmp_path)
    out = tmp_path / "t.csv"
    r = track(tmp_path / "nope.mp4", "--run", tmp_path / "run.toml", "--camera", "onshore",
              "--out", out)
    assert r.returncode == 2
    assert "nope.mp4: video file not found" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(b"this is not a video" * 100)
    r = track(junk, "--run", tmp_path / "run.toml", "--camera", "onshore", "--out", out)
    assert r.returncode == 2
    assert "junk.mp4" in r.stderr and "Traceback" not in r.stderr
    assert not out.exists()


def test_no_body_in_any_frame(tmp_path):
    write_video(tmp_path / "onshore.mp4", n=10, body=False)
    write_run(tmp_path, every=1)
    out = tmp_path / "t.csv"
    r = track(tmp_path / "onshore.mp4", "--run", tmp_path / "run.toml", "--camera", "onshore",
              "--out", out, "--quiet")
    assert r.returncode == 2
    assert "no body found in any of the 10 sampled frames" in r.stderr
    assert not out.exists()
    assert list(tmp_path.glob("*.csv")) == [] and list(tmp_path.glob(".t.*")) == []


def test_truncated_video_processes_what_decodes(tmp_path):
    import cv2

    # an AVI (MJPG) keeps its index at the end: cut it and the frames before the cut decode
    path = tmp_path / "onshore.avi"
    write_video(path, fourcc="MJPG")
    data = path.read_bytes()
    path.write_bytes(data[:int(len(data) * 0.6)])
    write_run(tmp_path, every=1, video="onshore.avi")
    out = tmp_path / "t.csv"
    r = track(path, "--run", tmp_path / "run.toml", "--camera", "onshore", "--out", out, "--quiet")
    assert r.returncode == 0, r.stderr
    df = pd.read_csv(out)
    assert 0 < len(df) < N_FRAMES
    assert df["frame"].tolist() == list(range(len(df)))
    assert f"of {len(df)} decoded" in r.stderr
    assert f"truncated or damaged: {len(df)} of {N_FRAMES} frames decode" in r.stderr


def test_truncated_mp4_without_index_is_an_error(tmp_path):
    # an mp4 cut before its index (moov atom at the end) cannot be opened
    path = tmp_path / "onshore.mp4"
    write_video(path)
    data = path.read_bytes()
    path.write_bytes(data[:len(data) // 2])
    write_run(tmp_path)
    out = tmp_path / "t.csv"
    r = track(path, "--run", tmp_path / "run.toml", "--camera", "onshore", "--out", out)
    assert r.returncode == 2
    assert "onshore.mp4: cannot open the video (unreadable or not a video)" in r.stderr
    assert not out.exists()


def test_bad_every_and_unknown_camera(run_dir, tmp_path):
    d, _ = run_dir
    r = track(d / "onshore.mp4", "--run", d / "run.toml", "--camera", "onshore",
              "--out", tmp_path / "t.csv", "--every", 0)
    assert r.returncode == 2 and "--every must be an integer >= 1, got 0" in r.stderr
    r = track(d / "onshore.mp4", "--run", d / "run.toml", "--camera", "sideways",
              "--out", tmp_path / "t.csv")
    assert r.returncode == 2 and "no [camera.sideways] section" in r.stderr


@pytest.mark.parametrize("scenario,seed", [("steep", 3), ("bright", 2)])
def test_end_to_end_on_a_synthetic_run(tmp_path, scenario, seed, request):
    # oracle: truth/onshore.csv of a run written by `waterentry synth --small` (mp4v
    # encoded, so the codec is part of the test); tolerances: the targets
    from pipeline.cli import main

    if (scenario, seed) == ("steep", 3):    # the session's run of that scenario and seed
        run = request.getfixturevalue("steep_small")
    else:
        run = tmp_path / "run"
        assert main(["synth", str(run), "--scenario", scenario, "--seed", str(seed), "--small",
                     "--quiet"]) == 0
    out = tmp_path / "track.csv"
    r = track(run / "onshore.mp4", "--run", run / "run.toml", "--camera", "onshore",
              "--every", 1, "--out", out, "--quiet")
    assert r.returncode == 0, r.stderr
    from pipeline.config import load_run

    mpp = load_run(run / "run.toml").camera("onshore").mm_per_px
    df = pd.read_csv(out)
    truth = pd.read_csv(run / "truth" / "onshore.csv").set_index("frame").loc[df["frame"]]
    truth = truth.reset_index()
    full = truth["visible"].to_numpy() >= 1.0
    eh = np.hypot(df.head_x_mm - truth.head_x_mm, df.head_y_mm - truth.head_y_mm) / mpp
    et = np.hypot(df.tail_x_mm - truth.tail_x_mm, df.tail_y_mm - truth.tail_y_mm) / mpp
    es = df.slope_deg - truth.slope_deg
    swap = np.hypot(df.head_x_mm - truth.tail_x_mm, df.head_y_mm - truth.tail_y_mm) / mpp < eh
    assert full.sum() > 50
    assert int(swap[full].sum()) == 0
    assert np.sqrt(np.mean(eh[full] ** 2)) < 1.0
    assert np.sqrt(np.mean(et[full] ** 2)) < 1.0
    assert np.sqrt(np.mean(es[full] ** 2)) < 0.3
    assert df["ok"][full].mean() >= 0.98


def test_read_frame_and_draw_a_track_row(run_dir, tmp_path):
    # oracle: the frame list written into the video (frame k holds the pose of k)
    from pipeline.errors import InputError
    from pipeline.vision import draw_track_row, read_frame

    d, heads = run_dir
    out = tmp_path / "t.csv"
    assert track(d / "onshore.mp4", "--run", d / "run.toml", "--camera", "onshore", "--out", out,
                 "--quiet").returncode == 0
    row = pd.read_csv(out).iloc[3]
    img = read_frame(d / "onshore.mp4", int(row["frame"]))
    assert img.shape == (SIZE[0], SIZE[1], 3)
    frames, _ = _frames(N_FRAMES, True)
    # the decoded frame is the written one (mp4v: within a few grey levels)
    assert np.mean(np.abs(img[:, :, 1].astype(float) - frames[int(row["frame"])])) < 3.0
    drawn = draw_track_row(img, row, cg_fraction=0.54)
    hu, hv = int(round(row["head_u_px"])), int(round(row["head_v_px"]))
    assert tuple(drawn[hv, hu]) == (0, 0, 255)        # red head marker at the head
    with pytest.raises(InputError, match="only 30 frames decode"):
        read_frame(d / "onshore.mp4", 99)
