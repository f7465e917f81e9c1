"""Frame-exact video reading.

Frames are numbered by counting decoded frames from the start of the file
(``cv2.VideoCapture.grab()`` / ``retrieve()``); the reader never seeks, because
OpenCV's seeking (``CAP_PROP_POS_FRAMES``) lands on the wrong frame for many
codecs (opencv/opencv#9053). Frame ``k`` is therefore the ``k``-th frame the
decoder returns, and its time is ``t = t0_s + k / fps`` with the fps of the
run configuration (a high-speed camera often stores a playback rate such as
30 fps in the container, so the container's rate is only checked, not used).

Grey frames come by the fastest route that gives the same grey levels as
OpenCV's BGR -> grey conversion of the decoded colour image. With
``CAP_PROP_CONVERT_RGB = 0`` the FFmpeg backend returns the decoder's first
plane; for the usual YUV formats that is the luma ``Y``, from which the grey
image follows by a per-level map (limited range: ``grey ~ 1.164 (Y - 16)``),
without the colour conversion. Whether that holds depends on the backend, the
pixel format and the colour coding of the file, so it is verified on every
file (:func:`luma_map`: the first frame decoded both ways) and used only where
it reproduces the grey image; otherwise the frames are converted as before.
Decoding runs in a worker thread (OpenCV releases the GIL while it decodes)
while the calling thread converts and stores the frames.
"""

from __future__ import annotations

import contextlib
import math
import queue
import threading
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


# Acceptance of the luma route (grey levels of the BGR -> grey image of frame 0).
# The route must give the grey image itself, not an approximation: a grey
# video passes with a handful of pixels one level off (RMS ~0.005); a colour
# video, whose grey level depends on its chroma too, misses by 0.15-0.3 RMS
# and keeps the conversion (the under-water measurement moves by pixels for
# such input changes).
LUMA_RMS_MAX = 0.1          # largest RMS of mapped luma - grey image [grey levels]
LUMA_OUTLIER_GREY = 1.0     # a pixel further off than this [grey levels] is an outlier ...
LUMA_OUTLIER_FRAC = 1e-3    # ... and at most this fraction of the pixels may be outliers
LUMA_SLOPE = (0.9, 1.3)     # sane slopes: full range 1, limited range 255 / 219 = 1.164
LUMA_OFFSET_MAX = 40.0      # sane offsets [grey levels]: limited range -1.164 * 16 = -18.6
LUMA_LEVEL_MIN_COUNT = 16   # pixels of a luma level for its own measured grey level


@dataclass(frozen=True)
class LumaMap:
    """Grey level per luma level, verified on one frame of a file.

    ``table[y]`` is the grey level of luma ``y``: the rounded mean grey level
    of the pixels with that luma in the verification frame where it had at
    least ``LUMA_LEVEL_MIN_COUNT`` of them, else the fitted straight line
    ``slope * y + offset`` rounded and clipped to [0, 255]. ``rms`` is the
    residual of the map on that frame [grey levels]. With ``affine`` the
    table is exactly OpenCV's ``addWeighted`` of the line (checked on all 256
    levels) and is applied that way (faster than ``cv2.LUT``).
    """

    table: np.ndarray
    slope: float
    offset: float
    rms: float
    affine: bool

    def apply(self, y: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Grey image of the luma plane ``y`` (uint8), into ``out`` when given."""
        import cv2

        if self.affine:
            return cv2.addWeighted(y, self.slope, y, 0.0, self.offset, dst=out)
        return cv2.LUT(y, self.table, dst=out)


def fit_luma_map(y: np.ndarray, grey: np.ndarray) -> LumaMap | None:
    """The map luma -> grey level that reproduces ``grey`` from ``y``, or None.

    ``y`` is the decoder's first plane and ``grey`` the BGR -> grey image of
    the same frame (both 2-D uint8 of one shape). None unless the map is sane
    (slope in ``LUMA_SLOPE``, ``|offset| <= LUMA_OFFSET_MAX``) and reproduces
    ``grey``: RMS below ``LUMA_RMS_MAX`` and at most ``LUMA_OUTLIER_FRAC`` of
    the pixels off by more than ``LUMA_OUTLIER_GREY``. A colour frame whose
    grey image is not a function of its luma (saturated colours clipped by
    the RGB conversion, a different colour matrix) fails the check.
    """
    import cv2

    if (y.ndim != 2 or grey.shape != y.shape or y.dtype != np.uint8
            or grey.dtype != np.uint8 or y.size == 0):
        return None
    yi = y.ravel()
    cnt = np.bincount(yi, minlength=256).astype(np.float64)
    tot = np.bincount(yi, weights=grey.ravel().astype(np.float64), minlength=256)
    own = cnt >= LUMA_LEVEL_MIN_COUNT
    lev = np.flatnonzero(own)
    if lev.size < 2:
        return None
    mean = tot[lev] / cnt[lev]
    # straight line through the measured levels (each level once: the line
    # carries the map to the levels this frame does not show)
    slope, offset = (float(v) for v in np.polyfit(lev.astype(np.float64), mean, 1))
    if not (LUMA_SLOPE[0] <= slope <= LUMA_SLOPE[1] and abs(offset) <= LUMA_OFFSET_MAX):
        return None
    line = np.clip(np.round(slope * np.arange(256) + offset), 0, 255)
    table = line.copy()
    table[lev] = np.round(mean)
    table = table.astype(np.uint8)
    res = table[y].astype(np.float32) - grey
    rms = float(np.sqrt(np.mean(res * res)))
    if not (rms < LUMA_RMS_MAX
            and np.count_nonzero(np.abs(res) > LUMA_OUTLIER_GREY) <= LUMA_OUTLIER_FRAC * y.size):
        return None
    levels = np.arange(256, dtype=np.uint8)[None, :]
    affine = bool(np.array_equal(cv2.addWeighted(levels, slope, levels, 0.0, offset)[0], table))
    return LumaMap(table, slope, offset, rms, affine)


@contextlib.contextmanager
def _opencv_quiet():
    """OpenCV's log level at 'error' (its note on raw YUV frames is expected)."""
    import cv2

    log = getattr(getattr(cv2, "utils", None), "logging", None)
    if log is None:
        yield
        return
    old = log.getLogLevel()
    log.setLogLevel(log.LOG_LEVEL_ERROR)
    try:
        yield
    finally:
        log.setLogLevel(old)


def luma_map(path: str | Path) -> LumaMap | None:
    """Verify the luma route on frame 0 of ``path``; the map, or None to convert as before.

    Frame 0 is decoded twice: as OpenCV's BGR image converted to grey (the
    reference) and as the decoder's first plane (``CAP_PROP_CONVERT_RGB = 0``).
    The raw frame must be a 2-D uint8 image of the frame's size, and the
    fitted map (:func:`fit_luma_map`) must reproduce the grey image.
    """
    import cv2

    ref = cv2.VideoCapture(str(path))
    raw = cv2.VideoCapture(str(path))
    try:
        if not (ref.isOpened() and raw.isOpened()):
            return None
        if not raw.set(cv2.CAP_PROP_CONVERT_RGB, 0) or raw.get(cv2.CAP_PROP_CONVERT_RGB) != 0:
            return None
        ok1, bgr = ref.read()
        with _opencv_quiet():
            ok2, y = raw.read()
    finally:
        ref.release()
        raw.release()
    if not (ok1 and ok2) or bgr is None or y is None:
        return None
    if bgr.ndim != 3 or bgr.shape[2] != 3 or y.ndim != 2 or y.shape != bgr.shape[:2]:
        return None
    return fit_luma_map(y, cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY))


QUEUE_DEPTH = 8   # decoded frames waiting for the converting thread


class FrameReader:
    """Decode a video from the start, counting frames; never seeks.

    Iterating yields ``(k, image)`` for the frames ``wanted(k)`` selects
    (``k`` counts decoded frames from 0). Frames that are not wanted are
    decoded with ``grab()`` only (no colour conversion). ``image`` is a 2-D
    uint8 grey image when ``gray`` (BGR -> grey with OpenCV's luma weights, or
    the verified luma map of :func:`luma_map`, which gives the same grey
    levels; ``luma`` holds it, None on the conversion route), else the
    decoder's BGR image. ``out(k)``, when given, returns the array a grey
    frame ``k`` is written into (or None for a new one). Iteration stops at
    the first frame that does not decode; afterwards ``decoded`` holds how
    many frames decoded. Decoding runs in a worker thread, a few frames
    ahead; ``wanted`` is called from it. (The grey conversion stays in the
    calling thread, in parallel with the decoding: measured faster than
    converting in the worker.)
    """

    def __init__(self, path: str | Path, wanted: Callable[[int], bool], gray: bool = True,
                 out: Callable[[int], np.ndarray | None] | None = None, fast: bool = True):
        self.path = Path(path)
        self.wanted = wanted
        self.gray = gray
        self.out = out
        self.fast = fast
        self.decoded = 0
        self.luma: LumaMap | None = None

    def __iter__(self) -> Iterator[tuple[int, np.ndarray]]:
        import cv2

        self.luma = luma_map(self.path) if (self.gray and self.fast) else None
        cap = cv2.VideoCapture(str(self.path))
        if not cap.isOpened():
            raise InputError(f"{self.path}: cannot open the video (unreadable or not a video)")
        if self.luma is not None and not cap.set(cv2.CAP_PROP_CONVERT_RGB, 0):
            self.luma = None
        full: queue.Queue = queue.Queue(QUEUE_DEPTH)
        free: queue.Queue = queue.Queue()
        for _ in range(QUEUE_DEPTH + 2):
            free.put(None)          # decode buffers: None = allocate, then reused
        stop = threading.Event()
        reuse = self.gray
        quiet = _opencv_quiet if self.luma is not None else contextlib.nullcontext

        def decode():
            k = 0
            try:
                while not stop.is_set() and cap.grab():
                    if self.wanted(k):
                        buf = free.get()
                        if stop.is_set():
                            break
                        with quiet():
                            ok, img = (cap.retrieve(buf) if reuse and buf is not None
                                       else cap.retrieve())
                        if not ok or img is None:
                            break
                        full.put(("frame", k, img))
                    k += 1
                full.put(("end", k, None))
            except BaseException as exc:  # handed to the iterating thread
                full.put(("error", k, exc))

        worker = threading.Thread(target=decode, name="frame-decoder", daemon=True)
        worker.start()
        try:
            while True:
                kind, k, item = full.get()
                if kind == "end":
                    self.decoded = k
                    return
                if kind == "error":
                    self.decoded = k
                    raise item
                img = item
                if self.gray:
                    dst = self.out(k) if self.out is not None else None
                    if self.luma is not None:
                        g = self.luma.apply(img, dst)
                    elif img.ndim == 3:
                        g = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY, dst=dst)
                    elif dst is not None and dst.shape == img.shape:
                        dst[...] = img
                        g = dst
                    else:
                        g = img.copy()
                    free.put(img)
                    img = g
                else:
                    free.put(None)
                self.decoded = k + 1
                yield k, img
        finally:
            stop.set()
            while worker.is_alive():   # unblock the worker wherever it waits
                try:
                    full.get(timeout=0.01)
                except queue.Empty:
                    pass
                free.put(None)
            worker.join()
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
