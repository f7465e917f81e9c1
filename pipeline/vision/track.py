"""Track head, tail, CG and slope through a video (the ``track`` stage).

See :mod:`pipeline.vision` for the API and the output columns.
"""

from __future__ import annotations

import contextlib
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline.config import Camera, Vehicle
from pipeline.errors import InputError
from pipeline.kinematics import cg_and_slope
from pipeline.model.geometry import Shape
from pipeline.vision.background import gain_and_noise_samples, median_background, sparse_grid
from pipeline.vision.detect import (BodyModel, Detection, FrameContext, FramePair,
                                    find_candidates, measure, reduction_factor)
from pipeline.vision.underwater import UnderwaterTracker, orient_by_motion
from pipeline.vision.video import FrameReader, fps_disagreement, probe

COLUMNS = ["t_s", "frame", "head_x_mm", "head_y_mm", "tail_x_mm", "tail_y_mm",
           "cg_x_mm", "cg_y_mm", "slope_deg", "ok"]
EXTRA_COLUMNS = ["reason", "cg_from", "visible", "length_mm", "head_u_px", "head_v_px",
                 "tail_u_px", "tail_v_px", "fit_rms", "contrast"]

# frames kept in memory for the background model and the measurement; above
# this the video is decoded twice (background pool first, then measurement)
MEMORY_BUDGET_BYTES = 3 << 30
BACKGROUND_POOL = 31


def vehicle_shape(vehicle: Vehicle) -> Shape:
    """The vehicle's shape: its table when given, else the paper's body scaled."""
    if vehicle.shape_csv is None:
        return Shape.paper(vehicle.length_m)
    import pandas as pd

    try:
        tab = pd.read_csv(vehicle.shape_csv)
        x, r = tab.iloc[:, 0].to_numpy(float), tab.iloc[:, 1].to_numpy(float)
        return Shape.from_table(x, r, name=Path(vehicle.shape_csv).stem)
    except (OSError, ValueError, IndexError) as exc:
        raise InputError(f"{vehicle.shape_csv}: cannot read the shape table ({exc})") from None


def medium_of(camera: Camera) -> str:
    """'water' for a camera whose name says it is under water, else 'air'."""
    return "water" if "under" in camera.name.lower() else "air"


def usable_rows(camera: Camera, height: int, medium: str) -> tuple[float, float]:
    """Image rows (v range) where the body can be seen by this camera.

    Under water the free surface at ``water_line_y_mm`` is a mirror seen from
    below: above it lies the inverted reflection, never the body. On shore
    the body is hidden below the water line. A line out of the picture
    leaves the whole picture usable.
    """
    v_wl = camera.origin_px[1] - camera.water_line_y_mm / camera.mm_per_px
    if medium == "water":
        return (max(v_wl, -0.5), height - 0.5)
    return (-0.5, min(v_wl, height - 0.5))


# px: an end of a one-strip (fast path) measurement further than this from
# the prediction sends the frame to the full measurement. Flight in air is
# predicted from the last two frames to under a pixel (the one-strip ends were
# within 0.8 px of it on 99 % of the frames of the synthetic runs, every 2nd
# frame, and of the benchmark video); a fit that ends further away has found
# a real change or has not converged in its two iterations.
FAST_TRUST_PX = 2.0


@dataclass
class _Tracker:
    ctx: FrameContext
    polarity: int | None = None
    contrast: float | None = None
    last: list | None = None  # [(frame, head_px, tail_px)] of the last good measurements
    cache: dict = field(default_factory=dict)  # shading level reused between frames

    def predict(self, k: int):
        if not self.last:
            return None
        if len(self.last) == 1:
            _, h, t = self.last[-1]
            return h, t
        (k1, h1, t1), (k2, h2, t2) = self.last[-2], self.last[-1]
        if float((h1 - t1) @ (h2 - t2)) < 0:   # turned round: the same end follows itself
            h1, t1 = t1, h1
        a = (k - k2) / (k2 - k1)
        if a > 6:  # too far to extrapolate
            return h2, t2
        return h2 + a * (h2 - h1), t2 + a * (t2 - t1)

    def step(self, k: int, frame: np.ndarray, fg) -> Detection:
        """Measure frame ``k``; ``fg(roi)`` returns (foreground of roi, origin, sigma)."""
        body = self.ctx.body
        pred = self.predict(k)
        tried = []
        # the fast path needs a prediction to a pixel or two: a velocity
        # (two measurements) and no more than one frame skipped
        near = self.last is not None and len(self.last) >= 2 and k - self.last[-1][0] <= 2
        if near and k - self.cache.get("frame", k) > 2:
            # the shading level was measured before a gap (frames not tracked
            # by the fast path): the body has moved on, measure it again
            self.cache.pop("level", None)
        if pred is not None and self.polarity is not None and self.contrast is not None:
            h, t = pred
            if near:
                self.cache["frame"] = k
            pair, sigma = fg("pair")
            # next frame: one strip around the prediction; a longer gap: the
            # full measurement, seeded with the predicted axis
            det = measure(self.ctx, pair, (0, 0), sigma, (h + t) / 2.0, h - t, self.polarity,
                          self.contrast, h, fast=near, cache=self.cache)
            tried.append(det)
            if det.head_px is not None and self._plausible(det, pred):
                if not near or self._as_predicted(det, pred):
                    return self._accept(k, det)
                # the one-strip fit ended far from a prediction that is good
                # to a pixel (it may not have converged): measure in full
                det = measure(self.ctx, pair, (0, 0), sigma, (det.head_px + det.tail_px) / 2.0,
                              det.head_px - det.tail_px, self.polarity, self.contrast, h,
                              fast=False, cache=self.cache)
                tried.append(det)
                if det.head_px is not None and self._plausible(det, pred):
                    return self._accept(k, det)
        ds, sigma = fg("reduced")
        pair, _ = fg("pair")
        center = None if pred is None else (pred[0] + pred[1]) / 2.0
        cands = find_candidates(ds, (0, 0), sigma, body, self.contrast, self.polarity, center,
                                reduced=True)
        if not cands and self.polarity is not None:
            cands = find_candidates(ds, (0, 0), sigma, body, None, None, center, reduced=True)
        for cand in cands:
            det = measure(self.ctx, pair, (0, 0), sigma, cand.center, cand.direction,
                          cand.polarity, None, None if pred is None else pred[0])
            tried.append(det)
            if det.head_px is not None:
                if self.polarity is None or cand.polarity == self.polarity or det.ok:
                    self.polarity = cand.polarity
                    return self._accept(k, det)
        for det in tried:
            if det.head_px is not None:
                return det
        return tried[0] if tried else Detection()

    def _plausible(self, det: Detection, pred) -> bool:
        h, t = pred
        tol = 0.25 * self.ctx.body.length_px
        return (np.hypot(*(det.head_px - h)) < tol and np.hypot(*(det.tail_px - t)) < tol
                and (det.ok or det.reason == "partly_visible"))

    def _as_predicted(self, det: Detection, pred) -> bool:
        h, t = pred
        return bool(np.hypot(*(det.head_px - h)) <= FAST_TRUST_PX
                    and np.hypot(*(det.tail_px - t)) <= FAST_TRUST_PX)

    def _accept(self, k: int, det: Detection) -> Detection:
        if det.ok or det.reason == "partly_visible":
            self.last = (self.last or [])[-1:] + [(k, det.head_px, det.tail_px)]
        if det.ok and np.isfinite(det.contrast):
            self.contrast = abs(det.contrast)
        return det


class _Foreground:
    """``frame - gain * background`` on a region, NaN where the body cannot be seen."""

    def __init__(self, background: np.ndarray, rows: tuple[float, float], f: int = 1):
        import cv2

        self.bg = background
        self.f = f
        self.grid = np.ravel_multi_index(sparse_grid(background.shape), background.shape)
        # the background's grid samples are the same for every frame
        self.bg_grid = background.reshape(-1).take(self.grid)
        self.bg_good_mask = self.bg_grid > 8.0
        self.bg_good = self.bg_grid[self.bg_good_mask]
        self.rows = rows
        h = background.shape[0]
        self.bg_nan = background.copy()
        lo = int(np.ceil(rows[0]))
        hi = int(np.floor(rows[1])) + 1
        if lo > 0:
            self.bg_nan[:min(lo, h)] = np.nan
        if hi < h:
            self.bg_nan[max(hi, 0):] = np.nan
        # block-averaged background for the candidate search; unusable blocks NaN
        hh, ww = h // f, background.shape[1] // f
        self.small_shape = (ww, hh)
        self.bg_small = cv2.resize(self.bg_nan[:hh * f, :ww * f], (ww, hh),
                                   interpolation=cv2.INTER_AREA)

    def bind(self, frame: np.ndarray):
        gain, sigma = gain_and_noise_samples(frame.reshape(-1).take(self.grid), self.bg_grid,
                                             self.bg_good_mask, self.bg_good)
        h, w = frame.shape

        def fg(roi):
            if roi == "pair":  # frame and background, resampled separately
                return FramePair(frame, self.bg_nan, gain), sigma
            if roi == "reduced":  # block-averaged foreground for the candidate search
                import cv2

                f = self.f
                fs = cv2.resize(frame[:self.small_shape[1] * f, :self.small_shape[0] * f],
                                self.small_shape, interpolation=cv2.INTER_AREA)
                return fs.astype(np.float32) - np.float32(gain) * self.bg_small, sigma
            if roi is None:
                u0, v0, u1, v1 = 0, 0, w, h
            else:
                u0 = int(max(0, np.floor(roi[0])))
                v0 = int(max(0, np.floor(roi[1])))
                u1 = int(min(w, np.ceil(roi[2]) + 1))
                v1 = int(min(h, np.ceil(roi[3]) + 1))
                if u1 - u0 < 4 or v1 - v0 < 4:
                    u0, v0, u1, v1 = 0, 0, w, h
            d = frame[v0:v1, u0:u1].astype(np.float32)
            d -= np.float32(gain) * self.bg[v0:v1, u0:u1]
            lo = int(np.ceil(self.rows[0])) - v0
            hi = int(np.floor(self.rows[1])) + 1 - v0
            if lo > 0:
                d[:min(lo, d.shape[0])] = np.nan
            if hi < d.shape[0]:
                d[max(hi, 0):] = np.nan
            return d, (u0, v0), sigma

        return fg


def track_video(video_path: str | Path, camera: Camera, vehicle: Vehicle,
                every: int | None = None, overlay: str | Path | None = None,
                quiet: bool = True, medium: str | None = None):
    """Track the body through ``video_path``; one row per sampled frame.

    Parameters
    ----------
    video_path : path
        The video (any format OpenCV's FFmpeg backend decodes).
    camera : pipeline.config.Camera
        Scale ``mm_per_px``, origin ``origin_px`` [px], ``fps`` [1/s], ``t0_s``
        [s], ``sample_every``, ``travel``, ``water_line_y_mm``.
    vehicle : pipeline.config.Vehicle
        Length, CG station (Eq. 21) and optional shape table.
    every : int, optional
        Sample every ``every``-th decoded frame (default ``camera.sample_every``).
    overlay : path, optional
        Write the detection overlay: a ``.mp4``/``.avi`` video of the sampled
        frames, or a folder of PNG images (one per sampled frame).
    quiet : bool
        No progress bar on stderr.
    medium : 'air' or 'water', optional
        Where the camera looks; default from the camera name
        (:func:`medium_of`).

    Returns
    -------
    pandas.DataFrame
        Columns ``COLUMNS`` then ``EXTRA_COLUMNS``; ``df.attrs`` holds
        ``frames_decoded``, ``frames_in_header``, ``fps_file``, ``every``,
        ``medium``, ``warnings``, ``timing_s`` and ``grey_route`` (``"luma"``
        where the grey frames came from the decoder's verified luma plane,
        ``"bgr"`` where they were converted from its colour image).
    """
    medium = medium or medium_of(camera)
    # on shore without OpenCV's worker threads; under water unchanged: some
    # of the OpenCV operations it uses give (slightly) different results with
    # another number of threads
    with _opencv_threads(OPENCV_THREADS):
        return _track_video(video_path, camera, vehicle, every, overlay, quiet, medium)


# OpenCV's own worker threads while tracking, on shore and under water. One:
# for the many small operations of the tracker (strip resampling, thresholds,
# the grey conversion of each frame) their hand-offs cost more than they save,
# and the decoder (FFmpeg's threads) and the tracker's decoding thread use the
# other core; and cv2.warpAffine (the strip resampling) does not give the same
# values with one thread as with several, which moved under-water rows by up
# to 1.2 px between machines with different core counts. Restored afterwards.
OPENCV_THREADS = 1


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


def _track_video(video_path, camera, vehicle, every, overlay, quiet, medium):
    from pipeline.progress import Progress

    video_path = Path(video_path)
    every = int(camera.sample_every if every is None else every)
    if every < 1:
        raise InputError(f"--every must be >= 1, got {every}")
    info = probe(video_path)
    notes = []
    msg = fps_disagreement(info, camera.fps)
    if msg:
        notes.append(msg)
        warnings.warn(msg, stacklevel=2)
    medium = medium or medium_of(camera)
    vehicle_shape(vehicle)  # a bad shape table fails before the video is decoded

    n_hdr = info.n_frames
    frame_bytes = max(info.width * info.height, 1)
    n_sampled_est = (n_hdr + every - 1) // every if n_hdr else 0
    single_pass = n_sampled_est * frame_bytes <= MEMORY_BUDGET_BYTES
    pool_stride = max(1, (n_hdr // BACKGROUND_POOL) if n_hdr else 10)

    kept: dict[int, np.ndarray] = {}
    pool: list[np.ndarray] = []
    bar_total = n_hdr * (1 if single_pass else 2) + (n_sampled_est or 0)
    with Progress(bar_total or None, f"track {camera.name}", enabled=not quiet) as bar:
        def want_first(k: int) -> bool:
            bar.update()
            return (single_pass and k % every == 0) or k % pool_stride == 0

        # the frames kept for the measurement go into one block (one allocation,
        # large pages) in the order they are measured; beyond the header's
        # count (or without one) each frame gets its own array
        block = (np.empty((n_sampled_est, info.height, info.width), np.uint8)
                 if single_pass and n_sampled_est and info.width and info.height else None)

        def out(k: int):
            if block is not None and k % every == 0 and k // every < len(block):
                return block[k // every]
            return None

        reader = FrameReader(video_path, want_first, out=out)
        t_start = time.perf_counter()
        for k, img in reader:
            if k % pool_stride == 0:
                pool.append(img)
            if single_pass and k % every == 0:
                kept[k] = img
        n_dec = reader.decoded
        if n_dec == 0:
            raise InputError(f"{video_path}: no frame decodes")
        if n_hdr and n_dec < n_hdr:
            m = (f"{video_path}: truncated or damaged: {n_dec} of {n_hdr} frames decode; "
                 f"tracking those")
            notes.append(m)
            warnings.warn(m, stacklevel=2)
        t_decoded = time.perf_counter()
        bg = median_background(pool, BACKGROUND_POOL)
        del pool
        t_bg = time.perf_counter()

        def frames():
            if single_pass:
                for k in sorted(kept):
                    yield k, kept.pop(k)  # frees each frame once measured
            else:
                r2 = FrameReader(video_path, lambda k: (bar.update() or True) and k % every == 0)
                yield from r2

        over = (_OverlaySink(overlay, camera, vehicle.cg_from_tail_m / vehicle.length_m)
                if overlay is not None else None)
        df = track_frames(frames(), bg, camera, vehicle, medium=medium, sink=over,
                          progress=bar, parallel=single_pass)
        t_end = time.perf_counter()
    # a body counts as found where something body-like was measured, even
    # poorly (rows flagged poor_fit are kept, with their reason)
    found = np.isfinite(df["head_x_mm"].to_numpy(float))
    if not found.any():
        raise InputError(f"{video_path}: no body found in any of the {len(df)} sampled frames")
    df.attrs.update(frames_decoded=int(n_dec), frames_in_header=int(n_hdr),
                    fps_file=float(info.fps), every=every, medium=medium,
                    warnings=notes, grey_route="luma" if reader.luma is not None else "bgr",
                    timing_s=dict(decode=t_decoded - t_start, background=t_bg - t_decoded,
                                  measure=t_end - t_bg))
    return df


# On shore a long sequence is measured in CHUNKS pieces, each by its own
# tracker that starts WARMUP frames before its piece (those rows are measured
# again and dropped), so that every piece starts with a running track. The
# pieces are fixed by the frame count alone, never by the machine: they run
# in parallel (forked worker processes) where the platform forks and has a
# second core, one after the other otherwise, with the same rows either way.
# Under water the tracker keeps state across the whole run (a lost body, the
# orientation settled by the motion) and runs in one piece.
CHUNK_MIN_FRAMES = 200
CHUNKS = 2
WARMUP = 4


def chunk_bounds(n: int, medium: str) -> list[tuple[int, int, int]]:
    """Pieces ``(warm, start, end)`` of a sequence of ``n`` frames (indices into it).

    Rows ``start:end`` of each piece are kept; rows ``warm:start`` only warm
    its tracker up. One piece under water and below ``CHUNK_MIN_FRAMES``.
    """
    if medium == "water" or n < CHUNK_MIN_FRAMES:
        return [(0, 0, n)]
    edges = [round(i * n / CHUNKS) for i in range(CHUNKS + 1)]
    return [(max(0, a - WARMUP), a, b) for a, b in zip(edges[:-1], edges[1:])]


def track_frames(frames, background: np.ndarray, camera: Camera, vehicle: Vehicle,
                 medium: str | None = None, sink=None, progress=None, parallel: bool = True):
    """Track an iterable of ``(frame_index, grey uint8 image)`` against ``background``.

    The core of :func:`track_video` without the file handling: the caller
    supplies the frames (in increasing index order) and the background model
    (:func:`pipeline.vision.background.median_background`). ``sink`` (with
    ``add(k, image, detection)``, ``close()``, ``abort()``) receives every
    frame's detection. On shore the frames are collected and measured in the
    pieces of :func:`chunk_bounds` (in parallel where possible; the rows do
    not depend on it); ``parallel=False`` measures them one by one in one
    piece, without holding them all (for sequences larger than memory).
    Returns the track table (see :mod:`pipeline.vision`).
    """
    medium = medium or medium_of(camera)
    body = BodyModel(vehicle_shape(vehicle), camera.mm_per_px)
    h, w = background.shape
    ctx = FrameContext(body, (h, w), usable_rows(camera, h, medium))
    with _opencv_threads(OPENCV_THREADS):
        if parallel and medium != "water":
            frames = list(frames)
            pieces = chunk_bounds(len(frames), medium)
        else:
            pieces = None
        try:
            if pieces is None or len(pieces) == 1:
                dets = _detect(frames, background, ctx, medium, sink, progress)
            else:
                dets = _detect_pieces(frames, pieces, background, ctx, medium, progress)
                if sink is not None:
                    for (k, img), (_, det) in zip(frames, dets):
                        sink.add(k, img, det)
            if sink is not None:
                sink.close()
        except BaseException:
            if sink is not None:
                sink.abort()
            raise
    return _table(dets, camera, vehicle, body)


def _detect(frames, background, ctx, medium, sink=None, progress=None):
    """Detections ``[(k, Detection)]`` of one piece, by one tracker, in order."""
    fore = _Foreground(background, ctx.usable_rows, reduction_factor(ctx.body))
    tracker = _Tracker(ctx)
    uw = UnderwaterTracker(ctx) if medium == "water" else None
    dets: list[tuple[int, Detection]] = []
    held: list = []
    for k, img in frames:
        if img.shape != background.shape:
            raise InputError(f"frame {k}: size {img.shape} differs from the first frames "
                             f"{background.shape}")
        det = uw.step(k, img) if uw is not None else tracker.step(k, img, fore.bind(img))
        dets.append((k, det))
        if sink is not None and uw is not None:
            held.append((k, img))   # drawn once the orientation is settled
        elif sink is not None:
            sink.add(k, img, det)
        if progress is not None:
            progress.update()
    if uw is not None:
        orient_by_motion(dets)
        if sink is not None:
            for (k, img), (_, det) in zip(held, dets):
                sink.add(k, img, det)
    return dets


class _Counted:
    """A progress bar stand-in for a worker: counts frames into a shared integer."""

    def __init__(self, value):
        self.value = value

    def update(self, k: int = 1) -> None:
        with self.value.get_lock():
            self.value.value += k


class _Skip:
    """Pass progress on to ``bar`` after the first ``n`` frames (a piece's warm-up)."""

    def __init__(self, bar, n: int):
        self.bar = bar
        self.n = n

    def update(self, k: int = 1) -> None:
        if self.n > 0:
            used = min(self.n, k)
            self.n -= used
            k -= used
        if k and self.bar is not None:
            self.bar.update(k)


def _fork_context():
    """The multiprocessing 'fork' context when it can help here, else None."""
    import multiprocessing as mp
    import os

    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    if cores < 2 or "fork" not in mp.get_all_start_methods():
        return None
    return mp.get_context("fork")


def _detect_pieces(frames, pieces, background, ctx, medium, progress):
    """Detections of every piece of :func:`chunk_bounds`, in frame order.

    The first piece is measured here; the others, where the platform forks,
    in worker processes at the same time (they see the frames without a
    copy), else here one after the other. The rows are the same either way.
    """
    def run(piece, prog):
        warm, start, end = piece
        dets = _detect(frames[warm:end], background, ctx, medium,
                       progress=_Skip(prog, start - warm))
        return dets[start - warm:]

    mpc = _fork_context()
    if mpc is None:
        out = []
        for piece in pieces:
            out.extend(run(piece, progress))
        return out
    workers = []
    try:
        for piece in pieces[1:]:
            count = mpc.Value("l", 0)
            recv, send = mpc.Pipe(duplex=False)

            def work(piece=piece, send=send, count=count):
                try:
                    res = ("ok", run(piece, _Counted(count)))
                except BaseException as exc:  # handed to the parent
                    res = ("error", exc if isinstance(exc, Exception) else RuntimeError(repr(exc)))
                try:
                    send.send(res)
                except Exception as exc:  # an unpicklable error
                    send.send(("error", RuntimeError(f"{type(exc).__name__}: {exc}")))
                send.close()

            proc = mpc.Process(target=work, name="track-piece", daemon=True)
            proc.start()
            send.close()
            workers.append((proc, recv, count))
        shown = [0] * len(workers)

        class _Both:  # the parent's bar also shows the workers' frames
            def update(self, k: int = 1) -> None:
                extra = 0
                for i, (_, _, c) in enumerate(workers):
                    v = c.value
                    extra += v - shown[i]
                    shown[i] = v
                if progress is not None:
                    progress.update(k + extra)

        out = run(pieces[0], _Both())
        for i, (proc, recv, count) in enumerate(workers):
            while not recv.poll(0.1):
                if not proc.is_alive() and not recv.poll(0):
                    raise RuntimeError(f"a tracking worker died (exit code {proc.exitcode})")
                _Both().update(0)
            kind, res = recv.recv()
            if kind == "error":
                raise res
            out.extend(res)
        _Both().update(0)
        return out
    finally:
        for proc, recv, _ in workers:
            recv.close()
            if proc.is_alive():
                proc.terminate()
            proc.join()


def px_to_mm(camera: Camera, uv: np.ndarray) -> np.ndarray:
    """World frame of ``docs/formats.md``: x = (u - u0) mpp, y = (v0 - v) mpp [mm]."""
    u0, v0 = camera.origin_px
    uv = np.asarray(uv, float)
    return np.stack([(uv[..., 0] - u0) * camera.mm_per_px,
                     (v0 - uv[..., 1]) * camera.mm_per_px], axis=-1)


def _table(dets, camera: Camera, vehicle: Vehicle, body: BodyModel):
    import pandas as pd

    n = len(dets)
    head = np.full((n, 2), np.nan)
    tail = np.full((n, 2), np.nan)
    for i, (_, det) in enumerate(dets):
        if det.head_px is not None:
            head[i] = det.head_px
            tail[i] = det.tail_px
    frames = np.array([k for k, _ in dets], dtype=int)
    head_mm = px_to_mm(camera, head)
    tail_mm = px_to_mm(camera, tail)
    # Eqs. 21-22 with the run's own CG station; slope unwrapped along the track
    cg_mm, slope = cg_and_slope(head_mm, tail_mm, vehicle.cg_from_tail_m / vehicle.length_m,
                                travel=camera.travel, unwrap=True)
    df = pd.DataFrame({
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
    return df


class _OverlaySink:
    """Collect overlay frames into a video or a folder of PNG files (atomically)."""

    def __init__(self, target, camera: Camera, cg_fraction: float | None = None):
        self.target = Path(target)
        self.camera = camera
        self.cg_fraction = cg_fraction
        self.is_video = self.target.suffix.lower() in (".mp4", ".avi", ".mkv", ".mov")
        self.writer = None
        self._tmp = None
        self._files: list[tuple[Path, Path]] = []
        self._ctx = None
        if not self.is_video:
            self.target.mkdir(parents=True, exist_ok=True)

    def add(self, k: int, gray: np.ndarray, det: Detection) -> None:
        import cv2

        from pipeline.vision.overlay import draw_detection

        img = draw_detection(gray, det.head_px, det.tail_px, ok=det.ok,
                             cg_fraction=self.cg_fraction,
                             label=f"frame {k} {det.reason}")
        if self.is_video:
            if self.writer is None:
                from pipeline.ioutil import atomic_path

                self._ctx = atomic_path(self.target)
                self._tmp = self._ctx.__enter__()
                fourcc = cv2.VideoWriter_fourcc(*("mp4v" if self.target.suffix.lower() != ".avi"
                                                  else "MJPG"))
                self.writer = cv2.VideoWriter(str(self._tmp), fourcc, 25.0,
                                              (img.shape[1], img.shape[0]))
                if not self.writer.isOpened():
                    raise InputError(f"{self.target}: cannot write the overlay video")
            self.writer.write(img)
        else:
            from pipeline.ioutil import atomic_path

            path = self.target / f"frame_{k:06d}.png"
            with atomic_path(path) as tmp:
                if not cv2.imwrite(str(tmp), img):
                    raise InputError(f"{path}: cannot write the overlay image")

    def close(self) -> None:
        if self.writer is not None:
            self.writer.release()
            self._ctx.__exit__(None, None, None)
            self.writer = None

    def abort(self) -> None:
        if self.writer is not None:
            self.writer.release()
            self.writer = None
            try:
                self._ctx.__exit__(RuntimeError, RuntimeError("aborted"), None)
            except RuntimeError:
                pass
