"""Rendering of synthetic high-speed camera frames.

``render_frame(scenario, camera_name, frame_index) -> np.ndarray`` returns one
frame as an (height, width, 3) uint8 BGR image, the same layout OpenCV's
``VideoCapture.read`` returns. Frames are independent: each one is drawn from
the scenario alone (its random numbers are seeded by scenario seed, camera and
frame index), so any frame can be rendered in any order and twice gives the
same pixels.

What a frame holds:
- the exact side-view silhouette of R(x) (Eq. 1), anti-aliased by coverage:
  a first-order signed distance ``|n| - R(s)`` (capped by the two end faces),
  evaluated only near the body's axis, sorts pixels into inside, outside and
  edge; edge pixels get their exact coverage from 4 x 4 sub-pixel samples of
  the inside test ``0 <= s <= L, |n| <= R(s)``; cylinder shading;
- motion blur: the average of ``SUB_EXPOSURES`` renderings spread over the
  exposure, centred on the frame time ``t0_s + i / fps``;
- on shore: a sky (or brick wall) background with low-frequency structure and
  vignetting, the water below the water line (the part of the body under it is
  hidden), spray at the entry point after the entry;
- under water: dark turbid water brighter toward the surface, a bright bubble
  cloud along the path of the nose behind the body, drawn behind the body and,
  sparser, in front of its edges; above the free surface line the inverted
  reflection of the scene; the part of the body above the surface is not seen;
- sensor noise (read noise plus shot noise) and an 8-bit quantisation.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from pipeline.synth.scenarios import Scenario, SynthCamera

SUB_EXPOSURES = 5
SUPERSAMPLE = 4  # edge pixels: 4 x 4 sub-pixel samples per sub-exposure
_CAM_ID = {"onshore": 1, "underwater": 2}


def _lowfreq(rng, h, w, cells, octaves=3, aspect=1.0):
    """Smooth random field of unit standard deviation (cubic-upsampled noise)."""
    out = np.zeros((h, w), np.float32)
    amp = 1.0
    for o in range(octaves):
        cy = max(2, int(cells * 2**o))            # aspect > 1: streaks along the rows
        cx = max(2, int(cells * 2**o / aspect))
        small = rng.standard_normal((cy, cx)).astype(np.float32)
        out += amp * cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC)
        amp *= 0.5
    out -= out.mean()
    return out / max(float(out.std()), 1e-6)


def _vignette(h, w, strength):
    v, u = np.mgrid[0:h, 0:w].astype(np.float32)
    r2 = ((u - 0.5 * w) / (0.5 * w)) ** 2 + ((v - 0.5 * h) / (0.5 * h)) ** 2
    return 1.0 - strength * 0.5 * r2


class _Static:
    """Per-camera static layers, built once per scenario and camera."""

    def __init__(self, sc: Scenario, cam: SynthCamera):
        rng = np.random.default_rng([sc.seed, _CAM_ID.get(cam.name, 3), 12345])
        h, w = cam.height, cam.width
        lk = cam.look
        rows = np.arange(h, dtype=np.float32)[:, None]
        # fraction of each pixel row above the surface line (anti-aliased)
        above = np.clip(cam.v_y0 - rows + 0.5, 0.0, 1.0)
        self.above = above
        vig = _vignette(h, w, lk.get("vignette", 0.2))
        if not cam.underwater:
            frac = np.clip(rows / max(cam.v_y0, 1.0), 0, 1)
            sky = lk["top"] + (lk["bottom"] - lk["top"]) * frac
            sky = sky + lk["clouds"] * _lowfreq(rng, h, w, 3, 4)
            if lk["kind"] == "wall":
                sky = sky + self._bricks(rng, h, w, cam)
            water = (lk["water"] + lk["water_tex"] * _lowfreq(rng, h, w, 6, 3, aspect=8.0)
                     + 0.3 * lk["water_tex"] * _lowfreq(rng, h, w, 40, 1, aspect=6.0))
            bg = above * sky + (1 - above) * water
            # a light band where the far side of the pool meets the water
            band = np.exp(-0.5 * ((rows - cam.v_y0 + 1.5) / 1.2) ** 2)
            bg = bg + 25.0 * band
        else:
            depth_m = np.maximum(rows - cam.v_y0, 0.0) * cam.mm_per_px / 1000.0
            water = lk["water"] + lk["gradient"] * np.exp(-depth_m / 1.2)
            water = water + lk["turbid"] * _lowfreq(rng, h, w, 4, 4)
            bg = water + 0 * rows
            # bubble speckle: fixed in the picture (bubbles drift slowly)
            fine = cv2.GaussianBlur(rng.random((h, w), dtype=np.float32), (0, 0), 1.2)
            fine = (fine - fine.mean()) / max(float(fine.std()), 1e-6)
            med = _lowfreq(rng, h, w, 24, 2)
            self.tex_back = np.clip(0.8 + 0.25 * fine + 0.2 * med, 0.2, 1.5).astype(np.float32)
            self.tex_front = np.clip(0.6 * fine + 0.5 * med - 0.2, 0.0, 1.0).astype(np.float32)
            self.ripple = (1.0 + 0.08 * _lowfreq(rng, h, w, 10, 2, aspect=5.0)).astype(np.float32)
        self.bg = (bg * vig).astype(np.float32)
        self.vig = vig

        if cam.underwater:
            self.bubble_col = (lk["bubbles"] * vig).astype(np.float32)
        tint = lk.get("tint", (1.0, 1.0, 1.0))
        levels = np.arange(256, dtype=np.float64)
        self.tint_lut = np.clip(np.round(levels[:, None] * np.asarray(tint)[None, :]), 0, 255
                                ).astype(np.uint8).reshape(256, 1, 3)
        # radius lookup table for the silhouette
        self.lut_n = 16000
        self.lut_s = np.linspace(0.0, sc.length_m, self.lut_n + 1)
        self.lut_r = sc.shape.radius(self.lut_s).astype(np.float32)
        self.lut_r[-1] = 0.0

    @staticmethod
    def _bricks(rng, h, w, cam):
        bh = max(4, int(round(90.0 / cam.mm_per_px)))   # 9 cm courses
        bw = 2 * bh + bh // 2
        v, u = np.mgrid[0:h, 0:w]
        course = v // bh
        shift = (course % 2) * (bw // 2)
        col = (u + shift) // bw
        tone = rng.normal(0.0, 9.0, size=(h // bh + 2, w // bw + 3)).astype(np.float32)
        out = tone[course, col]
        mortar = ((v % bh) < max(1, bh // 9)) | (((u + shift) % bw) < max(1, bh // 9))
        return np.where(mortar, -28.0, out).astype(np.float32)


def _static(sc: Scenario, cam: SynthCamera) -> _Static:
    cache = sc.__dict__.setdefault("_render_cache", {})
    if cam.name not in cache:
        cache[cam.name] = _Static(sc, cam)
    return cache[cam.name]


def _body_layer(sc: Scenario, cam: SynthCamera, st: _Static, times: np.ndarray):
    """Coverage (alpha) and premultiplied shade of the body averaged over ``times``.

    Returns (v0, v1, u0, u1, alpha, shade) for the bounding box, or None."""
    tr = sc.truth
    L = sc.length_m
    px_m = cam.mm_per_px / 1000.0
    rmax = float(st.lut_r.max())
    s_all = tr.state(times)
    hu, hv = cam.to_px(*tr.points(times, L))
    tu, tv = cam.to_px(*tr.points(times, 0.0))
    pad = rmax / px_m + 3
    u0 = int(max(0, math.floor(min(hu.min(), tu.min()) - pad)))
    u1 = int(min(cam.width, math.ceil(max(hu.max(), tu.max()) + pad) + 1))
    v0 = int(max(0, math.floor(min(hv.min(), tv.min()) - pad)))
    v1 = int(min(cam.height, math.ceil(max(hv.max(), tv.max()) + pad) + 1))
    if u1 <= u0 or v1 <= v0:
        return None
    vv, uu = np.mgrid[v0:v1, u0:u1].astype(np.float32)
    # only pixels near the axis segment at mid-exposure need the full evaluation
    m = len(times) // 2
    seg_u, seg_v = np.float32(hu[m] - tu[m]), np.float32(hv[m] - tv[m])
    seg2 = float(seg_u * seg_u + seg_v * seg_v)
    du = uu - np.float32(tu[m])
    dv = vv - np.float32(tv[m])
    w = np.clip((du * seg_u + dv * seg_v) / np.float32(max(seg2, 1e-9)), 0.0, 1.0)
    dist2 = (du - w * seg_u) ** 2 + (dv - w * seg_v) ** 2
    blur_px = max(float(np.hypot(hu - hu[m], hv - hv[m]).max()),
                  float(np.hypot(tu - tu[m], tv - tv[m]).max()))
    reach = rmax / px_m + blur_px + 2.0
    sel = np.flatnonzero(dist2.ravel() <= np.float32(reach * reach))
    uu = uu.ravel()[sel]
    vv = vv.ravel()[sel]
    alpha = np.zeros(uu.shape, np.float32)
    shade = np.zeros(uu.shape, np.float32)
    lk = cam.look
    for k in range(len(times)):
        th = float(s_all["theta"][k])
        c, sn = math.cos(th), math.sin(th)
        ax_u, ax_v = cam.travel * c, sn           # body axis (tail -> nose) in pixels
        ny_u, ny_v = cam.travel * sn, -c          # body "up" normal in pixels
        du = uu - np.float32(tu[k])
        dv = vv - np.float32(tv[k])
        s = (du * ax_u + dv * ax_v) * px_m        # station from the tail [m]
        n = (du * ny_u + dv * ny_v) * px_m        # offset from the axis [m]
        idx = np.clip(s * np.float32(st.lut_n / L) + np.float32(0.5), 0, st.lut_n).astype(np.int32)
        r = st.lut_r[idx]                         # R(s) [m], nearest of 16000 stations
        # first-order signed distance [px]: >= the true distance at the sides (by at most
        # 1/cos of the generator's slope, 30 deg at the tip), <= it at the end faces
        d = np.maximum(np.maximum(np.abs(n) - r, -s), s - L) / px_m
        cov = (d < 0).astype(np.float32)
        edge = np.flatnonzero(np.abs(d) < 1.0)    # pixels the outline may cross
        if edge.size:
            cov[edge] = _edge_coverage(s[edge], n[edge], ax_u, ax_v, ny_u, ny_v, px_m, L, st)
        q = np.clip(n / np.maximum(r, 1e-4), -1.0, 1.0)        # -1 lower .. +1 upper side
        lum = lk["body"] * (0.7 + 0.3 * q) + lk["highlight"] * np.exp(-((q - 0.45) / 0.3) ** 2)
        alpha += cov
        shade += cov * lum
    a_box = np.zeros((v1 - v0) * (u1 - u0), np.float32)
    s_box = np.zeros((v1 - v0) * (u1 - u0), np.float32)
    a_box[sel] = alpha / len(times)
    s_box[sel] = shade / len(times)
    return v0, v1, u0, u1, a_box.reshape(v1 - v0, u1 - u0), s_box.reshape(v1 - v0, u1 - u0)


def _edge_coverage(s, n, ax_u, ax_v, ny_u, ny_v, px_m, L, st) -> np.ndarray:
    """Exact coverage of edge pixels to 1/SUPERSAMPLE^2 of a pixel: the fraction of
    SUPERSAMPLE x SUPERSAMPLE sub-pixel centres inside the silhouette
    (0 <= s <= L and |n| <= R(s))."""
    o = (np.arange(SUPERSAMPLE, dtype=np.float32) + 0.5) / SUPERSAMPLE - 0.5
    ou, ov = np.meshgrid(o, o)
    ou, ov = ou.ravel(), ov.ravel()
    ds = ((ou * ax_u + ov * ax_v) * px_m).astype(np.float32)
    dn = ((ou * ny_u + ov * ny_v) * px_m).astype(np.float32)
    ss = s[:, None] + ds[None, :]
    nn = n[:, None] + dn[None, :]
    idx = np.clip(ss * np.float32(st.lut_n / L) + np.float32(0.5), 0, st.lut_n).astype(np.int32)
    inside = (ss >= 0) & (ss <= L) & (np.abs(nn) <= st.lut_r[idx])
    return inside.mean(axis=1, dtype=np.float32)


def _bubbles(sc: Scenario, cam: SynthCamera, st: _Static, t: float):
    """Bubble-cloud density (0..1) up to time t, with its bounding box.

    The cloud is a union of discs drawn on a quarter-resolution canvas: along
    the path of the nose shoulder (the cavity it opens; older discs larger and
    dimmer), along the path of the tail (its wake) and a thin sheath along the
    immersed body. Returns (v0, v1, u0, u1, density) or None."""
    if t <= 0.0:
        return None
    f = 4
    h, w = (cam.height + f - 1) // f, (cam.width + f - 1) // f
    canvas = np.zeros((h, w), np.float32)
    tr = sc.truth
    rmax = float(st.lut_r.max())
    kpx = 1000.0 / cam.mm_per_px / f
    taus = np.arange(0.0, t, 0.5e-3)
    ages = t - taus
    order = np.argsort(-ages)  # oldest first, the brighter young cloud on top
    discs = []
    for station, gain, grow in ((sc.length_m - 1.5 * rmax, 1.0, 10.0), (0.0, 0.7, 6.0)):
        xs, ys = tr.points(taus, station)
        u, v = cam.to_px(xs, ys)
        for j in order:
            age, depth = ages[j], -ys[j]
            if depth < -0.05:
                continue
            r_m = rmax * min(1.2 + grow * age, 3.0) * (1.0 + 1.0 * math.exp(-max(depth, 0.0) / 0.2))
            lvl = gain * math.exp(-age / 0.10) * (0.75 + 0.25 * math.sin(12.9898 * (j + 1)) ** 2)
            discs.append((u[j] / f, v[j] / f, r_m * kpx, lvl))
    # the sheath: bubbles clinging to the immersed body, from the shoulder back
    st_s = np.linspace(0.0, sc.length_m - 1.5 * rmax, 24)
    xs, ys = tr.points(np.full(st_s.shape, t), st_s)
    u, v = cam.to_px(xs, ys)
    for j in range(len(st_s)):
        if ys[j] < 0.0:
            discs.append((u[j] / f, v[j] / f, 1.3 * rmax * kpx, 0.4))
    if not discs:
        return None
    for cu, cv_, rp, lvl in discs:
        cv2.circle(canvas, (int(round(cu * 4)), int(round(cv_ * 4))), int(round(rp * 4)),
                   float(lvl), thickness=-1, lineType=cv2.LINE_8, shift=2)
    arr = np.array(discs)
    pad = 6
    cu0 = int(max(0, math.floor((arr[:, 0] - arr[:, 2]).min()) - pad))
    cu1 = int(min(w, math.ceil((arr[:, 0] + arr[:, 2]).max()) + pad))
    cv0 = int(max(0, math.floor((arr[:, 1] - arr[:, 2]).min()) - pad))
    cv1 = int(min(h, math.ceil((arr[:, 1] + arr[:, 2]).max()) + pad))
    if cu1 <= cu0 or cv1 <= cv0:
        return None
    part = cv2.GaussianBlur(canvas[cv0:cv1, cu0:cu1], (0, 0), 1.5)
    full = cv2.resize(part, ((cu1 - cu0) * f, (cv1 - cv0) * f), interpolation=cv2.INTER_LINEAR)
    v0, u0 = cv0 * f, cu0 * f
    v1, u1 = min(cam.height, cv1 * f), min(cam.width, cu1 * f)
    full = full[:v1 - v0, :u1 - u0]
    dens = np.clip(full * st.tex_back[v0:v1, u0:u1], 0.0, 1.0) * (1.0 - st.above[v0:v1])
    return v0, v1, u0, u1, dens


def render_frame(scenario: Scenario, camera_name: str, frame_index: int,
                 noise: bool = True) -> np.ndarray:
    """Render frame ``frame_index`` of camera ``camera_name`` (uint8 BGR image)."""
    cam = scenario.camera(camera_name)
    if not 0 <= frame_index < cam.n_frames:
        raise IndexError(f"frame {frame_index} outside 0..{cam.n_frames - 1}")
    st = _static(scenario, cam)
    lk = cam.look
    t = float(cam.frame_time(frame_index))
    times = t + cam.exposure_s * ((np.arange(SUB_EXPOSURES) + 0.5) / SUB_EXPOSURES - 0.5)
    img = st.bg.copy()
    bub = _bubbles(scenario, cam, st, t) if cam.underwater else None
    if bub is not None:
        bv0, bv1, bu0, bu1, dens = bub
        a = 0.85 * dens
        sub = img[bv0:bv1, bu0:bu1]
        img[bv0:bv1, bu0:bu1] = _blend(sub, st.bubble_col[bv0:bv1, bu0:bu1], a)
    layer = _body_layer(scenario, cam, st, times)
    if layer is not None:
        v0, v1, u0, u1, alpha, shade = layer
        keep = st.above[v0:v1] if not cam.underwater else 1.0 - st.above[v0:v1]
        if not cam.underwater:  # a little of the body shows through the water
            keep = keep + 0.08 * (1.0 - keep)
        alpha = alpha * keep
        shade = shade * keep
        sub = img[v0:v1, u0:u1]
        img[v0:v1, u0:u1] = sub * (1.0 - alpha) + shade * st.vig[v0:v1, u0:u1]
    if bub is not None:
        af = np.clip(dens * (1.2 * lk["bubble_front"]) * st.tex_front[bv0:bv1, bu0:bu1], 0.0, 1.0)
        sub = img[bv0:bv1, bu0:bu1]
        img[bv0:bv1, bu0:bu1] = _blend(sub, st.bubble_col[bv0:bv1, bu0:bu1], af)
    if cam.underwater:
        img = _reflect(img, cam, st)
    elif t > 0.0:
        img = _spray(img, cam, t, scenario.seed)
    if noise:
        # read noise plus shot noise: sigma^2 = n0^2 + 0.03 * signal (DN)
        rng = np.random.default_rng([scenario.seed, _CAM_ID.get(cam.name, 3), frame_index])
        sigma = cv2.sqrt(cv2.add(cv2.multiply(cv2.max(img, 0.0), 0.03), float(lk["noise"]) ** 2))
        img = cv2.add(img, cv2.multiply(sigma, rng.standard_normal(img.shape, dtype=np.float32)))
    # 8-bit gray (convertScaleAbs rounds and saturates; negatives clipped first), then the
    # colour tint of the look through a 256-entry table per channel
    gray = cv2.convertScaleAbs(cv2.max(img, 0.0))
    return cv2.LUT(cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR), st.tint_lut)


def _blend(dst: np.ndarray, color: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """dst (1 - alpha) + color alpha, with OpenCV arithmetic (float32)."""
    return cv2.add(dst, cv2.multiply(cv2.subtract(color, dst), alpha))


def _reflect(img: np.ndarray, cam: SynthCamera, st: _Static) -> np.ndarray:
    """Above the surface line: the inverted image of the scene below it."""
    top = int(math.floor(cam.v_y0))
    if top <= 0:
        return img
    rows = np.arange(top + 1)
    src = np.clip(np.round(2 * cam.v_y0 - rows).astype(int), 0, cam.height - 1)
    lk = cam.look
    r = lk["reflect"]
    mirror = img[src] * st.ripple[:top + 1]
    level = (lk["water"] + 1.3 * lk["gradient"]) * st.vig[:top + 1]
    a = st.above[:top + 1]
    img[:top + 1] = a * (r * mirror + (1 - r) * level) + (1 - a) * img[:top + 1]
    # the surface itself: a thin bright line
    b0, b1 = max(0, top - 4), min(img.shape[0], top + 6)
    band = np.exp(-0.5 * ((np.arange(b0, b1, dtype=np.float32) - cam.v_y0) / 1.0) ** 2)
    img[b0:b1] += np.float32(35.0) * band[:, None]
    return img


def _spray(img: np.ndarray, cam: SynthCamera, t: float, seed: int) -> np.ndarray:
    """On shore after the entry: a white spray cloud rising at the entry point."""
    uc, vc = cam.to_px(0.0, 0.0)
    k = 1000.0 / cam.mm_per_px
    rx = (0.12 + 5.0 * t) * k
    ry = (0.05 + 3.0 * t) * k
    u0, u1 = int(max(0, uc - 2 * rx)), int(min(cam.width, uc + 2 * rx + 1))
    v0, v1 = int(max(0, vc - 3 * ry)), int(min(cam.height, vc + 0.5 * ry + 1))
    if u1 <= u0 or v1 <= v0:
        return img
    vv, uu = np.mgrid[v0:v1, u0:u1].astype(np.float32)
    e = ((uu - uc) / rx) ** 2 + ((vv - vc + ry) / (1.6 * ry)) ** 2
    rng = np.random.default_rng([seed, 99])
    speck = rng.random(uu.shape, dtype=np.float32)
    a = np.clip(np.exp(-e) * (0.4 + 0.8 * speck), 0.0, 0.85)
    img[v0:v1, u0:u1] = img[v0:v1, u0:u1] * (1 - a) + 235.0 * a
    return img
