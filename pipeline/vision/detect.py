"""Find the body in one frame and measure its two ends with sub-pixel accuracy.

Pipeline for one frame (all in image pixels, ``u`` column, ``v`` row):

1. **Foreground.** ``d = frame - gain * background`` (gain and noise from
   :func:`pipeline.vision.background.gain_and_noise`). Where the camera sees no
   body (above the free surface under water, where the inverted reflection
   lives; below the water line on shore, where the body is submerged), ``d``
   is undefined (NaN).
2. **Candidates** (only when no prediction is available or the prediction
   failed): ``|d|`` is reduced by block averaging, thresholded at a multiple
   of the noise and a fraction of the body's contrast, and split into
   connected regions of either polarity. Each region is scored against the
   known silhouette (its second moments along and across its principal axis,
   computed from image moments rather than ``minAreaRect``/``fitEllipse``,
   whose angle conventions changed between OpenCV versions) and against the
   predicted position. Bubbles, splash and the launcher are rejected because
   their size, width or elongation does not match.
3. **Strip.** Frame and background are resampled (bilinear) on a grid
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
   (:func:`_measure_fast`); the result is accepted only when both ends lie
   within a quarter length of the prediction, so a head/tail swap cannot
   pass, and otherwise the full search runs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pipeline.model.geometry import Shape
from pipeline.vision.background import median1d


@dataclass
class BodyModel:
    """The vehicle's silhouette in pixels of one camera.

    ``width(u)`` is the full width [px] at ``u`` px from the tail along the
    axis, blurred by a Gaussian of ``blur_px`` (anti-aliasing, optics and
    the bilinear resampling of the strip).
    """

    shape: Shape
    mm_per_px: float
    blur_px: float = 0.8
    step_px: float = 0.05
    length_px: float = field(init=False)
    r_max_px: float = field(init=False)
    r_tail_px: float = field(init=False)

    def __post_init__(self):
        m_per_px = self.mm_per_px / 1000.0
        self.length_px = self.shape.length_m / m_per_px
        self.r_max_px = self.shape.max_radius_m / m_per_px
        self.r_tail_px = float(self.shape.radius(np.array([0.0]))[0]) / m_per_px
        pad = 6.0 * self.blur_px + 2.0
        self._u0 = -pad
        u = np.arange(-pad, self.length_px + pad + self.step_px, self.step_px)
        x_m = u * m_per_px
        w = 2.0 * self.shape.radius(x_m) / m_per_px
        w[(u < 0) | (u > self.length_px)] = 0.0
        if self.blur_px > 0:
            half = int(np.ceil(4 * self.blur_px / self.step_px))
            k = np.exp(-0.5 * (np.arange(-half, half + 1) * self.step_px / self.blur_px) ** 2)
            w = np.convolve(w, k / k.sum(), mode="same")
        self._u = u
        self._w = w
        self._dw = np.gradient(w, self.step_px)
        # second moments of the silhouette area along and across the axis
        ui = np.arange(0.0, self.length_px, 0.25)
        wi = 2.0 * self.shape.radius(ui * m_per_px) / m_per_px
        area = wi.sum() * 0.25
        uc = (ui * wi).sum() * 0.25 / area
        self.area_px2 = area
        self.centroid_u_px = uc
        self.var_along_px2 = ((ui - uc) ** 2 * wi).sum() * 0.25 / area
        self.var_across_px2 = (wi ** 3 / 12.0).sum() * 0.25 / area

    def width(self, u: np.ndarray) -> np.ndarray:
        return np.interp(u, self._u, self._w, left=0.0, right=0.0)

    def dwidth(self, u: np.ndarray) -> np.ndarray:
        return np.interp(u, self._u, self._dw, left=0.0, right=0.0)

    def width_and_slope(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """width(u) [px] and its derivative d width / du, linear in the table."""
        return (np.interp(u, self._u, self._w, left=0.0, right=0.0),
                np.interp(u, self._u, self._dw, left=0.0, right=0.0))


@dataclass
class Detection:
    """One frame's measurement, image pixels (``u`` column, ``v`` row)."""

    head_px: np.ndarray | None = None      # (u, v) of the nose tip
    tail_px: np.ndarray | None = None      # (u, v) of the stern-face centre
    ok: bool = False
    reason: str = "not_found"
    length_px: float = float("nan")       # measured tail-to-head distance
    visible: float = 0.0                  # fraction of the length in usable view
    fit_rms: float = float("nan")         # width-profile residual RMS / max width
    contrast: float = float("nan")        # body contrast C [grey levels], signed
    orientation_margin: float = float("nan")  # cost ratio wrong/right orientation
    cg_from: str = ""   # "ends", "nose_and_length", "tail_and_length" or "" (no CG)
    alt: "Detection | None" = field(default=None, repr=False)  # the other orientation
    support: float = float("nan")  # share of the body's edge columns on the fitted silhouette


@dataclass
class Candidate:
    center: np.ndarray   # (u, v)
    direction: np.ndarray  # unit (eu, ev), sign arbitrary
    polarity: int
    score: float
    var_along: float
    var_across: float


def _moments_axis(m) -> tuple[np.ndarray, np.ndarray, float, float] | None:
    if m["m00"] <= 0:
        return None
    cu, cv = m["m10"] / m["m00"], m["m01"] / m["m00"]
    mu20, mu02, mu11 = m["mu20"] / m["m00"], m["mu02"] / m["m00"], m["mu11"] / m["m00"]
    # principal axis from the covariance matrix [[mu20, mu11], [mu11, mu02]]
    ang = 0.5 * np.arctan2(2.0 * mu11, mu20 - mu02)
    tr = mu20 + mu02
    disc = np.sqrt(max(((mu20 - mu02) / 2.0) ** 2 + mu11 ** 2, 0.0))
    return (np.array([cu, cv]), np.array([np.cos(ang), np.sin(ang)]),
            tr / 2.0 + disc, max(tr / 2.0 - disc, 1e-6))


def reduction_factor(body: BodyModel) -> int:
    """Block size of the candidate search: the body stays >= ~6 blocks wide."""
    return int(np.clip(round(body.r_max_px / 3.0), 1, 8))


def find_candidates(d: np.ndarray, origin: tuple[int, int], sigma: float, body: BodyModel,
                    contrast: float | None, polarity: int | None,
                    predicted_center: np.ndarray | None, max_candidates: int = 3,
                    reduced: bool = False) -> list[Candidate]:
    """Body candidates in the foreground ``d`` (a crop whose corner is ``origin``).

    ``d`` may hold NaN where the camera cannot see the body; with ``reduced``
    it is already block-averaged by :func:`reduction_factor` (``origin`` then
    in full-resolution pixels). Returns at most ``max_candidates``
    candidates, best score first.
    """
    import cv2

    h, w = d.shape
    f = reduction_factor(body)
    dz = np.nan_to_num(d, nan=0.0)
    if reduced:
        ds = dz
    elif f > 1:
        hh, ww = h // f, w // f
        if hh < 2 or ww < 2:
            return []
        ds = cv2.resize(dz[:hh * f, :ww * f], (ww, hh), interpolation=cv2.INTER_AREA)
    else:
        ds = dz
    sig = sigma / f
    thr = 5.0 * sig
    # grey-level windows: "more than thr" finds a body that is the strongest
    # thing in view; windows [lo, 3 lo] find a faint body next to a much
    # brighter (or darker) distractor of the same polarity, such as a bubble
    # cloud, whose level lies above the window
    if contrast is not None and np.isfinite(contrast):
        windows = [(max(thr, 0.3 * abs(contrast)), np.inf)]
    else:
        top = float(np.percentile(np.abs(ds), 99.9))
        windows = [(max(thr, 0.3 * top), np.inf)]
        lo = thr
        while lo * 3.0 < 0.8 * top:
            windows.append((lo, 3.0 * lo))
            lo *= 1.7
    exp_area = body.area_px2 / f ** 2
    cands: list[Candidate] = []
    for pol, (lo, hi) in [(p_, w_) for p_ in ((polarity,) if polarity else (1, -1))
                          for w_ in windows]:
        pds = pol * ds
        mask = ((pds > lo) & (pds < hi)).astype(np.uint8)
        n, lab, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        big = np.flatnonzero(stats[1:, cv2.CC_STAT_AREA] >= max(6.0, 0.08 * exp_area)) + 1
        for i in big:
            area = stats[i, cv2.CC_STAT_AREA]
            x0, y0 = stats[i, cv2.CC_STAT_LEFT], stats[i, cv2.CC_STAT_TOP]
            bw, bh = stats[i, cv2.CC_STAT_WIDTH], stats[i, cv2.CC_STAT_HEIGHT]
            sub = (lab[y0:y0 + bh, x0:x0 + bw] == i).astype(np.uint8)
            ax = _moments_axis(cv2.moments(sub, binaryImage=True))
            if ax is None:
                continue
            c, e, l1, l2 = ax
            c = (c + np.array([x0, y0]) + 0.5) * f - 0.5 + np.array(origin)
            l1 *= f * f
            l2 *= f * f
            r_across = l2 / body.var_across_px2
            if not 0.2 < r_across < 5.0:
                continue
            r_along = l1 / body.var_along_px2
            score = 1.5 * abs(np.log(r_across))
            score += 2.0 * max(0.0, np.log(r_along)) + 0.4 * max(0.0, -np.log(r_along))
            score += 0.5 * abs(np.log(area / exp_area))
            if predicted_center is not None:
                score += 2.0 * np.hypot(*(c - predicted_center)) / body.length_px
            cands.append(Candidate(c, e, pol, float(score), float(l1), float(l2)))
    cands.sort(key=lambda k: k.score)
    return cands[:max_candidates]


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


FACE_PEAK = 1.8   # the stern-face peak of |dS/ds| over the median of its neighbourhood
FACE_REACH = 4.0  # px, largest correction of the fitted tail station by the stern face


def face_station(src, c: np.ndarray, e: np.ndarray, s_t: float,
                 r_face: float, reach: float = 6.0) -> float | None:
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
    if r_face < 3.0:
        return None
    S, s, t = sample_strip(src, (0, 0), c, e, (s_t - reach - 2, s_t + reach + 2), 0.7 * r_face)
    S = S[np.abs(t) <= 0.7 * r_face]
    if not np.isfinite(S.sum()):      # NaN anywhere: part of it out of view
        return None
    g = np.abs(np.diff(S, axis=1)).mean(axis=0)      # between columns j and j+1
    k = int(np.argmax(g))
    if k == 0 or k == g.size - 1:
        return None
    others = np.concatenate((g[:k - 1], g[k + 2:]))
    if not g[k] > FACE_PEAK * median1d(others):
        return None
    den = g[k - 1] - 2 * g[k] + g[k + 1]
    off = 0.5 * (g[k - 1] - g[k + 1]) / den if den < 0 else 0.0
    return float(s[k] + 0.5 + min(max(off, -0.5), 0.5))


def _profile(S: np.ndarray, t: np.ndarray, contrast: float, band: float, sigma: float,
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
            need = np.abs(t[inb])[:, None] <= (r_exp[None, :] + 2.0)
            valid = np.all(fin | ~need, axis=0)
        c = np.nan_to_num(B, nan=0.0, copy=True)
    if cache is not None and cache.get("level") is not None \
            and cache["level"].shape == c.shape and cache["age"] < LEVEL_REUSE_FRAMES:
        # consecutive frames: the body sits at the same place of the strip and
        # its shading changes slowly; the level is re-measured every few frames
        level = cache["level"]
        cache["age"] += 1
    else:
        level = (_shading_level(c, t[inb], r_exp, valid, contrast, s)
                 if r_exp is not None else None)
        if cache is not None:
            cache.update(level=level, age=0)
    if level is None:
        c = c * np.float32(1.0 / contrast) if finite else np.multiply(
            c, np.float32(1.0 / contrast), out=c)
    else:
        c = c / level if finite else np.divide(c, level, out=c)
    # coverage: 0 above BRIGHT_CLUTTER, then clipped to [0, 1]
    # (OpenCV thresholds: one pass each, in place)
    cv2.threshold(c, BRIGHT_CLUTTER, 0.0, cv2.THRESH_TOZERO_INV, dst=c)
    cv2.threshold(c, 1.0, 1.0, cv2.THRESH_TRUNC, dst=c)
    cv2.threshold(c, 0.0, 0.0, cv2.THRESH_TOZERO, dst=c)
    # zero-mean noise on the background would bias a clipped sum: count only
    # pixels that stand out of the noise, or touch a pixel that does
    thr = min(3.0 * sigma / contrast, 0.5)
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


BRIGHT_CLUTTER = 2.5  # coverage above this multiple of the body contrast is not body
LEVEL_REUSE_FRAMES = 4  # tracking path: frames between two measurements of the shading


def _shading_level(B: np.ndarray, tb: np.ndarray, r_exp: np.ndarray, valid: np.ndarray,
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
    cyl = valid & (r_exp >= 0.97 * r_cyl)
    core = np.abs(tb) <= r_cyl - 1.0
    if cyl.sum() < 10 or core.sum() < 3:
        return None
    prof = median_axis0(B[np.ix_(core, cyl)].T)
    prof = np.maximum(prof, 0.3 * contrast)
    tc = tb[core]
    q = tb[:, None] * (r_cyl / np.maximum(r_exp[None, :], 0.5))
    level = np.interp(q, tc, prof).astype(np.float32)
    # the contrast also drifts along the body: the scene behind it is
    # brighter at one end (a sky gradient, vignetting) while the body's own
    # shading stays the same. The offset of the inner pixels is measured per
    # column, smoothed by a running median, and carried to the thin tip.
    inner = np.abs(q) <= 0.6 * r_cyl
    body_cols = valid & (r_exp >= 0.3 * r_cyl)
    if s is not None and body_cols.sum() >= 10:
        inn = inner[:, body_cols]
        cnt = inn.sum(axis=0)
        with np.errstate(all="ignore"):
            # mean of the inner pixels per column; the running median below
            # removes columns spoilt by clutter
            g = ((B - level)[:, body_cols] * inn).sum(axis=0) / cnt
        ok = np.isfinite(g) & (cnt > 0)
        if ok.sum() >= 10:
            sg = s[body_cols][ok]
            gs = running_median(g[ok], 15)
            level = level + np.interp(s, sg, gs).astype(np.float32)[None, :]
            level = np.maximum(level, np.float32(0.3 * contrast))
    return level


def running_median(x: np.ndarray, size: int) -> np.ndarray:
    """Running median of odd ``size`` over a 1-D array, the ends repeated outward.

    The same values as ``scipy.ndimage.median_filter(x, size, mode="nearest")``
    (the middle order statistic of each window), without importing SciPy.
    """
    h = size // 2
    win = np.lib.stride_tricks.sliding_window_view(np.pad(x, h, mode="edge"), size)
    return np.partition(win, h, axis=1)[:, h]


def median_axis0(X: np.ndarray) -> np.ndarray:
    """``np.median(X, axis=0)`` of a 2-D array without NaN: the same values, faster.

    The columns are partitioned as contiguous rows of the transposed copy; the
    middle order statistic (odd row count) or the mean of the two middle ones
    in the array's own precision (even count), as ``np.median`` computes it.
    """
    n = X.shape[0]
    m = n // 2
    Xt = np.ascontiguousarray(X.T)
    if n % 2:
        return np.partition(Xt, m, axis=1)[:, m]
    p = np.partition(Xt, (m - 1, m), axis=1)
    return (p[:, m - 1] + p[:, m]) / 2


def _contrast(S: np.ndarray, t: np.ndarray, r_px: float) -> float:
    """Body contrast [grey levels] of a polarity-corrected strip.

    The 30th percentile of the values near the axis (|t| < r/2) in the columns
    where the body is widest: a level most of the body's inside exceeds.
    """
    core = np.abs(t) <= max(0.5 * r_px, 1.0)
    Sz = S[core]
    if not np.isfinite(Sz.sum()):
        Sz = np.nan_to_num(Sz, nan=0.0)
    colmed = median_axis0(Sz)
    top = np.percentile(colmed, 95)
    if not top > 0:
        return float("nan")
    cols = colmed >= 0.6 * top
    return float(np.percentile(Sz[:, cols], 30))


def _line_fit(s: np.ndarray, y: np.ndarray, wts: np.ndarray) -> tuple[float, float]:
    """Robust weighted straight line y = a + b s (two Huber reweightings)."""
    a = b = 0.0
    ww = wts.copy()
    pos = wts > 0
    for it in range(2):
        sw = ww.sum()
        if sw <= 0:
            return 0.0, 0.0
        sm = (ww * s).sum() / sw
        ym = (ww * y).sum() / sw
        var = (ww * (s - sm) ** 2).sum()
        b = (ww * (s - sm) * (y - ym)).sum() / var if var > 0 else 0.0
        a = ym - b * sm
        if it == 1:
            break       # the reweighting below would only serve a third pass
        r = np.abs(y - a - b * s)
        scale = 1.2533 * float(np.mean(r[pos])) + 0.05
        ww = wts * np.minimum(1.0, 1.5 * scale / np.maximum(r, 1e-12))
    return float(a), float(b)


@dataclass
class ProfileFit:
    s_tail: float
    scale: float
    amp: float
    cost: float
    rms: float
    n: int


def fit_profile(body: BodyModel, s: np.ndarray, w: np.ndarray, valid: np.ndarray,
                reverse: bool, fix_scale: bool, init: tuple[float, float, float] | None = None,
                max_iter: int = 10, col_w: np.ndarray | None = None) -> ProfileFit | None:
    """Fit ``w(s)`` by ``amp * scale * width((s - s_tail) / scale)`` (head toward +s).

    With ``reverse`` the head points toward -s (the profile is mirrored and
    the result mapped back: ``s_tail`` is then the tail station in the
    original coordinates and the head lies at ``s_tail - scale * length``).
    Gauss-Newton with Huber weights; returns None when there is nothing to fit.
    """
    if reverse:
        s = -s[::-1]
        w = w[::-1]
        valid = valid[::-1]
    sv, wv = s[valid], w[valid]
    if sv.size < 10:
        return None
    L = body.length_px
    if init is not None:
        st0 = -init[0] if reverse else init[0]
        cw = None if col_w is None else (col_w[::-1] if reverse else col_w)[valid]
        return _gauss_newton(body, sv, wv, np.array([st0, init[1], init[2]]), fix_scale, reverse,
                             max_iter, cw)
    # start: best integer shift of the template (scale 1, amplitude 1)
    tmpl_u = np.arange(0.0, np.ceil(L) + 1.0)
    tmpl = body.width(tmpl_u)
    ws = np.where(valid, w, 0.0)
    vs = valid.astype(float)
    c1 = np.correlate(ws, tmpl, mode="full")
    c2 = np.correlate(vs, tmpl * tmpl, mode="full")
    cost = c2 - 2.0 * c1
    # shift k: template starts at strip index k - (len(tmpl) - 1)
    k = int(np.argmin(cost))
    st = s[0] + (k - (len(tmpl) - 1))
    return _gauss_newton(body, sv, wv, np.array([st, 1.0, 1.0]), fix_scale, reverse)


_EYE3_1E9 = 1e-9 * np.eye(3)   # regularisation of the 3 x 3 normal equations


def _gauss_newton(body: BodyModel, sv: np.ndarray, wv: np.ndarray, p: np.ndarray,
                  fix_scale: bool, reverse: bool, max_iter: int = 10,
                  col_w: np.ndarray | None = None) -> ProfileFit:
    """Huber-weighted Gauss-Newton on (s_tail, scale, amp) from the start ``p``."""
    L = body.length_px
    cw = np.ones_like(wv) if col_w is None else col_w
    # only the columns near the body matter; the rest is background
    near0 = (sv > p[0] - 0.2 * L) & (sv < p[0] + 1.2 * L)
    if near0.sum() >= 10:
        sv, wv, cw = sv[near0], wv[near0], cw[near0]
    wts = cw
    mad = None
    for it in range(max_iter):
        u = (sv - p[0]) / p[1]
        W, dW = body.width_and_slope(u)
        r = wv - p[2] * p[1] * W
        if it >= 1:
            if mad is None or it == 3:
                # mean absolute residual: 0.80 sigma for Gaussian noise, no sort
                mad = 1.2533 * float(np.abs(r).sum() / r.size) + 1e-3
            wts = cw * np.minimum(1.0, (2.0 * mad) / np.maximum(np.abs(r), 1e-12))
        J = np.empty((3, u.size))
        np.multiply(-p[2], dW, out=J[0])
        if fix_scale:
            J[1] = 0.0
        else:
            np.multiply(p[2], W - u * dW, out=J[1])
        np.multiply(p[1], W, out=J[2])
        Jw = J * wts
        A = Jw @ J.T + _EYE3_1E9
        if fix_scale:
            A[1, 1] = 1.0
        g = Jw @ r
        try:
            d = np.linalg.solve(A, g)
        except np.linalg.LinAlgError:
            return None
        # step limits (scalars: min/max, not np.clip)
        dp = np.array([min(max(d[0], -5.0), 5.0), min(max(d[1], -0.05), 0.05),
                       min(max(d[2], -0.3), 0.3)])
        p = p + dp
        if abs(dp[0]) < 2e-3 and abs(dp[1]) < 1e-5 and it >= 2:
            break
    u = (sv - p[0]) / p[1]
    r = wv - p[2] * p[1] * body.width(u)
    # robust cost over the columns the body covers plus a margin
    near = (u > -0.1 * L) & (u < 1.1 * L)
    rn = r[near] if near.any() else r
    rn2 = rn ** 2
    rms = float(np.sqrt(rn2.sum() / rn2.size))    # (sum / size: np.mean's own steps)
    costv = float(np.minimum(rn2, (0.25 * 2 * body.r_max_px) ** 2).sum() / rn2.size)
    st = p[0]
    if reverse:
        st = -st
    return ProfileFit(float(st), float(p[1]), float(p[2]), costv, rms, int(near.sum()))


@dataclass
class FrameContext:
    """Per-camera constants of the measurement."""

    body: BodyModel
    image_shape: tuple[int, int]          # (rows, cols)
    usable_rows: tuple[float, float]      # v range where the body can be seen
    min_fit_quality: float = 0.12         # max fit_rms (relative to max width) for ok


def _inside(ctx: FrameContext, pts: np.ndarray, margin: float = 1.0) -> np.ndarray:
    h, w = ctx.image_shape
    v_lo, v_hi = ctx.usable_rows
    return ((pts[:, 0] >= margin - 0.5) & (pts[:, 0] <= w - 0.5 - margin)
            & (pts[:, 1] >= max(v_lo, -0.5) + margin) & (pts[:, 1] <= min(v_hi, h - 0.5) - margin))


_X201 = np.linspace(0.0, 1.0, 201)   # stations along the axis for visible_fraction


def visible_fraction(ctx: FrameContext, tail: np.ndarray, head: np.ndarray) -> float:
    """Fraction of the body length whose axis lies in usable view (``visible`` of
    ``docs/formats.md``: in the picture and on the camera's side of the surface)."""
    ends = np.stack([tail, head])
    if _inside(ctx, ends, margin=0.0).all():
        return 1.0      # the usable view is a box: the segment between lies in it
    c = tail[None, :] + _X201[:, None] * (head - tail)[None, :]
    return float(_inside(ctx, c, margin=0.0).mean())


def _expected_radius(body: BodyModel, s: np.ndarray, s_tail: float, scale: float,
                     reverse: bool) -> np.ndarray:
    """Half-width [px] of the fitted silhouette at strip stations ``s``."""
    u = ((s_tail - s) if reverse else (s - s_tail)) / scale
    return 0.5 * scale * body.width(u)


def _move_axis(c: np.ndarray, e: np.ndarray, a: float, b: float):
    """Put the axis on the fitted centre line t = a + b s of the strip."""
    n = np.array([-e[1], e[0]])
    ang = np.arctan(b)
    return c + a * n, np.cos(ang) * e + np.sin(ang) * n


def edges_sub(S: np.ndarray, t: np.ndarray, r_exp: np.ndarray, win: float = 3.0):
    """Sub-pixel lower (``t = -r_exp``) and upper (``+r_exp``) silhouette edge per strip column.

    Each edge is the sub-pixel extremum (parabola through three gradient
    samples) of ``|dS/dt|`` within ``win`` px of the expected edge; the
    location of the steepest grey-level change of a blurred step does not
    depend on the step's height, hence on the shading. Only the rows near
    the expected edges are read. Returns ``[(t_lo, g_lo, p_lo), (t_hi, g_hi,
    p_hi)]``: position [px], gradient strength, and the strength above the
    mean of the window (a true edge is a peak); strengths 0 without an edge.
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
    return [(pos[:ns], strength[:ns], peak[:ns]), (pos[ns:], strength[ns:], peak[ns:])]


def _edge_midpoints(S: np.ndarray, t: np.ndarray, r_exp: np.ndarray, win: float = 3.0):
    """Midpoint of the two silhouette edges per strip column [px] and its weight.

    The edges are those of :func:`edges_sub`; columns without two clear
    edges get weight 0.
    """
    (lo, glo, _), (hi, ghi, _) = edges_sub(S, t, r_exp, win)
    return 0.5 * (lo + hi), np.minimum(glo, ghi)


MID_STEP = 4  # column spacing [px] of the middle of the body in the tracking path


def _measure_fast(ctx: FrameContext, src, origin, sigma, c, e, polarity, C, s_half, band,
                  t_half, cache: dict | None = None) -> Detection:
    """One strip, one fit: the tracking path when the axis is predicted to a pixel.

    The strip is sampled once around the predicted axis; the width profile is
    fitted (head toward +s, as predicted); the edge midpoints give the centre
    line ``t = a + b s`` of the strip, and the two ends are put on it (the
    along-axis stations are unaffected to first order by the small rotation).
    """
    body = ctx.body
    L = body.length_px
    # both ends at 1 px, the long middle (which only sets scale and
    # amplitude) every MID_STEP px: a third of the pixels of a full strip
    m0, m1 = -0.5 * L + 0.22 * L, 0.5 * L - 0.3 * L
    if m1 - m0 > 60 * MID_STEP:  # long bodies only: three strips cost more calls
        parts = [sample_strip(src, origin, c, e, (-s_half, m0), t_half, polarity=polarity),
                 sample_strip(src, origin, c, e, (m0 + MID_STEP, m1 - 1), t_half, step=MID_STEP,
                              polarity=polarity),
                 sample_strip(src, origin, c, e, (m1, s_half), t_half, polarity=polarity)]
        S = np.concatenate([p[0] for p in parts], axis=1)
        s = np.concatenate([p[1] for p in parts])
        t = parts[0][2]
        col_w = np.concatenate([np.ones(parts[0][1].size), np.full(parts[1][1].size, MID_STEP),
                                np.ones(parts[2][1].size)])
    else:
        S, s, t = sample_strip(src, origin, c, e, (-s_half, s_half), t_half, polarity=polarity)
        col_w = None
    # the predicted silhouette on the strip: the same stations every frame
    key = ("r_pred", float(s[0]), s.size, None if col_w is None else float(s[-1]))
    r_pred = cache.get(key) if cache is not None else None
    if r_pred is None:
        r_pred = _expected_radius(body, s, -0.5 * L, 1.0, False)
        if cache is not None:
            cache[key] = r_pred
    w, tc, valid = _profile(S, t, C, band, sigma, r_exp=r_pred, centroid=False, s=s,
                            cache=cache)
    fit = fit_profile(body, s, w, valid, False, False, init=(-0.5 * L, 1.0, 1.0), max_iter=2,
                      col_w=col_w)
    if fit is None:
        return Detection(reason="not_found")
    r_exp = _expected_radius(body, s, fit.s_tail, fit.scale, False)
    # every other column is plenty for a straight centre line
    k2 = slice(None, None, 2)
    mid, strength = _edge_midpoints(S[:, k2], t, r_exp[k2])
    sel = valid[k2] & (r_exp[k2] > 3.0) & (strength > 0)
    if sel.sum() < 5:
        return Detection(reason="not_found")
    sw = strength if col_w is None else strength * col_w[k2]
    a, b = _line_fit(s[k2][sel], mid[sel], sw[sel])
    n = np.array([-e[1], e[0]])
    s_h = fit.s_tail + fit.scale * L
    fit = _face_refined(fit, src, *_move_axis(c, e, a, b), body, s_h, False)
    s_t = fit.s_tail
    tail = c + s_t * e + (a + b * s_t) * n
    head = c + s_h * e + (a + b * s_h) * n
    return _finish(ctx, body, fit, tail, head, s, valid, s_t, s_h, polarity, C, np.inf, True,
                   w, False)


def measure(ctx: FrameContext, src: np.ndarray, origin: tuple[int, int], sigma: float,
            center: np.ndarray, direction: np.ndarray, polarity: int,
            contrast: float | None, head_prior: np.ndarray | None,
            fast: bool = False, cache: dict | None = None) -> Detection:
    """Measure the body around an axis estimate (steps 3-4 of the module doc).

    ``src`` is the foreground ``d`` (float32, NaN where unusable) of a crop
    with corner ``origin``; ``head_prior`` is the predicted head position
    (or None) used when the profile does not tell nose from stern. With
    ``fast`` the axis estimate is taken to be good to a pixel or two (a
    prediction from the previous frames; ``center`` the mid-point of the
    predicted head and tail, ``direction`` tail -> head): the coarse axis
    passes are skipped and the fits start from the prediction.
    """
    body = ctx.body
    L = body.length_px
    e = np.asarray(direction, float) / np.hypot(*direction)
    c = np.asarray(center, float)
    s_half = (0.5 if fast else 1.0) * L + 2.0 * body.r_max_px + 8.0
    band = 1.25 * body.r_max_px + 3.0
    t_half = 1.6 * body.r_max_px + 8.0
    C = contrast
    inits = {False: (-0.5 * L, 1.0, 1.0), True: (0.5 * L, 1.0, 1.0)} if fast else None
    if fast and (C is None or not np.isfinite(C)):
        return Detection(reason="no_contrast")
    if fast:
        # the prediction is good to a pixel or two: a tighter strip
        return _measure_fast(ctx, src, origin, sigma, c, e, polarity, C,
                             0.5 * L + 0.6 * body.r_max_px + 8.0, band,
                             band + 1.0, cache)
    # pass 1: intensity centroids put the axis within a fraction of a pixel
    for it in range(1 if fast else 2):
        S, s, t = sample_strip(src, origin, c, e, (-s_half, s_half), t_half, polarity=polarity)
        if C is None or not np.isfinite(C) or it == 0:
            Cn = _contrast(S, t, body.r_max_px)
            if np.isfinite(Cn) and Cn > 5.0 * sigma:
                C = Cn
            elif C is None or not np.isfinite(C):
                return Detection(reason="no_contrast")
        w, tc, valid = _profile(S, t, C, t_half if it == 0 else band, sigma)
        wmax = np.percentile(np.where(valid, w, 0.0), 98)
        if not wmax > 0.2 * body.r_max_px:
            return Detection(reason="not_found")
        sel = valid & (w > 0.5 * wmax)
        if sel.sum() < 5:
            return Detection(reason="not_found")
        a, b = _line_fit(s[sel], tc[sel], w[sel])
        c, e = _move_axis(c, e, a, b)
    # pass 2: the shading of a round body biases intensity centroids toward
    # its darker (or brighter) side; the midpoints of its two edges do not
    # depend on the shading. Edges are searched near the fitted silhouette.
    gn_iter = 6 if fast else 10
    rv0 = False
    for it in range(1 if fast else 2):
        S, s, t = sample_strip(src, origin, c, e, (-s_half, s_half), t_half, polarity=polarity)
        w, tc, valid = _profile(S, t, C, band, sigma)
        if fast:
            fits = [(fit_profile(body, s, w, valid, False, False, init=inits[False],
                                 max_iter=gn_iter), False)]
        else:
            fwd = fit_profile(body, s, w, valid, reverse=False, fix_scale=False)
            rev = fit_profile(body, s, w, valid, reverse=True, fix_scale=False)
            fits = [(fwd, False), (rev, True)]
        fits = [fr for fr in fits if fr[0] is not None]
        if not fits:
            return Detection(reason="not_found")
        f0, rv0 = min(fits, key=lambda o: o[0].cost)
        inits = {rv0: (f0.s_tail, f0.scale, f0.amp),
                 not rv0: (f0.s_tail + (-1 if rv0 else 1) * f0.scale * L, f0.scale, f0.amp)}
        r_exp = _expected_radius(body, s, f0.s_tail, f0.scale, rv0)
        mid, strength = _edge_midpoints(S, t, r_exp)
        sel = valid & (r_exp > 3.0) & (strength > 0)
        if sel.sum() < 5:
            break
        a, b = _line_fit(s[sel], mid[sel], strength[sel])
        c, e = _move_axis(c, e, a, b)
        if abs(a) < 0.02 and abs(b) < 1e-4:
            break
    S, s, t = sample_strip(src, origin, c, e, (-s_half, s_half), t_half, polarity=polarity)
    st0, sc0, _ = inits[rv0]
    r_exp = _expected_radius(body, s, st0, sc0, rv0)
    w, tc, valid = _profile(S, t, C, band, sigma, r_exp=r_exp, s=s)
    # the axis moved by a fraction of a pixel: the fits restart from the last ones
    fwd = fit_profile(body, s, w, valid, reverse=False, fix_scale=False, init=inits[False],
                      max_iter=gn_iter)
    rev = None if fast else fit_profile(body, s, w, valid, reverse=True, fix_scale=False,
                                        init=inits[True], max_iter=gn_iter)
    if fwd is None and rev is None:
        return Detection(reason="not_found")

    def ends(fit: ProfileFit, reverse: bool):
        sh = fit.s_tail - fit.scale * L if reverse else fit.s_tail + fit.scale * L
        return c + fit.s_tail * e, c + sh * e

    # orientation: profile first, continuity in time when the profile is unsure
    opts = []
    for f, rv in ((fwd, False), (rev, True)):
        if f is not None:
            opts.append((f, rv))
    opts.sort(key=lambda o: o[0].cost)
    margin = (opts[1][0].cost / max(opts[0][0].cost, 1e-9)) if len(opts) == 2 else np.inf
    best, rv = opts[0]
    by_continuity = fast
    if head_prior is not None and len(opts) == 2 and margin < 1.5:
        by_continuity = True
        d_best = np.hypot(*(ends(best, rv)[1] - head_prior))
        d_other = np.hypot(*(ends(*opts[1])[1] - head_prior))
        if d_other < d_best:
            best, rv = opts[1]
            margin = 1.0 / margin
    s_h = best.s_tail - best.scale * L if rv else best.s_tail + best.scale * L
    best = _face_refined(best, src, c, e, body, s_h, rv)
    tail, head = ends(best, rv)
    s_t = best.s_tail
    return _finish(ctx, body, best, tail, head, s, valid, s_t, s_h, polarity, C, margin,
                   by_continuity, w, rv, refit=lambda: fit_profile(body, s, w, valid, reverse=rv,
                                                                fix_scale=True),
                   ends=lambda f: ends(f, rv))


def _face_refined(fit: ProfileFit, src, c: np.ndarray, e: np.ndarray, body: BodyModel,
                  s_h: float, reverse: bool) -> ProfileFit:
    """The fit with its tail station moved onto the stern face where the face is in view.

    The width-profile fit places the tail from the whole narrowing profile
    (face and stern cone) through a coverage that rests on the modelled
    shading; :func:`face_station` places the face itself. The head station
    ``s_h`` stays, so the scale (length) follows.
    """
    import dataclasses

    sf = face_station(src, c, e, fit.s_tail, body.r_tail_px * fit.scale)
    if sf is None or not abs(sf - fit.s_tail) < FACE_REACH:
        return fit
    return dataclasses.replace(fit, s_tail=sf, scale=abs(s_h - sf) / body.length_px)


# relative length below which a body with both ends in view is checked for an
# end cut off by the edge of the view (LENGTH_TOL of the under-water method)
SHORT_TOL = 0.02


def _finish(ctx: FrameContext, body: BodyModel, best: ProfileFit, tail, head, s, valid, s_t,
            s_h, polarity, C, margin, by_continuity, w, rv, refit=None, ends=None) -> Detection:
    """Visibility, flags and the partly-visible refit shared by both paths."""
    L = body.length_px

    def col_valid(s0: float, inward: float) -> bool:
        # the end and 3 px of body behind it usable, and 1 px beyond it
        x = inward * (s - s0)
        near = (x >= -1.0) & (x <= 3.0)
        return bool(near.any() and valid[near].all()) and s[0] <= s0 <= s[-1]

    inward = 1.0 if s_h > s_t else -1.0
    tail_seen = col_valid(s_t, inward)
    head_seen = col_valid(s_h, -inward)
    vis = visible_fraction(ctx, tail, head)
    if best.scale < 1.0 - SHORT_TOL and tail_seen and head_seen:
        # short, with both ends in view: where the body at its known length
        # would reach out of view (the nose under the water line, a tail
        # beyond the border), that end is the edge of the view, not the body's
        u = (head - tail) / max(float(np.hypot(*(head - tail))), 1e-9)
        if visible_fraction(ctx, tail, tail + L * u) < 0.999:
            head_seen = False
        elif visible_fraction(ctx, head - L * u, head) < 0.999:
            tail_seen = False
    det = Detection(contrast=float(polarity * C), orientation_margin=float(margin))
    if vis < 0.999 or not (tail_seen and head_seen):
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
    det.length_px = float(best.scale * L)
    det.visible = vis
    det.fit_rms = float(best.rms / (2.0 * body.r_max_px))
    if det.reason == "partly_visible":
        det.ok = False
        if det.fit_rms > ctx.min_fit_quality:
            det.reason = "poor_fit"   # measured, but the profile does not fit: unreliable
    elif det.fit_rms > ctx.min_fit_quality or not 0.6 < best.amp < 1.6:
        det.reason = "poor_fit"
    elif abs(best.scale - 1.0) > 0.05:
        det.reason = "length_mismatch"
    elif margin < 1.05 and not by_continuity:
        det.reason = "orientation_unsure"
    else:
        det.ok = True
        det.reason = ""
    return det
