"""Vision stage: sub-pixel ends, orientation and body selection on rendered frames.

Oracles: (1) silhouettes rendered here from ``Shape.radius`` (Eq. 1) at a known
pose by 4x4 supersampling (exact coverage to 1/16 px^2); (2) the synthetic
runs of :mod:`pipeline.synth` (their truth rows). Tolerances are the targets of
the video-stage issue: head and tail RMS < 1 px, slope RMS < 0.3 deg, ok on
>= 98 % of the fully visible frames, no head/tail swap.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.model.geometry import Shape
from pipeline.vision import CameraModel, track_frames
from pipeline.vision.background import median_background
from pipeline.vision.body import BodyModel



def render_body(tail_uv, ang_rad, mm_per_px, size=(400, 560), bg=180.0, body=60.0,
                shade=0.0, ss=4, length_m=2.0):
    """Grey image of the body (tail at ``tail_uv`` px, axis at ``ang_rad`` in (u, v)).

    ``shade`` makes one side darker than the other (lum = body (1 + shade q),
    q = -1..1 across the body), as a round body lit from one side.
    Returns (image float, head_uv).
    """
    h, w = size
    shape = Shape.paper(length_m)
    v, u = np.mgrid[0:h * ss, 0:w * ss].astype(np.float64)
    u = (u + 0.5) / ss - 0.5
    v = (v + 0.5) / ss - 0.5
    e = np.array([np.cos(ang_rad), np.sin(ang_rad)])
    du, dv = u - tail_uv[0], v - tail_uv[1]
    s = (du * e[0] + dv * e[1]) * mm_per_px / 1000.0
    t = (-du * e[1] + dv * e[0]) * mm_per_px / 1000.0
    r = shape.radius(s)
    inside = (np.abs(t) <= r) & (s >= 0) & (s <= length_m)
    q = np.clip(t / np.maximum(r, 1e-9), -1, 1)
    img = np.where(inside, body * (1 + shade * q), bg)
    img = img.reshape(h, ss, w, ss).mean(axis=(1, 3))
    head = np.asarray(tail_uv, float) + e * length_m * 1000.0 / mm_per_px
    return img, head


def camera(mm_per_px=8.0, name="onshore", water_line_y_mm=-1e6):
    """The tracker's view of the 2 m paper body (CG 1.08 m from the tail)."""
    return CameraModel(name=name, fps=1000.0, sample_every=1, mm_per_px=mm_per_px,
                       origin_px=(0.0, 0.0), travel=1, water_line_y_mm=water_line_y_mm,
                       t0_s=0.0, shape=Shape.paper(2.0), cg_from_tail_m=1.08)


def _poses(n, rng, size, mm_per_px):
    L = 2000.0 / mm_per_px
    out = []
    for _ in range(n):
        ang = rng.uniform(-np.pi, np.pi)
        c = np.array([size[1] / 2, size[0] / 2]) + rng.uniform(-10, 10, 2)
        out.append((c - 0.5 * L * np.array([np.cos(ang), np.sin(ang)]), ang))
    return out


@pytest.mark.parametrize("shade", [0.0, 0.3])
def test_subpixel_ends_on_exact_silhouettes(shade):
    # oracle: supersampled silhouette of Eq. 1 at a known pose; tolerance 0.35 px
    # (the 1 px target, with margin for the synthetic-run effects)
    rng = np.random.default_rng(7)
    mpp = 8.0
    frames, truth = [], []
    for k, (tail, ang) in enumerate(_poses(8, rng, (400, 560), mpp)):
        img, head = render_body(tail, ang, mpp, shade=shade)
        img = img + rng.normal(0.0, 2.0, img.shape)
        frames.append((k, np.clip(img + 0.5, 0, 255).astype(np.uint8)))
        truth.append((np.asarray(tail), head))
    bg = np.full(frames[0][1].shape, 180.0, np.float32)
    # every frame is far from the previous one: each is found from scratch
    df = track_frames(iter(frames), bg, camera(mpp))
    for i, (tail, head) in enumerate(truth):
        r = df.iloc[i]
        assert r["ok"] == 1, r["reason"]
        assert np.hypot(r["head_u_px"] - head[0], r["head_v_px"] - head[1]) < 0.35
        assert np.hypot(r["tail_u_px"] - tail[0], r["tail_v_px"] - tail[1]) < 0.35


def test_body_model_moments_match_a_cylinder_limit():
    # oracle: the silhouette area of the paper body, 2 * integral of R dx
    body = BodyModel(Shape.paper(2.0), mm_per_px=5.0)
    x = np.linspace(0, 2, 200001)
    area_m2 = 2 * np.trapezoid(Shape.paper(2.0).radius(x), x)
    assert body.area_px2 * (5e-3) ** 2 == pytest.approx(area_m2, rel=2e-3)
    assert body.length_px == pytest.approx(400.0)


def test_bright_distractor_and_no_swap_over_a_track():
    # a bright disc (bubble-like, opposite polarity) and a small dark blob
    # (same polarity, wrong size) next to the body; the body pitches through 120 deg
    mpp = 8.0
    rng = np.random.default_rng(3)
    frames, truth = [], []
    for k in range(12):
        ang = np.radians(-20 + 10 * k)
        c = np.array([280.0 + 3 * k, 200.0])
        tail = c - 125.0 * np.array([np.cos(ang), np.sin(ang)])
        img, head = render_body(tail, ang, mpp)
        vv, uu = np.mgrid[0:400, 0:560]
        img[(uu - 60) ** 2 + (vv - 60) ** 2 < 25 ** 2] = 250.0
        img[(uu - 500) ** 2 + (vv - 340) ** 2 < 6 ** 2] = 40.0
        img = img + rng.normal(0.0, 2.0, img.shape)
        frames.append((k, np.clip(img, 0, 255).astype(np.uint8)))
        truth.append((tail, head))
    bg = median_background([f for _, f in frames])
    bg = np.full_like(bg, 180.0)  # the distractors are not in the scene
    df = track_frames(iter(frames), bg, camera(mpp))
    for i, (tail, head) in enumerate(truth):
        r = df.iloc[i]
        assert r["ok"] == 1
        assert np.hypot(r["head_u_px"] - head[0], r["head_v_px"] - head[1]) < 0.5
    # slope: unwrapped, increasing (the oracle: the pose sequence, slope = angle below +x)
    assert np.all(np.diff(df["slope_deg"]) > 9.0)


def test_partly_visible_body_is_measured_and_flagged():
    # the tail beyond the right border: the head is measured, ok = 0
    mpp = 8.0
    img, head = render_body((600.0, 200.0), np.pi, mpp)   # tail outside, head at u = 350
    img = np.clip(img + 0.5, 0, 255).astype(np.uint8)
    bg = np.full(img.shape, 180.0, np.float32)
    df = track_frames(iter([(0, img)]), bg, camera(mpp))
    r = df.iloc[0]
    assert r["ok"] == 0 and r["reason"] == "partly_visible"
    assert np.hypot(r["head_u_px"] - head[0], r["head_v_px"] - head[1]) < 0.5
    assert r["visible"] < 0.9


def _synth_accuracy(name, seed, cam_name, every):
    synth = pytest.importorskip("pipeline.synth.scenarios")
    import cv2

    from pipeline.synth.render import render_frame

    sc = synth.make_scenario(name, seed)
    c = sc.camera(cam_name)
    cam = CameraModel(cam_name, c.mm_per_px, c.origin_px, c.water_line_y_mm, c.fps, c.t0_s,
                      c.sample_every, c.travel, sc.shape, sc.cg_from_tail_m, sc.length_m)
    ks = list(range(0, c.n_frames, every))
    frames = [cv2.cvtColor(render_frame(sc, cam_name, k), cv2.COLOR_BGR2GRAY) for k in ks]
    df = track_frames(zip(ks, frames), median_background(frames), cam)
    import pandas as pd

    T = pd.DataFrame(synth.truth_rows(sc, cam_name, ks))
    # the whole body in view: its outline, not only its axis (``visible``), in
    # the picture and on the camera's side of the surface
    full = (T["visible"].to_numpy() >= 1.0) & synth.silhouette_in_view(sc, c, c.frame_time(ks))
    mpp = c.mm_per_px
    eh = np.hypot(df.head_x_mm - T.head_x_mm, df.head_y_mm - T.head_y_mm).to_numpy() / mpp
    et = np.hypot(df.tail_x_mm - T.tail_x_mm, df.tail_y_mm - T.tail_y_mm).to_numpy() / mpp
    swap = np.hypot(df.head_x_mm - T.tail_x_mm, df.head_y_mm - T.tail_y_mm).to_numpy() / mpp < eh
    es = (df.slope_deg - T.slope_deg).to_numpy()
    ok = df["ok"].to_numpy() == 1
    ec = np.hypot(df.cg_x_mm - T.cg_x_mm, df.cg_y_mm - T.cg_y_mm).to_numpy()
    part = ~full & (df["cg_from"].to_numpy() == "nose_and_length")
    part_ok = bool(part.any())
    return dict(full=int(full.sum()), ok_frac=float(ok[full].mean()) if full.any() else 0.0,
                part=int(part.sum()),
                part_ok_rows=int(np.sum(ok[part])),
                part_slope_rms=float(np.sqrt(np.mean(es[part] ** 2))) if part_ok else np.nan,
                part_cg_rms_mm=float(np.sqrt(np.mean(ec[part] ** 2))) if part_ok else np.nan,
                part_head_rms=float(np.sqrt(np.mean(eh[part] ** 2))) if part_ok else np.nan,
                part_swaps=int(np.sum(swap[part])),
                head_rms=float(np.sqrt(np.nanmean(eh[full] ** 2))),
                tail_rms=float(np.sqrt(np.nanmean(et[full] ** 2))),
                slope_rms=float(np.sqrt(np.nanmean(es[full] ** 2))),
                swaps=int(np.sum(swap[full & np.isfinite(eh)])))


@pytest.mark.parametrize("name,seed", [("murky", 0), ("paper", 1), ("steep", 2)])
def test_onshore_accuracy_on_synthetic_runs(name, seed):
    # oracle: synth truth rows; tolerances: the accuracy targets
    m = _synth_accuracy(name, seed, "onshore", 20)
    assert m["full"] >= 10
    assert m["swaps"] == 0
    assert m["slope_rms"] < 0.3
    assert m["head_rms"] < 1.0 and m["tail_rms"] < 1.0, m
    assert m["ok_frac"] >= 0.98, m


def test_underwater_accuracy_on_synthetic_runs():
    # oracle: synth truth rows; tolerances: the accuracy targets (not
    # loosened), over the fully visible frames of two runs pooled (25 frames:
    # the field of view holds the whole body in only ~13 frames of a run)
    ms = [_synth_accuracy("paper", seed, "underwater", 2) for seed in (0, 1)]
    n = np.array([m["full"] for m in ms], float)
    assert n.min() >= 10, ms

    def pooled(key):
        return float(np.sqrt(np.sum(n * np.array([m[key] for m in ms]) ** 2) / n.sum()))

    assert sum(m["swaps"] for m in ms) == 0
    assert pooled("head_rms") < 1.0 and pooled("tail_rms") < 1.0, ms
    assert pooled("slope_rms") < 0.3, ms
    assert np.sum(n * np.array([m["ok_frac"] for m in ms])) / n.sum() >= 0.98, ms


@pytest.mark.parametrize("name,seed", [("steep", 0), ("paper", 1)])
def test_underwater_partly_visible_rows_from_the_nose(name, seed):
    # oracle: synth truth rows. Rows with the nose in view and the tail out of
    # view (or above the surface) give the CG from the nose and the known
    # length: ok = 0, cg_from = nose_and_length. Tolerances: the slope
    # target (0.3 deg) and head target (1 px, with margin 1.5 px for a nose in
    # the bubble cloud); CG: 1.5 px at the nose plus the 0.3 deg slope target
    # over the nose-to-CG distance (0.92 m): 1.5 * 2.5 + 4.8 = 8.6 mm -> 9 mm
    m = _synth_accuracy(name, seed, "underwater", 4)
    assert m["part"] >= 6, m
    assert m["part_ok_rows"] == 0
    assert m["part_swaps"] == 0 and m["swaps"] == 0, m
    assert m["part_slope_rms"] < 0.3, m
    assert m["part_head_rms"] < 1.5, m
    assert m["part_cg_rms_mm"] < 9.0, m


def test_orientation_of_a_run_follows_the_motion():
    # oracle: a body moving along +u by 5 px a frame has its nose toward +u; a
    # run measured the wrong way round is replaced by its other orientation
    from pipeline.vision.body import Detection
    from pipeline.vision.underwater import orient_by_motion

    dets = []
    for k in range(4):
        tail = np.array([100.0 + 5 * k, 50.0])
        head = tail + np.array([200.0, 0.0])
        right = Detection(head_px=head, tail_px=tail, ok=True, reason="", cg_from="ends")
        wrong = Detection(head_px=tail.copy(), tail_px=head.copy(), ok=True, reason="",
                          cg_from="ends", alt=right)
        dets.append((k, wrong))
    assert orient_by_motion(dets) == 4
    assert all(d.head_px[0] > d.tail_px[0] for _, d in dets)
    assert orient_by_motion(dets) == 0   # already right: nothing changes


def test_a_slow_body_measured_either_way_round_in_short_runs_is_turned_nose_first():
    # oracle: a body moving along +u by 0.7 px a frame, its measured ends
    # 1 px off at random, measured the wrong way round in runs of 1-3 frames
    # between runs the right way round (tuning clip 11 of the corpus): each
    # run's own motion is noise, the mid-point's velocity over the nearby
    # frames is not; every frame ends nose toward +u
    from pipeline.vision.body import Detection
    from pipeline.vision.underwater import orient_by_motion

    rng = np.random.default_rng(3)
    wrong_way = {0, 1, 2, 5, 9, 10, 14, 18, 19, 20, 25}
    dets = []
    for k in range(30):
        tail = np.array([100.0 + 0.7 * k, 50.0]) + rng.normal(0.0, 1.0, 2)
        head = np.array([300.0 + 0.7 * k, 50.0]) + rng.normal(0.0, 1.0, 2)
        right = Detection(head_px=head, tail_px=tail, ok=True, reason="", cg_from="ends")
        wrong = Detection(head_px=tail.copy(), tail_px=head.copy(), ok=True, reason="",
                          cg_from="ends", alt=right)
        right.alt = None
        dets.append((k, wrong if k in wrong_way else right))
    orient_by_motion(dets)
    assert all(d.head_px[0] > d.tail_px[0] for _, d in dets)


def test_an_ok_row_without_a_stern_face_and_narrow_widths_is_end_hidden():
    # oracle: the rule of docs/tracking.md (under water, step 9) on hand-made
    # detections: five ok rows on the stern face with widths 1.00 of the
    # profile; a row without a face at 0.985 (edges inside the outline) is
    # end_hidden, CG from the nose, the tail at the known length (250 px)
    # along its axis; one at 0.995 stays ok; without five face rows nothing
    # changes (no reference: the widths depend on the footage)
    from pipeline.vision.body import Detection
    from pipeline.vision.underwater_orient import confirm_stern

    def row(amp, face, length=248.0):
        return Detection(head_px=np.array([300.0, 40.0]), tail_px=np.array([300.0 - length, 40.0]),
                         ok=True, reason="", cg_from="ends", stern_face=face, width_amp=amp,
                         length_px=length)

    dets = [(k, row(1.0, True, 250.0)) for k in range(5)] + [(5, row(0.985, False)),
                                                              (6, row(0.995, False))]
    assert confirm_stern(dets, 250.0) == 1
    d = dets[5][1]
    assert (d.ok, d.reason, d.cg_from, d.length_px) == (False, "end_hidden", "nose_and_length", 250.0)
    np.testing.assert_allclose(d.tail_px, [50.0, 40.0])
    assert dets[6][1].ok and all(d.ok for _, d in dets[:5])
    few = [(k, row(1.0, True, 250.0)) for k in range(4)] + [(4, row(0.9, False))]
    assert confirm_stern(few, 250.0) == 0 and few[4][1].ok


def test_an_ok_row_off_the_tracks_motion_is_off_track():
    # oracle: the rule of docs/tracking.md (under water, step 10) on hand-made
    # detections: a body 250 px long moving 3 px a frame with an acceleration
    # of 0.1 px/frame^2 and 0.2 px of noise; one row slid 4 px along its axis
    # (both ends, the length kept) is off_track with its numbers kept, the
    # others stay ok; a row 1.5 px off stays ok (under the 2 px floor); with
    # fewer than 4 measured neighbours, or none on one side, nothing is judged
    from pipeline.vision.body import Detection
    from pipeline.vision.underwater_orient import confirm_motion

    rng = np.random.default_rng(5)
    u = np.array([0.8, 0.6])

    def track(shift):
        dets = []
        for k in range(30):
            mid = np.array([100.0, 80.0]) + (3.0 * k + 0.05 * k * k) * u + rng.normal(0, 0.2, 2)
            mid = mid + shift.get(k, 0.0) * u
            dets.append((k, Detection(head_px=mid + 125 * u, tail_px=mid - 125 * u, ok=True,
                                      reason="", cg_from="ends")))
        return dets

    dets = track({12: 4.0, 20: 1.5})
    before = dets[12][1].head_px.copy()
    assert confirm_motion(dets) == 1
    d = dets[12][1]
    assert (d.ok, d.reason, d.cg_from) == (False, "off_track", "ends")
    np.testing.assert_array_equal(d.head_px, before)
    assert all(d.ok for k, d in dets if k != 12)
    few = track({2: 6.0})[:4]
    assert confirm_motion(few) == 0 and all(d.ok for _, d in few)
    # the last row has no row after it: an extrapolation, not judged
    last = track({29: 6.0})
    assert confirm_motion(last) == 0 and last[29][1].ok
    # a lone ok row (frames 8-22 not measured but for 15: 2 measured rows,
    # 7 and 23, within 8 frames of it, under the 4 needed) is off_track,
    # on the motion: nothing confirms it; rows 7 and 23, with 8 measured rows
    # about them, stay ok
    lone = track({})
    for k in set(range(8, 23)) - {15}:
        lone[k] = (k, Detection())
    assert confirm_motion(lone) == 1
    assert [k for k, d in lone if d.reason == "off_track"] == [15]
    assert lone[7][1].ok and lone[23][1].ok


def test_two_equally_good_refits_apart_leave_the_placement_open():
    # oracle: the rule of docs/tracking.md (under water, step 8) on hand-made
    # refits and detections: refits at the known length settled 4 px apart
    # with rms within 10 % of each other are 4 px apart; 20 % apart in rms,
    # or a single refit, are not (0); a whole body ok row 3 px apart becomes
    # length_mismatch with its numbers kept, one 2 px apart stays ok (under
    # the 2.5 px of the rule), and a row already not ok keeps its reason
    from types import SimpleNamespace

    from pipeline.vision.body import Detection
    from pipeline.vision.underwater_fit import _ends_apart
    from pipeline.vision.underwater_orient import confirm_placement
    from pipeline.vision.underwater_params import PARAMS

    def refit(s_t, rms):
        return {"s_t": s_t, "fit": SimpleNamespace(rms=rms)}

    assert _ends_apart([refit(10.0, 1.0), refit(14.0, 1.05)], PARAMS) == 4.0
    assert _ends_apart([refit(10.0, 1.05), refit(14.0, 1.0)], PARAMS) == 4.0
    assert _ends_apart([refit(10.0, 1.0), refit(14.0, 1.2)], PARAMS) == 0.0
    assert _ends_apart([refit(10.0, 1.0)], PARAMS) == 0.0

    def row(apart, ok=True, reason=""):
        return Detection(head_px=np.array([300.0, 40.0]), tail_px=np.array([50.0, 40.0]), ok=ok,
                         reason=reason, cg_from="ends", ends_apart=apart)

    dets = [(0, row(3.0)), (1, row(2.0)), (2, row(5.0, False, "off_track"))]
    assert confirm_placement(dets) == 1
    d = dets[0][1]
    assert (d.ok, d.reason, d.cg_from) == (False, "length_mismatch", "ends")
    np.testing.assert_array_equal(d.head_px, [300.0, 40.0])
    assert dets[1][1].ok and dets[2][1].reason == "off_track"


def test_ransac_draws_kept_per_count_are_those_drawn_in_each_strip():
    # oracle: the draws as the RANSAC line drew them in every strip (a
    # generator seeded 0, one choice of two distinct columns per try) for
    # column sets of several sizes; the kept draws must be the same, so that
    # keeping them changes no row
    from pipeline.vision.underwater_search import _ransac_draws

    for n in (2, 3, 17, 64, 311):
        idx = np.sort(np.random.default_rng(n).choice(1000, n, replace=False))
        rng = np.random.default_rng(0)
        drawn = np.array([rng.choice(idx, 2, replace=False) for _ in range(60)])
        np.testing.assert_array_equal(idx[_ransac_draws(n, 60)], drawn)
        assert _ransac_draws(n, 60) is _ransac_draws(n, 60)


def test_tracking_does_not_depend_on_opencvs_thread_count():
    # oracle: the same frames (the under-water window, every 5th, as the run
    # samples it) tracked with OpenCV set to 1 and to 4 worker
    # threads give identical tables (cv2.warpAffine alone does not: the
    # tracker runs OpenCV single-threaded while it works, and restores it)
    import cv2

    synth = pytest.importorskip("pipeline.synth.scenarios")
    from pipeline.synth.render import render_frame

    sc = synth.make_scenario("paper", 0)
    c = sc.camera("underwater")
    cam = CameraModel("underwater", c.mm_per_px, c.origin_px, c.water_line_y_mm, c.fps,
                      c.t0_s, c.sample_every, c.travel, sc.shape, sc.cg_from_tail_m, sc.length_m)
    ks = list(range(30, 160, 5))
    frames = [cv2.cvtColor(render_frame(sc, "underwater", k), cv2.COLOR_BGR2GRAY) for k in ks]
    bg = median_background(frames)
    old = cv2.getNumThreads()
    try:
        out = []
        for n in (1, 4):
            cv2.setNumThreads(n)
            out.append(track_frames(zip(ks, frames), bg, cam))
            assert cv2.getNumThreads() == n
    finally:
        cv2.setNumThreads(old)
    cols = ["head_u_px", "head_v_px", "tail_u_px", "tail_v_px", "ok"]
    assert np.array_equal(out[0][cols].to_numpy(), out[1][cols].to_numpy(), equal_nan=True)


@pytest.mark.parametrize("below_px", [8.0, 30.0, 80.0])
def test_nose_under_the_water_line_is_not_a_short_body(below_px):
    # on shore the rows below the water line are hidden: a nose under it
    # leaves a body cut at the line, not a short whole body. The surface is
    # drawn 3 px above the configured water line (a line calibrated a little
    # low, a band of waves), so the cut is in usable view. Oracle: the pose;
    # the tail is measured (< 0.5 px, as the partly-visible test) and the
    # rest follows from the known length (CG within 1 px)
    mpp = 8.0
    wl_v = 300.0
    ang = np.radians(35.0)
    e = np.array([np.cos(ang), np.sin(ang)])
    L = 2000.0 / mpp
    head_v = wl_v + below_px
    tail = np.array([420.0, head_v]) - L * e
    img, head = render_body(tail, ang, mpp)
    img[int(wl_v) - 3:] = 120.0       # the water, 3 px above the configured line
    img = np.clip(img + 0.5, 0, 255).astype(np.uint8)
    bg = np.full(img.shape, 180.0, np.float32)
    bg[int(wl_v) - 3:] = 120.0
    cam = camera(mpp, water_line_y_mm=-wl_v * mpp)
    r = track_frames(iter([(0, img)]), bg, cam).iloc[0]
    assert r["ok"] == 0 and r["cg_from"] == "tail_and_length", r["reason"]
    assert np.hypot(r["tail_u_px"] - tail[0], r["tail_v_px"] - tail[1]) < 0.5
    cg = tail + 0.54 * (head - tail)
    cg_px = np.array([r["cg_x_mm"], -r["cg_y_mm"]]) / mpp
    assert np.hypot(*(cg_px - cg)) < 1.0


def test_an_edge_on_the_border_of_its_window_is_no_edge():
    # oracle: strips of one column, a blurred step (sigmoid) 1.3 px from the
    # expected edge lies inside the 2.5 px window: found at its sub-pixel
    # place either way; a step 4 px away leaves the window's largest change
    # on its border, rising beyond it: taken (at the border) without
    # ``interior``, no edge with it
    from pipeline.vision.strip import edges_sub

    t = np.arange(-20.0, 21.0)
    r_exp = np.array([10.0])

    def strip(edge):
        # body (200) inside |t| < edge, water (50) outside, on both sides
        return (50.0 + 150.0 / (1.0 + np.exp((np.abs(t) - edge) / 0.6)))[:, None]

    for interior in (False, True):
        (lo, g_lo, p_lo, *_), (hi, g_hi, p_hi, *_) = edges_sub(strip(11.3), t, r_exp, 2.5,
                                                             interior=interior)
        assert hi[0] == pytest.approx(11.3, abs=0.1) and p_hi[0] > 0
        assert lo[0] == pytest.approx(-11.3, abs=0.1) and p_lo[0] > 0
    (_, _, p_out), (hi, _, p_hi) = edges_sub(strip(14.0), t, r_exp, 2.5)
    assert p_hi[0] > 0 and abs(hi[0] - 12.5) <= 0.5         # the border, taken as an edge
    (_, _, p_out), (_, _, p_hi) = edges_sub(strip(14.0), t, r_exp, 2.5, interior=True)
    assert p_hi[0] == 0.0 and p_out[0] == 0.0


def test_edges_no_stronger_than_the_changes_about_them_are_no_body():
    # oracle: the same body (50 on water 150) measured on its true axis, on
    # clean water (ok) and with stripes (30 and 200, 4 px each) from 5 px
    # beyond its outline on: its edges still lie on the silhouette (support),
    # but stand out of nothing
    from pipeline.vision.body import FrameContext
    from pipeline.vision.underwater_frame import UnderwaterFrame
    from pipeline.vision.underwater_measure import FrameMeasurer

    mmpx = 8.0
    cam = camera(mmpx, name="underwater")
    size = (160, 420)
    body = BodyModel(cam.shape, mmpx)
    tail = np.array([80.0, 80.0])
    img, head = render_body(tail, 0.0, mmpx, size=size, bg=150.0, body=50.0)
    ctx = FrameContext(body, size, (0.0, float(size[0])))
    v = np.arange(size[0])[:, None] - 80.0
    stripes = np.where(np.abs(v) > body.r_max_px + 5.0,
                       np.where((np.floor(v / 4.0) % 2) == 0, 30.0, 200.0), 0.0)
    out = {}
    for name, gray in (("clean", img), ("striped", np.where(stripes > 0, stripes, img))):
        fr = UnderwaterFrame(size, ctx.usable_rows).load(np.clip(gray, 0, 255).astype(np.uint8))
        m = FrameMeasurer(ctx)
        out[name] = m.measure(fr, (tail + head) / 2.0, head - tail)
    assert out["clean"].ok and np.hypot(*(out["clean"].head_px - head)) < 1.0
    assert out["striped"].reason == "no_contrast" and not out["striped"].ok

