"""Randomized looks of the tracking corpus: a second renderer.

Not the code path of :mod:`pipeline.synth.render`: the body is an outline
polygon point-sampled on a 4x canvas by a scan-line fill and area-averaged
(every pixel's coverage exact to 1/16 of its area), in colour, over layered
backgrounds. Everything is drawn from the clip's seed; a frame depends only on
the clip and its index, so frames can be rendered in any order.

Layers, back to front (under water):
- water: a colour (blue, green, teal, brown or grey) with a gradient in depth,
  low-frequency texture, light rays from the surface swaying slowly, caustics
  near the surface, vignetting;
- marine snow behind the body; the bubble wake behind the body (bubbles shed
  along the hull and from the stern, left in place as the body moves on, rising
  and fading); an air cavity around the fore-body after a surface entry;
- the body: supersampled fill, shading across it, an optional specular stripe,
  dark on bright, bright on dark or at low contrast; motion blur as the mean of
  sub-exposures spread along the travel;
- bubbles and snow in front of the body (some touching its ends);
- above the free surface: the mirror of the scene below, rippled, and a bright
  surface line; the body above the surface is not seen from under water;
- on shore instead: a sky gradient with clouds and sun glare, a shore line at
  the horizon, the water below the water line (hiding the body) and splash at
  the entry point;
- per-frame gain (flicker), colour cast or grey, defocus blur, Gaussian and
  shot noise, 8-bit rounding, optionally a JPEG pass before the video codec.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

SS = 4   # supersampling of the body fill

_WATER = {   # BGR base colours of the water
    "blue": (150.0, 95.0, 35.0), "green": (70.0, 125.0, 70.0), "teal": (130.0, 120.0, 40.0),
    "brown": (45.0, 80.0, 95.0), "grey": (100.0, 100.0, 100.0),
}


def _u(rng, lo, hi):
    return float(rng.uniform(lo, hi))


def draw_look(rng: np.random.Generator, clip) -> dict:
    """The random look of a clip: every layer's parameters (plain numbers)."""
    hue = list(_WATER)[int(rng.integers(len(_WATER)))]
    level = _u(rng, 0.25, 1.25)
    water = [c * level for c in _WATER[hue]]
    # the body's contrast is against what lies behind it: water, or the sky on shore
    sky = _u(rng, 150, 230), _u(rng, 110, 200)
    mean_w = float(np.mean(water)) if clip.underwater else 0.5 * (sky[0] + sky[1])
    pol = ["dark", "bright", "low"][int(rng.choice(3, p=[0.45, 0.35, 0.2]))]
    if pol == "dark":
        body_lum = mean_w * _u(rng, 0.15, 0.6)
    elif pol == "bright":
        body_lum = min(245.0, mean_w + _u(rng, 50, 150))
    else:
        body_lum = mean_w + (1 if rng.random() < 0.5 else -1) * _u(rng, 12, 25)
    tint = [_u(rng, 0.8, 1.2) for _ in range(3)]
    density = float(rng.choice([0.0, 0.3, 1.0, 2.5, 5.0]) * _u(rng, 0.5, 1.0))
    return dict(
        water_hue=hue, water_bgr=water, depth_gradient=_u(rng, -0.45, 0.35),
        texture=_u(rng, 0.0, 8.0), rays=int(rng.integers(0, 9)), ray_gain=_u(rng, 10, 60),
        ray_tilt_deg=_u(rng, -30, 30), caustics=_u(rng, 0.0, 40.0),
        snow=int(rng.integers(0, 400 if not clip.small else 60)), snow_front=_u(rng, 0.1, 0.5),
        cast=[_u(rng, 0.85, 1.15) for _ in range(3)], grey=bool(rng.random() < 0.15),
        flicker=float(rng.choice([0.0, 0.02, 0.06]) * _u(rng, 0.5, 1.0)),
        vignette=_u(rng, 0.0, 0.5), noise=_u(rng, 0.5, 6.0), shot=_u(rng, 0.0, 0.05),
        defocus=float(rng.choice([0.0, 0.0, 0.6, 1.2]) * _u(rng, 0.5, 1.0)),
        jpeg=int(rng.integers(40, 95)) if rng.random() < 0.3 else 0,
        polarity=pol, body_lum=body_lum, body_tint=tint, shading=_u(rng, 0.0, 0.45),
        highlight=float(rng.choice([0.0, 0.0, 60.0, 120.0]) * _u(rng, 0.5, 1.0)),
        highlight_q=_u(rng, 0.2, 0.7), highlight_w=_u(rng, 0.08, 0.2),
        bubble_density=density, bubble_lum=_u(rng, 150, 250), bubble_alpha=_u(rng, 0.4, 0.9),
        bubble_front=_u(rng, 0.1, 0.5), bubble_size=_u(rng, 0.08, 0.3),
        cavity=bool(clip.family == "surface" and rng.random() < 0.85),
        cavity_gain=_u(rng, 0.3, 0.7), mirror=_u(rng, 0.3, 0.8),
        sky_top=sky[0], sky_bottom=sky[1], clouds=_u(rng, 0, 30),
        glare=_u(rng, 0, 80), shore=_u(rng, 40, 120),
    )


def _lowfreq(rng, h, w, cells):
    """Smooth random field of about unit standard deviation."""
    small = rng.standard_normal((max(2, int(cells * h / max(h, w))),
                                 max(2, int(cells * w / max(h, w))))).astype(np.float32)
    out = cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC)
    return out / max(float(out.std()), 1e-6)


class ClipRenderer:
    """Renders the frames of one :class:`pipeline.synth.corpus.Clip`."""

    def __init__(self, clip):
        self.clip = clip
        lk = clip.look
        h, w = clip.height, clip.width
        rng = np.random.default_rng([clip.seed, 20261216, 3])
        vv, uu = np.mgrid[0:h, 0:w].astype(np.float32)
        self.rows = vv[:, :1]
        vw = clip.v_water
        r2 = ((uu - 0.5 * w) / (0.5 * w)) ** 2 + ((vv - 0.5 * h) / (0.5 * h)) ** 2
        self.vig = (1.0 - 0.5 * lk["vignette"] * r2).astype(np.float32)
        if clip.underwater:
            depth = np.clip((vv - vw) / h, 0.0, None)
            base = np.asarray(lk["water_bgr"], np.float32)
            grad = 1.0 + lk["depth_gradient"] * (depth - 0.5)
            bg = grad[..., None] * base[None, None, :]
            bg = bg + lk["texture"] * (_lowfreq(rng, h, w, 8) + 0.5 * _lowfreq(rng, h, w, 40))[..., None]
            self.ray_dir = math.radians(lk["ray_tilt_deg"])
            self.ray_pos = rng.uniform(-0.2, 1.2, lk["rays"])
            self.ray_width = rng.uniform(0.01, 0.06, lk["rays"])
            self.ray_phase = rng.uniform(0, 2 * np.pi, lk["rays"])
            self.caustic_k = rng.normal(0.0, 1.0, (6, 2)) * (2 * np.pi / (0.08 * w))
            self.caustic_w = rng.uniform(0.5, 2.0, 6)
            self.caustic_fade = np.exp(-np.clip(vv - vw, 0.0, None) / (0.25 * h)).astype(np.float32)
            # the sheet of water above the line is the mirror; its own level is the sky's light
        else:
            t = np.clip(vv / max(vw, 1.0), 0.0, 1.0)
            sky = lk["sky_top"] + (lk["sky_bottom"] - lk["sky_top"]) * t
            sky = sky + lk["clouds"] * np.clip(_lowfreq(rng, h, w, 5), -1.5, None)
            gu, gv = rng.uniform(0, w), rng.uniform(0, 0.4 * vw if vw > 0 else 0)
            sky = sky + lk["glare"] * np.exp(-((uu - gu) ** 2 + (vv - gv) ** 2) / (0.08 * w * w))
            shore = vw - rng.uniform(0.03, 0.12) * h - 0.03 * h * _lowfreq(rng, 1, w, 8)
            sky = np.where(vv > shore, lk["shore"] + 10 * _lowfreq(rng, h, w, 30), sky)
            base = np.asarray(lk["water_bgr"], np.float32)
            bg = np.repeat(sky[..., None], 3, axis=2) * np.array([1.05, 1.0, 0.92], np.float32)
            water = base[None, None, :] + (lk["texture"] + 4) * _lowfreq(rng, h, w, 30)[..., None]
            below = np.clip(vv - vw + 0.5, 0.0, 1.0)[..., None]
            bg = below * water + (1 - below) * bg
        self.bg = (bg * self.vig[..., None]).astype(np.float32)
        # the free surface as a row coverage: fraction of each row on the camera's side
        side = np.clip(self.rows - vw + 0.5, 0.0, 1.0)
        self.side = (side if clip.underwater else 1.0 - side).astype(np.float32)
        n = clip.n_frames
        self.snow = dict(u=rng.uniform(0, w, lk["snow"]), v=rng.uniform(0, h, lk["snow"]),
                         r=rng.uniform(0.4, 2.2, lk["snow"]), lum=rng.uniform(0.3, 1.0, lk["snow"]),
                         du=rng.normal(0, 0.15, lk["snow"]), dv=rng.normal(-0.1, 0.15, lk["snow"]),
                         front=rng.random(lk["snow"]) < lk["snow_front"])
        self._bubbles(rng, n)
        self.tint = np.asarray(lk["body_tint"], np.float32)

    def _bubbles(self, rng, n):
        """The wake: bubbles shed at a birth time and a body station, then left behind."""
        clip, lk = self.clip, self.clip.look
        count = int(round(lk["bubble_density"] * 12 * (n + 20))) if clip.underwater else 0
        R = clip.shape.max_radius_m * 1000.0 / clip.mm_per_px
        # stations in body lengths: along the hull, at the stern face, beyond the
        # stern (trailing) and a few at the nose tip
        kind = rng.choice(4, count, p=[0.45, 0.25, 0.2, 0.1])
        st = np.where(kind == 0, rng.uniform(0.0, 1.0, count),
                      np.where(kind == 1, rng.uniform(-0.03, 0.02, count),
                               np.where(kind == 2, rng.uniform(-0.6, -0.03, count),
                                        rng.uniform(0.97, 1.02, count))))
        self.bub = dict(
            birth=rng.uniform(-20.0, n, count), station=st,
            off=rng.uniform(-1.35, 1.35, count), r=np.maximum(0.6, R * lk["bubble_size"]
                                                             * rng.lognormal(0.0, 0.5, count)),
            rise=rng.uniform(0.05, 0.6, count), spread=rng.normal(0.0, 0.4, (count, 2)),
            life=rng.uniform(8.0, 60.0, count), lum=rng.uniform(0.6, 1.0, count),
            front=rng.random(count) < lk["bubble_front"])

    # ------------------------------------------------------------------ pieces
    def coverage(self, frame: float, sub: int = 1, box=None):
        """Body coverage (0..1) in the box (u0, u1, v0, v1) at ``frame``; ``sub``
        sub-exposures spread over the blur length along the travel."""
        clip = self.clip
        u0, u1, v0, v1 = self.body_box(frame) if box is None else box
        cov = np.zeros((v1 - v0, u1 - u0), np.float32)
        step = max(_step(clip, frame), 1e-6)
        offs = ((np.arange(sub) + 0.5) / sub - 0.5) * (clip.blur_px / step) if sub > 1 else [0.0]
        for o in offs:
            p = clip.outline(frame + float(o)) - np.array([u0, v0])
            cov += fill_coverage(p, u1 - u0, v1 - v0)
        return cov / len(offs), (u0, u1, v0, v1)

    def body_box(self, frame: float, pad: float = 3.0):
        clip = self.clip
        reach = clip.blur_px + pad
        ps = [clip.outline(frame + d) for d in (-1.0, 0.0, 1.0)]
        p = np.vstack(ps)
        u0 = int(max(0, math.floor(p[:, 0].min() - reach)))
        u1 = int(min(clip.width, math.ceil(p[:, 0].max() + reach) + 1))
        v0 = int(max(0, math.floor(p[:, 1].min() - reach)))
        v1 = int(min(clip.height, math.ceil(p[:, 1].max() + reach) + 1))
        return u0, max(u0 + 1, u1), v0, max(v0 + 1, v1)

    def _shade(self, frame, box):
        clip, lk = self.clip, self.clip.look
        u0, u1, v0, v1 = box
        tu, tv, th = (float(x) for x in clip.pose(frame))
        (au, av), (nu, nv) = clip.axis(th)
        vv, uu = np.mgrid[v0:v1, u0:u1].astype(np.float32)
        s = ((uu - tu) * au + (vv - tv) * av) * (clip.mm_per_px / 1000.0)
        n = (uu - tu) * nu + (vv - tv) * nv
        r = clip.shape.radius(np.clip(s, 0.0, clip.length_m)) * 1000.0 / clip.mm_per_px
        q = np.clip(n / np.maximum(r, 0.5), -1.0, 1.0).astype(np.float32)
        lum = lk["body_lum"] * (1.0 + lk["shading"] * q)
        lum = lum + lk["highlight"] * np.exp(-((q - lk["highlight_q"]) / lk["highlight_w"]) ** 2)
        return lum[..., None] * self.tint[None, None, :]

    def _draw_bubbles(self, img, frame, front: bool):
        clip, lk, b = self.clip, self.clip.look, self.bub
        if not len(b["birth"]):
            return
        sel = (b["birth"] <= frame) & (frame - b["birth"] < b["life"]) & (b["front"] == front)
        if not sel.any():
            return
        idx = np.flatnonzero(sel)
        age = frame - b["birth"][idx]
        tu, tv, th = clip.pose(b["birth"][idx])
        (au, av), (nu, nv) = clip.axis(th)
        L = clip.length_px
        st = b["station"][idx]
        r_body = clip.shape.radius(np.clip(st, 0, 1) * clip.length_m) * 1000 / clip.mm_per_px
        off = b["off"][idx] * np.where(st < 0, 1.0, np.maximum(r_body, 1.0))
        u = tu + st * L * au + off * nu + b["spread"][idx, 0] * age
        v = tv + st * L * av + off * nv + b["spread"][idx, 1] * age - b["rise"][idx] * age
        keep = v > clip.v_water + 1.0
        if not keep.any():
            return
        mask = np.zeros((clip.height, clip.width), np.uint8)
        fade = np.clip(1.0 - age / b["life"][idx], 0.0, 1.0) * b["lum"][idx]
        k = np.flatnonzero(keep)
        for cu, cv_, rr, lv in zip(np.round(u[k] * 16).astype(int).tolist(),
                                   np.round(v[k] * 16).astype(int).tolist(),
                                   np.maximum(1, np.round(b["r"][idx][k] * 16)).astype(int).tolist(),
                                   (255 * fade[k]).astype(int).tolist()):
            cv2.circle(mask, (cu, cv_), rr, lv, -1, cv2.LINE_AA, shift=4)
        _over(img, mask.astype(np.float32) / 255.0 * lk["bubble_alpha"], lk["bubble_lum"])

    def _draw_snow(self, img, frame, front: bool):
        s = self.snow
        if not len(s["u"]):
            return
        clip = self.clip
        sel = s["front"] == front
        u = (s["u"][sel] + s["du"][sel] * frame) % clip.width
        v = (s["v"][sel] + s["dv"][sel] * frame) % clip.height
        mask = np.zeros((clip.height, clip.width), np.uint8)
        for uj, vj, rj, lj in zip(np.round(u * 16).astype(int).tolist(),
                                  np.round(v * 16).astype(int).tolist(),
                                  np.maximum(1, (s["r"][sel] * 16).astype(int)).tolist(),
                                  (200 * s["lum"][sel]).astype(int).tolist()):
            cv2.circle(mask, (uj, vj), rj, lj, -1, cv2.LINE_AA, shift=4)
        _over(img, mask.astype(np.float32) / 255.0 * 0.7, 220.0)

    def _rays_caustics(self, img, frame):
        clip, lk = self.clip, self.clip.look
        h, w = clip.height, clip.width
        t = frame / max(clip.n_frames, 1)
        f = 4     # both are smooth: drawn at a quarter of the resolution
        hs, ws = (h + f - 1) // f, (w + f - 1) // f
        vv, uu = np.mgrid[0:hs, 0:ws].astype(np.float32) * f
        if lk["rays"]:
            depth = np.clip(vv - clip.v_water, 0.0, None)
            x = (uu + depth * math.tan(self.ray_dir)) / w
            ray = np.zeros((hs, ws), np.float32)
            for p, wd, ph in zip(self.ray_pos, self.ray_width, self.ray_phase):
                c = p + 0.02 * math.sin(2 * math.pi * 0.7 * t + ph)
                ray += np.exp(-0.5 * ((x - c) / wd) ** 2)
            ray *= np.exp(-depth / (0.8 * h))
            ray = cv2.resize(ray, (w, h), interpolation=cv2.INTER_LINEAR) * self.side
            img += (lk["ray_gain"] * ray)[..., None]
        if lk["caustics"] > 0:
            acc = np.zeros((hs, ws), np.float32)
            for (ku, kv), om in zip(self.caustic_k, self.caustic_w):
                acc += np.sin(ku * uu + kv * vv + om * 2 * math.pi * 3 * t)
            c = np.clip(1.0 - np.abs(acc) / 1.5, 0.0, 1.0) ** 3
            c = cv2.resize(c, (w, h), interpolation=cv2.INTER_LINEAR) * self.caustic_fade
            img += (lk["caustics"] * c)[..., None]

    def _cavity(self, img, frame):
        """An air sheath around the fore-body for a while after the nose entered."""
        clip, lk = self.clip, self.clip.look
        hu, hv, _, _ = clip.ends(np.arange(clip.n_frames))
        wet = np.flatnonzero(hv > clip.v_water)
        if not len(wet) or frame < wet[0]:
            return
        age = (frame - wet[0]) / max(clip.n_frames, 1)
        gain = lk["cavity_gain"] * math.exp(-age / 0.3)
        if gain < 0.02:
            return
        tu, tv, th = (float(x) for x in clip.pose(frame))
        (au, av), (nu, nv) = clip.axis(th)
        L = clip.length_px
        s = np.linspace(0.35, 1.02, 40)
        R = clip.shape.max_radius_m * 1000 / clip.mm_per_px
        half = R * (1.0 + 0.8 * np.sin(np.pi * np.clip((s - 0.35) / 0.67, 0, 1)) ** 0.7)
        cu, cv_ = tu + s * L * au, tv + s * L * av
        poly = np.vstack([np.c_[cu + half * nu, cv_ + half * nv],
                          np.c_[cu - half * nu, cv_ - half * nv][::-1]])
        mask = np.zeros((clip.height, clip.width), np.uint8)
        cv2.fillPoly(mask, [np.round(poly * 16).astype(np.int32)], 255, cv2.LINE_AA, shift=4)
        a = cv2.GaussianBlur(mask.astype(np.float32) / 255.0, (0, 0), max(1.0, 0.3 * R))
        _over(img, a * gain * self.side, 230.0)

    def _mirror(self, img, frame):
        clip, lk = self.clip, self.clip.look
        top = int(math.floor(clip.v_water))
        if top <= 0:
            return img
        top = min(top, clip.height - 1)
        rows = np.arange(top + 1)
        src = np.clip(np.round(2 * clip.v_water - rows).astype(int), 0, clip.height - 1)
        mirror = img[src]
        shift = np.round(2.0 * np.sin(rows * 0.7 + frame * 0.3)).astype(int)
        mirror = np.stack([np.roll(mirror[i], shift[i], axis=0) for i in range(top + 1)])
        a = (1.0 - self.side[:top + 1])[..., None]
        sky = 0.5 * np.asarray(lk["water_bgr"], np.float32) + 60.0
        img[:top + 1] = a * (lk["mirror"] * mirror + (1 - lk["mirror"]) * sky) \
            + (1 - a) * img[:top + 1]
        band = np.exp(-0.5 * ((np.arange(clip.height, dtype=np.float32) - clip.v_water)) ** 2)
        img += (40.0 * band)[:, None, None]
        return img

    def _splash(self, img, frame, rng):
        clip = self.clip
        hu, hv, _, _ = clip.ends(np.arange(clip.n_frames))
        wet = np.flatnonzero(hv > clip.v_water)
        if not len(wet) or frame < wet[0]:
            return
        uc = float(hu[wet[0]])
        age = frame - wet[0]
        R = clip.shape.max_radius_m * 1000 / clip.mm_per_px
        mask = np.zeros((clip.height, clip.width), np.uint8)
        for _ in range(int(20 + 2 * age)):
            du, dv = rng.normal(0, R * (1 + 0.15 * age)), -abs(rng.normal(0, R * (0.5 + 0.2 * age)))
            cv2.circle(mask, (int((uc + du) * 16), int((clip.v_water + dv) * 16)),
                       int(rng.uniform(1, max(2, 0.4 * R)) * 16), 255, -1, cv2.LINE_AA, shift=4)
        _over(img, mask.astype(np.float32) / 255.0 * 0.85, 240.0)

    # ------------------------------------------------------------------ frame
    def render(self, frame: int) -> np.ndarray:
        """Frame ``frame`` as (height, width, 3) uint8 BGR."""
        clip, lk = self.clip, self.clip.look
        rng = np.random.default_rng([clip.seed, 20261216, 4, int(frame)])
        img = self.bg.copy()
        if clip.underwater:
            self._rays_caustics(img, frame)
            self._draw_snow(img, frame, False)
            self._draw_bubbles(img, frame, False)
            if lk["cavity"]:
                self._cavity(img, frame)
        sub = 1 if clip.blur_px < 0.3 else max(2, int(math.ceil(clip.blur_px * 2)))
        cov, box = self.coverage(frame, sub)
        u0, u1, v0, v1 = box
        a = (cov * self.side[v0:v1])[..., None]
        shade = self._shade(frame, box) * self.vig[v0:v1, u0:u1, None]
        img[v0:v1, u0:u1] = img[v0:v1, u0:u1] * (1.0 - a) + shade * a
        if clip.underwater:
            self._draw_bubbles(img, frame, True)
            self._draw_snow(img, frame, True)
            img = self._mirror(img, frame)
        else:
            self._splash(img, frame, rng)
        gain = 1.0 + lk["flicker"] * (math.sin(frame * 0.9) + rng.normal(0.0, 0.5))
        img *= np.asarray(lk["cast"], np.float32) * np.float32(gain)
        if lk["grey"]:
            img = np.repeat(img.mean(axis=2, keepdims=True), 3, axis=2)
        if lk["defocus"] > 0:
            img = cv2.GaussianBlur(img, (0, 0), lk["defocus"])
        sigma = np.sqrt(lk["noise"] ** 2 + lk["shot"] * np.maximum(img, 0.0))
        img = img + sigma * rng.standard_normal(img.shape, dtype=np.float32)
        out = np.clip(np.round(img), 0, 255).astype(np.uint8)
        if lk["jpeg"]:
            ok, buf = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, int(lk["jpeg"])])
            out = cv2.imdecode(buf, cv2.IMREAD_COLOR)
        if lk["grey"]:
            out = np.repeat(out[..., :1], 3, axis=2)
        return out


def fill_coverage(poly: np.ndarray, width: int, height: int, ss: int = SS) -> np.ndarray:
    """Coverage (0..1) of each pixel by a closed polygon (N, 2) of (u, v) [px].

    The polygon is point-sampled at the centres of ss x ss sub-pixels (even-odd
    rule, a sub-pixel centre on a left edge counts, on a right edge not) and
    the samples are averaged per pixel: exact to 1 / ss^2 of a pixel's area and
    unbiased (``cv2.fillPoly`` includes its boundary pixels, about half a
    sub-pixel outside the outline all around).
    """
    q = (np.asarray(poly, float) + 0.5) * ss - 0.5        # sub-pixel centres at integers
    x0, y0 = q[:, 0], q[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    rows = np.arange(height * ss, dtype=float)[:, None]
    lo_y, hi_y = np.minimum(y0, y1), np.maximum(y0, y1)
    cross = (rows >= lo_y) & (rows < hi_y)                  # half-open: each crossing once
    with np.errstate(divide="ignore", invalid="ignore"):
        x = x0 + (rows - y0) * (x1 - x0) / (y1 - y0)
    x = np.sort(np.where(cross, x, np.inf), axis=1)
    n_pairs = int(cross.sum(axis=1).max()) // 2 if cross.any() else 0
    wss = width * ss
    acc = np.zeros((height * ss, wss + 1), np.int32)
    r = np.arange(height * ss)
    for k in range(n_pairs):
        a, b = x[:, 2 * k], x[:, 2 * k + 1]
        ok = np.isfinite(b)
        ja = np.clip(np.ceil(a[ok]), 0, wss).astype(np.int64)
        jb = np.clip(np.ceil(b[ok]), 0, wss).astype(np.int64)
        np.add.at(acc, (r[ok], ja), 1)
        np.add.at(acc, (r[ok], jb), -1)
    inside = np.cumsum(acc[:, :wss], axis=1, dtype=np.int32) > 0
    return inside.reshape(height, ss, width, ss).mean(axis=(1, 3), dtype=np.float32)


def _over(img: np.ndarray, alpha: np.ndarray, level: float) -> None:
    """In place: img (1 - alpha) + level alpha (alpha per pixel, all channels)."""
    a = alpha[..., None]
    img *= 1.0 - a
    img += a * np.float32(level)


def _step(clip, frame) -> float:
    """Tail displacement over one frame around ``frame`` [px]."""
    tu, tv, _ = clip.pose(np.array([frame - 0.5, frame + 0.5]))
    return float(np.hypot(tu[1] - tu[0], tv[1] - tv[0]))
