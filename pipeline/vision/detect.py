"""Find the body in one frame and measure its two ends with sub-pixel accuracy.

Pipeline for one frame (all in image pixels, ``u`` column, ``v`` row):

1. **Foreground.** ``d = frame - gain * background`` (gain and noise from
   :func:`pipeline.vision.background.gain_and_noise`). Where the camera sees no
   body (above the free surface under water, where the inverted reflection
   lives; below the water line on shore, where the body is submerged), ``d``
   is undefined (NaN).
2. **Candidates** (:mod:`pipeline.vision.candidates`; only when no prediction is available or the prediction
   failed): ``|d|`` is reduced by block averaging, thresholded at a multiple
   of the noise and a fraction of the body's contrast, and split into
   connected regions of either polarity. Each region is scored against the
   known silhouette (its second moments along and across its principal axis,
   computed from image moments rather than ``minAreaRect``/``fitEllipse``,
   whose angle conventions changed between OpenCV versions) and against the
   predicted position. Bubbles, splash and the launcher are rejected because
   their size, width or elongation does not match.
3. **Strip** (:mod:`pipeline.vision.strip`). Frame and background are resampled (bilinear) on a grid
   aligned with the axis estimate: column ``s`` along the axis, row ``t``
   across it. Intensity centroids, then the midpoints of the two silhouette
   edges (independent of the body's shading) correct the axis.
4. **Ends.** The coverage-weighted width ``w(s)`` (foreground divided by the
   level of a fully covered pixel: the body's cross-shading measured on its
   cylinder as a function of ``t / r(s)``, plus a smoothed offset drifting
   along the body) is fitted by the known width profile ``2 R(x)`` of the
   vehicle, blurred by a small point-spread function, with three parameters:
   the tail station, a scale (the length in pixels) and an amplitude. Both
   orientations are fitted; the nose (ogive, pointed) and the stern (flat
   face of half the body radius) give very different profiles, and the
   better fit wins unless both fit alike, when continuity with the previous
   frame decides. With one end out of view the scale is fixed to the known
   length (only the visible end is measured; the other follows from the
   length); with no end in view nothing is measured.
   Where the flat stern face is in view, its steepest change along the axis
   (:func:`face_station`, independent of the shading and of the contrast
   against the local background) then places the tail.
5. **Tracking path.** Between consecutive frames the ends predicted from the
   last two measurements seed a single strip and a single fit
   (:func:`measure_fast`); the result is accepted only when both ends lie
   within a quarter length of the prediction, so a head/tail swap cannot
   pass, and otherwise the full search runs.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from pipeline.vision.body import (BodyModel, Detection, FrameContext, expected_radius,
                                  move_axis, visible_fraction)
from pipeline.vision.fitting import GAUSS_NEWTON, ProfileFit, fit_profile, line_fit
from pipeline.vision.strip import (FACE, body_contrast, edge_midpoints, face_station,
                                   sample_strip, width_profile)


@dataclass(frozen=True)
class StripSize:
    """Half-sizes of the strips [px]: ``a * L + b * r_max + c`` along, ``b r + c`` across."""

    along_radii: float = 2.0      # full path: s in +-(L + along_radii r + along_px)
    along_px: float = 8.0
    band_radii: float = 1.25      # rows of the width profile: |t| <= band_radii r + band_px
    band_px: float = 3.0
    across_radii: float = 1.6     # rows of the strip: |t| <= across_radii r + across_px
    across_px: float = 8.0
    fast_along_radii: float = 0.6  # tracking path: s in +-(L / 2 + fast_along_radii r + along_px)
    fast_across_px: float = 1.0    # tracking path rows: the band and this


@dataclass(frozen=True)
class MeasureTuning:
    """The full measurement (:func:`measure`) and the tracking path (:func:`measure_fast`)."""

    min_contrast_sigmas: float = 5.0   # a body contrast below this many noise sigma: none
    width_percentile: float = 98.0     # the strip's widest columns ...
    min_width_radii: float = 0.2       # ... must be wider than this many radii
    axis_width_share: float = 0.5      # centroid columns: wider than this share of them
    min_axis_columns: int = 5          # fewer columns for the axis line: nothing found
    min_edge_radius_px: float = 3.0    # edge midpoints only where the body is this wide
    axis_passes: int = 2               # intensity-centroid passes
    edge_passes: int = 2               # edge-midpoint passes ...
    settled: tuple[float, float] = (0.02, 1e-4)  # ... until the correction (a [px], b) is below
    continuity_margin: float = 1.5     # orientations closer than this cost ratio: continuity
    fast_iterations: int = 2           # Gauss-Newton iterations of the tracking path
    mid_step: int = 4                  # tracking path: column spacing of the body's middle ...
    mid_span: tuple[float, float] = (0.22, 0.3)  # ... which starts and ends this far [L] in
    three_strips_min: int = 60         # ... for a middle longer than this many steps
    edge_column_step: int = 2          # tracking path: every 2nd column for the centre line


@dataclass(frozen=True)
class FlagTuning:
    """When a measurement counts as the whole body (``ok``), and why not."""

    short: float = 0.02           # shorter than this with both ends in view: an end cut off?
    end_behind_px: float = 3.0    # an end is seen with this much body behind it usable ...
    end_beyond_px: float = 1.0    # ... and this much beyond it
    in_view: float = 0.999        # visible fraction of a body wholly in view
    amplitude: tuple[float, float] = (0.6, 1.6)  # sane amplitudes of the profile fit
    length_tol: float = 0.05      # relative length mismatch for ok
    orientation_margin: float = 1.05  # cost ratio of a clear orientation


STRIP = StripSize()
MEASURE = MeasureTuning()
FLAGS = FlagTuning()
# relative length below which a body with both ends in view is checked for an
# end cut off by the edge of the view (LENGTH_TOL of the under-water method)
SHORT_TOL = FLAGS.short


def _strip_sizes(body: BodyModel) -> tuple[float, float, float]:
    """(s_half, band, t_half) [px] of the full measurement."""
    L, r = body.length_px, body.r_max_px
    return (L + STRIP.along_radii * r + STRIP.along_px, STRIP.band_radii * r + STRIP.band_px,
            STRIP.across_radii * r + STRIP.across_px)


def _fast_strip(ctx: FrameContext, src, c, e, polarity, s_half, t_half):
    """The tracking path's strip: both ends at 1 px, the long middle (which
    only sets scale and amplitude) every ``mid_step`` px: a third of the
    pixels of a full strip. Returns ``(S, s, t, col_w)``."""
    L = ctx.body.length_px
    step = MEASURE.mid_step
    m0, m1 = -0.5 * L + MEASURE.mid_span[0] * L, 0.5 * L - MEASURE.mid_span[1] * L
    if m1 - m0 > MEASURE.three_strips_min * step:  # long bodies only: three strips cost more
        parts = [sample_strip(src, (0, 0), c, e, (-s_half, m0), t_half, polarity=polarity),
                 sample_strip(src, (0, 0), c, e, (m0 + step, m1 - 1), t_half, step=step,
                              polarity=polarity),
                 sample_strip(src, (0, 0), c, e, (m1, s_half), t_half, polarity=polarity)]
        S = np.concatenate([p[0] for p in parts], axis=1)
        s = np.concatenate([p[1] for p in parts])
        col_w = np.concatenate([np.ones(parts[0][1].size), np.full(parts[1][1].size, step),
                                np.ones(parts[2][1].size)])
        return S, s, parts[0][2], col_w
    S, s, t = sample_strip(src, (0, 0), c, e, (-s_half, s_half), t_half, polarity=polarity)
    return S, s, t, None


def measure_fast(ctx: FrameContext, src, sigma: float, center: np.ndarray,
                 direction: np.ndarray, polarity: int, contrast: float | None,
                 cache: dict | None = None) -> Detection:
    """One strip, one fit: the tracking path when the axis is predicted to a pixel.

    ``center`` is the mid-point of the predicted head and tail, ``direction``
    tail -> head (a prediction from the previous frames, good to a pixel or
    two); ``src`` a :class:`pipeline.vision.strip.FramePair` or a foreground
    image (NaN where unusable). The strip is sampled once around the
    predicted axis; the width profile is fitted (head toward +s, as
    predicted) from the prediction; the edge midpoints give the centre line
    ``t = a + b s`` of the strip, and the two ends are put on it (the
    along-axis stations are unaffected to first order by the small
    rotation). ``cache`` carries the shading level between frames. A body
    partly out of view comes back with ``reason = "partly_visible_fast"``
    (the caller measures it in full).
    """
    body = ctx.body
    L = body.length_px
    C = contrast
    if C is None or not np.isfinite(C):
        return Detection(reason="no_contrast")
    e = np.asarray(direction, float) / np.hypot(*direction)
    c = np.asarray(center, float)
    band = STRIP.band_radii * body.r_max_px + STRIP.band_px
    s_half = 0.5 * L + STRIP.fast_along_radii * body.r_max_px + STRIP.along_px
    S, s, t, col_w = _fast_strip(ctx, src, c, e, polarity, s_half, band + STRIP.fast_across_px)
    # the predicted silhouette on the strip: the same stations every frame
    key = ("r_pred", float(s[0]), s.size, None if col_w is None else float(s[-1]))
    r_pred = cache.get(key) if cache is not None else None
    if r_pred is None:
        r_pred = expected_radius(body, s, -0.5 * L, 1.0, False)
        if cache is not None:
            cache[key] = r_pred
    w, _, valid = width_profile(S, t, C, band, sigma, r_exp=r_pred, centroid=False, s=s,
                                cache=cache)
    fit = fit_profile(body, s, w, valid, False, False, init=(-0.5 * L, 1.0, 1.0),
                      max_iter=MEASURE.fast_iterations, col_w=col_w)
    if fit is None:
        return Detection(reason="not_found")
    r_exp = expected_radius(body, s, fit.s_tail, fit.scale, False)
    k2 = slice(None, None, MEASURE.edge_column_step)   # plenty for a straight centre line
    mid, strength = edge_midpoints(S[:, k2], t, r_exp[k2])
    sel = valid[k2] & (r_exp[k2] > MEASURE.min_edge_radius_px) & (strength > 0)
    if sel.sum() < MEASURE.min_axis_columns:
        return Detection(reason="not_found")
    sw = strength if col_w is None else strength * col_w[k2]
    a, b = line_fit(s[k2][sel], mid[sel], sw[sel])
    n = np.array([-e[1], e[0]])
    s_h = fit.s_tail + fit.scale * L
    fit = _face_refined(fit, src, *move_axis(c, e, a, b), body, s_h, False)
    s_t = fit.s_tail
    tail = c + s_t * e + (a + b * s_t) * n
    head = c + s_h * e + (a + b * s_h) * n
    return _finish(ctx, fit, tail, head, s, valid, s_t, s_h, polarity, C, np.inf, True)


def _centroid_axis(ctx, src, sigma, c, e, polarity, C):
    """Pass 1: intensity centroids put the axis within a fraction of a pixel.

    Returns ``(c, e, C)`` or a :class:`Detection` saying why nothing was found.
    """
    body = ctx.body
    s_half, band, t_half = _strip_sizes(body)
    for it in range(MEASURE.axis_passes):
        S, s, t = sample_strip(src, (0, 0), c, e, (-s_half, s_half), t_half, polarity=polarity)
        if C is None or not np.isfinite(C) or it == 0:
            Cn = body_contrast(S, t, body.r_max_px)
            if np.isfinite(Cn) and Cn > MEASURE.min_contrast_sigmas * sigma:
                C = Cn
            elif C is None or not np.isfinite(C):
                return Detection(reason="no_contrast")
        w, tc, valid = width_profile(S, t, C, t_half if it == 0 else band, sigma)
        wmax = np.percentile(np.where(valid, w, 0.0), MEASURE.width_percentile)
        if not wmax > MEASURE.min_width_radii * body.r_max_px:
            return Detection(reason="not_found")
        sel = valid & (w > MEASURE.axis_width_share * wmax)
        if sel.sum() < MEASURE.min_axis_columns:
            return Detection(reason="not_found")
        a, b = line_fit(s[sel], tc[sel], w[sel])
        c, e = move_axis(c, e, a, b)
    return c, e, C


def _edge_axis(ctx, src, sigma, c, e, polarity, C):
    """Pass 2: the edge midpoints refine the axis; both orientations are fitted.

    The shading of a round body biases intensity centroids toward its darker
    (or brighter) side; the midpoints of its two edges do not depend on the
    shading. Edges are searched near the fitted silhouette. Returns ``(c, e,
    inits, reverse)`` (the fits' starts for both orientations, and the better
    one) or a :class:`Detection` saying why nothing was found.
    """
    body = ctx.body
    L = body.length_px
    s_half, band, t_half = _strip_sizes(body)
    for _ in range(MEASURE.edge_passes):
        S, s, t = sample_strip(src, (0, 0), c, e, (-s_half, s_half), t_half, polarity=polarity)
        w, _, valid = width_profile(S, t, C, band, sigma, centroid=False)
        fwd = fit_profile(body, s, w, valid, reverse=False, fix_scale=False)
        rev = fit_profile(body, s, w, valid, reverse=True, fix_scale=False)
        fits = [fr for fr in ((fwd, False), (rev, True)) if fr[0] is not None]
        if not fits:
            return Detection(reason="not_found")
        f0, rv0 = min(fits, key=lambda o: o[0].cost)
        inits = {rv0: (f0.s_tail, f0.scale, f0.amp),
                 not rv0: (f0.s_tail + (-1 if rv0 else 1) * f0.scale * L, f0.scale, f0.amp)}
        r_exp = expected_radius(body, s, f0.s_tail, f0.scale, rv0)
        mid, strength = edge_midpoints(S, t, r_exp)
        sel = valid & (r_exp > MEASURE.min_edge_radius_px) & (strength > 0)
        if sel.sum() < MEASURE.min_axis_columns:
            break
        a, b = line_fit(s[sel], mid[sel], strength[sel])
        c, e = move_axis(c, e, a, b)
        if abs(a) < MEASURE.settled[0] and abs(b) < MEASURE.settled[1]:
            break
    return c, e, inits, rv0


def measure(ctx: FrameContext, src, sigma: float, center: np.ndarray, direction: np.ndarray,
            polarity: int, contrast: float | None,
            head_prior: np.ndarray | None) -> Detection:
    """Measure the body around an axis estimate (steps 3-4 of the module doc).

    ``src`` is a :class:`pipeline.vision.strip.FramePair` or the foreground
    ``d`` (float32, NaN where unusable); ``center``, ``direction`` the axis
    estimate (a candidate's, or a prediction's); ``contrast`` the body
    contrast if known; ``head_prior`` the predicted head position (or None),
    used when the profile does not tell nose from stern.
    """
    body = ctx.body
    L = body.length_px
    e = np.asarray(direction, float) / np.hypot(*direction)
    c = np.asarray(center, float)
    got = _centroid_axis(ctx, src, sigma, c, e, polarity, contrast)
    if isinstance(got, Detection):
        return got
    c, e, C = got
    got = _edge_axis(ctx, src, sigma, c, e, polarity, C)
    if isinstance(got, Detection):
        return got
    c, e, inits, rv0 = got
    s_half, band, t_half = _strip_sizes(body)
    S, s, t = sample_strip(src, (0, 0), c, e, (-s_half, s_half), t_half, polarity=polarity)
    st0, sc0, _ = inits[rv0]
    r_exp = expected_radius(body, s, st0, sc0, rv0)
    w, _, valid = width_profile(S, t, C, band, sigma, r_exp=r_exp, s=s, centroid=False)
    # the axis moved by a fraction of a pixel: the fits restart from the last ones
    opts = []
    for rv in (False, True):
        f = fit_profile(body, s, w, valid, reverse=rv, fix_scale=False, init=inits[rv],
                        max_iter=GAUSS_NEWTON.max_iter)
        if f is not None:
            opts.append((f, rv))
    if not opts:
        return Detection(reason="not_found")

    def ends(fit: ProfileFit, reverse: bool):
        sh = fit.s_tail - fit.scale * L if reverse else fit.s_tail + fit.scale * L
        return c + fit.s_tail * e, c + sh * e

    # orientation: profile first, continuity in time when the profile is unsure
    opts.sort(key=lambda o: o[0].cost)
    margin = (max(opts[1][0].cost, 1e-9) / max(opts[0][0].cost, 1e-9)) if len(opts) == 2 else np.inf
    best, rv = opts[0]
    by_continuity = False
    if head_prior is not None and len(opts) == 2 and margin < MEASURE.continuity_margin:
        by_continuity = True
        d_best = np.hypot(*(ends(best, rv)[1] - head_prior))
        d_other = np.hypot(*(ends(*opts[1])[1] - head_prior))
        if d_other < d_best:
            best, rv = opts[1]
            margin = 1.0 / margin
    s_h = best.s_tail - best.scale * L if rv else best.s_tail + best.scale * L
    best = _face_refined(best, src, c, e, body, s_h, rv)
    tail, head = ends(best, rv)
    return _finish(ctx, best, tail, head, s, valid, best.s_tail, s_h, polarity, C, margin,
                   by_continuity,
                   refit=lambda: fit_profile(body, s, w, valid, reverse=rv, fix_scale=True),
                   ends=lambda f: ends(f, rv))


def _face_refined(fit: ProfileFit, src, c: np.ndarray, e: np.ndarray, body: BodyModel,
                  s_h: float, reverse: bool) -> ProfileFit:
    """The fit with its tail station moved onto the stern face where the face is in view.

    The width-profile fit places the tail from the whole narrowing profile
    (face and stern cone) through a coverage that rests on the modelled
    shading; :func:`face_station` places the face itself. The head station
    ``s_h`` stays, so the scale (length) follows.
    """
    sf = face_station(src, c, e, fit.s_tail, body.r_tail_px * fit.scale)
    if sf is None or not abs(sf - fit.s_tail) < FACE.max_shift_px:
        return fit
    return dataclasses.replace(fit, s_tail=sf, scale=abs(s_h - sf) / body.length_px)


def _ends_seen(ctx, s, valid, s_t, s_h, tail, head, scale) -> tuple[bool, bool]:
    """Whether the tail and the head are in view (the end and the body behind it usable)."""
    L = ctx.body.length_px

    def col_valid(s0: float, inward: float) -> bool:
        x = inward * (s - s0)
        near = (x >= -FLAGS.end_beyond_px) & (x <= FLAGS.end_behind_px)
        return bool(near.any() and valid[near].all()) and s[0] <= s0 <= s[-1]

    inward = 1.0 if s_h > s_t else -1.0
    tail_seen = col_valid(s_t, inward)
    head_seen = col_valid(s_h, -inward)
    if scale < 1.0 - FLAGS.short and tail_seen and head_seen:
        # short, with both ends in view: where the body at its known length
        # would reach out of view (the nose under the water line, a tail
        # beyond the border), that end is the edge of the view, not the body's
        u = (head - tail) / max(float(np.hypot(*(head - tail))), 1e-9)
        if visible_fraction(ctx, tail, tail + L * u) < FLAGS.in_view:
            head_seen = False
        elif visible_fraction(ctx, head - L * u, head) < FLAGS.in_view:
            tail_seen = False
    return tail_seen, head_seen


def _finish(ctx: FrameContext, best: ProfileFit, tail, head, s, valid, s_t, s_h, polarity, C,
            margin, by_continuity, refit=None, ends=None) -> Detection:
    """Visibility, flags and the partly-visible refit shared by both paths."""
    body = ctx.body
    tail_seen, head_seen = _ends_seen(ctx, s, valid, s_t, s_h, tail, head, best.scale)
    vis = visible_fraction(ctx, tail, head)
    det = Detection(contrast=float(polarity * C), orientation_margin=float(margin))
    if vis < FLAGS.in_view or not (tail_seen and head_seen):
        if not (tail_seen or head_seen):
            det.visible = vis
            det.reason = "no_end_visible"
            return det
        if refit is None:
            det.reason = "partly_visible_fast"   # the caller retries the full path
            return det
        fixed = refit()
        if fixed is None:
            det.reason = "not_found"
            return det
        best = fixed
        tail, head = ends(best)
        vis = visible_fraction(ctx, tail, head)
        det.reason = "partly_visible"
        det.cg_from = "nose_and_length" if head_seen else "tail_and_length"
    else:
        det.cg_from = "ends"
    det.tail_px = tail
    det.head_px = head
    det.length_px = float(best.scale * body.length_px)
    det.visible = vis
    det.fit_rms = float(best.rms / (2.0 * body.r_max_px))
    _flag(ctx, det, best, margin, by_continuity)
    return det


def _flag(ctx: FrameContext, det: Detection, best: ProfileFit, margin: float,
          by_continuity: bool) -> None:
    """``ok`` and ``reason`` of a measured body."""
    amp_lo, amp_hi = FLAGS.amplitude
    if det.reason == "partly_visible":
        det.ok = False
        if det.fit_rms > ctx.min_fit_quality:
            det.reason = "poor_fit"   # measured, but the profile does not fit: unreliable
    elif det.fit_rms > ctx.min_fit_quality or not amp_lo < best.amp < amp_hi:
        det.reason = "poor_fit"
    elif abs(best.scale - 1.0) > FLAGS.length_tol:
        det.reason = "length_mismatch"
    elif margin < FLAGS.orientation_margin and not by_continuity:
        det.reason = "orientation_unsure"
    else:
        det.ok = True
        det.reason = ""

