"""Under-water measurement: the body from its two silhouette edges, not its grey level.

Under water the body is seen against turbid water and a bright, speckled
bubble cloud that trails from it and overlaps it; the temporal background is
spoilt by the cloud and the body's grey level may lie between the water's and
the cloud's. What stays is the geometry of the silhouette:

1. **Coherent edges.** The frame is median filtered (5 x 5), which removes
   isolated bubble speckle but keeps a straight edge in place. Edges (Canny,
   thresholds from the frame's own gradient percentiles) are kept where the
   gradient direction is coherent over a window (structure tensor coherence):
   a silhouette edge is, speckle is not.
2. **Line pair.** Long straight segments (probabilistic Hough) are paired when
   they are parallel and ``2 R`` apart (the known diameter); the mid-line of
   the best pair is the axis estimate. Between frames the ends predicted from
   the last two measurements replace this search.
3. **Edge template along the axis.** In a strip aligned with the axis the
   ridge strength of the grey-level gradient across the axis (gradient minus
   its local mean across the axis, so uniform speckle texture scores zero) is
   summed at ``t = +-r(s - s_tail)`` of the known profile for every tail
   station ``s_tail`` and both orientations: the best station and orientation
   put the known silhouette on the edges (nose ogive, cylinder, truncated
   stern). Only columns in usable view count.
4. **Sub-pixel.** Per column the two edges are located to a fraction of a
   pixel near the template (steepest grey-level change); their midpoints give
   the axis (robust line fit), their distance the width ``w(s)``, which is
   fitted by the known width profile (:func:`pipeline.vision.detect.fit_profile`)
   with the length free (both ends in view) or fixed to the known length (one
   end out of view). Columns where an edge is hidden (bubbles in front of it)
   do not count. Where the flat stern face is in view, its steepest change
   along the axis places the tail; where it is not (hidden by bubbles, or an
   edge crossing it) and the fitted length is 1.5 px to 2 % off the known
   one, the tail follows from the nose and the known length, since bubbles
   along the stern cone drag the narrowing profile while the nose is in
   clear water. A steepest change further from that point than the fitted
   stern (by 1 px) is an edge in the bubbles, not the face.

5. **Checks and orientation.** A measurement counts only where most body
   columns in view have an edge on the fitted silhouette, and an end only
   where its narrowing profile does. Both orientations are measured; within
   a frame the profile and continuity choose, over the track the motion does
   (:func:`orient_by_motion`: the body moves nose first). Between frames
   the ends predicted from the last two measurements seed the measurement,
   kept only within ``PLAUSIBLE`` of the length of the prediction.

``cg_from`` of the result: ``ends`` (both ends measured),
``nose_and_length`` (the nose measured, the tail and CG from the known
length along the measured axis) or ``tail_and_length``.
"""

from __future__ import annotations

import numpy as np

from pipeline.vision.detect import (FACE_REACH, BodyModel, Detection, FrameContext, _line_fit,
                                    fit_profile, sample_strip, visible_fraction)
from pipeline.vision.detect import edges_sub as _edges_sub
from pipeline.vision.detect import face_station as _face_station

MEDIAN_KSIZE = 5          # px, speckle suppression (keeps straight edges in place)
RIDGE_WIN = 9             # px across the axis: local mean removed from the gradient
MIN_AXIS_FRACTION = 0.3   # visible fraction of the length needed for an axis
CYLINDER_WEIGHT = 0.2     # template weight of the cylinder columns
SUPPORT_PX = 1.0          # px, an edge within this of the fitted silhouette supports it
MIN_END_SUPPORT = 0.5     # the same for the columns of one shaped end (ogive, stern cone)
MIN_SUPPORT = 0.6         # share of supporting columns for a measurement to count
RANSAC_TRIES = 60
PAIR_APART = 0.25         # radii: two axis lines this far apart somewhere are two answers
REFINE_ITER = 8           # sub-pixel passes (edge search window follows the fit)
EDGE_WIN = 2.5            # px, edge search window about the fitted silhouette
PLAUSIBLE = 0.06          # both ends within this fraction of L of the prediction
END_VIEW_MARGIN = 0.5     # px beyond the expected silhouette in view for an end to count as seen
VIEW_MARGIN = 2.0         # px beyond the expected silhouette that must be in view for a column
TAIL_SLACK_PX = 1.5       # px: no stern face and the length off by more (up to LENGTH_TOL):
#                           the tail from the nose and the known length
FACE_SLACK_PX = 1.0       # px: a stern face this much further than the fit from the known
#                           length behind the nose is an edge in the bubbles
MOTION_MIN_PX = 1.0       # px between sampled frames: a track moving stern first by more is turned
LOST_AFTER = 3            # sampled frames without a measurement: the prediction is dropped
LENGTH_TOL = 0.02         # |measured / known length - 1| above which the length is refitted
END_MARGIN = 0.5          # px beyond an end that must be in view for the end to count as seen


def preprocess(gray: np.ndarray, usable_rows: tuple[float, float]) -> np.ndarray:
    """Median-filtered frame as float32, NaN outside the usable rows (+2 px margin)."""
    import cv2

    med = cv2.medianBlur(gray, MEDIAN_KSIZE).astype(np.float32)
    h = med.shape[0]
    lo = int(np.ceil(usable_rows[0])) + 2
    hi = int(np.floor(usable_rows[1])) - 1
    if lo > 0:
        med[:min(lo, h)] = np.nan
    if hi < h - 1:
        med[max(hi, 0):] = np.nan
    return med


def _coherence(gx: np.ndarray, gy: np.ndarray, sigma: float) -> np.ndarray:
    """Structure-tensor coherence of the gradient ``(gx, gy)`` over a Gaussian window ``sigma``.

    The tensor is averaged on a grid of half the resolution (2 x 2 blocks,
    window ``sigma / 2`` there) and brought back by bilinear interpolation:
    a window of several pixels does not need every pixel, and the full-size
    blur was most of the time of a search.
    """
    import cv2

    h, w = gx.shape
    half = ((w + 1) // 2, (h + 1) // 2)
    j = [cv2.GaussianBlur(cv2.resize(a * b, half, interpolation=cv2.INTER_AREA), (0, 0), sigma / 2)
         for a, b in ((gx, gx), (gy, gy), (gx, gy))]
    coh = np.sqrt((j[0] - j[1]) ** 2 + 4 * j[2] ** 2) / (j[0] + j[1] + 1e-6)
    return cv2.resize(coh, (w, h), interpolation=cv2.INTER_LINEAR)


def _segment_pairs(p0: np.ndarray, p1: np.ndarray, e: np.ndarray, R: float, L: float) -> list:
    """Axis estimates ``(center, direction, score)`` of segment pairs parallel and ``2 R`` apart.

    Segments ``p0 -> p1`` (unit directions ``e``) within 4 deg of each other,
    ``1.6 R`` to ``2.3 R`` apart across their mean direction and overlapping
    by ``0.1 L`` along it; all pairs at once, in the order ``(i, j), i < j``.
    """
    i, j = np.triu_indices(len(p0), 1)
    dot = np.einsum("ij,ij->i", e[i], e[j])
    keep = np.abs(dot) >= np.cos(np.radians(4.0))
    i, j, dot = i[keep], j[keep], dot[keep]
    ej = np.where((dot > 0)[:, None], e[j], -e[j])
    ea = e[i] + ej
    ea /= np.hypot(ea[:, 0], ea[:, 1])[:, None]
    n = np.stack([-ea[:, 1], ea[:, 0]], axis=1)

    def along(p, k):
        return np.einsum("ij,ij->i", p[k], ea)

    # separation across and overlap along the mean direction
    ti = np.einsum("ij,ij->i", 0.5 * (p0[i] + p1[i]), n)
    tj = np.einsum("ij,ij->i", 0.5 * (p0[j] + p1[j]), n)
    sep = np.abs(ti - tj)
    a0, a1 = along(p0, i), along(p1, i)
    b0, b1 = along(p0, j), along(p1, j)
    lo = np.maximum(np.minimum(a0, a1), np.minimum(b0, b1))
    hi = np.minimum(np.maximum(a0, a1), np.maximum(b0, b1))
    ov = hi - lo
    good = (1.6 * R < sep) & (sep < 2.3 * R) & (ov >= 0.1 * L)
    c = 0.5 * (lo + hi)[:, None] * ea + 0.5 * (ti + tj)[:, None] * n
    score = ov * (1.0 - np.abs(sep - 2 * R) / (2 * R))
    return [(c[k], ea[k], float(score[k])) for k in np.flatnonzero(good)]


def line_pair_axes(med: np.ndarray, body: BodyModel, max_out: int = 4):
    """Axis estimates ``(center, direction, score)`` from pairs of parallel edges 2R apart."""
    import cv2

    ok = np.isfinite(med)
    img = np.where(ok, med, np.nanmedian(med) if ok.any() else 0.0).astype(np.float32)
    g = cv2.GaussianBlur(img, (0, 0), 1.2)
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0)
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1)
    coh = _coherence(gx, gy, 4.0)
    mag = np.hypot(gx, gy)
    er = cv2.erode(ok.astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
    if not er.any():
        return []
    hi_t = float(np.percentile(mag[er], 97))
    if not hi_t > 0:
        return []
    edges = cv2.Canny(np.clip(gx, -32767, 32767).astype(np.int16),
                      np.clip(gy, -32767, 32767).astype(np.int16), 0.4 * hi_t, hi_t,
                      L2gradient=True)
    edges[~er | (coh < 0.6)] = 0
    L = body.length_px
    R = body.r_max_px
    lines = cv2.HoughLinesP(edges, 1, np.pi / 720, max(20, int(0.08 * L)),
                            minLineLength=max(20.0, 0.12 * L), maxLineGap=max(5.0, 0.02 * L))
    if lines is None:
        return []
    segs = lines.reshape(-1, 4).astype(float)[:80]
    p0, p1 = segs[:, :2], segs[:, 2:]
    d = p1 - p0
    ln = np.hypot(d[:, 0], d[:, 1])
    e = d / ln[:, None]
    out = _segment_pairs(p0, p1, e, R, L)
    # one edge may be invisible (the body's dark side against dark water, its
    # lit side against the bright cloud): a long single edge gives two axis
    # candidates, R to either side, scored below any pair
    for i in np.argsort(-ln)[:4]:
        if ln[i] < 0.2 * L:
            break
        n = np.array([-e[i][1], e[i][0]])
        mid = 0.5 * (p0[i] + p1[i])
        for sgn in (1.0, -1.0):
            out.append((mid + sgn * R * n, e[i].copy(), float(0.25 * ln[i])))
    out.sort(key=lambda o: -o[2])
    # keep distinct axes only
    kept = []
    for c, ea, sc in out:
        if all(np.hypot(*(c - k[0])) > R or abs(ea @ k[1]) < 0.99 for k in kept):
            kept.append((c, ea, sc))
        if len(kept) >= max_out:
            break
    return kept


def _ridge(S: np.ndarray):
    """|dS/dt| between rows and its excess over the local mean across the axis."""
    from scipy.ndimage import uniform_filter1d

    G = np.abs(np.diff(S, axis=0))
    G = np.nan_to_num(G, nan=0.0)
    G = uniform_filter1d(G, 3, axis=1, mode="nearest")   # straight edges persist along s
    Gr = G - uniform_filter1d(G, RIDGE_WIN, axis=0, mode="nearest")
    return G, np.maximum(Gr, 0.0)


def _pair_axes(Gr: np.ndarray, tg0: float, s: np.ndarray, colv: np.ndarray, R: float,
               reach: int = 16) -> list:
    """Axis corrections ``t = a + b s`` from edge pairs exactly ``2 R`` apart.

    Per strip column the offset ``d`` (integer steps within ``reach`` px,
    parabola refined) with the strongest pair of ridges at ``d - R`` and
    ``d + R`` is the centre of the cylinder there; a robust line through the
    offsets of the strongest columns corrects position and angle. The pair
    is scored two ways: by the sum of its two ridge strengths (an edge
    hidden by bubbles leaves the other one counting) and by the weaker of
    the two (a pair needs both edges: a bright highlight along the body
    next to the water otherwise beats the faint true pair). Returns the
    sum's line, and the other one too where they lie more than
    ``PAIR_APART`` radii apart on the columns that carried the sum's line
    (the caller measures on both and keeps the better fit); an empty list
    when too few columns carry a pair.
    """
    from scipy.ndimage import maximum_filter1d

    nrow, ns = Gr.shape
    Gd = maximum_filter1d(Gr, 3, axis=0)
    d = np.arange(-reach, reach + 1)
    i_hi = np.clip(np.rint(d + R - tg0 - 0.5).astype(int), 0, nrow - 1)
    i_lo = np.clip(np.rint(d - R - tg0 - 0.5).astype(int), 0, nrow - 1)
    hi, lo = Gd[i_hi], Gd[i_lo]                  # (nd, ns)
    res_sum = _pair_line(hi + lo, d, s, colv)
    if res_sum is None:
        return []
    ab_sum, sel = res_sum
    res_min = _pair_line(np.minimum(hi, lo), d, s, colv)
    if res_min is None:
        return [ab_sum]
    ab_min = res_min[0]
    # on the columns whose pairs carried the sum's line (the body's, mostly)
    # lines within a quarter radius agree, and the sum's stands
    apart = np.abs((ab_sum[0] - ab_min[0]) + (ab_sum[1] - ab_min[1]) * s[sel])
    if apart.max() < PAIR_APART * R:
        return [ab_sum]
    return [ab_sum, ab_min]


def _pair_line(P: np.ndarray, d: np.ndarray, s: np.ndarray, colv: np.ndarray):
    """The line ``t = a + b s`` through the best pair offsets of score ``P`` (nd, ns).

    Returns ((a, b), the columns whose pairs were used), or None.
    """
    ns = P.shape[1]
    k = np.argmax(P, axis=0)
    cols = np.arange(ns)
    best = P[k, cols]
    km, kp = np.clip(k - 1, 0, d.size - 1), np.clip(k + 1, 0, d.size - 1)
    den = P[km, cols] - 2 * best + P[kp, cols]
    off = np.where(den < 0, 0.5 * (P[km, cols] - P[kp, cols]) / np.where(den < 0, den, -1), 0.0)
    dd = d[k] + np.clip(off, -0.5, 0.5)
    # a pair is distinct when it beats the column's typical pair score
    typ = np.median(P, axis=0)
    strength = (best - typ) * colv
    good = strength > 0
    if good.sum() < 10:
        return None
    thr = np.percentile(strength[good], 50)
    sel = strength >= thr
    if sel.sum() < 10:
        return None
    # RANSAC (fixed seed): the cylinder columns lie on one line; columns
    # at the ends or in the cloud give scattered offsets
    idx = np.flatnonzero(sel)
    rng = np.random.default_rng(0)
    best_ab, best_sup = None, -1.0
    for _ in range(RANSAC_TRIES):
        i, j = rng.choice(idx, 2, replace=False)
        if abs(s[j] - s[i]) < 0.1 * idx.size:
            continue
        bb = (dd[j] - dd[i]) / (s[j] - s[i])
        aa = dd[i] - bb * s[i]
        sup = float(strength[sel][np.abs(dd[sel] - aa - bb * s[sel]) < 1.5].sum())
        if sup > best_sup:
            best_ab, best_sup = (aa, bb), sup
    if best_ab is None:
        return None
    a, b = best_ab
    for _ in range(2):
        inl = sel & (np.abs(dd - a - b * s) < 1.5)
        if inl.sum() < 10:
            return None
        a, b = _line_fit(s[inl], dd[inl], strength[inl])
    return (a, b), sel


def _template_search(body: BodyModel, Gr: np.ndarray, tg0: float, s: np.ndarray,
                     colv: np.ndarray, reverse: bool, window: tuple[float, float] | None):
    """Score of the known edge template for every integer tail station (one orientation).

    The score of station ``j0`` is the sum over template points ``u`` of the
    ridge strength at ``t = +-r(u)``, column ``j0 + u`` (``j0 - u`` with
    ``reverse``): per strip row a correlation of that row with the template
    points falling on it, all stations at once by FFT. Returns (stations
    s_tail, score per station).
    """
    from scipy import fft
    from scipy.ndimage import maximum_filter1d

    L = body.length_px
    nrow, ns = Gr.shape
    Gd = maximum_filter1d(Gr, 3, axis=0)   # tolerate an axis a pixel off
    Gd *= colv[None, :]
    u = np.arange(0, int(np.ceil(L)) + 1)
    r = 0.5 * body.width(u.astype(float))
    use = r > 1.5
    u, r = u[use], r[use]
    # the cylinder is the same in both orientations and along the axis: the
    # shaped ends (ogive, stern cone) carry the station and the orientation
    wu = np.where(r < 0.97 * body.r_max_px, 1.0, CYLINDER_WEIGHT)
    i_hi = np.clip(np.rint(r - tg0 - 0.5).astype(int), 0, nrow - 1)
    i_lo = np.clip(np.rint(-r - tg0 - 0.5).astype(int), 0, nrow - 1)
    K = np.zeros((nrow, int(u[-1]) + 1 if u.size else 1))
    np.add.at(K, (i_hi, u), wu)
    np.add.at(K, (i_lo, u), wu)
    rows = np.flatnonzero(K.any(axis=1))
    n = fft.next_fast_len(ns + K.shape[1], real=True)
    FG = fft.rfft(Gd[rows], n, axis=1)
    FK = fft.rfft(K[rows], n, axis=1)
    # station j0: sum_u K[u] Gd[j0 + u] (correlation), or Gd[j0 - u] (convolution)
    score = fft.irfft((FG * (FK if reverse else np.conj(FK))).sum(axis=0), n)[:ns]
    j_lo, j_hi = 0, ns - 1
    if window is not None:
        j_lo = max(0, int(np.floor(window[0] - s[0])))
        j_hi = min(ns - 1, int(np.ceil(window[1] - s[0])))
    j0 = np.arange(j_lo, j_hi + 1)
    return s[0] + j0, score[j0]


def _end_offsets(body: BodyModel, Gr: np.ndarray, tg0: float, s: np.ndarray,
                 colv: np.ndarray, s_t: float, scale: float, reach: float = 12.0):
    """Best shift [px] along the axis of each shaped end (tail part, nose part).

    The edge template of the stern (u < L/2) and of the nose (u > L/2),
    without the cylinder, is slid by integer steps within ``reach`` px over
    the ridge strength ``Gr``; the maximum is refined by a parabola. Returns
    (tail shift or None, nose shift or None): None when that end has too
    few columns in view.
    """
    from scipy.ndimage import maximum_filter1d

    L = body.length_px
    nrow, ns = Gr.shape
    Gd = maximum_filter1d(Gr, 3, axis=0) * colv[None, :]
    u = np.arange(0.0, np.ceil(L) + 1.0, 0.5)
    r = 0.5 * scale * body.width(u)
    out = []
    for part in (u < 0.5 * L, u >= 0.5 * L):
        use = part & (r > 1.5) & (r < 0.97 * body.r_max_px)
        if use.sum() < 4:
            out.append(None)
            continue
        uu, rr = u[use], r[use]
        i_hi = np.clip(np.rint(rr - tg0 - 0.5).astype(int), 0, nrow - 1)
        i_lo = np.clip(np.rint(-rr - tg0 - 0.5).astype(int), 0, nrow - 1)
        offs = np.arange(-reach, reach + 1.0)
        # every shift at once: (shift, template point) column indices
        j = np.rint(s_t + offs[:, None] + scale * uu[None, :] - s[0]).astype(int)
        inb = (j >= 0) & (j < ns)
        jc = np.clip(j, 0, ns - 1)
        n_in = inb.sum(axis=1)
        cv_in = (colv[jc] * inb).sum(axis=1) / np.maximum(n_in, 1)
        sums = ((Gd[i_hi[None, :], jc] + Gd[i_lo[None, :], jc]) * inb).sum(axis=1)
        sc = np.where((n_in / uu.size >= 0.9) & (cv_in >= 0.9), sums, -np.inf)
        k = int(np.argmax(sc))
        if not np.isfinite(sc[k]):
            out.append(None)
            continue
        d = offs[k]
        if 0 < k < offs.size - 1 and np.isfinite(sc[k - 1]) and np.isfinite(sc[k + 1]):
            den = sc[k - 1] - 2 * sc[k] + sc[k + 1]
            if den < 0:
                d += float(np.clip(0.5 * (sc[k - 1] - sc[k + 1]) / den, -0.5, 0.5))
        out.append(float(d))
    return out[0], out[1]


class UnderwaterTracker:
    """Frame-by-frame under-water measurement (module doc), with prediction in time."""

    def __init__(self, ctx: FrameContext):
        self.ctx = ctx
        # [(k, head_px, tail_px, other)] of the last trusted measurements;
        # ``other`` the (head, tail) of the other orientation's fit, or None
        self.last: list = []
        self.misses = 0        # sampled frames without a measurement since the last one
        self.lost: list = []   # the last measurements before the track was lost

    def predict(self, k: int):
        return self._predict_from(self.last, k)

    @staticmethod
    def _predict_from(last: list, k: int):
        if not last:
            return None
        if len(last) == 1:
            return last[-1][1], last[-1][2]
        (k1, h1, t1, _), (k2, h2, t2, _) = last[-2], last[-1]
        if float((h1 - t1) @ (h2 - t2)) < 0:
            # measured the other way round (the motion settles it at the
            # end): the same end follows the same end
            h1, t1 = t1, h1
        a = (k - k2) / (k2 - k1)
        if a > 6:
            return h2, t2
        return h2 + a * (h2 - h1), t2 + a * (t2 - t1)

    def step(self, k: int, gray: np.ndarray) -> Detection:
        """Measure frame ``k`` (grey uint8): prediction first, else the line-pair search."""
        ctx = self.ctx
        body = ctx.body
        med = preprocess(gray, ctx.usable_rows)
        if self._moving_stern_first():
            self._turn_round()
        pred = self.predict(k)
        if pred is not None:
            h, t = pred
            det = self.measure(med, gray, (h + t) / 2.0, h - t, head_prior=h, window=True)
            if det.head_px is not None and not self._plausible(det, pred) \
                    and det.alt is not None and self._plausible(det.alt, pred):
                det = _swap(det)
            if det.head_px is not None and self._plausible(det, pred):
                return self._accept(k, det)
        best = None
        for c, e, _ in line_pair_axes(med, body):
            det = self.measure(med, gray, c, e, head_prior=None if pred is None else pred[0],
                               window=False)
            if det.head_px is None:
                continue
            if pred is not None and len(self.last) >= 2 and not self._plausible(det, pred):
                if det.alt is None or not self._plausible(det.alt, pred):
                    continue
                det = _swap(det)
            if pred is None and self.lost and not det.ok:
                # afresh after a loss: a body measured in part is kept only
                # near where the old track would be (one end of a body leaving
                # the picture is easily taken for the other)
                old = self._predict_from(self.lost, k)
                if not self._plausible(det, old):
                    if det.alt is None or not self._plausible(det.alt, old):
                        continue
                    det = _swap(det)
            key = (det.ok, det.cg_from != "", -det.fit_rms if np.isfinite(det.fit_rms) else -9)
            if best is None or key > best[0]:
                best = (key, det)
        if best is not None:
            return self._accept(k, best[1])
        self.misses += 1
        if self.misses >= LOST_AFTER and self.last:
            # lost: a prediction from measurements this old holds the search
            # to the wrong place; start afresh from the line pairs
            self.lost, self.last = self.last, []
        return Detection(reason="not_found")

    def _moving_stern_first(self) -> bool:
        """The last two measurements moved backwards along their axis (by MOTION_MIN_PX).

        A body under water moves nose first (:func:`orient_by_motion`); a
        track that moves stern first was measured the wrong way round, where
        the width profile could not tell the ends apart (bubbles, noise).
        """
        if len(self.last) < 2:
            return False
        (_, h1, t1, _), (_, h2, t2, _) = self.last[-2], self.last[-1]
        u = h2 - t2
        if float((h1 - t1) @ u) <= 0:
            return False
        u = u / np.hypot(*u)
        return float(((h2 + t2) - (h1 + t1)) @ u) / 2.0 < -MOTION_MIN_PX

    def _turn_round(self) -> None:
        """The track's measurements in their other orientation (its fit where there is one)."""
        turned = []
        for k, h, t, other in self.last:
            if other is not None:
                turned.append((k, other[0], other[1], (h, t)))
            else:
                turned.append((k, t, h, None))
        self.last = turned

    def _plausible(self, det: Detection, pred) -> bool:
        h, t = pred
        tol = PLAUSIBLE * self.ctx.body.length_px
        return bool(np.hypot(*(det.head_px - h)) < tol and np.hypot(*(det.tail_px - t)) < tol)

    def _accept(self, k: int, det: Detection) -> Detection:
        if det.ok or det.cg_from:
            other = None if det.alt is None or det.alt.head_px is None else (
                det.alt.head_px, det.alt.tail_px)
            self.last = self.last[-1:] + [(k, det.head_px, det.tail_px, other)]
            self.misses = 0
            self.lost = []
        return det

    def measure(self, med, gray, center, direction, head_prior=None, window=False) -> Detection:
        """Measure around an axis estimate; ``window``: the estimate is a prediction
        (center = mid-point of predicted head and tail, direction tail -> head)."""
        ctx = self.ctx
        body = ctx.body
        L = body.length_px
        R = body.r_max_px
        e = np.asarray(direction, float)
        e = e / np.hypot(*e)
        c = np.asarray(center, float)
        s_half = L + 2 * R + 8 if not window else 0.5 * L + 0.3 * L
        t_half = 1.6 * R + 10
        # pass 1: template along the axis (both orientations)
        S, s, t = sample_strip(med, (0, 0), c, e, (-s_half, s_half), t_half)
        colv = np.isfinite(S).all(axis=0).astype(float)
        if colv.sum() < 0.1 * L:
            return Detection(reason="not_found")
        _, Gr = _ridge(S)
        tg0 = t[0] + 0.5
        lines = _pair_axes(Gr, tg0, s, colv, R)
        if not lines:
            return self._measure_on(med, gray, c, e, S, s, t, colv, Gr, head_prior, window)
        dets = []
        for ab in lines:
            # re-sample on the corrected axis
            n = np.array([-e[1], e[0]])
            c2 = c + ab[0] * n
            ang = np.arctan(ab[1])
            e2 = np.cos(ang) * e + np.sin(ang) * n
            S, s, t = sample_strip(med, (0, 0), c2, e2, (-s_half, s_half), t_half)
            colv = np.isfinite(S).all(axis=0).astype(float)
            _, Gr = _ridge(S)
            dets.append(self._measure_on(med, gray, c2, e2, S, s, t, colv, Gr, head_prior,
                                         window))
        # two axis lines (module doc, step 3): the better measurement, the
        # first on a tie (max keeps the first of equal keys)
        return max(dets, key=_quality)

    def _measure_on(self, med, gray, c, e, S, s, t, colv, Gr, head_prior, window) -> Detection:
        """Steps 4-5 of the module doc on the strip ``S`` sampled along axis (c, e)."""
        body = self.ctx.body
        L = body.length_px
        tg0 = t[0] + 0.5
        res = {}
        for rv in (False, True):
            win = None
            if window:
                # predicted tail at s = -L/2 (head toward +s)
                st_pred = -0.5 * L if not rv else 0.5 * L
                win = (st_pred - 0.15 * L, st_pred + 0.15 * L)
            st, sc = _template_search(body, Gr, tg0, s, colv, rv, win)
            if st.size == 0:
                continue
            i = int(np.argmax(sc))
            res[rv] = (float(st[i]), float(sc[i]))
        if not res:
            return Detection(reason="not_found")
        order = sorted(res, key=lambda r_: -res[r_][1])
        rv = order[0]
        margin = (res[order[0]][1] / max(res[order[1]][1], 1e-9)) if len(order) == 2 else np.inf
        if head_prior is not None and len(order) == 2 and margin < 1.3:
            hp = []
            for r_ in order:
                sh = res[r_][0] + (-L if r_ else L)
                hp.append(np.hypot(*(c + sh * e - head_prior)))
            if hp[1] < hp[0]:
                rv = order[1]
                margin = 1.0 / max(margin, 1e-9)
        # both orientations are measured: the motion along the track decides
        # in the end (:func:`orient_by_motion`), the profile and continuity here
        cands = [rv, not rv]
        outs = []
        for r_ in cands:
            e_r = -e if r_ else e
            st_r = -res[r_][0] if r_ else res[r_][0]
            o = self._refine(gray, med, c, e_r, st_r)
            if o is not None:
                outs.append((o, r_))
        if not outs:
            return Detection(reason="not_found")
        if len(outs) == 2:
            # the shaped ends decide: the width profile of the wrong
            # orientation fits the measured edge widths much worse
            outs.sort(key=lambda o: -o[0][4].match)
            margin = outs[0][0][4].match / max(outs[1][0][4].match, 1e-3)
            if head_prior is not None and margin < 1.3:
                hp = [np.hypot(*(o[0][0] + (o[0][1] + o[0][2] * L) * o[0][3] - head_prior))
                      for o in outs]
                if hp[1] < hp[0]:
                    outs.reverse()
                    margin = 1.0 / max(margin, 1e-9)
        dets = [self._detection(o[0], margin if i == 0 else 1.0 / max(margin, 1e-9), head_prior)
                for i, o in enumerate(outs)]
        if len(dets) == 2 and dets[0].head_px is None and dets[1].head_px is not None:
            # the orientation whose shaped ends matched better has no end on
            # the outline at all (bubbles next to an end can do that): the
            # other one stands, and nothing competes with it
            dets = [self._detection(outs[1][0], np.inf, head_prior), dets[0]]
        det = dets[0]
        if len(dets) == 2 and dets[1].head_px is not None:
            det.alt = dets[1]
        return det

    def _detection(self, o, margin, head_prior) -> Detection:
        """Flags, visibility and ``cg_from`` of one refined orientation."""
        ctx = self.ctx
        body = ctx.body
        L = body.length_px
        R = body.r_max_px
        c, s_t, scale, e, fit, s, colv = o
        tail = c + s_t * e
        head = c + (s_t + scale * L) * e
        det = Detection(orientation_margin=float(margin))
        det.visible = visible_fraction(ctx, tail, head)
        # in view: the fitted silhouette about the end lies in the picture and
        # under the surface; seen: its narrowing profile is on the edges too
        tail_in = self._seen(s, colv, s_t, +1.0)
        head_in = self._seen(s, colv, s_t + scale * L, -1.0)
        det.fit_rms = float(fit.rms / (2.0 * R))
        det.length_px = float(scale * L)
        det.support = fit.support
        tail_seen = tail_in and fit.sup_tail >= MIN_END_SUPPORT
        head_seen = head_in and fit.sup_head >= MIN_END_SUPPORT
        # an end in view whose outline finds no edges (bubbles in front of
        # it) is hidden, not out of view
        hidden = (tail_in and not tail_seen) or (head_in and not head_seen)
        if not (tail_seen or head_seen):
            det.reason = "end_hidden" if hidden else "no_end_visible"
            return det
        if fit.support < MIN_SUPPORT:
            det.reason = "no_support"
            return det
        if det.visible < MIN_AXIS_FRACTION:
            det.reason = "too_little_visible"
            return det
        det.head_px, det.tail_px = head, tail
        if det.visible >= 0.999 and tail_seen and head_seen:
            det.cg_from = "ends"
            if det.fit_rms > ctx.min_fit_quality or not 0.6 < fit.amp < 1.6:
                det.reason = "poor_fit"
            elif abs(scale - 1.0) > LENGTH_TOL:
                det.reason = "length_mismatch"
            elif margin < 1.05 and head_prior is None and det.alt is None:
                det.reason = "orientation_unsure"
            else:
                det.ok = True
                det.reason = ""
            return det
        det.cg_from = "nose_and_length" if head_seen else "tail_and_length"
        det.reason = "end_hidden" if det.visible >= 0.999 and hidden else "partly_visible"
        if det.fit_rms > ctx.min_fit_quality:
            det.reason = "poor_fit"
            det.cg_from = ""
        return det

    def _refine(self, gray, med, c, e, s_t):
        """Pass 2 (module doc, step 4) for one orientation (head toward +s)."""
        import cv2

        body = self.ctx.body
        L = body.length_px
        R = body.r_max_px
        t_half = 1.6 * R + 10
        scale = 1.0
        # pass 2: sub-pixel edges on a lightly smoothed frame, axis and width
        src = self._smoothed(gray, med)
        # the median filter of pass 1 cuts off the thin nose tip: each shaped
        # end is first re-placed on the edges of the unfiltered frame
        S, s, t = sample_strip(src, (0, 0), c, e, (s_t - 2 * R - 20, s_t + L + 2 * R + 20), t_half)
        _, Gr = _ridge(S)
        colv0 = np.isfinite(S).all(axis=0).astype(float)
        dt_, dn_ = _end_offsets(body, Gr, t[0] + 0.5, s, colv0, s_t, scale)
        if dt_ is not None and dn_ is not None:
            s_t, scale = s_t + dt_, (scale * L + dn_ - dt_) / L
        elif dt_ is not None:
            s_t += dt_
        elif dn_ is not None:
            s_t += dn_
        st = self._iterate(src, c, e, s_t, scale, REFINE_ITER, fix=False)
        if st is None:
            return None
        if st["full"] and abs(st["scale"] - 1.0) > LENGTH_TOL:
            # both ends in view but the length far off the known one: one end
            # slid along the axis (onto a bubble trail that continues the
            # outline, say); refit at the known length from either end, each
            # on the edges sampled for its own extent (the columns of the
            # long fit would count the trail as body for both), and keep
            # the better fit
            best = None
            for s0 in (st["s_t"], st["s_t"] + (st["scale"] - 1.0) * L):
                cand = self._iterate(src, st["c"], st["e"], s0, 1.0, 3, fix=True)
                if cand is not None and (best is None or cand["fit"].rms < best["fit"].rms):
                    best = cand
            if best is not None:
                st = best
        c, e, s_t, scale, fit = st["c"], st["e"], st["s_t"], st["scale"], st["fit"]
        s, colv, lo, hi = st["s"], st["colv"], st["lo"], st["hi"]
        ok_lo, ok_hi, strong, ax_t = st["ok_lo"], st["ok_hi"], st["strong"], st["ax_t"]
        # the flat stern face is an edge across the axis: where it is in view
        # its steepest change along the axis places the tail directly
        sf = _face_station(src, c, e, s_t, body.r_tail_px * scale)
        s_h = s_t + scale * L
        head_seen = self._seen(s, st["colv_end"], s_h, -1.0)
        if sf is not None and head_seen \
                and abs(sf - (s_h - L)) > abs(s_t - (s_h - L)) + FACE_SLACK_PX:
            # a steepest change further from the known length behind the
            # nose than the fitted stern: an edge in the bubbles, not the face
            sf = None
        fit.face_off = float("nan")   # stern face found: its distance from nose - L [px]
        if sf is not None and abs(sf - s_t) < FACE_REACH:
            fit.face_off = float(sf - (s_h - L)) if head_seen else 0.0
            if head_seen:
                scale = (s_h - sf) / L
            s_t = sf
        elif TAIL_SLACK_PX < abs(scale - 1.0) * L <= LENGTH_TOL * L and head_seen:
            # no stern face found (hidden by bubbles, or a crossing edge): the
            # stern rests on the narrowing profile alone, which bubbles along
            # the stern cone can drag; with the length that far off, the tail
            # follows from the nose and the known length
            s_t += (scale - 1.0) * L
            scale = 1.0
        # orientation evidence: the share of the shaped-end columns in view
        # (ogive, stern cone) whose two edges lie on the fitted profile
        r_exp = 0.5 * scale * body.width((s - s_t) / scale)
        ends_c = colv & (r_exp > 2.5) & (r_exp < 0.97 * R)
        match = float((strong & ends_c).sum() / max(ends_c.sum(), 1))
        fit.match = match
        # support: share of the body columns in view whose edge lies on the
        # fitted silhouette (the better side: one side may show no contrast)
        body_c = colv & (r_exp > 2.5)
        nb = max(int(body_c.sum()), 1)
        on_lo = ok_lo & (np.abs((ax_t - lo) - r_exp) < SUPPORT_PX)
        on_hi = ok_hi & (np.abs((hi - ax_t) - r_exp) < SUPPORT_PX)
        fit.support = float(max((on_lo & body_c).sum(), (on_hi & body_c).sum()) / nb)
        # each shaped end on its own (an end placed on the cylinder finds
        # edges at the full radius, not on its narrowing profile)
        u_rel = (s - s_t) / (scale * L)
        on_any = on_lo | on_hi
        for name, part in (("sup_tail", u_rel < 0.5), ("sup_head", u_rel >= 0.5)):
            cols = ends_c & part
            setattr(fit, name, float((on_any & cols).sum() / cols.sum()) if cols.sum() >= 4
                    else float("nan"))
        return c, s_t, scale, e, fit, s, st["colv_end"]   # ends judged in view by colv_end

    def _smoothed(self, gray, med):
        """The lightly smoothed frame of pass 2, NaN where ``med`` is; once per frame."""
        import cv2

        cached = getattr(self, "_smooth", None)
        if cached is not None and cached[0] is gray and cached[1] is med:
            return cached[2]
        src = cv2.GaussianBlur(gray, (0, 0), 1.0).astype(np.float32)
        src[~np.isfinite(med)] = np.nan
        self._smooth = (gray, med, src)   # holds the arrays: their identity stays theirs
        return src

    def _iterate(self, src, c, e, s_t, scale, n_iter, fix):
        """Sub-pixel passes of :meth:`_refine` from tail station ``s_t`` and ``scale``.

        Each pass samples the edges for the current extent, refits the axis
        and then the width profile (at the known length with ``fix`` or
        when an end is out of view). Returns the last pass's state (axis,
        stations, fit, edges) or None when too few edges were found.
        """
        body = self.ctx.body
        L = body.length_px
        R = body.r_max_px
        t_half = 1.6 * R + 10
        fit = full = None
        for it in range(n_iter):
            S, s, t = sample_strip(src, (0, 0), c, e, (s_t - 2 * R - 6, s_t + scale * L + 2 * R + 6),
                                   t_half)
            u = (s - s_t) / scale
            r_exp = 0.5 * scale * body.width(u)
            fin = np.isfinite(S)
            need = np.abs(t)[:, None] <= r_exp[None, :] + VIEW_MARGIN
            colv = (fin | ~need).all(axis=0) & fin[np.argmin(np.abs(t))]
            # an end counts as in view with less room around it than a column
            # needs for its edges (a body just under the surface)
            need_end = np.abs(t)[:, None] <= r_exp[None, :] + END_VIEW_MARGIN
            colv_end = (fin | ~need_end).all(axis=0) & fin[np.argmin(np.abs(t))]
            (lo, glo, plo), (hi, ghi, phi) = _edges_sub(S, t, r_exp, EDGE_WIN)
            cyl = colv & (r_exp > 0.9 * R)
            if cyl.sum() < 5:
                cyl = colv & (r_exp > 3.0)
            if cyl.sum() < 5:
                return None
            # one threshold for both edges: an edge that is faint all along
            # (no contrast on that side) does not count anywhere
            thr = 0.3 * max(float(np.median(plo[cyl])), float(np.median(phi[cyl])), 1e-6)
            ok_lo = colv & (plo > thr)
            ok_hi = colv & (phi > thr)
            strong = ok_lo & ok_hi
            # axis points: edge midpoints where both edges show; on the
            # cylinder (radius known) a single edge gives the axis too
            on_cyl = r_exp >= 0.97 * R * scale
            one_lo = ok_lo & ~ok_hi & on_cyl
            one_hi = ok_hi & ~ok_lo & on_cyl
            sel = (strong & (r_exp > 3.0)) | one_lo | one_hi
            if sel.sum() < 10:
                return None
            mid = np.where(strong, 0.5 * (lo + hi), np.where(one_lo, lo + r_exp, hi - r_exp))
            wgt = np.where(strong, np.minimum(glo, ghi), 0.5 * np.maximum(glo * one_lo, ghi * one_hi))
            a, b = _line_fit(s[sel], mid[sel], wgt[sel])
            n = np.array([-e[1], e[0]])
            ang = np.arctan(b)
            c = c + a * n
            e = np.cos(ang) * e + np.sin(ang) * n
            # each edge on its own gives the half-width about the fitted axis
            # (bubbles in front of one edge leave the other one usable)
            ax_t = a + b * s
            ss = np.concatenate([s, s])
            ww = np.concatenate([np.where(ok_lo, 2.0 * (ax_t - lo), 0.0),
                                 np.where(ok_hi, 2.0 * (hi - ax_t), 0.0)])
            # only columns with an edge: a column beyond the fitted end that
            # is still body would be held at zero width and pin the end
            wv = np.concatenate([ok_lo & (r_exp > 2.0), ok_hi & (r_exp > 2.0)])
            tail_seen = self._seen(s, colv_end, s_t, +1.0)
            head_seen = self._seen(s, colv_end, s_t + scale * L, -1.0)
            full = tail_seen and head_seen
            if (fix or not full) and scale != 1.0:
                # one end out of view: the length is the known one (the
                # shift of the unseen end found above means nothing)
                if head_seen:
                    s_t += (scale - 1.0) * L
                scale = 1.0
            f = fit_profile(body, ss, ww, wv, reverse=False, fix_scale=fix or not full,
                            init=(s_t, scale, 1.0), max_iter=8)
            if f is None:
                return None
            fit = f
            moved = abs(f.s_tail - s_t) + abs(f.scale - scale) * L
            s_t, scale = f.s_tail, f.scale
            if moved < 0.05 and abs(a) < 0.05 and it >= 1:
                break
        if fit is None:
            return None
        return dict(c=c, e=e, s_t=s_t, scale=scale, fit=fit, full=full, s=s, colv=colv,
                    colv_end=colv_end, lo=lo, hi=hi, ok_lo=ok_lo, ok_hi=ok_hi,
                    strong=strong, ax_t=ax_t)

    @staticmethod
    def _seen(s, colv, s0, inward) -> bool:
        x = inward * (s - s0)
        near = (x >= -END_MARGIN) & (x <= 3.0)
        return bool(near.any() and colv[near].all()) and s[0] <= s0 <= s[-1]


def _quality(det: Detection) -> tuple:
    """Order of two measurements of one frame: ok, then measured, then with a CG.

    Ties keep the first (the sum-scored axis): where both lines give an ok
    measurement the sum's was the more accurate one in the bubble scenes.
    """
    return (det.ok, det.head_px is not None, det.cg_from != "")


def _swap(det: Detection) -> Detection:
    """The other orientation of a detection, carrying this one as its ``alt``."""
    alt = det.alt
    det.alt = None
    alt.alt = det
    return alt


def _seen_point(det: Detection) -> np.ndarray:
    if det.cg_from == "nose_and_length":
        return det.head_px
    if det.cg_from == "tail_and_length":
        return det.tail_px
    return 0.5 * (det.head_px + det.tail_px)


def orient_by_motion(dets: list) -> int:
    """Fix the orientation of whole runs of frames by the direction of motion.

    A body entering the water moves nose first: between two frames its
    measured point (the visible end, or the mid-point) moves along tail ->
    head. ``dets`` is the list of ``(frame, Detection)``; a run is a sequence
    of measured frames whose axis keeps its sense. Where the summed motion
    along the axis of a run is negative, every detection of the run is
    replaced by its other orientation (``Detection.alt``; a detection without
    one is dropped, ``reason = orientation_unsure``). Where the summed motion
    exceeds ``MOTION_MIN_PX`` either way, a detection flagged only for an
    orientation its width profile could not tell (``orientation_unsure``,
    both ends measured) is kept as measured (``ok``). Returns the number of
    detections swapped.
    """
    runs, cur = [], []
    prev = None
    for i, (k, d) in enumerate(dets):
        if d.head_px is None:
            if cur:
                runs.append(cur)
            cur, prev = [], None
            continue
        u = d.head_px - d.tail_px
        if prev is not None and float(u @ (prev.head_px - prev.tail_px)) < 0:
            runs.append(cur)
            cur = []
        cur.append(i)
        prev = d
    if cur:
        runs.append(cur)
    measured = [i for i, (_, d) in enumerate(dets) if d.head_px is not None]

    def motion(i, j, axis_of):
        # displacement of a common point from detection i to j along the axis
        # (tail -> head) of detection ``axis_of``; None without a common point
        di, dj, d = dets[i][1], dets[j][1], dets[axis_of][1]
        if di.head_px is None or dj.head_px is None or d.head_px is None:
            return None   # dropped above (measured the wrong way only)
        u = d.head_px - d.tail_px
        u = u / np.hypot(*u)
        if di.cg_from != dj.cg_from:
            return None   # a different end in view: no common point
        return float((_seen_point(dj) - _seen_point(di)) @ u)

    swapped = 0
    for run in runs:
        vote, pairs = 0.0, 0
        for i, j in zip(run[:-1], run[1:]):
            m = motion(i, j, i)
            if m is not None:
                vote, pairs = vote + m, pairs + 1
        if pairs == 0:
            # no two frames of the run share a point (a lone frame between
            # unmeasured ones, say): the motion of each of its frames with
            # both ends measured from the nearest such frames before and after
            # it (their mid-points do not depend on the orientation)
            ends = [i for i in measured if dets[i][1].cg_from == "ends"]
            for i in run:
                if dets[i][1].cg_from != "ends":
                    continue
                before = [j for j in ends if j < run[0]]
                after = [j for j in ends if j > run[-1]]
                for a, b in ((before[-1] if before else None, i), (i, after[0] if after else None)):
                    if a is not None and b is not None:
                        m = motion(a, b, i)
                        vote += 0.0 if m is None else m
        if vote < 0:
            for i in run:
                k, d = dets[i]
                if d.alt is not None:
                    dets[i] = (k, _swap(d))
                    swapped += 1
                else:
                    # measured the wrong way round, the other way not at all
                    dets[i] = (k, Detection(reason="orientation_unsure", visible=d.visible))
        if abs(vote) > MOTION_MIN_PX:
            # the motion settles the run's orientation: a frame whose only
            # flaw was an orientation its profile could not tell is measured
            for i in run:
                d = dets[i][1]
                if d.reason == "orientation_unsure" and d.cg_from == "ends":
                    d.ok, d.reason = True, ""
    return swapped
