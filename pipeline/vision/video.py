"""Frame-exact video reading.

Frames are numbered by counting decoded frames from the start of the file
(``cv2.VideoCapture.grab()`` / ``retrieve()``); the reader never seeks, because
OpenCV's seeking (``CAP_PROP_POS_FRAMES``) lands on the wrong frame for many
codecs (opencv/opencv#9053). Frame ``k`` is therefore the ``k``-th frame the
decoder returns, and its time is ``t = t0_s + k / fps`` with the fps of the
run configuration (a high-speed camera often stores a playback rate such as
30 fps in the container, so the container's rate is only checked, not used).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from pipeline.errors import InputError


@dataclass(frozen=True)
class VideoInfo:
    """What the container says about a video (before decoding it)."""

    path: Path
    width: int
    height: int
    fps: float          # container frame rate [1/s]; 0 or NaN when unknown
    n_frames: int       # container frame count; 0 when unknown


def probe(path: str | Path) -> VideoInfo:
    """Open ``path`` and read its size, frame rate and frame count.

    Raises :class:`InputError` (one line) for a missing or unreadable file.
    """
    import cv2

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: video file not found")
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise InputError(f"{path}: cannot open the video (unreadable or not a video)")
        w = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
        h = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        fps = float(cap.get(cv2.CAP_PROP_FPS))
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    finally:
        cap.release()
    return VideoInfo(path, w, h, fps, max(n, 0))


def fps_disagreement(info: VideoInfo, config_fps: float, rel_tol: float = 1e-3) -> str | None:
    """A one-line warning when the container's fps differs from ``config_fps``.

    Returns None when they agree (relative difference below ``rel_tol``) and a
    message otherwise (also when the container states no rate). The tracker
    keeps using the configured rate: it is the camera's real frame rate.
    """
    if not (math.isfinite(info.fps) and info.fps > 0):
        return (f"{info.path}: the file states no frame rate; using the configured "
                f"{config_fps:g} fps")
    if abs(info.fps - config_fps) > rel_tol * config_fps:
        return (f"{info.path}: the file's frame rate {info.fps:g} fps disagrees with the "
                f"configured {config_fps:g} fps; times use the configured rate")
    return None


class FrameReader:
    """Decode a video from the start, counting frames; never seeks.

    Iterating yields ``(k, image)`` for the frames ``wanted(k)`` selects
    (``k`` counts decoded frames from 0). Frames that are not wanted are
    decoded with ``grab()`` only (no colour conversion). ``image`` is a 2-D
    uint8 grey image when ``gray`` (BGR -> grey with OpenCV's luma weights),
    else the decoder's BGR image. Iteration stops at the first frame that does
    not decode; afterwards ``decoded`` holds how many frames decoded.
    """

    def __init__(self, path: str | Path, wanted: Callable[[int], bool], gray: bool = True):
        self.path = Path(path)
        self.wanted = wanted
        self.gray = gray
        self.decoded = 0

    def __iter__(self) -> Iterator[tuple[int, np.ndarray]]:
        import cv2

        cap = cv2.VideoCapture(str(self.path))
        if not cap.isOpened():
            raise InputError(f"{self.path}: cannot open the video (unreadable or not a video)")
        try:
            k = 0
            while cap.grab():
                if self.wanted(k):
                    ok, img = cap.retrieve()
                    if not ok or img is None:
                        break
                    if self.gray and img.ndim == 3:
                        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
                    k += 1
                    self.decoded = k
                    yield k - 1, img
                else:
                    k += 1
                    self.decoded = k
        finally:
            cap.release()


def count_frames(path: str | Path) -> int:
    """Number of frames that decode (counting ``grab()`` calls), without seeking."""
    r = FrameReader(path, lambda k: False)
    for _ in r:
        pass
    return r.decoded


def read_frame(path: str | Path, index: int, gray: bool = False) -> np.ndarray:
    """Frame ``index`` of ``path`` (counting decoded frames from 0; no seeking).

    BGR uint8 by default, grey with ``gray``. Raises :class:`InputError` when
    the file has fewer frames.
    """
    if index < 0:
        raise InputError(f"{path}: frame index must be >= 0, got {index}")
    reader = FrameReader(path, lambda k: k == index, gray=gray)
    for k, img in reader:
        if k == index:
            return img
    raise InputError(f"{path}: frame {index} requested, only {reader.decoded} frames decode")
