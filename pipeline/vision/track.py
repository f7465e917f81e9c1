"""Track head, tail, CG and slope through a video (the ``track`` stage).

See :mod:`pipeline.vision` for the API and the output columns.
"""

from __future__ import annotations

import contextlib
import threading
import time
import warnings
from pathlib import Path

import numpy as np

from pipeline.errors import InputError
from pipeline.kinematics import cg_and_slope
from pipeline.progress import Progress
from pipeline.vision.background import median_background
from pipeline.vision.body import BodyModel, FrameContext
from pipeline.vision.camera import CameraModel
from pipeline.vision.overlay import OverlaySink
from pipeline.vision.pieces import chunk_bounds, detect_pieces
from pipeline.vision.tracker import detect_frames, flag_track
from pipeline.vision.video import FrameReader, fps_disagreement, probe

COLUMNS = ["t_s", "frame", "head_x_mm", "head_y_mm", "tail_x_mm", "tail_y_mm",
           "cg_x_mm", "cg_y_mm", "slope_deg", "ok"]
EXTRA_COLUMNS = ["reason", "cg_from", "visible", "length_mm", "head_u_px", "head_v_px",
                 "tail_u_px", "tail_v_px", "fit_rms", "contrast"]

# frames kept in memory for the background model and the measurement; above
# this the video is decoded twice (background pool first, then measurement)
MEMORY_BUDGET_BYTES = 3 << 30
BACKGROUND_POOL = 31

# OpenCV's own worker threads while tracking, on shore and under water. One:
# for the many small operations of the tracker (strip resampling, thresholds,
# the grey conversion of each frame) their hand-offs cost more than they save,
# and the decoder (FFmpeg's threads) and the tracker's decoding thread use the
# other core; and cv2.warpAffine (the strip resampling) does not give the same
# values with one thread as with several, which moved under-water rows by up
# to 1.2 px between machines with different core counts. Restored afterwards.
OPENCV_THREADS = 1


def track_video(video_path: str | Path, camera: CameraModel, every: int | None = None,
                overlay: str | Path | None = None, quiet: bool = True,
                medium: str | None = None):
    """Track the body through ``video_path``; one row per sampled frame.

    Parameters
    ----------
    video_path : path
        The video (any format OpenCV's FFmpeg backend decodes).
    camera : pipeline.vision.camera.CameraModel
        The view (scale, origin, water line, fps, t0, sample_every, travel)
        and the body (outline, CG station).
    every : int, optional
        Sample every ``every``-th decoded frame (default ``camera.sample_every``).
    overlay : path, optional
        Write the detection overlay: a ``.mp4``/``.avi`` video of the sampled
        frames, or a folder of PNG images (one per sampled frame).
    quiet : bool
        No progress bar on stderr.
    medium : 'air' or 'water', optional
        Where the camera looks; default ``camera.medium``.

    Returns
    -------
    pandas.DataFrame
        Columns ``COLUMNS`` then ``EXTRA_COLUMNS``; ``df.attrs`` holds
        ``frames_decoded``, ``frames_in_header``, ``fps_file``, ``every``,
        ``medium``, ``warnings``, ``timing_s`` and ``grey_route`` (``"luma"``
        where the grey frames came from the decoder's verified luma plane,
        ``"bgr"`` where they were converted from its colour image).
    """
    every = int(camera.sample_every if every is None else every)
    if every < 1:
        raise InputError(f"sample_every must be >= 1, got {every}")
    with _opencv_threads(OPENCV_THREADS):
        return _track_video(Path(video_path), camera, every, overlay, quiet,
                            medium or camera.medium)


@contextlib.contextmanager
def _opencv_threads(n: int | None):
    import cv2

    if n is None:
        yield
        return
    old = cv2.getNumThreads()
    cv2.setNumThreads(n)
    try:
        yield
    finally:
        cv2.setNumThreads(old)


def _preload(module: str) -> threading.Thread:
    """Import ``module`` in a thread while the video decodes (the decoder
    releases the GIL); the table needs it only at the end."""
    import importlib

    th = threading.Thread(target=importlib.import_module, args=(module,),
                          name=f"import-{module}", daemon=True)
    th.start()
    return th


def _plan(info, every: int) -> tuple[int, bool]:
    """Sampled frames expected from the header, and whether they fit in memory."""
    n_hdr = info.n_frames
    n_est = (n_hdr + every - 1) // every if n_hdr else 0
    return n_est, n_est * max(info.width * info.height, 1) <= MEMORY_BUDGET_BYTES


def _frame_block(shape: tuple[int, int, int]) -> np.ndarray:
    """An uninitialised uint8 array for the kept frames, in small (4 KiB) pages where
    the platform can say so: with transparent huge pages the kernel zeroes (and
    compacts memory for) 2 MiB pages at the first touch, which cost 0.6-0.8 s of
    CPU time more for the 1 GB block of a 1000-frame 1024 x 1024 video."""
    import mmap

    if not hasattr(mmap, "MADV_NOHUGEPAGE"):
        return np.empty(shape, np.uint8)
    m = mmap.mmap(-1, int(np.prod(shape)), flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS)
    m.madvise(mmap.MADV_NOHUGEPAGE)
    return np.frombuffer(m, np.uint8).reshape(shape)


class _Decoded:
    """One decoding pass: the frames kept for the measurement and the background pool."""

    def __init__(self, video_path: Path, info, every: int, bar):
        n_hdr = info.n_frames
        n_est, self.single_pass = _plan(info, every)
        self.pool_stride = max(1, (n_hdr // BACKGROUND_POOL) if n_hdr else 10)
        self.kept: dict[int, np.ndarray] = {}
        self.pool: list[np.ndarray] = []
        # the frames kept for the measurement go into one block (one
        # allocation, large pages) in the order they are measured; beyond the
        # header's count (or without one) each frame gets its own array
        self.block = (_frame_block((n_est, info.height, info.width))
                      if self.single_pass and n_est and info.width and info.height else None)
        self.every = every
        self.bar = bar
        self.reader = FrameReader(video_path, self._wanted, out=self._out)

    def _wanted(self, k: int) -> bool:
        self.bar.update()
        return (self.single_pass and k % self.every == 0) or k % self.pool_stride == 0

    def _out(self, k: int):
        if self.block is not None and k % self.every == 0 and k // self.every < len(self.block):
            return self.block[k // self.every]
        return None

    def run(self) -> int:
        """Decode the whole file; the number of frames that decoded."""
        for k, img in self.reader:
            if k % self.pool_stride == 0:
                self.pool.append(img)
            if self.single_pass and k % self.every == 0:
                self.kept[k] = img
        # the reader holds this object's methods: without it no reference cycle
        # keeps the frames (a gigabyte) alive after the tracking, until a
        # garbage collection finds them
        self.luma, reader, self.reader = self.reader.luma, self.reader, None
        return reader.decoded

    def frames(self, video_path: Path):
        """The sampled frames in order (from memory, or decoded again)."""
        if self.single_pass:
            for k in sorted(self.kept):
                yield k, self.kept.pop(k)  # frees each frame once measured
        else:
            every, bar = self.every, self.bar
            yield from FrameReader(video_path, lambda k: (bar.update() or True) and k % every == 0)


def _track_video(video_path: Path, camera: CameraModel, every: int, overlay, quiet, medium):
    info = probe(video_path)
    pandas_ready = _preload("pandas")
    notes = []
    msg = fps_disagreement(info, camera.fps)
    if msg:
        notes.append(msg)
        warnings.warn(msg, stacklevel=2)
    size = getattr(camera.rectify, "image_size", None)
    if size and (info.width, info.height) != tuple(size):
        raise InputError(f"{video_path}: frames are {info.width} x {info.height} px, the "
                         f"camera's calibration is for {size[0]} x {size[1]} px")
    n_hdr = info.n_frames
    n_est, single = _plan(info, every)
    bar_total = n_hdr * (1 if single else 2) + (n_est or 0)
    with Progress(bar_total or None, f"track {camera.name}", enabled=not quiet) as bar:
        dec = _Decoded(video_path, info, every, bar)
        t_start = time.perf_counter()
        n_dec = dec.run()
        if n_dec == 0:
            raise InputError(f"{video_path}: no frame decodes")
        if n_hdr and n_dec < n_hdr:
            m = (f"{video_path}: truncated or damaged: {n_dec} of {n_hdr} frames decode; "
                 f"tracking those")
            notes.append(m)
            warnings.warn(m, stacklevel=2)
        t_decoded = time.perf_counter()
        fix = camera.rectify   # a calibrated camera: measured in its rectified view
        pool = dec.pool if fix is None else [fix(f) for f in dec.pool]
        # the under-water measurement reads the silhouette's edges, never a
        # background: only its size is needed there
        bg = (median_background(pool, BACKGROUND_POOL) if medium != "water"
              else np.zeros(pool[0].shape, np.float32))
        dec.pool = []
        del pool  # the background is built: the pool's frames are no longer needed
        t_bg = time.perf_counter()
        over = OverlaySink(overlay, camera.cg_fraction) if overlay is not None else None
        pandas_ready.join()
        frames = dec.frames(video_path)
        if fix is not None:
            frames = ((k, fix(img)) for k, img in frames)
        df = track_frames(frames, bg, camera, medium=medium, sink=over,
                          progress=bar, parallel=dec.single_pass)
        t_end = time.perf_counter()
    # a body counts as found where something body-like was measured, even
    # poorly (rows flagged poor_fit are kept, with their reason)
    found = np.isfinite(df["head_x_mm"].to_numpy(float))
    if not found.any():
        raise InputError(f"{video_path}: no body found in any of the {len(df)} sampled frames")
    df.attrs.update(frames_decoded=int(n_dec), frames_in_header=int(n_hdr),
                    fps_file=float(info.fps), every=every, medium=medium, warnings=notes,
                    grey_route="luma" if dec.luma is not None else "bgr",
                    timing_s=dict(decode=t_decoded - t_start, background=t_bg - t_decoded,
                                  measure=t_end - t_bg))
    return df


def track_frames(frames, background: np.ndarray, camera: CameraModel,
                 medium: str | None = None, sink=None, progress=None, parallel: bool = True):
    """Track an iterable of ``(frame_index, grey uint8 image)`` against ``background``.

    The core of :func:`track_video` without the file handling: the caller
    supplies the frames (in increasing index order) and the background model
    (:func:`pipeline.vision.background.median_background`). ``sink`` (with
    ``add(k, image, detection)``, ``close()``, ``abort()``) receives every
    frame's detection. On shore the frames are collected and measured in the
    pieces of :func:`pipeline.vision.pieces.chunk_bounds` (in parallel where
    possible; the rows do not depend on it); ``parallel=False`` measures them
    one by one in one piece, without holding them all (for sequences larger
    than memory). Returns the track table (see :mod:`pipeline.vision`).
    """
    medium = medium or camera.medium
    body = BodyModel(camera.shape, camera.mm_per_px)
    h, w = background.shape
    ctx = FrameContext(body, (h, w), camera.usable_rows(h, medium))
    with _opencv_threads(OPENCV_THREADS):
        if parallel:
            frames = list(frames)
            pieces = chunk_bounds(len(frames), medium)
        else:
            pieces = None
        try:
            # frames held in memory (on shore) are drawn once the whole track
            # is checked; a sequence streamed from the file is drawn as measured
            held = pieces is not None
            if pieces is None or len(pieces) == 1:
                dets = detect_frames(frames, background, ctx, medium,
                                     None if held else sink, progress)
            else:
                dets = detect_pieces(frames, pieces, background, ctx, medium, progress)
                if medium == "water":
                    from pipeline.vision.underwater import finish_track

                    finish_track(dets, body.length_px)
            if medium != "water":
                flag_track(dets)
            if sink is not None and held:
                for (k, img), (_, det) in zip(frames, dets):
                    sink.add(k, img, det)
            if sink is not None:
                sink.close()
        except BaseException:
            if sink is not None:
                sink.abort()
            raise
    return _table(dets, camera, body)


def _table(dets, camera: CameraModel, body: BodyModel):
    import pandas as pd

    n = len(dets)
    head = np.full((n, 2), np.nan)
    tail = np.full((n, 2), np.nan)
    for i, (_, det) in enumerate(dets):
        if det.head_px is not None:
            head[i] = det.head_px
            tail[i] = det.tail_px
    frames = np.array([k for k, _ in dets], dtype=int)
    head_mm = camera.px_to_mm(head)
    tail_mm = camera.px_to_mm(tail)
    # Eqs. 21-22 with the run's own CG station; slope unwrapped along the track
    cg_mm, slope = cg_and_slope(head_mm, tail_mm, camera.cg_fraction,
                                travel=camera.travel, unwrap=True)
    return pd.DataFrame({
        "t_s": camera.t0_s + frames / camera.fps,
        "frame": frames,
        "head_x_mm": head_mm[:, 0], "head_y_mm": head_mm[:, 1],
        "tail_x_mm": tail_mm[:, 0], "tail_y_mm": tail_mm[:, 1],
        "cg_x_mm": cg_mm[:, 0], "cg_y_mm": cg_mm[:, 1],
        "slope_deg": slope,
        "ok": np.array([int(det.ok) for _, det in dets], dtype=int),
        "reason": [det.reason for _, det in dets],
        "cg_from": [det.cg_from if det.head_px is not None else "" for _, det in dets],
        "visible": [round(det.visible, 4) for _, det in dets],
        "length_mm": [det.length_px * camera.mm_per_px for _, det in dets],
        "head_u_px": head[:, 0], "head_v_px": head[:, 1],
        "tail_u_px": tail[:, 0], "tail_v_px": tail[:, 1],
        "fit_rms": [det.fit_rms for _, det in dets],
        "contrast": [det.contrast for _, det in dets],
    })
