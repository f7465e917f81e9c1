"""Footage drawn by another tool than ``pipeline.synth``, read through the CLI.

The scenes here are drawn with OpenCV polygons (the outline of a body given as
a shape table, not the paper's Eq. 1), in colour, with a slope that changes
along the flight, and written as Motion-JPEG AVI: another renderer, another
codec, another container and another shape than the synthetic runs. The
outline is filled at 4x and area-averaged, so the coverage of every pixel is
exact to 1/16 of its area (cv2.fillPoly with LINE_AA would add about 0.7 px
around the outline).

Oracle: the poses the scenes are drawn at. Tolerances: the video-stage
issue's targets (head and tail < 1 px RMS, slope < 0.3 deg, ok on >= 98 % of
the frames with the whole body in view, no head/tail swap).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from conftest import WATER, camera_section, run_toml

SS = 4                 # supersampling of the fill
FPS = 250.0
W, H = 640, 480
L_M = 2.0


def _radius(x):
    """A body unlike Eq. 1: stern cone 0.15 m from r = 0.05 m, cylinder 0.1 m,
    elliptic nose over the last 0.5 m (x from the tail, metres)."""
    x = np.asarray(x, float)
    r = np.full_like(x, 0.1)
    c = x < 0.15
    r[c] = 0.05 + 0.05 * x[c] / 0.15
    n = x > 1.5
    r[n] = 0.1 * np.sqrt(np.clip(1 - ((x[n] - 1.5) / 0.5) ** 2, 0, 1))
    return r


XS = np.linspace(0.0, L_M, 400)
RS = _radius(XS)


def _outline(tail, ang, mpp):
    e = np.array([np.cos(ang), np.sin(ang)])
    n = np.array([-e[1], e[0]])
    k = 1000.0 / mpp
    up = tail + (XS * k)[:, None] * e + (RS * k)[:, None] * n
    dn = tail + (XS * k)[:, None] * e - (RS * k)[:, None] * n
    return np.vstack([up, dn[::-1]])


def _coverage(pts):
    import cv2

    big = np.zeros((H * SS, W * SS), np.uint8)
    # pixel centres at integer coordinates: big pixel j covers [j, j+1) / SS - 0.5
    q = (pts + 0.5) * SS - 0.5
    cv2.fillPoly(big, [np.round(q * 16).astype(np.int32)], 255, cv2.LINE_8, shift=4)
    return cv2.resize(big.astype(np.float32) / 255.0, (W, H), interpolation=cv2.INTER_AREA)


def _write_scene(folder: Path, camera: str, n: int = 40, seed: int = 0, bubbles: int = 0,
                 noise: float = 2.0, entry: bool = False, highlight: float = 0.0,
                 blur: float = 0.0):
    import cv2

    rng = np.random.default_rng(seed)
    mpp = 10.0 if camera == "onshore" else 8.0
    L = 1000.0 * L_M / mpp
    vv, uu = np.mgrid[0:H, 0:W].astype(np.float32)
    u0, v0 = 20.0, 460.0
    if camera == "onshore":
        wl_v = 430.0
        bg = np.dstack([215 - 50 * vv / H, 200 - 35 * vv / H, 180 - 15 * vv / H])
        for _ in range(5):      # dark blocks on the horizon
            x0, w, h = rng.uniform(0, W), rng.uniform(20, 80), rng.uniform(20, 80)
            m = (np.abs(uu - x0) < w / 2) & (vv > wl_v - h) & (vv < wl_v)
            bg[m] *= 0.5
        bg[vv >= wl_v] = (110, 95, 60)
        body = np.array([55.0, 50.0, 60.0])
    else:
        wl_v = 60.0
        bg = np.dstack([80 + 25 * vv / H, 60 + 10 * vv / H, 25 + 5 * vv / H])
        body = np.array([40.0, 75.0, 120.0])
    bg = bg.astype(np.float32)
    path = folder / f"{camera}.avi"
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), FPS, (W, H))
    rows = []
    for k in range(n):
        # the body crosses the picture by more than its length (a temporal
        # background needs every pixel free of it in most frames): 20 m/s on
        # shore, 14 m/s under water
        t = k / FPS
        if camera == "onshore" and entry:
            # steeper and lower: the nose reaches the water line at frame 26
            ang = np.radians(20 + 100 * t)
            c = np.array([120 + 1500 * t, 200 + 1700 * t])
        elif camera == "onshore":
            ang = np.radians(20 + 100 * t)            # 20 -> 36 deg over the clip
            c = np.array([120 + 2000 * t, 150 + 800 * t])
        elif entry:
            # in through the surface: the nose first, the whole body under
            # water from frame 30 on
            ang = np.radians(40 + 75 * t)
            c = np.array([130 + 1060 * t, 40 + 1060 * t])
        else:
            ang = np.radians(40 + 75 * t)             # 40 -> 52 deg
            c = np.array([200 + 1060 * t, 170 + 1060 * t])
        e = np.array([np.cos(ang), np.sin(ang)])
        tail = c - 0.54 * L * e
        head = tail + L * e
        img = bg.copy()
        if camera == "underwater":   # bubbles trailing the stern
            for _ in range(bubbles):
                p = tail - e * rng.uniform(5, 60) + rng.normal(0, 12, 2)
                cv2.circle(img, (int(p[0]), int(p[1])), int(rng.uniform(2, 6)),
                           (190, 200, 200), -1, cv2.LINE_AA)
        a = _coverage(_outline(tail, ang, mpp))[..., None]
        if camera == "onshore" and entry:
            a[int(wl_v):] = 0.0       # under the surface: not seen from the shore
            if np.any(_outline(tail, ang, mpp)[:, 1] > wl_v):
                for _ in range(15):   # splash drops about the entry point
                    p = np.array([head[0] - (head[1] - wl_v) / np.tan(ang) + rng.normal(0, 25),
                                  wl_v - abs(rng.normal(0, 15))])
                    cv2.circle(img, (int(p[0]), int(p[1])), int(rng.uniform(2, 5)),
                               (250, 250, 250), -1, cv2.LINE_AA)
        q = np.clip(((uu - c[0]) * -e[1] + (vv - c[1]) * e[0]) / (100.0 / mpp), -1, 1)[..., None]
        # shading across the body, and a specular highlight: a narrow bright
        # stripe along it, half way to its brighter edge
        lum = body * (1 + 0.25 * q) + highlight * np.exp(-((q - 0.5) / 0.12) ** 2)
        img = img * (1 - a) + lum * a
        if camera == "underwater":   # the surface mirrors the scene below it
            top = int(wl_v)
            img[:top] = 0.6 * img[2 * top - 1:top - 1:-1]
        img += rng.normal(0.0, noise, img.shape)
        frame = np.clip(img + 0.5, 0, 255).astype(np.uint8)
        if blur > 0:    # a soft lens (after the noise: the sensor's grain is blurred too)
            frame = cv2.GaussianBlur(frame, (0, 0), blur)
        vw.write(frame)
        rows.append((k, *head, *tail, float(np.degrees(ang))))
    vw.release()
    truth = pd.DataFrame(rows, columns=["frame", "hu", "hv", "tu", "tv", "slope_deg"])
    np.savetxt(folder / "shape.csv", np.c_[XS, RS], delimiter=",", header="x_m,r_m", comments="")
    (folder / "run.toml").write_text(run_toml("foreign", {
        "water": WATER, f"camera.{camera}": camera_section(
            f"{camera}.avi", FPS, 1, mpp, [u0, v0], (v0 - wl_v) * mpp, 0.0)},
        vehicle={"length_m": L_M, "shape_csv": "shape.csv"}))
    return path, truth, mpp, wl_v


def _track(folder: Path, camera: str) -> pd.DataFrame:
    out = folder / "track.csv"
    r = subprocess.run([sys.executable, "-m", "pipeline.cli", "track", str(folder / f"{camera}.avi"),
                        "--run", str(folder / "run.toml"), "--camera", camera, "--every", "1",
                        "--out", str(out), "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    return pd.read_csv(out)


def _errors(df, truth):
    T = truth.set_index("frame").loc[df["frame"]].reset_index()
    eh = np.hypot(df.head_u_px - T.hu, df.head_v_px - T.hv).to_numpy()
    et = np.hypot(df.tail_u_px - T.tu, df.tail_v_px - T.tv).to_numpy()
    swap = np.hypot(df.head_u_px - T.tu, df.head_v_px - T.tv).to_numpy() < eh
    return eh, et, swap, (df.slope_deg - T.slope_deg).to_numpy()


def _text(col: pd.Series) -> np.ndarray:
    """A text column of track.csv (empty cells read as NaN) as strings."""
    return col.astype("string").fillna("").to_numpy(str)


def _metrics(folder: Path, camera: str, bubbles: int = 0, noise: float = 2.0,
             entry: bool = False, highlight: float = 0.0, blur: float = 0.0,
             seed: int = 0) -> dict:
    _, truth, mpp, wl_v = _write_scene(folder, camera, bubbles=bubbles, noise=noise,
                                       entry=entry, highlight=highlight, blur=blur, seed=seed)
    df = _track(folder, camera)
    assert len(df) == len(truth)
    eh, et, swap, es = _errors(df, truth)
    # whole body in view: every outline point in the picture and clear of the surface
    full = []
    for _, r in truth.iterrows():
        p = _outline(np.array([r.tu, r.tv]), np.radians(r.slope_deg), mpp)
        inside = (p[:, 0] >= -0.5) & (p[:, 0] <= W - 0.5) & (p[:, 1] >= -0.5) & (p[:, 1] <= H - 0.5)
        side = p[:, 1] < wl_v if camera == "onshore" else p[:, 1] > wl_v
        full.append(bool(np.all(inside & side)))
    full = np.array(full)
    ok = df["ok"].to_numpy() == 1
    meas = np.isfinite(eh)

    def rms(x, m):
        return float(np.sqrt(np.mean(x[m] ** 2))) if m.any() else float("nan")

    # the CG (Eq. 21: 1.08 m of 2 m from the tail) of the rows with part of the body in view
    T = truth.set_index("frame").loc[df["frame"]]
    f = 1.08 / L_M
    cg_err_mm = mpp * np.hypot(
        (df.tail_u_px + f * (df.head_u_px - df.tail_u_px) - (T.tu + f * (T.hu - T.tu))).to_numpy(),
        (df.tail_v_px + f * (df.head_v_px - df.tail_v_px) - (T.tv + f * (T.hv - T.tv))).to_numpy())
    part = ~full & meas
    measured_part = part & (_text(df["reason"]) == "partly_visible")
    return dict(full=int(full.sum()), ok_frac=float(ok[full].mean()),
                part_ends=int(np.sum(part & (_text(df["cg_from"]) == "ends"))),
                part_n=int(measured_part.sum()),
                part_cg_max_mm=float(cg_err_mm[measured_part].max()) if measured_part.any()
                else float("nan"),
                swaps=int(np.sum(swap & meas)),
                head_rms=rms(eh, full & meas), tail_rms=rms(et, full & meas),
                slope_rms=rms(es, full & meas),
                head_rms_ok=rms(eh, ok), tail_rms_ok=rms(et, ok), slope_rms_ok=rms(es, ok),
                worst_ok=float(np.max(np.maximum(eh, et)[ok])) if ok.any() else float("nan"),
                reasons=sorted(set(_text(df["reason"]))))


@pytest.mark.parametrize("camera", ["onshore", "underwater"])
def test_foreign_footage_through_the_cli(tmp_path, camera):
    # under water: the mirror at the surface, no bubbles (see the next tests)
    m = _metrics(tmp_path, camera)
    assert m["full"] >= 30, m
    assert m["swaps"] == 0, m
    assert m["ok_frac"] >= 0.98, m
    assert m["head_rms"] < 1.0 and m["tail_rms"] < 1.0, m
    assert m["slope_rms"] < 0.3, m


def test_foreign_footage_on_shore_with_strong_noise(tmp_path):
    # sensor noise of 6 grey levels (three times the other scenes) at a body
    # contrast of about 130: the first frames, tracked from one measurement
    # only, once ended 4-6 px off and were flagged ok
    m = _metrics(tmp_path, "onshore", noise=6.0)
    assert m["swaps"] == 0, m
    assert m["ok_frac"] >= 0.98, m
    assert m["head_rms"] < 1.0 and m["tail_rms"] < 1.0 and m["slope_rms"] < 0.3, m
    assert m["head_rms_ok"] < 1.0 and m["tail_rms_ok"] < 1.0, m


def test_foreign_footage_on_shore_nose_into_the_water(tmp_path):
    # the flight ends in the water (hidden from the shore), with splash drops
    # about the entry point: a body cut by the water line is measured from
    # its tail and the known length, never as a whole short body (it once
    # was: 'ends' with the CG 56-319 mm off). There is no target for such
    # rows; 30 mm is 3 px (measured: 26 mm where the nose is 10 px under the
    # line and the cut columns pull the stern 2 px along the axis)
    m = _metrics(tmp_path, "onshore", entry=True)
    assert m["full"] >= 20 and m["ok_frac"] >= 0.98, m
    assert m["head_rms"] < 1.0 and m["tail_rms"] < 1.0 and m["slope_rms"] < 0.3, m
    assert m["part_ends"] == 0, m
    assert m["part_n"] >= 2 and m["part_cg_max_mm"] < 30.0, m


@pytest.mark.parametrize("seed", [0, 1])
def test_foreign_footage_on_shore_blurred_nose_at_the_water_line_is_not_ok(tmp_path, seed):
    # the flight into the water, a lens blur of 1 px and noise of 8 grey
    # levels: where the nose reaches the water line its blurred tip merges
    # with the line, and the fit ended 3.5-6 px off along the axis (length
    # 2-3 % off, within the 5 % of the length check) flagged ok. No ok row
    # may have an end more than 3 px off (the poor_fit rows after it, nose
    # in the water, may even be the wrong way round: no target for those)
    m = _metrics(tmp_path, "onshore", entry=True, blur=1.0, noise=8.0, seed=seed)
    assert m["full"] >= 20 and m["ok_frac"] >= 0.9, m
    assert m["worst_ok"] <= 3.0, {k: m[k] for k in ("full", "ok_frac", "worst_ok")}


def test_foreign_footage_on_shore_reasons_are_the_documented_ones(tmp_path):
    # the same flight, seed 3: the last frame (the body almost gone under the
    # line) came out with the tracking path's internal "partly_visible_fast"
    m = _metrics(tmp_path, "onshore", entry=True, blur=1.0, noise=8.0, seed=3)
    documented = {"", "partly_visible", "no_end_visible", "not_found", "no_contrast",
                  "poor_fit", "length_mismatch", "orientation_unsure"}
    assert set(m["reasons"]) <= documented, m["reasons"]
    assert m["worst_ok"] <= 3.0, m["worst_ok"]


@pytest.mark.parametrize("bubbles, noise", [(10, 2.0), (30, 2.0), (30, 6.0)])
def test_foreign_footage_under_water_with_bubbles_meets_the_targets(tmp_path, bubbles, noise):
    # bright bubbles trailing the stern in every frame, some touching the
    # stern face and continuing the outline: the targets on the fully
    # visible frames, no swap, and what is flagged ok is right. With strong
    # noise the width profile cannot tell nose from stern in many frames
    # (the track started the wrong way round and was lost at frame 25): the
    # motion along the track decides
    m = _metrics(tmp_path, "underwater", bubbles=bubbles, noise=noise)
    assert m["swaps"] == 0, m
    assert m["ok_frac"] >= 0.98, m
    assert m["head_rms"] < 1.0 and m["tail_rms"] < 1.0 and m["slope_rms"] < 0.3, m
    assert m["head_rms_ok"] < 1.0 and m["tail_rms_ok"] < 1.0 and m["slope_rms_ok"] < 0.3, m


def test_foreign_footage_under_water_with_a_specular_highlight(tmp_path):
    # a stripe 120 grey levels brighter than the body along it, next to a
    # faint edge on the body's dark side: the strongest ridge pairs 2 R apart
    # were highlight and water (1 of 40 frames ok); a pair needs both edges
    m = _metrics(tmp_path, "underwater", highlight=120.0)
    assert m["swaps"] == 0, m
    assert m["ok_frac"] >= 0.98, m
    assert m["head_rms"] < 1.0 and m["tail_rms"] < 1.0 and m["slope_rms"] < 0.3, m


def test_foreign_footage_under_water_entry_through_the_surface(tmp_path):
    # the body comes in through the mirror, nose first, ten bubbles at the
    # stern: the frame whose outline is 1.2 px under the surface (frame 30)
    # counts as fully visible and was flagged partly_visible (9 of 10 ok)
    m = _metrics(tmp_path, "underwater", bubbles=10, entry=True)
    assert m["full"] >= 8 and m["swaps"] == 0, m
    assert m["ok_frac"] >= 0.98, m
    assert m["head_rms"] < 1.0 and m["tail_rms"] < 1.0 and m["slope_rms"] < 0.3, m
