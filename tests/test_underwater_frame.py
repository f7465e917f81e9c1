"""The under-water frame's filtered images, filled tile by tile where strips read them.

Oracle: the whole-frame filters (``preprocess``: 5 x 5 median, NaN outside
the usable rows; the 8-bit Gaussian of the smoothed frame). A tile filtered
with too small a margin, or a strip reading a tile not yet filled, gives
other values.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from pipeline.vision.strip import sample_strip
from pipeline.vision.underwater_frame import TILE_PX, UnderwaterFrame, preprocess
from pipeline.vision.underwater_params import PARAMS

SHAPE = (203, 261)            # not a multiple of the tile size
ROWS = (37.4, 190.2)          # usable rows: NaN above (the surface) and below


def _frame(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    v, u = np.mgrid[:SHAPE[0], :SHAPE[1]]
    img = 90 + 0.2 * u + 40 * np.sin(v / 9.0) + rng.normal(0, 12, SHAPE)
    img[80:120, 30:230] -= 60      # a dark bar with sharp edges
    return np.clip(img, 0, 255).astype(np.uint8)


def _smooth(gray: np.ndarray) -> np.ndarray:
    out = cv2.GaussianBlur(gray, (0, 0), PARAMS.smooth_sigma).astype(np.float32)
    out[~np.isfinite(preprocess(gray, ROWS))] = np.nan
    return out


def _filled(img) -> np.ndarray:
    return np.kron(img.done, np.ones((TILE_PX, TILE_PX), bool))[:SHAPE[0], :SHAPE[1]]


@pytest.mark.parametrize("boxes", [
    [(0, 12, 0, 12)],                                   # a corner
    [(190, 203, 240, 261), (50, 70, 100, 140)],         # the far corner, then inside
    [(30, 45, 0, 261), (100, 101, 60, 61)],             # across the surface row
])
def test_tiles_hold_the_whole_frame_filters(boxes):
    gray = _frame()
    fr = UnderwaterFrame(SHAPE, ROWS).load(gray)
    for v0, v1, u0, u1 in boxes:
        fr.med.ensure(v0, v1, u0, u1)
        fr.smooth.ensure(v0, v1, u0, u1)
    filled = _filled(fr.med)
    assert 0 < filled.mean() < 1
    np.testing.assert_array_equal(fr.med.buf[filled], preprocess(gray, ROWS)[filled])
    np.testing.assert_array_equal(fr.smooth.buf[_filled(fr.smooth)], _smooth(gray)[_filled(fr.smooth)])


def test_a_strip_reads_what_the_whole_frame_gives_and_a_new_frame_starts_empty():
    gray = _frame(1)
    fr = UnderwaterFrame(SHAPE, ROWS).load(gray)
    c, e = np.array([130.3, 101.7]), np.array([np.cos(1.0), np.sin(1.0)])
    for which, whole in (("med", preprocess(gray, ROWS)), ("smooth", _smooth(gray))):
        S, s, t = fr.strip(which, c, e, (-80.0, 95.0), 30.0)
        S0, s0, t0 = sample_strip(whole, (0, 0), c, e, (-80.0, 95.0), 30.0)
        np.testing.assert_array_equal(S, S0)
        assert np.isnan(S).any() and np.isfinite(S).any()   # the strip crosses the surface
    # the next frame: nothing filled until read, then its own values
    other = _frame(2)
    fr.load(other)
    assert not fr.med.done.any() and not fr.smooth.done.any()
    np.testing.assert_array_equal(fr.full_med(), preprocess(other, ROWS))
