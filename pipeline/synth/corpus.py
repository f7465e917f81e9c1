"""Randomized tracking corpus: clips the tracker is not tuned on.

``waterentry synth OUT --look random --seed N [--family NAME]`` writes one clip
per seed: a run folder with one under-water (or on-shore) video, drawn by
:mod:`pipeline.synth.looks` (not the scenario renderer of
:mod:`pipeline.synth.render`), and a per-frame truth with image-pixel columns.
Seeds 0-999 are the tuning range, seeds >= 1000 the evaluation range
(``docs/tracking.md``, "Test corpus").

A clip's motion is defined in the image: the stern-face centre ``(u, v)`` [px]
and the slope ``theta`` [rad below the direction of travel] as functions of the
normalised clip time ``tau = frame / (n_frames - 1)``. The CG moves along the
path angle ``gamma = theta - alpha`` (a constant angle of attack) at a speed
that may decay; the slope follows a smooth step (pitch-over families turn
through 90 deg and beyond). The path is placed and scaled per family so that
the body is wholly in view, enters or leaves through a border, comes in
through the free surface, or fills most of the picture. The truth is the
drawn pose itself: the outline the renderer fills is built from the same
(tail, theta) and the shape table.

Pixel convention (``docs/formats.md``): pixel (0, 0) is centred at u = v = 0;
``x_mm = (u - u0) * mm_per_px``, ``y_mm = (v0 - v) * mm_per_px``. The body axis
(tail -> nose) in pixels is ``(travel cos theta, sin theta)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pipeline.model.geometry import Shape
from pipeline.synth.names import CODECS, FAMILIES

EVALUATION_SEED = 1000     # seeds below: tuning range; from here on: evaluation range
TRUTH_COLUMNS = ["t_s", "frame", "head_x_mm", "head_y_mm", "tail_x_mm", "tail_y_mm",
                 "cg_x_mm", "cg_y_mm", "slope_deg", "visible",
                 "head_u_px", "head_v_px", "tail_u_px", "tail_v_px", "full_view"]
BORDERS = ("top", "bottom", "left", "right")
_TAU_GRID = np.linspace(-1.0, 1.25, 9001)   # the unit path is tabulated on this grid
_SIZES = ((640, 480), (800, 600), (720, 540), (768, 576), (640, 512), (704, 528))
_SMALL_SIZES = ((240, 180), (256, 192), (224, 224))


@dataclass
class Clip:
    """One corpus clip: camera, body, motion and look (all drawn from the seed)."""

    seed: int
    family: str
    camera: str                 # "underwater" or "onshore"
    width: int
    height: int
    fps: float
    n_frames: int
    mm_per_px: float
    origin_px: tuple[float, float]
    travel: int
    v_water: float              # image row of the free surface (may lie outside)
    shape: Shape
    shape_kind: str             # "paper" or the table's name
    cg_from_tail_m: float
    codec: str                  # key of CODECS
    # motion (see the module docstring); the unit path is scaled by path_px
    theta0: float
    d_theta: float
    theta_rate: float           # linear part of the slope change over the clip [rad]
    tau_theta: float            # centre of the smooth slope step
    w_theta: float              # its width
    alpha: float
    decel: float                # speed falls to (1 - decel) at tau = 1
    path_px: float
    anchor_tau: float
    anchor_px: tuple[float, float]   # tail (u, v) at anchor_tau
    blur_px: float              # motion-blur length along the travel [px]
    border: str = ""            # family border: which border
    direction: str = ""         # family border: "enter" or "leave"
    look: dict = field(default_factory=dict)
    small: bool = False

    @property
    def length_m(self) -> float:
        return self.shape.length_m

    @property
    def length_px(self) -> float:
        return 1000.0 * self.length_m / self.mm_per_px

    @property
    def underwater(self) -> bool:
        return self.camera == "underwater"

    @property
    def video_name(self) -> str:
        return f"{self.camera}{CODECS[self.codec]}"

    @property
    def water_line_y_mm(self) -> float:
        return (self.origin_px[1] - self.v_water) * self.mm_per_px

    def tau(self, frame) -> np.ndarray:
        return np.asarray(frame, float) / max(self.n_frames - 1, 1)

    def theta(self, tau) -> np.ndarray:
        tau = np.asarray(tau, float)
        step = 0.5 * (1.0 + np.tanh((tau - self.tau_theta) / self.w_theta))
        return self.theta0 + self.theta_rate * tau + self.d_theta * step

    def pose(self, frame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tail (u, v) [px] and slope theta [rad] at (fractional) frame numbers."""
        tau = self.tau(frame)
        su, sv = _unit_path(self)
        du = np.interp(tau, _TAU_GRID, su) - np.interp(self.anchor_tau, _TAU_GRID, su)
        dv = np.interp(tau, _TAU_GRID, sv) - np.interp(self.anchor_tau, _TAU_GRID, sv)
        return (self.anchor_px[0] + self.path_px * du, self.anchor_px[1] + self.path_px * dv,
                self.theta(tau))

    def axis(self, theta):
        """Unit vectors of the body axis (tail -> nose) and its 'up' normal, in pixels."""
        c, s = np.cos(theta), np.sin(theta)
        return (self.travel * c, s), (self.travel * s, -c)

    def ends(self, frame):
        """Head and tail (u, v) [px] at frame numbers."""
        tu, tv, th = self.pose(frame)
        (au, av), _ = self.axis(th)
        L = self.length_px
        return tu + L * au, tv + L * av, tu, tv

    def outline(self, frame: float) -> np.ndarray:
        """Closed silhouette outline at one (fractional) frame: (N, 2) pixel (u, v)."""
        tu, tv, th = (float(x) for x in self.pose(frame))
        return _outline(self, tu, tv, th)

    def frame_time(self, frame) -> np.ndarray:
        return np.asarray(frame, float) / self.fps


def _unit_path(clip: Clip):
    """Tail path for path_px = 1 on the tau grid (cached on the clip)."""
    cache = clip.__dict__.setdefault("_path", {})
    if "uv" not in cache:
        tau = _TAU_GRID
        gam = clip.theta(tau) - clip.alpha
        speed = np.clip(1.0 - clip.decel * tau, 0.2, None)
        vu = clip.travel * np.cos(gam) * speed
        vv = np.sin(gam) * speed
        # the tail follows the CG with the body's rotation: tail = cg - d e_x
        d = clip.cg_from_tail_m / clip.length_m   # in body lengths; scaled below
        dt = np.diff(tau)
        cu = np.concatenate([[0.0], np.cumsum(0.5 * (vu[1:] + vu[:-1]) * dt)])
        cv = np.concatenate([[0.0], np.cumsum(0.5 * (vv[1:] + vv[:-1]) * dt)])
        cache["uv"] = (cu, cv)
        cache["d"] = d
    cu, cv = cache["uv"]
    # CG path scaled by path_px, tail = CG - d L e_x: express the tail path in
    # units of path_px (the body term does not scale with the path)
    th = clip.theta(_TAU_GRID)
    k = cache["d"] * clip.length_px / max(clip.path_px, 1e-9)
    return cu - k * clip.travel * np.cos(th), cv - k * np.sin(th)


def _stations(shape: Shape, n: int = 160) -> np.ndarray:
    """Outline stations [m from the tail]: uniform, denser toward the nose, and the
    shape's breakpoints."""
    L = shape.length_m
    u = np.linspace(0.0, 1.0, n)
    s = L * (1.0 - (1.0 - u) ** 2)
    return np.unique(np.concatenate([s, shape.breakpoints_m, [0.0, L]]))


def _outline(clip: Clip, tu: float, tv: float, th: float) -> np.ndarray:
    cache = clip.__dict__.setdefault("_outline", {})
    if "sr" not in cache:
        st = _stations(clip.shape)
        r = clip.shape.radius(st)
        r[-1] = 0.0
        k = 1000.0 / clip.mm_per_px
        cache["sr"] = (st * k, r * k)
    s, r = cache["sr"]
    (au, av), (nu, nv) = clip.axis(th)
    up = np.stack([tu + s * au + r * nu, tv + s * av + r * nv], axis=1)
    dn = np.stack([tu + s * au - r * nu, tv + s * av - r * nv], axis=1)
    return np.vstack([up, dn[-2::-1]])


def _in_view(clip: Clip, u, v) -> np.ndarray:
    inside = (u >= -0.5) & (u <= clip.width - 0.5) & (v >= -0.5) & (v <= clip.height - 0.5)
    side = (v > clip.v_water) if clip.underwater else (v < clip.v_water)
    return inside & side


def full_view(clip: Clip, frame: int) -> bool:
    """The whole silhouette inside the picture and strictly on the camera's side of
    the free surface (below it under water, above it on shore)."""
    p = clip.outline(frame)
    return bool(np.all(_in_view(clip, p[:, 0], p[:, 1])))


def visible_fraction(clip: Clip, frame: int, n: int = 401) -> float:
    """Fraction of the body axis in the picture and on the camera's side."""
    tu, tv, th = (float(x) for x in clip.pose(frame))
    (au, av), _ = clip.axis(th)
    s = np.linspace(0.0, clip.length_px, n)
    return round(float(np.mean(_in_view(clip, tu + s * au, tv + s * av))), 4)


def truth_rows(clip: Clip) -> list[dict]:
    """Truth of every frame: the columns of :data:`TRUTH_COLUMNS`."""
    f = np.arange(clip.n_frames)
    hu, hv, tu, tv = clip.ends(f)
    th = clip.theta(clip.tau(f))
    m = clip.mm_per_px
    u0, v0 = clip.origin_px
    c = clip.cg_from_tail_m / clip.length_m
    cu, cv = tu + c * (hu - tu), tv + c * (hv - tv)
    rows = []
    for i in f:
        rows.append(dict(
            t_s=float(clip.frame_time(i)), frame=int(i),
            head_x_mm=(hu[i] - u0) * m, head_y_mm=(v0 - hv[i]) * m,
            tail_x_mm=(tu[i] - u0) * m, tail_y_mm=(v0 - tv[i]) * m,
            cg_x_mm=(cu[i] - u0) * m, cg_y_mm=(v0 - cv[i]) * m,
            slope_deg=math.degrees(th[i]), visible=visible_fraction(clip, i),
            head_u_px=float(hu[i]), head_v_px=float(hv[i]),
            tail_u_px=float(tu[i]), tail_v_px=float(tv[i]),
            full_view=int(full_view(clip, i))))
    return rows


# ---------------------------------------------------------------- drawing the clip

def _table_shape(rng: np.random.Generator, length_m: float) -> tuple[Shape, str]:
    """A body other than Eq. 1: stern cone, cylinder, elliptic or ogive nose."""
    R = length_m / rng.uniform(16.0, 26.0)           # fineness L / D 8..13
    r_tail = R * rng.uniform(0.35, 0.85)
    x_cone = length_m * rng.uniform(0.04, 0.15)
    l_nose = length_m * rng.uniform(0.12, 0.3)
    kind = "elliptic" if rng.random() < 0.5 else "ogive"
    x_nose = length_m - l_nose
    xs = np.concatenate([np.linspace(0.0, x_cone, 6), np.linspace(x_cone, x_nose, 4)[1:],
                         x_nose + l_nose * (1.0 - np.cos(np.linspace(0, np.pi / 2, 60)[1:]))])
    r = np.full_like(xs, R)
    cone = xs <= x_cone
    r[cone] = r_tail + (R - r_tail) * xs[cone] / x_cone
    z = np.clip(xs - x_nose, 0.0, l_nose)
    if kind == "elliptic":
        r_n = R * np.sqrt(np.clip(1.0 - (z / l_nose) ** 2, 0.0, 1.0))
    else:   # tangent ogive of radius rho, tangent to the cylinder at the nose base
        rho = (R * R + l_nose * l_nose) / (2.0 * R)
        r_n = np.sqrt(np.clip(rho * rho - z * z, 0.0, None)) + R - rho
    nose = xs > x_nose
    r[nose] = np.clip(r_n[nose], 0.0, None)
    r[-1] = 0.0
    xs = np.round(xs, 6)
    keep = np.concatenate([[True], np.diff(xs) > 0])
    return Shape.from_table(xs[keep], np.round(r[keep], 6), name=f"corpus-{kind}"), kind


def _bbox(clip: Clip, frames) -> np.ndarray:
    """(umin, umax, vmin, vmax) of the silhouette at each frame (rows)."""
    out = []
    for f in np.atleast_1d(frames):
        p = clip.outline(float(f))
        out.append((p[:, 0].min(), p[:, 0].max(), p[:, 1].min(), p[:, 1].max()))
    return np.array(out)


def _fits(box, lo_u, hi_u, lo_v, hi_v) -> bool:
    return box[0] >= lo_u and box[1] <= hi_u and box[2] >= lo_v and box[3] <= hi_v


def _beyond(box, border: str, clip: Clip) -> bool:
    """The whole silhouette box past ``border`` (the picture side left behind)."""
    if border == "top":
        return box[3] < -0.5
    if border == "bottom":
        return box[2] > clip.height - 0.5
    if border == "left":
        return box[1] < -0.5
    if border == "right":
        return box[0] > clip.width - 0.5
    # "surface": wholly on the other side of the free surface than the camera
    return box[3] < clip.v_water if clip.underwater else box[2] > clip.v_water


def _place(clip: Clip, rng, anchor_tau: float, area, slack_frac=1.0):
    """Put the silhouette of frame anchor_tau at a random place inside area."""
    clip.anchor_tau = anchor_tau
    clip.anchor_px = (0.0, 0.0)
    clip.__dict__.pop("_path", None)
    f = anchor_tau * (clip.n_frames - 1)
    b = _bbox(clip, [f])[0]
    lo_u, hi_u, lo_v, hi_v = area
    su = (hi_u - lo_u) - (b[1] - b[0])
    sv = (hi_v - lo_v) - (b[3] - b[2])
    if su < 0 or sv < 0:
        return False
    du = lo_u - b[0] + rng.uniform(0.5 - 0.5 * slack_frac, 0.5 + 0.5 * slack_frac) * su
    dv = lo_v - b[2] + rng.uniform(0.5 - 0.5 * slack_frac, 0.5 + 0.5 * slack_frac) * sv
    clip.anchor_px = (float(du), float(dv))
    return True


def _water_row(family: str, underwater: bool, border: str, h: int, frng) -> float:
    """The free surface's image row: in the picture near the top (its mirror above)
    or above it (always above it when the body comes in or goes out through the
    top border); on shore low in the picture."""
    if family == "surface":
        return float(np.round(h * (frng.uniform(0.12, 0.3) if underwater
                                      else frng.uniform(0.55, 0.85)), 2))
    elif underwater and border == "top":
        return float(np.round(-h * frng.uniform(0.1, 1.0), 2))
    elif underwater:
        return float(np.round(h * frng.uniform(0.04, 0.2), 2)) if frng.random() < 0.6 \
            else float(np.round(-h * frng.uniform(0.1, 1.0), 2))
    else:
        return float(np.round(h * frng.uniform(0.8, 0.96), 2))


def _family_attitude(family: str, frng, border: str, direction: str, travel: int,
                     theta0: float, d_theta: float, rate: float, alpha: float):
    """The family's initial slope, its change and the travel: (theta0, d_theta, travel)."""
    if family == "pitchover":
        theta0 = math.radians(frng.uniform(45, 75))
        d_theta = math.radians(frng.uniform(100, 150)) - theta0
    elif family == "closeup":
        theta0 = math.radians(frng.uniform(-25, 25))
        d_theta = math.radians(frng.uniform(-5, 5))
    elif family == "border":
        # the motion points across the border (inward to enter, outward to leave)
        inward = {"top": 90.0, "bottom": -90.0, "left": 0.0, "right": 180.0}[border]
        gam = inward if direction == "enter" else inward + 180.0
        gam = math.radians(gam + frng.uniform(-30, 30))
        # image direction (cos g, sin g) = (travel cos gamma, sin gamma)
        travel = 1 if math.cos(gam) >= 0 else -1
        gam_t = math.atan2(math.sin(gam), travel * math.cos(gam))
        d_theta = math.radians(frng.uniform(-6, 6))
        theta0 = gam_t + alpha - 0.5 * d_theta - 0.5 * rate
    elif family == "surface":
        theta0 = math.radians(frng.uniform(35, 70))
    return theta0, d_theta, travel


def make_clip(seed: int, family: str | None = None, camera: str = "underwater",
              small: bool = False, codec: str | None = None) -> Clip:
    """Draw clip ``seed`` (family, codec drawn from the seed unless given)."""
    from pipeline.synth.looks import draw_look

    if camera not in ("underwater", "onshore"):
        raise ValueError(f"camera must be underwater or onshore, got {camera!r}")
    rng = np.random.default_rng([int(seed), 20261216, 0 if camera == "underwater" else 1])
    fams = list(FAMILIES)
    pick = fams[int(rng.integers(len(fams)))]
    family = pick if family is None else family
    if family not in FAMILIES:
        raise ValueError(f"unknown family {family!r}; choose one of {', '.join(FAMILIES)}")
    codecs = list(CODECS)
    pick_codec = codecs[int(rng.choice(3, p=[0.45, 0.3, 0.25]))]
    codec = pick_codec if codec is None else codec
    if codec not in CODECS:
        raise ValueError(f"unknown codec {codec!r}; choose one of {', '.join(CODECS)}")
    # a family's own stream: the same seed gives the same body and look in every family
    frng = np.random.default_rng([int(seed), sum(map(ord, family)), 7])
    sizes = _SMALL_SIZES if small else _SIZES
    w, h = sizes[int(rng.integers(len(sizes)))]
    n = int(rng.integers(24, 36)) if small else int(rng.integers(80, 141))
    fps = float(rng.choice([500.0, 1000.0, 2000.0]))
    # the body: the same for both cameras of a seed
    brng = np.random.default_rng([int(seed), 20261216, 5])
    length_m = round(float(brng.uniform(1.2, 2.5)), 4)
    if brng.random() < 0.5:
        shape, kind = Shape.paper(length_m), "paper"
    else:
        shape, kind = _table_shape(brng, length_m)
    cg = round(length_m * float(brng.uniform(0.45, 0.6)), 4)
    travel = 1 if rng.random() < 0.5 else -1
    look_rng = np.random.default_rng([int(seed), 20261216, 2])
    underwater = camera == "underwater"
    border = direction = ""
    if family == "border":
        # on shore the bottom of the picture is water: the body is hidden there
        sides = BORDERS if underwater else ("top", "left", "right")
        border = sides[int(frng.integers(len(sides)))]
        direction = "enter" if frng.random() < 0.5 else "leave"
    # the free surface: in the picture near the top (its mirror above) or above it
    # (always above it when the body comes in or goes out through the top border)
    v_water = _water_row(family, underwater, border, h, frng)
    lo_v = max(v_water, 0.0) + 2.0 if underwater else 2.0
    hi_v = h - 3.0 if underwater else min(v_water, h) - 2.0
    area = (3.0, w - 4.0, lo_v, hi_v)
    clip = None
    for attempt in range(200):
        frac = {"closeup": (0.6, 0.9)}.get(family, (0.22, 0.45) if family != "pitchover"
                                           else (0.18, 0.3))
        L_px = w * frng.uniform(*frac)
        mpp = round(1000.0 * length_m / L_px, 4)
        theta0, d_theta, rate, alpha = (math.radians(frng.uniform(25, 70)),
                                        math.radians(frng.uniform(-8, 25)),
                                        math.radians(frng.uniform(-6, 6)),
                                        math.radians(frng.uniform(-6, 6)))
        theta0, d_theta, travel = _family_attitude(family, frng, border, direction, travel,
                                                   theta0, d_theta, rate, alpha)
        clip = Clip(seed=int(seed), family=family, camera=camera, width=w, height=h, fps=fps,
                    n_frames=n, mm_per_px=mpp, origin_px=(0.0, 0.0), travel=travel,
                    v_water=v_water, shape=shape, shape_kind=kind, cg_from_tail_m=cg,
                    codec=codec, theta0=theta0, d_theta=d_theta, theta_rate=rate,
                    tau_theta=float(frng.uniform(0.3, 0.7)),
                    w_theta=float(frng.uniform(0.12, 0.3)), alpha=alpha,
                    decel=float(frng.uniform(0.0, 0.5)), path_px=1.0, anchor_tau=0.0,
                    anchor_px=(0.0, 0.0), blur_px=0.0, border=border, direction=direction,
                    small=small)
        if _lay_out(clip, frng, area):
            break
    else:
        raise ValueError(f"seed {seed}: no layout found for family {family}")
    clip.origin_px = (float(round(w * frng.uniform(0.05, 0.3))),
                      float(round(h * frng.uniform(0.7, 0.95))))
    step_px = max_step_px(clip)
    clip.blur_px = float(min(frng.choice([0.0, 0.0, 1.0, 2.0, 4.0]) * frng.uniform(0.5, 1.0),
                             2.0 * step_px))
    clip.look = draw_look(look_rng, clip)
    return clip


def max_step_px(clip: Clip) -> float:
    """Largest tail step between two frames [px]."""
    hu, hv, tu, tv = clip.ends(np.arange(clip.n_frames))
    return float(max(np.hypot(np.diff(tu), np.diff(tv)).max(),
                     np.hypot(np.diff(hu), np.diff(hv)).max()))


def _lay_out(clip: Clip, rng, area) -> bool:
    """Scale and place the path for the clip's family; False if it cannot be done."""
    L = clip.length_px
    nf = clip.n_frames - 1
    fam = clip.family
    if fam in ("normal", "pitchover"):
        # the whole flight in view: the longest path (up to the target) that fits
        target = L * rng.uniform(0.8, 2.0) if fam == "normal" else L * rng.uniform(0.4, 1.0)
        frames = np.linspace(0, nf, 25)
        for k in range(30):
            clip.path_px = target * 0.88**k
            clip.__dict__.pop("_path", None)
            clip.anchor_tau, clip.anchor_px = 0.0, (0.0, 0.0)
            b = _bbox(clip, frames)
            box = (b[:, 0].min(), b[:, 1].max(), b[:, 2].min(), b[:, 3].max())
            if (box[1] - box[0] <= area[1] - area[0]) and (box[3] - box[2] <= area[3] - area[2]):
                break
        else:
            return False
        # anchor at tau 0, shift the whole box into the area at random
        su = (area[1] - area[0]) - (box[1] - box[0])
        sv = (area[3] - area[2]) - (box[3] - box[2])
        clip.anchor_px = (float(area[0] - box[0] + rng.uniform(0, 1) * su),
                          float(area[2] - box[2] + rng.uniform(0, 1) * sv))
        return True
    if fam == "closeup":
        clip.path_px = L * rng.uniform(0.5, 1.0)
        return _place(clip, rng, 0.0, area, 0.5)
    # border / surface: one end of the clip wholly in view, the other past the border
    border = clip.border if fam == "border" else "surface"
    # through the surface: into the under-water view, out of the on-shore view
    enter = clip.underwater if fam == "surface" else clip.direction == "enter"
    anchor = 1.0 if enter else 0.0
    far = 0.0 if enter else 1.0
    clip.path_px = L
    for k in range(40):
        if not _place(clip, rng, anchor, area, 0.6):
            return False
        b = _bbox(clip, [far * nf])[0]
        if _beyond(b, border, clip):
            # a short while wholly out of view, and the anchor end must stay in view
            return _fits(_bbox(clip, [anchor * nf])[0], *area)
        clip.path_px *= 1.15
    return False
