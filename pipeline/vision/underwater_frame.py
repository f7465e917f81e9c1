"""One under-water frame's filtered images, computed only where a strip reads them.

The measurement reads the median-filtered frame (pass 1, the search) and the
lightly smoothed one (pass 2) along strips about the body; a frame tracked
from a prediction reads a band about the body only. :class:`UnderwaterFrame`
holds both images for the whole picture but fills them tile by tile, on the
first read of a region: a tile is filtered with a margin of the filter's
reach (or up to the picture's border, where the filter's own border rule
applies), so every value is the one the whole-picture filter gives
(:func:`preprocess`, ``GaussianBlur`` of the frame); the rows outside the
usable view are NaN in both.
"""

from __future__ import annotations

import numpy as np

from pipeline.vision.strip import FACE, sample_strip
from pipeline.vision.underwater_params import PARAMS, UnderwaterParams

TILE_PX = 32          # side of the tiles filled on demand
BILINEAR_PAD_PX = 2   # pixels a bilinear sample reads beyond its point


def usable_span(usable_rows: tuple[float, float], height: int,
                p: UnderwaterParams = PARAMS) -> tuple[int, int]:
    """Rows ``[lo, hi)`` of the usable view less the pads (the rest is NaN)."""
    lo = int(np.ceil(usable_rows[0])) + p.surface_pad_px
    hi = int(np.floor(usable_rows[1])) - p.bottom_pad_px
    if hi >= height - 1:
        hi = height
    return max(lo, 0), max(hi, 0)


def preprocess(gray: np.ndarray, usable_rows: tuple[float, float],
               p: UnderwaterParams = PARAMS) -> np.ndarray:
    """Median-filtered frame as float32, NaN outside the usable rows (and a pad)."""
    import cv2

    med = cv2.medianBlur(gray, p.median_ksize).astype(np.float32)
    lo, hi = usable_span(usable_rows, med.shape[0], p)
    med[:lo] = np.nan
    med[hi:] = np.nan
    return med


class _LazyImage:
    """A filtered copy of the frame, filled tile by tile on demand."""

    def __init__(self, shape: tuple[int, int], span: tuple[int, int], reach: int, filt):
        self.buf = np.empty(shape, np.float32)
        self.span = span
        self.reach = reach            # px of the frame a filtered pixel depends on, each side
        self.filt = filt              # uint8 crop -> filtered uint8 crop
        ny = -(-shape[0] // TILE_PX)
        nx = -(-shape[1] // TILE_PX)
        self.done = np.zeros((ny, nx), bool)
        self.gray = None

    def reset(self, gray: np.ndarray) -> None:
        self.gray = gray
        self.done[:] = False

    def ensure(self, v0: int, v1: int, u0: int, u1: int) -> None:
        """Rows ``[v0, v1)`` and columns ``[u0, u1)`` (clipped to the picture) filled."""
        h, w = self.buf.shape
        v0, v1, u0, u1 = max(v0, 0), min(v1, h), max(u0, 0), min(u1, w)
        if v0 >= v1 or u0 >= u1:
            return
        ty0, ty1 = v0 // TILE_PX, (v1 - 1) // TILE_PX + 1
        tx0, tx1 = u0 // TILE_PX, (u1 - 1) // TILE_PX + 1
        miss = ~self.done[ty0:ty1, tx0:tx1]
        if not miss.any():
            return
        rows = np.flatnonzero(miss.any(axis=1))
        cols = np.flatnonzero(miss.any(axis=0))
        ty0, ty1 = ty0 + rows[0], ty0 + rows[-1] + 1
        tx0, tx1 = tx0 + cols[0], tx0 + cols[-1] + 1
        y0, y1 = ty0 * TILE_PX, min(ty1 * TILE_PX, h)
        x0, x1 = tx0 * TILE_PX, min(tx1 * TILE_PX, w)
        r = self.reach
        cy0, cy1, cx0, cx1 = max(y0 - r, 0), min(y1 + r, h), max(x0 - r, 0), min(x1 + r, w)
        out = self.filt(self.gray[cy0:cy1, cx0:cx1])
        self.buf[y0:y1, x0:x1] = out[y0 - cy0:y1 - cy0, x0 - cx0:x1 - cx0]
        lo, hi = self.span
        self.buf[y0:min(y1, lo), x0:x1] = np.nan
        self.buf[max(y0, hi):y1, x0:x1] = np.nan
        self.done[ty0:ty1, tx0:tx1] = True

    def full(self) -> np.ndarray:
        self.ensure(0, self.buf.shape[0], 0, self.buf.shape[1])
        return self.buf


class UnderwaterFrame:
    """The grey frame with its median-filtered (``med``) and smoothed (``smooth``) images.

    One object per tracker, reused from frame to frame (:meth:`load`).
    """

    def __init__(self, shape: tuple[int, int], usable_rows: tuple[float, float],
                 p: UnderwaterParams = PARAMS):
        import cv2

        span = usable_span(usable_rows, shape[0], p)
        k = p.median_ksize
        sigma = p.smooth_sigma
        # OpenCV's kernel of an 8-bit GaussianBlur: 2 round(3 sigma) + 1 taps
        g_reach = int(np.ceil(3 * sigma)) + 1
        self.med = _LazyImage(shape, span, k // 2, lambda a: cv2.medianBlur(a, k))
        self.smooth = _LazyImage(shape, span, g_reach,
                                 lambda a: cv2.GaussianBlur(a, (0, 0), sigma))

    def load(self, gray: np.ndarray) -> "UnderwaterFrame":
        self.med.reset(gray)
        self.smooth.reset(gray)
        return self

    def full_med(self) -> np.ndarray:
        """The whole median-filtered frame (the search)."""
        return self.med.full()

    def strip(self, which: str, center, direction, s_range, t_half):
        """:func:`pipeline.vision.strip.sample_strip` of image ``which`` (``med`` or
        ``smooth``), the region it reads filled first."""
        img = getattr(self, which)
        self._ensure_strip(img, center, direction, s_range, t_half)
        return sample_strip(img.buf, (0, 0), center, direction, s_range, t_half)

    def ensure_face(self, c, e, s_t: float, r_face: float) -> None:
        """The region :func:`pipeline.vision.strip.face_station` reads of ``smooth``."""
        reach, pad = FACE.reach_px, FACE.pad_px
        self._ensure_strip(self.smooth, c, e, (s_t - reach - pad - 1, s_t + reach + pad + 1),
                           FACE.rows * r_face + 1)

    @staticmethod
    def _ensure_strip(img: _LazyImage, center, direction, s_range, t_half) -> None:
        e = np.asarray(direction, float)
        n = np.array([-e[1], e[0]])
        c = np.asarray(center, float)
        s0, s1 = np.floor(s_range[0]) - 1, np.ceil(s_range[1]) + 1
        t = np.ceil(t_half) + 1
        pts = np.array([c + a * e + b * n for a in (s0, s1) for b in (-t, t)])
        lo = np.floor(pts.min(axis=0)).astype(int) - BILINEAR_PAD_PX
        hi = np.ceil(pts.max(axis=0)).astype(int) + BILINEAR_PAD_PX + 1
        img.ensure(lo[1], hi[1], lo[0], hi[0])
