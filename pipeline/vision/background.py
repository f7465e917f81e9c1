"""Background model and noise level, estimated from the video itself.

The background is the per-pixel temporal median of a pool of frames spread
over the whole video: a body that moves through the picture covers any pixel
in fewer than half of them, so the median is the scene without it. Nothing in
the segmentation uses a fixed grey level; thresholds are multiples of the
noise measured on each frame (median absolute deviation) and fractions of the
body's own contrast.
"""

from __future__ import annotations

import numpy as np

MAD_TO_SIGMA = 1.4826  # Gaussian: sigma = 1.4826 * median absolute deviation


def median_background(frames: list[np.ndarray], max_frames: int = 31) -> np.ndarray:
    """Per-pixel temporal median [grey level] of up to ``max_frames`` frames.

    The frames are taken evenly spaced from ``frames`` (all of the same shape,
    uint8). Returns a float32 image.
    """
    if not frames:
        raise ValueError("no frames for the background")
    idx = np.unique(np.linspace(0, len(frames) - 1, min(max_frames, len(frames))).round()
                    .astype(int))
    stack = np.stack([frames[i] for i in idx])
    # rows in blocks keep the temporary arrays of np.median small
    out = np.empty(stack.shape[1:], np.float32)
    step = max(1, (1 << 22) // max(1, stack.shape[0] * stack.shape[2]))
    for r in range(0, stack.shape[1], step):
        out[r:r + step] = np.median(stack[:, r:r + step], axis=0)
    return out


def sparse_grid(shape: tuple[int, int], n: int = 4096) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of about ``n`` pixels on a regular grid."""
    h, w = shape[:2]
    step = max(1, int(np.sqrt(h * w / n)))
    rr, cc = np.mgrid[step // 2:h:step, step // 2:w:step]
    return rr.ravel(), cc.ravel()


def gain_and_noise(frame: np.ndarray, background: np.ndarray,
                   grid: tuple[np.ndarray, np.ndarray]) -> tuple[float, float]:
    """Exposure gain of ``frame`` against ``background`` and its noise sigma.

    Both are robust statistics over the sparse ``grid`` (a moving body covers
    a small part of it): gain = median(frame / background) where the
    background is not black, sigma = 1.4826 * MAD of ``frame - gain*bg``
    [grey levels]. A flickering light or an auto-exposure step thus does not
    show as foreground.
    """
    f = frame[grid].astype(np.float32)
    b = background[grid]
    good = b > 8.0
    gain = float(np.median(f[good] / b[good])) if good.sum() > 100 else 1.0
    if not np.isfinite(gain) or gain <= 0:
        gain = 1.0
    r = f - gain * b
    sigma = MAD_TO_SIGMA * float(np.median(np.abs(r - np.median(r))))
    return gain, max(sigma, 0.5)
