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

from pipeline.vision.fitting import median1d

MAD_TO_SIGMA = 1.4826  # Gaussian: sigma = 1.4826 * median absolute deviation
# grid pixels of a darker background do not give the exposure gain [grey levels]
DARK_BACKGROUND = 8.0


def median_background(frames: list[np.ndarray], max_frames: int = 31) -> np.ndarray:
    """Background [grey level] from up to ``max_frames`` frames (float32 image).

    Per pixel, the candidates are five temporal quantiles (10, 25, 50, 75 and
    90 %) of the frames taken evenly spaced from ``frames``. Where a body,
    its bubble cloud or a splash covers a pixel in fewer than half of them
    the median is the background; but a slender body moving along its own
    axis, and the bubbles it leaves, can cover the pixels of its path in most
    frames. There the pixel keeps the quantile closest to a smooth
    background interpolated from the pixels whose quantiles all agree (never
    covered), i.e. the level of the surrounding scene.
    """
    import cv2

    if not frames:
        raise ValueError("no frames for the background")
    idx = np.unique(np.linspace(0, len(frames) - 1, min(max_frames, len(frames))).round()
                    .astype(int))
    stack = np.stack([frames[i] for i in idx]).reshape(len(idx), -1)
    n = stack.shape[0]
    h, w = frames[0].shape[:2]
    # only pixels that change need sorting: elsewhere every quantile is the mean
    lo = stack.min(axis=0)
    hi = stack.max(axis=0)
    rng_ = hi.astype(np.int16) - lo
    # the range of pure noise over n frames is a few sigma; "changing" is well above it
    moving = np.flatnonzero(rng_ > 1.5 * float(np.median(rng_[::97])) + 2.0)
    mean = stack.mean(axis=0, dtype=np.float32)
    q = [int(round(x)) for x in np.array([0.1, 0.25, 0.5, 0.75, 0.9]) * (n - 1)]
    # the five quantiles of the changing pixels (rows of ``qm``); one row per
    # pixel sorted by OpenCV (contiguous rows sort faster than strided columns)
    if moving.size:
        srt = cv2.sort(np.ascontiguousarray(stack[:, moving].T),
                       cv2.SORT_EVERY_ROW | cv2.SORT_ASCENDING)
        qm = np.ascontiguousarray(srt[:, q].T).astype(np.float32)
        del srt
    else:
        qm = np.zeros((5, 0), np.float32)
    del stack
    med = mean.copy()
    med[moving] = qm[2]
    # noise: the quantile spread of never-covered pixels is about 2.6 sigma
    # (the inter-quartile range is 0 where nothing changes)
    iqr = np.zeros(h * w, np.float32)
    iqr[moving] = qm[3] - qm[1]
    sig = max(float(np.median(iqr)) / 1.35, 0.5)
    del iqr
    # candidates disagree (spread of the quantiles) only where the pixel changes
    off = (qm[4] - qm[0]) > 4.0 * sig
    agree = np.ones(h * w, np.float32)
    agree[moving[off]] = 0.0
    med = med.reshape(h, w)
    if agree.mean() > 0.97 or n < 5:
        return med
    agree = agree.reshape(h, w)
    f = max(1, int(min(h, w) // 128))
    sm = cv2.resize(med * agree, (w // f, h // f), interpolation=cv2.INTER_AREA)
    sa = cv2.resize(agree, (w // f, h // f), interpolation=cv2.INTER_AREA)
    sigma_px = max(3.0, 16.0 / f * (min(h, w) / 512.0))
    num = cv2.GaussianBlur(sm, (0, 0), sigma_px)
    den = cv2.GaussianBlur(sa, (0, 0), sigma_px)
    for _ in range(4):  # grow into large covered areas
        hole = den < 1e-3
        if not hole.any():
            break
        num = np.where(hole, cv2.GaussianBlur(num, (0, 0), 4 * sigma_px), num)
        den = np.where(hole, cv2.GaussianBlur(den, (0, 0), 4 * sigma_px), den)
    smooth = num / np.maximum(den, 1e-6)
    smooth = cv2.resize(smooth, (w, h), interpolation=cv2.INTER_LINEAR)
    # where the quantiles disagree: the one closest to the smooth background
    px = moving[off]
    cand = qm[:, off]
    pick = np.argmin(np.abs(cand - smooth.reshape(-1)[px][None]), axis=0)
    out = med.reshape(-1).copy()
    out[px] = np.take_along_axis(cand, pick[None], axis=0)[0]
    return out.reshape(h, w).astype(np.float32, copy=False)


def sparse_grid(shape: tuple[int, int], n: int = 1024) -> tuple[np.ndarray, np.ndarray]:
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
    show as foreground. ``grid`` may also be the flat indices of the grid
    pixels (``np.ravel_multi_index``; faster).
    """
    if isinstance(grid, np.ndarray):
        f = frame.reshape(-1).take(grid)
        b = background.reshape(-1).take(grid)
    else:
        f = frame[grid]
        b = background[grid]
    return gain_and_noise_samples(f, b)


def gain_and_noise_samples(f: np.ndarray, b: np.ndarray, good: np.ndarray | None = None,
                           b_good: np.ndarray | None = None) -> tuple[float, float]:
    """:func:`gain_and_noise` from the grid samples ``f`` (frame) and ``b``
    (background); ``good = b > 8`` and ``b_good = b[good]`` may be passed
    precomputed (the background is the same for every frame)."""
    f = f.astype(np.float32)
    if good is None:
        good = b > DARK_BACKGROUND
    if b_good is None:
        b_good = b[good]
    gain = float(median1d(f[good] / b_good)) if b_good.size > 100 else 1.0
    if not np.isfinite(gain) or gain <= 0:
        gain = 1.0
    r = f - gain * b
    sigma = MAD_TO_SIGMA * float(median1d(np.abs(r - median1d(r))))
    return gain, max(sigma, 0.5)
