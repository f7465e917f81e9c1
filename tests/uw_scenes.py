"""Under-water scenes drawn by a renderer of their own, for the under-water tracker.

Not :mod:`pipeline.synth` and not the polygons of ``test_foreign_footage``:
the body (the paper's profile, Eq. 1 through :class:`pipeline.model.geometry.Shape`)
is drawn from its distance field, ``coverage = clip(r(x) - |t| + 1/2)``
with ``x`` along and ``t`` across its axis (2 x 2 supersampled), in front of
water of a colour and gradient of its own, with light rays from the surface
that move, marine snow, and bubble wakes that are drawn over the body along
its sides and trailing behind it (touching the stern face), an optional air
cavity round the fore-body, in colour, written as Motion-JPEG or FFV1.

Scenes are described by :class:`Scene`; :func:`write_scene` writes the
video, a ``run.toml`` and returns the truth (pixel poses and whether the whole
outline is in view and under the water line).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from conftest import WATER, camera_section, run_toml

L_M = 2.0


@dataclass(frozen=True)
class Scene:
    """One scene: size, scale, water, path of the body and what hides it."""

    width: int = 640
    height: int = 480
    mm_per_px: float = 8.0
    n: int = 40
    fps: float = 250.0
    water: tuple = (60.0, 90.0, 40.0)       # BGR at the top
    water_bottom: tuple = (30.0, 50.0, 25.0)
    body: tuple = (35.0, 45.0, 55.0)         # BGR, lit side brighter by ``shade``
    shade: float = 0.5
    surface_v: float | None = 40.0           # water line row (None: no surface in view)
    tail0: tuple = (100.0, 120.0)            # tail in frame 0 [px]
    vel: tuple = (5.0, 5.0)                  # px per frame
    slope0_deg: float = 45.0
    pitch_deg_per_frame: float = 0.5
    wake: int = 80                           # bubbles per frame along and behind the body
    wake_reach: float = 1.0                  # of L behind the tail
    side_bubbles: float = 0.4                # share of the wake along the rear body sides
    nose_bubbles: int = 0                    # bubbles about the nose
    cavity: bool = False                     # bright air layer round the fore-body
    rays: int = 4
    snow: int = 300
    noise: float = 2.0
    codec: str = "MJPG"
    seed: int = 0


def _radius_px(scene: Scene, x_px: np.ndarray) -> np.ndarray:
    from pipeline.model.geometry import Shape

    shape = Shape.paper(L_M)
    k = 1000.0 / scene.mm_per_px
    x = np.clip(x_px / k, 0.0, L_M)
    r = shape.radius(np.clip(x, 1e-9, L_M - 1e-9)) * k
    return np.where((x_px >= 0) & (x_px <= L_M * k), r, 0.0)


def pose(scene: Scene, k: int):
    """Tail [px], unit axis tail -> head and slope [deg] in frame ``k``."""
    ang = np.radians(scene.slope0_deg + scene.pitch_deg_per_frame * k)
    e = np.array([np.cos(ang), np.sin(ang)])
    tail = np.array(scene.tail0) + k * np.array(scene.vel)
    return tail, e, float(np.degrees(ang))


def _coverage(scene: Scene, tail, e, uu, vv):
    L = 1000.0 * L_M / scene.mm_per_px
    n = np.array([-e[1], e[0]])
    x = (uu - tail[0]) * e[0] + (vv - tail[1]) * e[1]
    t = (uu - tail[0]) * n[0] + (vv - tail[1]) * n[1]
    r = _radius_px(scene, x)
    # signed distance to the outline along its normal (r - |t| over
    # sqrt(1 + r'^2)), at sub-sample points half a pixel apart: a ramp half a
    # pixel wide, so that the 2 x 2 average is the pixel's area coverage
    slope = (_radius_px(scene, x + 0.25) - _radius_px(scene, x - 0.25)) / 0.5
    dist = (r - np.abs(t)) / np.sqrt(1.0 + slope ** 2)
    cov = np.clip(2.0 * dist + 0.5, 0.0, 1.0)
    cov *= np.clip(2.0 * x + 0.5, 0.0, 1.0) * (x <= L)
    return cov, x, t, r


def _supersampled(scene: Scene, tail, e):
    """Coverage, ``q = t / R`` and ``x`` on the pixel grid (2 x 2 samples per pixel).

    Computed in the body's bounding box only (coverage 0, ``x = -1``
    elsewhere).
    """
    import cv2

    W, H = scene.width, scene.height
    L = 1000.0 * L_M / scene.mm_per_px
    R = 0.5 * 0.2 * 1000.0 / scene.mm_per_px
    ends = np.array([tail, tail + L * np.asarray(e)])
    lo = np.clip(np.floor(ends.min(axis=0) - R - 3), 0, [W, H]).astype(int)
    hi = np.clip(np.ceil(ends.max(axis=0) + R + 3), 0, [W, H]).astype(int)
    cov_p = np.zeros((H, W), np.float32)
    q_p = np.zeros((H, W), np.float32)
    x_p = np.full((H, W), -1.0, np.float32)
    if (hi <= lo).any():
        return cov_p, q_p, x_p
    w, h = hi - lo
    vv, uu = np.mgrid[0:2 * h, 0:2 * w].astype(np.float64)
    uu = lo[0] + (uu - 0.5) / 2.0
    vv = lo[1] + (vv - 0.5) / 2.0
    cov, x, t, _ = _coverage(scene, tail, e, uu, vv)
    q = np.clip(t / max(R, 1.0), -1.0, 1.0)
    for out, a in ((cov_p, cov), (q_p, q), (x_p, x)):
        out[lo[1]:hi[1], lo[0]:hi[0]] = cv2.resize(a.astype(np.float32), (int(w), int(h)),
                                                   interpolation=cv2.INTER_AREA)
    return cov_p, q_p, x_p


def _bubble(img, p, rad, level, rim=0.6):
    """A bubble: a bright disk with a darker rim, anti-aliased, drawn over ``img``."""
    W, H = img.shape[1], img.shape[0]
    r0 = int(np.ceil(rad + 2))
    u0, v0 = int(np.floor(p[0])), int(np.floor(p[1]))
    ul, uh = max(u0 - r0, 0), min(u0 + r0 + 1, W)
    vl, vh = max(v0 - r0, 0), min(v0 + r0 + 1, H)
    if ul >= uh or vl >= vh:
        return
    vv, uu = np.mgrid[vl:vh, ul:uh].astype(np.float64)
    d = np.hypot(uu - p[0], vv - p[1])
    a = np.clip(rad - d + 0.5, 0, 1)[..., None]
    lv = level * (1.0 - (1.0 - rim) * np.clip(d / max(rad, 0.5), 0, 1) ** 4)[..., None]
    img[vl:vh, ul:uh] = img[vl:vh, ul:uh] * (1 - a) + lv * a


def write_scene(folder: Path, scene: Scene, name: str = "underwater") -> pd.DataFrame:
    """Write ``name.avi`` and ``run.toml`` into ``folder``; return the truth per frame."""
    import cv2

    rng = np.random.default_rng(scene.seed)
    W, H = scene.width, scene.height
    vv, uu = np.mgrid[0:H, 0:W].astype(np.float32)
    f = (vv / H)[..., None]
    bg = (1 - f) * np.array(scene.water, np.float32) + f * np.array(scene.water_bottom, np.float32)
    L = 1000.0 * L_M / scene.mm_per_px
    R = 0.1 * 1000.0 / scene.mm_per_px
    snow = np.c_[rng.uniform(0, W, scene.snow), rng.uniform(0, H, scene.snow)]
    ray_c = rng.uniform(0, W, scene.rays)
    ray_w = rng.uniform(8, 30, scene.rays)
    ray_a = rng.uniform(15, 40, scene.rays)
    ray_ang = np.radians(rng.uniform(-25, 25))
    path = folder / f"{name}.avi"
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*scene.codec), scene.fps, (W, H))
    rows = []
    for k in range(scene.n):
        tail, e, slope = pose(scene, k)
        n = np.array([-e[1], e[0]])
        head = tail + L * e
        img = bg.copy()
        # light rays from the surface: bands slanted by ray_ang, drifting, fading with depth
        across = uu * np.cos(ray_ang) - vv * np.sin(ray_ang)
        for c, w, a in zip(ray_c, ray_w, ray_a):
            band = a * np.exp(-((across - c - 0.8 * k) / w) ** 2) * np.exp(-vv / (1.5 * H))
            img += band[..., None] * np.array([0.8, 1.0, 0.9], np.float32)
        cov, q, x = _supersampled(scene, tail, e)
        lum = np.array(scene.body, np.float32) * (1 + scene.shade * q[..., None])
        if scene.cavity:
            # a thin bright air layer round the fore-body, just outside the outline
            cav_cov, _, _ = _supersampled(
                Scene(**{**scene.__dict__, "mm_per_px": scene.mm_per_px * 0.93}),
                tail - 0.02 * L * e, e)
            ring = np.clip(cav_cov - cov, 0, 1) * (x > 0.55 * L)
            img = img * (1 - 0.6 * ring[..., None]) + 0.6 * ring[..., None] * 170.0
        img = img * (1 - cov[..., None]) + lum * cov[..., None]
        for p in snow + rng.normal(0, 0.3, snow.shape) + np.array([0.0, -0.5 * k]):
            u0, v0 = int(p[0]) % W, int(p[1]) % H
            img[v0, u0] += 18.0
        nw = scene.wake
        ns = int(scene.side_bubbles * nw)
        for i in range(nw):
            if i < ns:     # along the rear body sides, on and just off the outline
                xs = rng.uniform(0.0, 0.5 * L)
                side = rng.choice([-1.0, 1.0])
                p = tail + xs * e + side * (float(_radius_px(scene, np.array([xs]))[0])
                                            + rng.normal(0, 3)) * n
            else:          # trailing the stern, from the stern face on
                p = tail - e * rng.uniform(0, scene.wake_reach * L) + rng.normal(0, 0.7 * R) * n
            _bubble(img, p, rng.uniform(1.5, 5.0), rng.uniform(150, 230))
        for _ in range(scene.nose_bubbles):
            p = head - e * rng.uniform(0, 0.3 * L) + rng.choice([-1, 1]) * n * rng.uniform(0.3, 1.2) * R
            _bubble(img, p, rng.uniform(1.5, 3.5), rng.uniform(150, 220))
        if scene.surface_v is not None:
            top = int(scene.surface_v)
            img[:top] = 0.6 * img[2 * top - 1:top - 1:-1]
        img += rng.normal(0.0, scene.noise, img.shape)
        vw.write(np.clip(img + 0.5, 0, 255).astype(np.uint8))
        # whole outline in the picture and under the surface
        xs = np.linspace(0, L, 200)
        rs = _radius_px(scene, xs)
        pts = np.vstack([tail + xs[:, None] * e + rs[:, None] * n,
                         tail + xs[:, None] * e - rs[:, None] * n])
        inside = ((pts[:, 0] >= -0.5) & (pts[:, 0] <= W - 0.5) & (pts[:, 1] >= -0.5)
                  & (pts[:, 1] <= H - 0.5))
        if scene.surface_v is not None:
            inside &= pts[:, 1] > scene.surface_v
        rows.append((k, *head, *tail, slope, bool(inside.all())))
    vw.release()
    u0, v0 = 20.0, float(H - 20)
    wl_mm = (v0 - (scene.surface_v if scene.surface_v is not None else -1000.0)) * scene.mm_per_px
    (folder / "run.toml").write_text(run_toml("uw-scene", {
        "water": WATER, f"camera.{name}": camera_section(
            f"{name}.avi", scene.fps, 1, scene.mm_per_px, [u0, v0], wl_mm, 0.0)},
        vehicle={"length_m": L_M}))
    return pd.DataFrame(rows, columns=["frame", "hu", "hv", "tu", "tv", "slope_deg", "full"])


#: the failure modes of the under-water method, one scene each (module doc)
SCENES = {
    # a dense wake along the rear body and behind the stern, greenish water, rays
    "wake": Scene(wake=120, side_bubbles=0.4, seed=1),
    # pitch-over from 60 deg through the vertical to 120 deg, blue water, no
    # surface in view: the body comes in through the top border
    "pitch": Scene(water=(110.0, 70.0, 30.0), water_bottom=(70.0, 40.0, 15.0),
                   body=(60.0, 55.0, 50.0), surface_v=None, height=600, tail0=(300.0, -200.0),
                   vel=(0.0, 12.0), slope0_deg=60.0, pitch_deg_per_frame=1.5,
                   wake=60, n=44, seed=2),
    # close-up: the body 80 % of the frame width, leaving through the right
    # border; brownish water, an air cavity round the fore-body, bubbles at the nose
    "closeup": Scene(mm_per_px=4.0, water=(50.0, 80.0, 95.0), water_bottom=(30.0, 50.0, 60.0),
                     body=(25.0, 30.0, 35.0), surface_v=None, tail0=(40.0, 150.0),
                     vel=(4.0, 1.0), slope0_deg=8.0, pitch_deg_per_frame=0.1,
                     wake=80, cavity=True, nose_bubbles=10, seed=3, n=40),
    # FFV1, strong noise, the wake touching both sides, a bright body side
    "ffv1": Scene(codec="FFV1", noise=5.0, body=(90.0, 100.0, 110.0), shade=0.6,
                  wake=100, side_bubbles=0.6, slope0_deg=30.0, pitch_deg_per_frame=1.0,
                  seed=4),
}
