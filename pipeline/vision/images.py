"""Still images for the documents: two views side by side, PNG bytes in and out.

The frame stages and the report reach OpenCV only through these functions;
the callers own the files and turn a ValueError into a message naming one.
"""

from __future__ import annotations

import numpy as np


def resized(img: np.ndarray, width: int, height: int) -> np.ndarray:
    """``img`` resampled to ``width`` x ``height`` [px] (area averaging, for shrinking)."""
    import cv2

    return cv2.resize(img, (width, height), interpolation=cv2.INTER_AREA)


def side_by_side(left: np.ndarray, right: np.ndarray, gap: int = 8) -> np.ndarray:
    """Two colour images on one canvas, the same height, a white gap [px] between them."""
    h = max(left.shape[0], right.shape[0])

    def fit(im):
        f = h / im.shape[0]
        return resized(im, max(1, round(im.shape[1] * f)), h)
    a, b = fit(left), fit(right)
    out = np.full((h, a.shape[1] + gap + b.shape[1], 3), 255, np.uint8)
    out[:, :a.shape[1]] = a
    out[:, a.shape[1] + gap:] = b
    return out


def png_bytes(img: np.ndarray) -> bytes:
    """A BGR (or grey) image as PNG bytes; ValueError when it cannot be encoded."""
    import cv2

    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise ValueError("cannot encode the image as PNG")
    return buf.tobytes()


def png_rgb(data: bytes, max_px: int | None = None) -> np.ndarray:
    """PNG bytes -> an RGB image (H, W, 3) uint8, shrunk so that its longer side is
    at most ``max_px`` [px] when given; ValueError when the bytes are not an image."""
    import cv2

    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise ValueError("not a readable PNG image")
    h, w = img.shape[:2]
    if max_px is not None and max(h, w) > max_px:
        f = max_px / max(h, w)
        img = resized(img, max(1, round(w * f)), max(1, round(h * f)))
    return img[:, :, ::-1].copy()
