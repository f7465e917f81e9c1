"""Tracking in pieces: the rows do not depend on how the pieces run.

Oracle: bodies rendered from ``Shape.radius`` (Eq. 1) at known poses
(``tests/test_vision.render_body``); the issue's 1 px target on head and tail,
with the 0.35 px of the exact-silhouette test as tolerance. Under water: a
scene of ``tests/uw_scenes.py`` (its own renderer) and its drawn poses.
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.errors import InputError
from pipeline.vision import pieces as T
from pipeline.vision import track_frames
from test_vision import camera, render_body
import uw_scenes

MPP = 16.0


def _moving_body(n, size=(200, 300), seed=5):
    """``n`` frames of a body sliding and pitching; (frames, [(tail, head)])."""
    rng = np.random.default_rng(seed)
    frames, truth = [], []
    for k in range(n):
        ang = np.radians(10 + 1.5 * k)
        c = np.array([120.0 + 1.7 * k, 90.0 + 0.6 * k])
        tail = c - 0.5 * 2000.0 / MPP * np.array([np.cos(ang), np.sin(ang)])
        img, head = render_body(tail, ang, MPP, size=size, ss=2)
        img = img + rng.normal(0.0, 2.0, img.shape)
        frames.append((k, np.clip(img + 0.5, 0, 255).astype(np.uint8)))
        truth.append((tail, head))
    return frames, truth


@pytest.fixture
def short_pieces(monkeypatch):
    # a short sequence cut in pieces as a long one would be
    monkeypatch.setitem(T.CHUNK_MIN_FRAMES, "air", 10)
    monkeypatch.setitem(T.CHUNK_MIN_FRAMES, "water", 10)


@pytest.mark.parametrize("medium, n_short", [("air", 150), ("water", 40)])
def test_chunk_bounds_depend_on_the_frame_count_only(medium, n_short):
    assert T.chunk_bounds(n_short, medium) == [(0, 0, n_short)]
    pieces = T.chunk_bounds(1001, medium)
    assert len(pieces) == T.CHUNKS
    assert pieces[0][:2] == (0, 0) and pieces[-1][2] == 1001
    for (_, _, end), (warm, start, _) in zip(pieces[:-1], pieces[1:]):
        assert start == end and warm == start - T.WARMUP[medium]


def test_under_water_pieces(tmp_path, monkeypatch):
    # the pitch-over scene with a wake (44 frames) cut in two pieces: the same
    # rows forked or one after the other; the first piece measured as one
    # piece measures it (without the tail check, whose reference is the
    # whole track's face rows, and so depends on the second half too); the
    # second piece, which starts with its own search and warm-up, keeps as
    # many ok rows as one piece does there, as accurate (its RMS within
    # 0.2 px of one piece's: the scene's ok rows are 1-2 px RMS off either way)
    from pipeline.vision import underwater_orient
    import cv2
    from pipeline.adapter import vision_camera
    from pipeline.config import load_run

    truth = uw_scenes.write_scene(tmp_path, uw_scenes.SCENES["pitch"])
    cap = cv2.VideoCapture(str(tmp_path / "underwater.avi"))
    frames = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        frames.append((len(frames), cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)))
    cam = vision_camera(load_run(tmp_path / "run.toml"), "underwater")
    bg = np.zeros(frames[0][1].shape, np.float32)
    whole = track_frames(iter(frames), bg, cam)
    monkeypatch.setitem(T.CHUNK_MIN_FRAMES, "water", 10)
    pieces = T.chunk_bounds(len(frames), "water")
    assert len(pieces) == 2
    forked = track_frames(iter(frames), bg, cam)
    monkeypatch.setattr(T, "_fork_context", lambda: None)
    serial = track_frames(iter(frames), bg, cam)
    assert forked.equals(serial)
    assert forked["frame"].tolist() == list(range(len(frames)))
    first = pieces[0][2]
    with monkeypatch.context() as m:
        m.setattr(underwater_orient, "confirm_stern", lambda dets, length_px, p=None: 0)
        m.setitem(T.CHUNK_MIN_FRAMES, "water", 10**6)
        one_raw = track_frames(iter(frames), bg, cam)
        m.setitem(T.CHUNK_MIN_FRAMES, "water", 10)
        pieces_raw = track_frames(iter(frames), bg, cam)
    assert pieces_raw.iloc[:first].equals(one_raw.iloc[:first])
    tt = truth.set_index("frame")

    def second_piece(df):
        eh = np.hypot(df.head_u_px - tt.hu, df.head_v_px - tt.hv).to_numpy()
        et = np.hypot(df.tail_u_px - tt.tu, df.tail_v_px - tt.tv).to_numpy()
        ok = df["ok"].to_numpy() == 1
        ok[:first] = False
        wrong = int((ok & (np.maximum(eh, et) > 3.0)).sum())
        return ok.sum(), np.sqrt(np.mean(eh[ok] ** 2)), np.sqrt(np.mean(et[ok] ** 2)), wrong

    # with every rule, no ok row of the second piece is more than 3 px off
    assert second_piece(whole)[3] == 0 and second_piece(forked)[3] == 0
    # the count and the RMS compare the tracking of the pieces: without the
    # placement rule (docs/tracking.md, under water, step 8), a flag on two
    # refits' spread that rows measured tenths of a pixel apart fall either
    # side of (in two pieces it takes row 27, 3.0 px off, and row 28, 1.5 px)
    with monkeypatch.context() as m:
        m.setattr(underwater_orient, "confirm_placement", lambda dets, p=None: 0)
        m.setitem(T.CHUNK_MIN_FRAMES, "water", 10**6)
        one_track = track_frames(iter(frames), bg, cam)
        m.setitem(T.CHUNK_MIN_FRAMES, "water", 10)
        two_tracks = track_frames(iter(frames), bg, cam)
    n1, h1, t1, _ = second_piece(one_track)
    n2, h2, t2, _ = second_piece(two_tracks)
    assert n1 >= 5 and n2 >= n1
    assert h2 < h1 + 0.2 and t2 < t1 + 0.2


def test_pieces_give_the_same_rows_forked_or_one_after_the_other(short_pieces, monkeypatch):
    frames, truth = _moving_body(24)
    bg = np.full(frames[0][1].shape, 180.0, np.float32)
    assert len(T.chunk_bounds(len(frames), "air")) == 2
    forked = track_frames(iter(frames), bg, camera(MPP))
    monkeypatch.setattr(T, "_fork_context", lambda: None)
    serial = track_frames(iter(frames), bg, camera(MPP))
    assert forked.equals(serial)
    assert forked["frame"].tolist() == list(range(24))
    for (tail, head), (_, r) in zip(truth, forked.iterrows()):
        assert r["ok"] == 1, r["reason"]
        assert np.hypot(r["head_u_px"] - head[0], r["head_v_px"] - head[1]) < 0.35
        assert np.hypot(r["tail_u_px"] - tail[0], r["tail_v_px"] - tail[1]) < 0.35


def test_progress_counts_each_frame_once(short_pieces):
    frames, _ = _moving_body(20)
    bg = np.full(frames[0][1].shape, 180.0, np.float32)

    class Bar:
        n = 0

        def update(self, k=1):
            self.n += k

    bar = Bar()
    track_frames(iter(frames), bg, camera(MPP), progress=bar)
    assert bar.n == 20


def test_an_error_in_a_worker_piece_reaches_the_caller(short_pieces):
    frames, _ = _moving_body(20)
    frames[15] = (15, frames[15][1][:-1])       # a frame of another size, second piece
    bg = np.full(frames[0][1].shape, 180.0, np.float32)
    with pytest.raises(InputError, match="frame 15: size"):
        track_frames(iter(frames), bg, camera(MPP))
