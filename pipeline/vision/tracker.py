"""The on-shore tracker: a running track through the frames of one camera.

Between consecutive frames the ends predicted from the last two measurements
seed the one-strip measurement (:func:`pipeline.vision.detect.measure_fast`);
otherwise, or where it fails, the candidates of the frame are measured in
full. :func:`detect_frames` runs one tracker (or the under-water one,
:mod:`pipeline.vision.underwater`) through a sequence of frames.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pipeline.errors import InputError
from pipeline.vision.background import DARK_BACKGROUND, gain_and_noise_samples, sparse_grid
from pipeline.vision.body import Detection, FrameContext
from pipeline.vision.candidates import find_candidates, reduction_factor
from pipeline.vision.detect import measure, measure_fast
from pipeline.vision.strip import FramePair


@dataclass(frozen=True)
class TrackerTuning:
    """When the one-strip measurement of the tracking path is trusted."""

    # px: an end of a one-strip measurement further than this from the
    # prediction sends the frame to the full measurement. Flight in air is
    # predicted from the last two frames to under a pixel (the one-strip ends
    # were within 0.8 px of it on 99 % of the frames of the synthetic runs,
    # every 2nd frame, and of the benchmark video); a fit that ends further
    # away has found a real change or has not converged in its two iterations.
    trust_px: float = 2.0
    plausible: float = 0.25     # both ends within this share of the length of the prediction
    max_gap: int = 2            # the one-strip path: at most one frame skipped
    max_extrapolation: float = 6.0  # gaps [measurement spacings] the velocity is carried over
    # the body is rigid: its length in one camera is the same in every frame.
    # A whole-body row whose length departs from the median of the track's
    # whole-body rows by more than this [px] has an end off along the axis by
    # about as much (the nose cut by the water line and blurred into it, an
    # end slid into a splash) and is not ok. The median, not the vehicle's
    # length, so that a scale off by a per cent or two does not count.
    length_spread_px: float = 3.0
    length_min_rows: int = 5    # fewer whole-body rows: no median to compare with


TRACKER = TrackerTuning()


@dataclass
class OnshoreTracker:
    """Running track of one camera: last ends, polarity, contrast, shading level."""

    ctx: FrameContext
    polarity: int | None = None
    contrast: float | None = None
    last: list | None = None  # [(frame, head_px, tail_px)] of the last good measurements
    cache: dict = field(default_factory=dict)  # shading level reused between frames

    def predict(self, k: int):
        """Predicted (head, tail) [px] of frame ``k``: constant velocity of both ends."""
        if not self.last:
            return None
        if len(self.last) == 1:
            _, h, t = self.last[-1]
            return h, t
        (k1, h1, t1), (k2, h2, t2) = self.last[-2], self.last[-1]
        if float((h1 - t1) @ (h2 - t2)) < 0:   # turned round: the same end follows itself
            h1, t1 = t1, h1
        a = (k - k2) / (k2 - k1)
        if a > TRACKER.max_extrapolation:  # too far to extrapolate
            return h2, t2
        return h2 + a * (h2 - h1), t2 + a * (t2 - t1)

    def step(self, k: int, frame: np.ndarray, fg: "BoundForeground") -> Detection:
        """Measure frame ``k``; ``fg`` is its foreground (:meth:`Foreground.bind`)."""
        pred = self.predict(k)
        tried = []
        # the fast path needs a prediction to a pixel or two: a velocity
        # (two measurements) and no more than one frame skipped
        near = (self.last is not None and len(self.last) >= 2
                and k - self.last[-1][0] <= TRACKER.max_gap)
        if near and k - self.cache.get("frame", k) > TRACKER.max_gap:
            # the shading level was measured before a gap (frames not tracked
            # by the fast path): the body has moved on, measure it again
            self.cache.pop("level", None)
        if pred is not None and self.polarity is not None and self.contrast is not None:
            det = self._predicted(k, fg, pred, near, tried)
            if det is not None:
                return det
        return self._search(k, fg, pred, tried)

    def _predicted(self, k, fg, pred, near, tried) -> Detection | None:
        """The measurement seeded by the prediction, or None where it fails."""
        h, t = pred
        pair = fg.pair()
        if near:
            # next frame: one strip around the prediction
            self.cache["frame"] = k
            det = measure_fast(self.ctx, pair, fg.sigma, (h + t) / 2.0, h - t, self.polarity,
                               self.contrast, cache=self.cache)
        else:
            # a longer gap: the full measurement, seeded with the predicted axis
            det = measure(self.ctx, pair, fg.sigma, (h + t) / 2.0, h - t, self.polarity,
                          self.contrast, h)
        tried.append(det)
        if det.head_px is None or not self._plausible(det, pred):
            return None
        if not near or self._as_predicted(det, pred):
            return self._accept(k, det)
        # the one-strip fit ended far from a prediction that is good to a
        # pixel (it may not have converged): measure in full
        det = measure(self.ctx, pair, fg.sigma, (det.head_px + det.tail_px) / 2.0,
                      det.head_px - det.tail_px, self.polarity, self.contrast, h)
        tried.append(det)
        if det.head_px is not None and self._plausible(det, pred):
            return self._accept(k, det)
        return None

    def _search(self, k, fg, pred, tried) -> Detection:
        """The candidates of the whole frame, measured in full."""
        body = self.ctx.body
        ds = fg.reduced()
        pair = fg.pair()
        center = None if pred is None else (pred[0] + pred[1]) / 2.0
        cands = find_candidates(ds, (0, 0), fg.sigma, body, self.contrast, self.polarity, center,
                                reduced=True)
        if not cands and self.polarity is not None:
            cands = find_candidates(ds, (0, 0), fg.sigma, body, None, None, center, reduced=True)
        for cand in cands:
            det = measure(self.ctx, pair, fg.sigma, cand.center, cand.direction, cand.polarity,
                          None, None if pred is None else pred[0])
            tried.append(det)
            if det.head_px is not None:
                if self.polarity is None or cand.polarity == self.polarity or det.ok:
                    self.polarity = cand.polarity
                    return self._accept(k, det)
        for det in tried:
            if det.head_px is not None:
                return det
        # the tracking path's "partly_visible_fast" only asks for the full
        # measurement; it is no reason to report
        said = [det for det in tried if det.reason != "partly_visible_fast"]
        return said[0] if said else Detection()

    def _plausible(self, det: Detection, pred) -> bool:
        h, t = pred
        tol = TRACKER.plausible * self.ctx.body.length_px
        return (np.hypot(*(det.head_px - h)) < tol and np.hypot(*(det.tail_px - t)) < tol
                and (det.ok or det.reason == "partly_visible"))

    def _as_predicted(self, det: Detection, pred) -> bool:
        h, t = pred
        return bool(np.hypot(*(det.head_px - h)) <= TRACKER.trust_px
                    and np.hypot(*(det.tail_px - t)) <= TRACKER.trust_px)

    def _accept(self, k: int, det: Detection) -> Detection:
        if det.ok or det.reason == "partly_visible":
            self.last = (self.last or [])[-1:] + [(k, det.head_px, det.tail_px)]
        if det.ok and np.isfinite(det.contrast):
            self.contrast = abs(det.contrast)
        return det


class BoundForeground:
    """One frame's foreground: ``frame - gain * background`` as the measurement reads it."""

    def __init__(self, fore: "Foreground", frame: np.ndarray, gain: float, sigma: float):
        self.fore = fore
        self.frame = frame
        self.gain = gain
        self.sigma = sigma   # noise of the frame [grey levels]

    def pair(self) -> FramePair:
        """Frame and background, resampled separately by the strips."""
        return FramePair(self.frame, self.fore.bg_nan, self.gain)

    def reduced(self) -> np.ndarray:
        """Block-averaged foreground for the candidate search; unusable blocks NaN."""
        import cv2

        f = self.fore.f
        sw, sh = self.fore.small_shape
        fs = cv2.resize(self.frame[:sh * f, :sw * f], self.fore.small_shape,
                        interpolation=cv2.INTER_AREA)
        return fs.astype(np.float32) - np.float32(self.gain) * self.fore.bg_small


class Foreground:
    """The background of one camera, prepared for :meth:`bind` to each frame.

    NaN outside the usable ``rows`` (where the body cannot be seen); ``f`` is
    the block size of the candidate search.
    """

    def __init__(self, background: np.ndarray, rows: tuple[float, float], f: int = 1):
        import cv2

        self.f = f
        self.grid = np.ravel_multi_index(sparse_grid(background.shape), background.shape)
        # the background's grid samples are the same for every frame
        self.bg_grid = background.reshape(-1).take(self.grid)
        self.bg_good_mask = self.bg_grid > DARK_BACKGROUND
        self.bg_good = self.bg_grid[self.bg_good_mask]
        h = background.shape[0]
        self.bg_nan = background.copy()
        lo = int(np.ceil(rows[0]))
        hi = int(np.floor(rows[1])) + 1
        if lo > 0:
            self.bg_nan[:min(lo, h)] = np.nan
        if hi < h:
            self.bg_nan[max(hi, 0):] = np.nan
        hh, ww = h // f, background.shape[1] // f
        self.small_shape = (ww, hh)
        self.bg_small = cv2.resize(self.bg_nan[:hh * f, :ww * f], (ww, hh),
                                   interpolation=cv2.INTER_AREA)

    def bind(self, frame: np.ndarray) -> BoundForeground:
        """The foreground of ``frame``, with its gain and noise (sparse grid)."""
        gain, sigma = gain_and_noise_samples(frame.reshape(-1).take(self.grid), self.bg_grid,
                                             self.bg_good_mask, self.bg_good)
        return BoundForeground(self, frame, gain, sigma)


def flag_track(dets: list[tuple[int, Detection]]) -> int:
    """The checks of a finished on-shore track on its whole-body (ok) rows.

    A length off the track's median length: ``length_mismatch`` (checked on
    the finished track, so that the tracking itself does not change).
    ``dets`` (the detections of the whole track) are changed in place.
    Returns how many rows were flagged.
    """
    n = 0
    ok = [det for _, det in dets if det.ok]
    if len(ok) < TRACKER.length_min_rows:
        return n
    med = float(np.median([det.length_px for det in ok]))
    for det in ok:
        if abs(det.length_px - med) > TRACKER.length_spread_px:
            det.ok = False
            det.reason = "length_mismatch"
            n += 1
    return n


def detect_frames(frames, background, ctx, medium, sink=None, progress=None, finish=True):
    """Detections ``[(k, Detection)]`` of a sequence, by one tracker, in order.

    ``sink`` (``add(k, image, detection)``) receives every frame's detection
    (under water once the orientation of the run is settled). Under water
    the track-level rules (:func:`pipeline.vision.underwater.finish_track`:
    orientation by the motion, the tail check) are applied unless
    ``finish`` is false (a piece of a longer track; its caller applies them
    to the whole).
    """
    fore = Foreground(background, ctx.usable_rows, reduction_factor(ctx.body))
    tracker = OnshoreTracker(ctx)
    uw = None
    if medium == "water":  # the under-water method: loaded for the cameras that need it
        from pipeline.vision.underwater import UnderwaterTracker, finish_track

        uw = UnderwaterTracker(ctx)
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
        if finish:
            finish_track(dets, ctx.body.length_px)
        if sink is not None:
            for (k, img), (_, det) in zip(held, dets):
                sink.add(k, img, det)
    return dets
