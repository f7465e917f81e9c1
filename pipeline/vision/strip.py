"""Strips along the axis estimate and what is read from them.

A strip resamples frame and background (bilinear) on a grid aligned with
the axis estimate: column ``s`` along the axis, row ``t`` across it. From it
come the coverage-weighted width profile (:func:`width_profile`, with the
body's own cross-shading, :func:`shading_level`), the body contrast, the
sub-pixel silhouette edges (:func:`edges_sub`) and the stern face
(:func:`face_station`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.vision.fitting import median1d, median_axis0, running_median


@dataclass(frozen=True)
class FaceTuning:
    """The stern face: steepest change along the axis (:func:`face_station`)."""

    min_radius_px: float = 3.0    # a smaller face is not searched
    reach_px: float = 6.0         # searched within this of the fitted tail station
    pad_px: float = 2.0           # strip beyond the reach
    rows: float = 0.7             # rows |t| < rows * r_face (the face covers them)
    peak: float = 1.8             # peak of |dS/ds| over the median of its neighbourhood
    max_shift_px: float = 4.0     # largest correction of the fitted tail station


@dataclass(frozen=True)
class ProfileTuning:
    """Coverage and width profile (:func:`width_profile`)."""

    column_margin_px: float = 2.0  # a column counts where r_exp + this is usable
    bright_clutter: float = 2.5    # coverage above this multiple of the contrast is not body
    level_reuse_frames: int = 4    # tracking path: frames between two shading measurements
    sure_sigmas: float = 3.0       # a pixel stands out of the noise above this ...
    sure_max: float = 0.5          # ... or above this coverage


@dataclass(frozen=True)
class ShadingTuning:
    """The body's cross-shading and its drift along the body (:func:`shading_level`)."""

    cylinder: float = 0.97         # columns of radius >= this * the largest: the cylinder
    core_margin_px: float = 1.0    # rows |t| <= r - this measure the shading
    min_cylinder_cols: int = 10
    min_core_rows: int = 3
    floor: float = 0.3             # the level stays >= this * the body contrast
    min_radius_px: float = 0.5     # radius floor of the q = t / r(s) map
    inner: float = 0.6             # |q| <= this * r: the inner pixels of the drift
    body_cols: float = 0.3         # columns of radius >= this * the largest carry the drift
    min_drift_cols: int = 10
    drift_window: int = 15         # running median of the drift [columns]


@dataclass(frozen=True)
class ContrastTuning:
    """The body contrast of a strip (:func:`body_contrast`)."""

    core: float = 0.5              # rows |t| <= core * r near the axis ...
    core_min_px: float = 1.0       # ... at least this wide
    top_percentile: float = 95.0   # the widest columns: median >= wide * this percentile
    wide: float = 0.6
    level_percentile: float = 30.0  # a level most of the body's inside exceeds


FACE = FaceTuning()
PROFILE = ProfileTuning()
SHADING = ShadingTuning()
CONTRAST = ContrastTuning()
EDGE_WINDOW_PX = 3.0   # silhouette edges are searched within this of the expected edge
# names the under-water method imports
FACE_PEAK = FACE.peak
FACE_REACH = FACE.max_shift_px


@dataclass
class FramePair:
    """A frame and its background, resampled separately (no full foreground image).

    ``frame`` uint8 grey; ``background`` float32 with NaN where the body cannot
    be seen; the strip is ``frame - gain * background``. Bilinear values of
    the uint8 frame are rounded to integers by OpenCV, an error below 0.5 grey
    level, far below the sensor noise.
    """

    frame: np.ndarray
    background: np.ndarray
    gain: float


def sample_strip(src, origin: tuple[int, int], center: np.ndarray,
                 direction: np.ndarray, s_range: tuple[float, float],
                 t_half: float, step: int = 1,
                 polarity: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Resample ``src`` (float32, NaN = unusable) on an axis-aligned grid.

    Returns ``(S, s, t)``: ``S[i, j]`` is the value at image point
    ``center + s[j] * direction + t[i] * normal`` with ``normal`` the
    direction turned by +90 deg in (u, v); 1 px spacing; NaN outside ``src``.
    With ``polarity = -1`` the values come negated (exactly ``-S``).
    """
    import cv2

    eu, ev = float(direction[0]), float(direction[1])
    s0 = float(np.floor(s_range[0]))
    ns = int(np.ceil((s_range[1] - s0) / step)) + 1
    t0 = -float(np.ceil(t_half))
    nt = int(2 * np.ceil(t_half)) + 1
    cu = float(center[0]) - origin[0]
    cv_ = float(center[1]) - origin[1]
    # point = c + s e + t n with the normal n = (-ev, eu), s = s0 + step j, t = t0 + i
    m = np.array([[step * eu, -ev, cu + s0 * eu - t0 * ev],
                  [step * ev, eu, cv_ + s0 * ev + t0 * eu]], dtype=np.float64)
    flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
    if isinstance(src, FramePair):
        F = cv2.warpAffine(src.frame, m, (ns, nt), flags=flags, borderMode=cv2.BORDER_REPLICATE)
        S = cv2.warpAffine(src.background, m, (ns, nt), flags=flags,
                           borderMode=cv2.BORDER_CONSTANT, borderValue=float("nan"))
        # in place: F - g B = F + (-g) B, and its negation g B - F (both exact)
        g = np.float32(src.gain)
        if polarity < 0:
            np.multiply(S, g, out=S)
            np.subtract(S, F, out=S)
        else:
            np.multiply(S, -g, out=S)
            np.add(S, F, out=S)
    else:
        S = cv2.warpAffine(src, m, (ns, nt), flags=flags, borderMode=cv2.BORDER_CONSTANT,
                           borderValue=float("nan"))
        if polarity < 0:
            np.negative(S, out=S)
    return S, s0 + step * np.arange(ns), t0 + np.arange(nt)


def face_station(src, c: np.ndarray, e: np.ndarray, s_t: float,
                 r_face: float, reach: float = FACE.reach_px) -> float | None:
    """Sub-pixel station of the flat stern face: steepest grey-level change along the axis.

    ``src`` is anything :func:`sample_strip` reads (an image with NaN where
    unusable, or a :class:`FramePair`). ``|dS/ds|`` is averaged over the rows
    the face covers (``|t| < 0.7 r_face``; per-row magnitudes, so a face
    brighter than the background on one side and darker on the other still
    adds up) within ``reach`` px of ``s_t``. Inside those rows the body's
    coverage is a step at the face (the stern cone only widens behind it), and
    the steepest point of a step blurred by any symmetric point-spread
    function (optics, anti-aliasing, motion along the axis) is the step
    itself, whatever its height: unlike the width-profile fit, the station
    does not depend on the body's shading or contrast there. None when part
    of it is out of view or no clear peak stands out.
    """
    if r_face < FACE.min_radius_px:
        return None
    pad = FACE.pad_px
    S, s, t = sample_strip(src, (0, 0), c, e, (s_t - reach - pad, s_t + reach + pad),
                           FACE.rows * r_face)
    S = S[np.abs(t) <= FACE.rows * r_face]
    if not np.isfinite(S.sum()):      # NaN anywhere: part of it out of view
        return None
    g = np.abs(np.diff(S, axis=1)).mean(axis=0)      # between columns j and j+1
    k = int(np.argmax(g))
    if k == 0 or k == g.size - 1:
        return None
    others = np.concatenate((g[:k - 1], g[k + 2:]))
    if not g[k] > FACE.peak * median1d(others):
        return None
    den = g[k - 1] - 2 * g[k] + g[k + 1]
    off = 0.5 * (g[k - 1] - g[k + 1]) / den if den < 0 else 0.0
    return float(s[k] + 0.5 + min(max(off, -0.5), 0.5))


def width_profile(S: np.ndarray, t: np.ndarray, contrast: float, band: float, sigma: float,
             r_exp: np.ndarray | None = None, centroid: bool = True,
             s: np.ndarray | None = None, cache: dict | None = None):
    """Width w(s) [px], centroid t_c(s) [px] and validity per strip column.

    Coverage is ``pol * d / C`` clipped to [0, 1]: opposite-polarity clutter
    counts as background, and so does anything far brighter (in the body's
    polarity) than the body itself, such as a bubble cloud seen around a
    body that is only a little brighter than the water. Clipping at 1 keeps
    the shading of the body (a highlight, a darker side) out of the width and
    the centroid.
    """
    import cv2

    inb = np.abs(t) <= band
    rows = np.flatnonzero(inb)
    if rows.size and rows[-1] - rows[0] + 1 == rows.size:
        B = S[rows[0]:rows[-1] + 1]     # the band is a block of rows: a view
    else:
        B = S[inb]
    finite = bool(np.isfinite(B.sum()))
    if finite:
        # the usual case (the whole strip usable): nothing to mask; the
        # coverage below is computed out of place from B
        valid = np.ones(B.shape[1], dtype=bool)
        c = B
    else:
        fin = np.isfinite(B)
        if r_exp is None:
            valid = np.all(fin, axis=0)
        else:
            # a column counts where the rows the body can cover there are usable
            need = np.abs(t[inb])[:, None] <= (r_exp[None, :] + PROFILE.column_margin_px)
            valid = np.all(fin | ~need, axis=0)
        c = np.nan_to_num(B, nan=0.0, copy=True)
    if cache is not None and cache.get("level") is not None \
            and cache["level"].shape == c.shape and cache["age"] < PROFILE.level_reuse_frames:
        # consecutive frames: the body sits at the same place of the strip and
        # its shading changes slowly; the level is re-measured every few frames
        level = cache["level"]
        cache["age"] += 1
    else:
        level = (shading_level(c, t[inb], r_exp, valid, contrast, s)
                 if r_exp is not None else None)
        if cache is not None:
            cache.update(level=level, age=0)
    if level is None:
        c = c * np.float32(1.0 / contrast) if finite else np.multiply(
            c, np.float32(1.0 / contrast), out=c)
    else:
        c = c / level if finite else np.divide(c, level, out=c)
    # coverage: 0 above the bright-clutter level, then clipped to [0, 1]
    # (OpenCV thresholds: one pass each, in place)
    cv2.threshold(c, PROFILE.bright_clutter, 0.0, cv2.THRESH_TOZERO_INV, dst=c)
    cv2.threshold(c, 1.0, 1.0, cv2.THRESH_TRUNC, dst=c)
    cv2.threshold(c, 0.0, 0.0, cv2.THRESH_TOZERO, dst=c)
    # zero-mean noise on the background would bias a clipped sum: count only
    # pixels that stand out of the noise, or touch a pixel that does
    thr = min(PROFILE.sure_sigmas * sigma / contrast, PROFILE.sure_max)
    sure = c > thr
    near = sure.copy()
    near[1:] |= sure[:-1]
    near[:-1] |= sure[1:]
    c *= near
    w = c.sum(axis=0, dtype=np.float64)
    if not centroid:
        return w, None, valid
    tc = np.where(w > 0, (c * t[inb][:, None]).sum(axis=0) / np.maximum(w, 1e-9), 0.0)
    return w, tc, valid


def shading_level(B: np.ndarray, tb: np.ndarray, r_exp: np.ndarray, valid: np.ndarray,
                   contrast: float, s: np.ndarray | None = None) -> np.ndarray | None:
    """Expected grey-level contrast of a fully covered pixel, per strip pixel.

    A round body is shaded across its width (a highlight, a darker side); the
    shading is a function of the normalised offset q = t / r(s). It is
    measured on the cylinder (the columns of largest radius) as the median
    over columns at each row, and mapped to every column through q. Dividing
    by it turns grey levels into coverage also at the edge pixels, where a
    single body level would over- or under-count partly covered pixels.
    Returns None when there is too little cylinder to measure it.
    """
    r_cyl = float(np.max(r_exp))
    sh = SHADING
    cyl = valid & (r_exp >= sh.cylinder * r_cyl)
    core = np.abs(tb) <= r_cyl - sh.core_margin_px
    if cyl.sum() < sh.min_cylinder_cols or core.sum() < sh.min_core_rows:
        return None
    prof = median_axis0(B[np.ix_(core, cyl)].T)
    prof = np.maximum(prof, sh.floor * contrast)
    tc = tb[core]
    q = tb[:, None] * (r_cyl / np.maximum(r_exp[None, :], sh.min_radius_px))
    level = np.interp(q, tc, prof).astype(np.float32)
    # the contrast also drifts along the body: the scene behind it is
    # brighter at one end (a sky gradient, vignetting) while the body's own
    # shading stays the same. The offset of the inner pixels is measured per
    # column, smoothed by a running median, and carried to the thin tip.
    inner = np.abs(q) <= sh.inner * r_cyl
    body_cols = valid & (r_exp >= sh.body_cols * r_cyl)
    if s is not None and body_cols.sum() >= sh.min_drift_cols:
        inn = inner[:, body_cols]
        cnt = inn.sum(axis=0)
        with np.errstate(all="ignore"):
            # mean of the inner pixels per column; the running median below
            # removes columns spoilt by clutter
            g = ((B - level)[:, body_cols] * inn).sum(axis=0) / cnt
        ok = np.isfinite(g) & (cnt > 0)
        if ok.sum() >= sh.min_drift_cols:
            sg = s[body_cols][ok]
            gs = running_median(g[ok], sh.drift_window)
            level = level + np.interp(s, sg, gs).astype(np.float32)[None, :]
            level = np.maximum(level, np.float32(sh.floor * contrast))
    return level



def body_contrast(S: np.ndarray, t: np.ndarray, r_px: float) -> float:
    """Body contrast [grey levels] of a polarity-corrected strip.

    The 30th percentile of the values near the axis (|t| < r/2) in the columns
    where the body is widest: a level most of the body's inside exceeds.
    """
    core = np.abs(t) <= max(CONTRAST.core * r_px, CONTRAST.core_min_px)
    Sz = S[core]
    if not np.isfinite(Sz.sum()):
        Sz = np.nan_to_num(Sz, nan=0.0)
    colmed = median_axis0(Sz)
    top = np.percentile(colmed, CONTRAST.top_percentile)
    if not top > 0:
        return float("nan")
    cols = colmed >= CONTRAST.wide * top
    return float(np.percentile(Sz[:, cols], CONTRAST.level_percentile))



def edges_sub(S: np.ndarray, t: np.ndarray, r_exp: np.ndarray, win: float = EDGE_WINDOW_PX,
              interior: bool = False):
    """Sub-pixel lower (``t = -r_exp``) and upper (``+r_exp``) silhouette edge per strip column.

    Each edge is the sub-pixel extremum (parabola through three gradient
    samples) of ``|dS/dt|`` within ``win`` px of the expected edge; the
    location of the steepest grey-level change of a blurred step does not
    depend on the step's height, hence on the shading. Only the rows near
    the expected edges are read. Returns ``[(t_lo, g_lo, p_lo), (t_hi, g_hi,
    p_hi)]``: position [px], gradient strength, and the strength above the
    mean of the window (a true edge is a peak); strengths 0 without an edge.
    With ``interior``, a maximum with a neighbour outside the window (or out
    of view) is no edge either: the steepest change may lie beyond the
    window, or there is none, and its position would be the window's limit.
    """
    nt, ns = S.shape
    k = int(np.ceil(win)) + 1
    offs = np.arange(-k, k + 1)
    # both edges at once: columns 0..ns-1 the lower edge (t = -r_exp), ns..2ns-1
    # the upper one (t = +r_exp)
    te = np.concatenate([-r_exp, r_exp])
    cols = np.concatenate([np.arange(ns), np.arange(ns)])
    cc = np.arange(2 * ns)
    # gradient sample g_j between rows j and j+1 sits at t[0] + j + 0.5
    j0 = np.rint(te - t[0] - 0.5).astype(np.intp)
    rows = np.clip(j0[None, :] + offs[:, None], 0, nt - 2)          # (2k+1, 2 ns)
    g = np.abs(S[rows + 1, cols] - S[rows, cols])
    g = np.where(np.isfinite(g), g, -1.0)
    tg = t[0] + rows + 0.5
    g = np.where(np.abs(tg - te) <= win, g, -1.0)
    i = np.argmax(g[1:-1], axis=0) + 1                                # keep neighbours
    g0 = g[i, cc]
    gm, gp = g[i - 1, cc], g[i + 1, cc]
    den = gm - 2.0 * g0 + gp
    off = np.where(den < 0, 0.5 * (gm - gp) / np.where(den < 0, den, -1.0), 0.0)
    off = np.clip(off, -0.5, 0.5)
    gmean = np.where(g >= 0, g, 0.0).mean(axis=0)
    pos = tg[i, cc] + off
    strength = np.maximum(g0, 0.0)
    peak = np.maximum(g0 - gmean, 0.0)
    if interior:
        inside = (gm >= 0) & (gp >= 0)
        strength = np.where(inside, strength, 0.0)
        peak = np.where(inside, peak, 0.0)
    return [(pos[:ns], strength[:ns], peak[:ns]), (pos[ns:], strength[ns:], peak[ns:])]


def edge_midpoints(S: np.ndarray, t: np.ndarray, r_exp: np.ndarray,
                   win: float = EDGE_WINDOW_PX):
    """Midpoint of the two silhouette edges per strip column [px] and its weight.

    The edges are those of :func:`edges_sub`; columns without two clear
    edges get weight 0.
    """
    (lo, glo, _), (hi, ghi, _) = edges_sub(S, t, r_exp, win)
    return 0.5 * (lo + hi), np.minimum(glo, ghi)


