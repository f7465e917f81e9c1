"""The body's silhouette in pixels, one frame's measurement, and the usable view.

Shared by the on-shore measurement (:mod:`pipeline.vision.detect`) and the
under-water one (:mod:`pipeline.vision.underwater`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pipeline.model.geometry import Shape


@dataclass
class BodyModel:
    """The vehicle's silhouette in pixels of one camera.

    ``width(u)`` is the full width [px] at ``u`` px from the tail along the
    axis, blurred by a Gaussian of ``blur_px`` (anti-aliasing, optics and
    the bilinear resampling of the strip).
    """

    shape: Shape
    mm_per_px: float
    blur_px: float = 0.8
    step_px: float = 0.05
    length_px: float = field(init=False)
    r_max_px: float = field(init=False)
    r_tail_px: float = field(init=False)

    def __post_init__(self):
        m_per_px = self.mm_per_px / 1000.0
        self.length_px = self.shape.length_m / m_per_px
        self.r_max_px = self.shape.max_radius_m / m_per_px
        self.r_tail_px = float(self.shape.radius(np.array([0.0]))[0]) / m_per_px
        pad = 6.0 * self.blur_px + 2.0
        self._u0 = -pad
        u = np.arange(-pad, self.length_px + pad + self.step_px, self.step_px)
        x_m = u * m_per_px
        w = 2.0 * self.shape.radius(x_m) / m_per_px
        w[(u < 0) | (u > self.length_px)] = 0.0
        if self.blur_px > 0:
            half = int(np.ceil(4 * self.blur_px / self.step_px))
            k = np.exp(-0.5 * (np.arange(-half, half + 1) * self.step_px / self.blur_px) ** 2)
            w = np.convolve(w, k / k.sum(), mode="same")
        self._u = u
        self._w = w
        self._dw = np.gradient(w, self.step_px)
        # second moments of the silhouette area along and across the axis
        ui = np.arange(0.0, self.length_px, 0.25)
        wi = 2.0 * self.shape.radius(ui * m_per_px) / m_per_px
        area = wi.sum() * 0.25
        uc = (ui * wi).sum() * 0.25 / area
        self.area_px2 = area
        self.centroid_u_px = uc
        self.var_along_px2 = ((ui - uc) ** 2 * wi).sum() * 0.25 / area
        self.var_across_px2 = (wi ** 3 / 12.0).sum() * 0.25 / area

    def width(self, u: np.ndarray) -> np.ndarray:
        return np.interp(u, self._u, self._w, left=0.0, right=0.0)

    def dwidth(self, u: np.ndarray) -> np.ndarray:
        return np.interp(u, self._u, self._dw, left=0.0, right=0.0)

    def width_and_slope(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """width(u) [px] and its derivative d width / du, linear in the table."""
        return (np.interp(u, self._u, self._w, left=0.0, right=0.0),
                np.interp(u, self._u, self._dw, left=0.0, right=0.0))


@dataclass
class Detection:
    """One frame's measurement, image pixels (``u`` column, ``v`` row)."""

    head_px: np.ndarray | None = None      # (u, v) of the nose tip
    tail_px: np.ndarray | None = None      # (u, v) of the stern-face centre
    ok: bool = False
    reason: str = "not_found"
    length_px: float = float("nan")       # measured tail-to-head distance
    visible: float = 0.0                  # fraction of the length in usable view
    fit_rms: float = float("nan")         # width-profile residual RMS / max width
    contrast: float = float("nan")        # body contrast C [grey levels], signed
    orientation_margin: float = float("nan")  # cost ratio wrong/right orientation
    cg_from: str = ""   # "ends", "nose_and_length", "tail_and_length" or "" (no CG)
    alt: "Detection | None" = field(default=None, repr=False)  # the other orientation
    support: float = float("nan")  # share of the body's edge columns on the fitted silhouette
    stern_face: bool = False       # under water: the tail placed on the measured stern face
    width_amp: float = float("nan")  # under water: fitted edge widths / the known profile's
    ends_apart: float = 0.0        # under water: two equally good refits at the known length, px apart


@dataclass
class FrameContext:
    """Per-camera constants of the measurement."""

    body: BodyModel
    image_shape: tuple[int, int]          # (rows, cols)
    usable_rows: tuple[float, float]      # v range where the body can be seen
    min_fit_quality: float = 0.12         # max fit_rms (relative to max width) for ok


def inside(ctx: FrameContext, pts: np.ndarray, margin: float = 1.0) -> np.ndarray:
    """Points ``(u, v)`` at least ``margin`` px inside the usable view."""
    h, w = ctx.image_shape
    v_lo, v_hi = ctx.usable_rows
    return ((pts[:, 0] >= margin - 0.5) & (pts[:, 0] <= w - 0.5 - margin)
            & (pts[:, 1] >= max(v_lo, -0.5) + margin) & (pts[:, 1] <= min(v_hi, h - 0.5) - margin))


_X201 = np.linspace(0.0, 1.0, 201)   # stations along the axis for visible_fraction


def visible_fraction(ctx: FrameContext, tail: np.ndarray, head: np.ndarray) -> float:
    """Fraction of the body length whose axis lies in usable view (``visible`` of
    ``docs/formats.md``: in the picture and on the camera's side of the surface)."""
    ends = np.stack([tail, head])
    if inside(ctx, ends, margin=0.0).all():
        return 1.0      # the usable view is a box: the segment between lies in it
    c = tail[None, :] + _X201[:, None] * (head - tail)[None, :]
    return float(inside(ctx, c, margin=0.0).mean())


def expected_radius(body: BodyModel, s: np.ndarray, s_tail: float, scale: float,
                    reverse: bool) -> np.ndarray:
    """Half-width [px] of the fitted silhouette at strip stations ``s``."""
    u = ((s_tail - s) if reverse else (s - s_tail)) / scale
    return 0.5 * scale * body.width(u)


def move_axis(c: np.ndarray, e: np.ndarray, a: float, b: float):
    """Put the axis on the fitted centre line t = a + b s of the strip."""
    n = np.array([-e[1], e[0]])
    ang = np.arctan(b)
    return c + a * n, np.cos(ang) * e + np.sin(ang) * n

