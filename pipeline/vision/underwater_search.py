"""Under-water search primitives: coherent edges, line pairs, ridge pairs, edge template.

Steps 1-4 of :mod:`pipeline.vision.underwater`: the whole-frame search for
axis estimates (after a loss) and the strip-level scores that place the
known silhouette along an axis estimate. Numbers are the
:class:`~pipeline.vision.underwater_params.UnderwaterParams` fields.
"""

from __future__ import annotations

import numpy as np

from pipeline.vision.body import BodyModel
from pipeline.vision.fitting import line_fit as _line_fit
from pipeline.vision.underwater_params import PARAMS, UnderwaterParams

SAMPLE_STEP = 4   # px: the grid of the frame's order statistics in the search


def _coherence(gx: np.ndarray, gy: np.ndarray, sigma: float) -> np.ndarray:
    """Structure-tensor coherence of the gradient ``(gx, gy)`` over a window of ``sigma``.

    The window is two box filters whose widths give the variance ``sigma**2``
    (a trapezoid close to the Gaussian, a fifth of its time at sigma 4).
    (Averaged on a half-size grid it was 3 times faster, but moved the
    coherence enough to lose a fully visible frame of the synthetic paper
    run, seed 0.)
    """
    import cv2

    w1, w2 = box_widths(sigma)
    j = [cv2.blur(cv2.blur(a * b, (w1, w1)), (w2, w2)) for a, b in ((gx, gx), (gy, gy), (gx, gy))]
    return np.sqrt((j[0] - j[1]) ** 2 + 4 * j[2] ** 2) / (j[0] + j[1] + 1e-6)


def box_widths(sigma: float) -> tuple[int, int]:
    """Two odd box widths ``w1 <= w2`` (``w2 = w1 + 2``) whose successive filtering has
    a variance ``(w1**2 - 1) / 12 + (w2**2 - 1) / 12`` nearest to ``sigma**2``."""
    best = None
    for w1 in range(1, 4 * int(np.ceil(sigma)) + 3, 2):
        var = ((w1 ** 2 - 1) + ((w1 + 2) ** 2 - 1)) / 12.0
        if best is None or abs(var - sigma ** 2) < abs(best[0] - sigma ** 2):
            best = (var, w1)
    return best[1], best[1] + 2


def _subsample(a: np.ndarray, step: int = SAMPLE_STEP) -> np.ndarray:
    """Every ``step``-th pixel of every ``step``-th row (order statistics of the frame)."""
    return a[::step, ::step]


def _coherent_edges(med: np.ndarray, p: UnderwaterParams) -> np.ndarray | None:
    """Canny edges of ``med`` where the gradient is coherent and the view usable (uint8)."""
    import cv2

    ok = np.isfinite(med)
    sub = _subsample(med)
    sub = sub[np.isfinite(sub)]
    img = np.where(ok, med, float(np.median(sub)) if sub.size else 0.0).astype(np.float32)
    g = cv2.GaussianBlur(img, (0, 0), p.search_blur_sigma)
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0)
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1)
    coh = _coherence(gx, gy, p.coherence_sigma)
    mag = cv2.magnitude(gx, gy)
    k = p.search_border_px
    er = cv2.erode(ok.astype(np.uint8), np.ones((k, k), np.uint8)) > 0
    if not er.any():
        return None
    # the percentile on a sparse grid of the view (a sixteenth of its pixels)
    vals = _subsample(mag)[_subsample(er)]
    if vals.size == 0:
        vals = mag[er]
    hi_t = float(np.percentile(vals, p.canny_high_pct))
    if not hi_t > 0:
        return None
    edges = cv2.Canny(np.clip(gx, -32767, 32767).astype(np.int16),
                      np.clip(gy, -32767, 32767).astype(np.int16), p.canny_low_ratio * hi_t, hi_t,
                      L2gradient=True)
    edges[~er | (coh < p.coherence_min)] = 0
    return edges


def _segment_pairs(p0: np.ndarray, p1: np.ndarray, e: np.ndarray, R: float, L: float,
                   p: UnderwaterParams = PARAMS, relax: float = 1.0) -> list:
    """Axis estimates ``(center, direction, score)`` of segment pairs parallel and ``2 R`` apart.

    Segments ``p0 -> p1`` (unit directions ``e``) within ``pair_parallel_deg``
    of each other, ``pair_sep_r`` radii apart across their mean direction and
    overlapping by ``relax * pair_overlap_L`` along it; all pairs at once, in
    the order ``(i, j), i < j``.
    """
    i, j = np.triu_indices(len(p0), 1)
    dot = np.einsum("ij,ij->i", e[i], e[j])
    keep = np.abs(dot) >= np.cos(np.radians(p.pair_parallel_deg))
    i, j, dot = i[keep], j[keep], dot[keep]
    ej = np.where((dot > 0)[:, None], e[j], -e[j])
    ea = e[i] + ej
    ea /= np.hypot(ea[:, 0], ea[:, 1])[:, None]
    n = np.stack([-ea[:, 1], ea[:, 0]], axis=1)

    def along(q, k):
        return np.einsum("ij,ij->i", q[k], ea)

    # separation across and overlap along the mean direction
    ti = np.einsum("ij,ij->i", 0.5 * (p0[i] + p1[i]), n)
    tj = np.einsum("ij,ij->i", 0.5 * (p0[j] + p1[j]), n)
    sep = np.abs(ti - tj)
    a0, a1 = along(p0, i), along(p1, i)
    b0, b1 = along(p0, j), along(p1, j)
    lo = np.maximum(np.minimum(a0, a1), np.minimum(b0, b1))
    hi = np.minimum(np.maximum(a0, a1), np.maximum(b0, b1))
    ov = hi - lo
    good = (p.pair_sep_r[0] * R < sep) & (sep < p.pair_sep_r[1] * R) & (ov >= relax * p.pair_overlap_L * L)
    c = 0.5 * (lo + hi)[:, None] * ea + 0.5 * (ti + tj)[:, None] * n
    score = ov * (1.0 - np.abs(sep - 2 * R) / (2 * R))
    return [(c[k], ea[k], float(score[k])) for k in np.flatnonzero(good)]


def line_pair_axes(med: np.ndarray, body: BodyModel, max_out: int | None = None,
                   p: UnderwaterParams = PARAMS) -> list:
    """Axis estimates ``(center, direction, score)`` from pairs of parallel edges 2R apart.

    (On a grid reduced by ``R // 12`` this was 4 times cheaper on the
    shipped clip, but an evaluation clip of the corpus, a close-up of 25 px
    radius, was then found in no frame at all: the full grid.)
    """
    import cv2

    max_out = p.max_axes if max_out is None else max_out
    edges = _coherent_edges(med, p)
    if edges is None:
        return []
    L = body.length_px
    R = body.r_max_px
    # an outline broken by bubbles into short straight runs gives no segment
    # as long as a clear one: a second pass with shorter segments
    found = None
    for relax in (1.0, p.search_relax):
        lines = cv2.HoughLinesP(edges, 1, np.radians(p.hough_step_deg),
                                max(p.hough_votes_px, int(relax * p.hough_votes_L * L)),
                                minLineLength=max(p.hough_len_px, relax * p.hough_len_L * L),
                                maxLineGap=max(p.hough_gap_px, p.hough_gap_L * L))
        if lines is None or len(lines) == 0:
            continue
        segs = lines.reshape(-1, 4).astype(float)[:p.max_segments]
        p0, p1 = segs[:, :2], segs[:, 2:]
        d = p1 - p0
        ln = np.hypot(d[:, 0], d[:, 1])
        e = d / ln[:, None]
        out = _segment_pairs(p0, p1, e, R, L, p, relax)
        if found is None or out:
            found = (p0, p1, e, ln, out)   # the first pass's single edges, unless pairs
        if out:
            break
    if found is None:
        return []
    p0, p1, e, ln, out = found
    # one edge may be invisible (the body's dark side against dark water, its
    # lit side against the bright cloud): a long single edge gives two axis
    # candidates, R to either side, scored below any pair
    for i in np.argsort(-ln)[:p.single_edges]:
        if ln[i] < p.single_edge_L * L:
            break
        n = np.array([-e[i][1], e[i][0]])
        mid = 0.5 * (p0[i] + p1[i])
        for sgn in (1.0, -1.0):
            out.append((mid + sgn * R * n, e[i].copy(), float(p.single_edge_score * ln[i])))
    out.sort(key=lambda o: -o[2])
    # keep distinct axes only
    kept = []
    for c, ea, sc in out:
        if all(np.hypot(*(c - k[0])) > R or abs(ea @ k[1]) < p.distinct_cos for k in kept):
            kept.append((c, ea, sc))
        if len(kept) >= max_out:
            break
    return kept


def ridge(S: np.ndarray, p: UnderwaterParams = PARAMS):
    """|dS/dt| between rows and its excess over the local mean across the axis.

    Running means by OpenCV's box filter with replicated borders (the values
    of ``scipy.ndimage.uniform_filter1d(mode="nearest")`` to rounding;
    scipy.ndimage alone took half a second to import).
    """
    import cv2

    G = np.abs(np.diff(S, axis=0))
    G = np.nan_to_num(G, nan=0.0)
    G = cv2.blur(G, (p.ridge_along_px, 1), borderType=cv2.BORDER_REPLICATE)
    Gr = G - cv2.blur(G, (1, p.ridge_win_px), borderType=cv2.BORDER_REPLICATE)
    return G, np.maximum(Gr, 0.0)


def _slack(Gr: np.ndarray, p: UnderwaterParams) -> np.ndarray:
    """Running maximum across the axis over ``ridge_slack_px`` rows (tolerate an axis a
    pixel off); out-of-strip rows do not count (``maximum_filter1d`` along axis 0)."""
    import cv2

    return cv2.dilate(Gr, np.ones((p.ridge_slack_px, 1), np.uint8))


def pair_axes(Gr: np.ndarray, tg0: float, s: np.ndarray, colv: np.ndarray, R: float,
              p: UnderwaterParams = PARAMS) -> list:
    """Axis corrections ``t = a + b s`` from edge pairs exactly ``2 R`` apart.

    Per strip column the offset ``d`` (integer steps within ``pair_reach_px``,
    parabola refined) with the strongest pair of ridges at ``d - R`` and
    ``d + R`` is the centre of the cylinder there; a robust line through the
    offsets of the strongest columns corrects position and angle. The pair
    is scored two ways: by the sum of its two ridge strengths (an edge
    hidden by bubbles leaves the other one counting) and by the weaker of
    the two (a pair needs both edges: a bright highlight along the body
    next to the water otherwise beats the faint true pair). Returns the
    sum's line, and the other one too where they lie more than
    ``pair_apart_r`` radii apart on the columns that carried the sum's line
    (the caller measures on both and keeps the better fit); an empty list
    when too few columns carry a pair.
    """
    nrow, ns = Gr.shape
    Gd = _slack(Gr, p)
    d = np.arange(-p.pair_reach_px, p.pair_reach_px + 1)
    i_hi = np.clip(np.rint(d + R - tg0 - 0.5).astype(int), 0, nrow - 1)
    i_lo = np.clip(np.rint(d - R - tg0 - 0.5).astype(int), 0, nrow - 1)
    hi, lo = Gd[i_hi], Gd[i_lo]                  # (nd, ns)
    res_sum = _pair_line(hi + lo, d, s, colv, p)
    if res_sum is None:
        return []
    ab_sum, sel = res_sum
    res_min = _pair_line(np.minimum(hi, lo), d, s, colv, p)
    if res_min is None:
        return [ab_sum]
    ab_min = res_min[0]
    # on the columns whose pairs carried the sum's line (the body's, mostly)
    # lines within a quarter radius agree, and the sum's stands
    apart = np.abs((ab_sum[0] - ab_min[0]) + (ab_sum[1] - ab_min[1]) * s[sel])
    if apart.max() < p.pair_apart_r * R:
        return [ab_sum]
    return [ab_sum, ab_min]


def _pair_line(P: np.ndarray, d: np.ndarray, s: np.ndarray, colv: np.ndarray,
               p: UnderwaterParams):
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
    if good.sum() < p.pair_min_cols:
        return None
    thr = np.percentile(strength[good], p.pair_keep_pct)
    sel = strength >= thr
    if sel.sum() < p.pair_min_cols:
        return None
    ab = _ransac_line(s, dd, strength, sel, p)
    if ab is None:
        return None
    a, b = ab
    for _ in range(p.ransac_refits):
        inl = sel & (np.abs(dd - a - b * s) < p.ransac_inlier_px)
        if inl.sum() < p.pair_min_cols:
            return None
        a, b = _line_fit(s[inl], dd[inl], strength[inl])
    return (a, b), sel


def _ransac_line(s, dd, strength, sel, p: UnderwaterParams):
    """RANSAC line (fixed seed) through the offsets ``dd`` of the columns ``sel``.

    The cylinder columns lie on one line; columns at the ends or in the
    cloud give scattered offsets. All tries scored at once. Returns (a, b)
    or None.
    """
    idx = np.flatnonzero(sel)
    ij = idx[_ransac_draws(idx.size, p.ransac_tries)]
    i, j = ij[:, 0], ij[:, 1]
    use = np.abs(s[j] - s[i]) >= p.ransac_span * idx.size
    if not use.any():
        return None
    i, j = i[use], j[use]
    bb = (dd[j] - dd[i]) / (s[j] - s[i])
    aa = dd[i] - bb * s[i]
    ss, ds, ws = s[sel], dd[sel], strength[sel]
    inl = np.abs(ds[None, :] - aa[:, None] - bb[:, None] * ss[None, :]) < p.ransac_inlier_px
    sup = (inl * ws[None, :]).sum(axis=1)
    k = int(np.argmax(sup))     # the first of equal supports, as the loop kept
    return float(aa[k]), float(bb[k])


_DRAWS: dict = {}


def _ransac_draws(n: int, tries: int) -> np.ndarray:
    """The RANSAC draws ``(tries, 2)`` of two distinct positions out of ``n``.

    Drawn as ever (a generator seeded 0, one ``choice`` of two per try), so
    they depend on ``n`` only and are kept per ``n``: the same draws without
    drawing them in every strip (a sixth of a tracked frame's time).
    """
    key = (n, tries)
    if key not in _DRAWS:
        rng = np.random.default_rng(0)
        draws = np.array([rng.choice(n, 2, replace=False) for _ in range(tries)])
        draws.flags.writeable = False     # shared by every strip of that count
        _DRAWS[key] = draws
    return _DRAWS[key]


def template_search(body: BodyModel, Gr: np.ndarray, tg0: float, s: np.ndarray,
                    colv: np.ndarray, windows: dict, p: UnderwaterParams = PARAMS,
                    cache: dict | None = None) -> dict:
    """Score of the known edge template for every integer tail station, both orientations.

    The score of station ``j0`` is the sum over template points ``u`` of the
    ridge strength at ``t = +-r(u)``, column ``j0 + u`` (``j0 - u`` for the
    reversed orientation): per strip row a correlation of that row with the
    template points falling on it, all stations at once by FFT (one
    transform of the strip for both orientations). ``windows`` maps
    ``reverse`` (False, True) to the range of tail stations searched, or
    None for all. ``cache`` (a dict kept by the caller for one body) holds
    the template's transforms per strip geometry. Returns ``{reverse:
    (stations s_tail, score per station)}``.
    """
    nrow, ns = Gr.shape
    Gd = _slack(Gr, p)
    Gd *= colv[None, :]
    rows, n, FK = _template_fft(body, nrow, tg0, ns, p, cache)
    FG = np.fft.rfft(Gd[rows], n, axis=1)
    out = {}
    for reverse, window in windows.items():
        # station j0: sum_u K[u] Gd[j0 + u] (correlation), or Gd[j0 - u] (convolution)
        score = np.fft.irfft((FG * (FK if reverse else np.conj(FK))).sum(axis=0), n)[:ns]
        j_lo, j_hi = 0, ns - 1
        if window is not None:
            j_lo = max(0, int(np.floor(window[0] - s[0])))
            j_hi = min(ns - 1, int(np.ceil(window[1] - s[0])))
        j0 = np.arange(j_lo, j_hi + 1)
        out[reverse] = (s[0] + j0, score[j0])
    return out


def _template_fft(body: BodyModel, nrow: int, tg0: float, ns: int, p: UnderwaterParams,
                  cache: dict | None):
    """The edge template on a strip of ``nrow`` rows from ``tg0``: its rows, the FFT
    length and the transform of those rows (cached per geometry)."""
    key = (nrow, tg0, ns)
    if cache is not None and key in cache:
        return cache[key]
    L = body.length_px
    u = np.arange(0, int(np.ceil(L)) + 1)
    r = 0.5 * body.width(u.astype(float))
    use = r > p.template_r_px
    u, r = u[use], r[use]
    # the cylinder is the same in both orientations and along the axis: the
    # shaped ends (ogive, stern cone) carry the station and the orientation
    wu = np.where(r < p.cylinder_frac * body.r_max_px, 1.0, p.cylinder_weight)
    i_hi = np.clip(np.rint(r - tg0 - 0.5).astype(int), 0, nrow - 1)
    i_lo = np.clip(np.rint(-r - tg0 - 0.5).astype(int), 0, nrow - 1)
    K = np.zeros((nrow, int(u[-1]) + 1 if u.size else 1))
    np.add.at(K, (i_hi, u), wu)
    np.add.at(K, (i_lo, u), wu)
    rows = np.flatnonzero(K.any(axis=1))
    n = _fast_len(ns + K.shape[1])
    out = (rows, n, np.fft.rfft(K[rows], n, axis=1))
    if cache is not None:
        if len(cache) > 16:
            cache.clear()
        cache[key] = out
    return out


def _fast_len(n: int) -> int:
    """The smallest 2^a 3^b 5^c >= n (a length the FFT splits into small factors)."""
    best = 1 << max(int(n - 1).bit_length(), 0)
    p5 = 1
    while p5 < best:
        p35 = p5
        while p35 < best:
            m = p35
            while m < n:
                m *= 2
            best = min(best, m)
            p35 *= 3
        p5 *= 5
    return best


def end_offsets(body: BodyModel, Gr: np.ndarray, tg0: float, s: np.ndarray,
                colv: np.ndarray, s_t: float, scale: float, p: UnderwaterParams = PARAMS):
    """Best shift [px] along the axis of each shaped end (tail part, nose part).

    The edge template of the stern (u < L/2) and of the nose (u > L/2),
    without the cylinder, is slid by integer steps within ``end_reach_px``
    over the ridge strength ``Gr``; the maximum is refined by a parabola.
    Returns (tail shift or None, nose shift or None): None when that end has
    too few columns in view.
    """
    L = body.length_px
    Gd = _slack(Gr, p) * colv[None, :]
    u = np.arange(0.0, np.ceil(L) + 1.0, 0.5)
    r = 0.5 * scale * body.width(u)
    out = []
    for part in (u < 0.5 * L, u >= 0.5 * L):
        use = part & (r > p.template_r_px) & (r < p.cylinder_frac * body.r_max_px)
        if use.sum() < p.min_end_points:
            out.append(None)
            continue
        out.append(_end_shift(Gd, tg0, s, colv, s_t, scale, u[use], r[use], p))
    return out[0], out[1]


def _end_shift(Gd, tg0, s, colv, s_t, scale, uu, rr, p: UnderwaterParams):
    """The shift of one shaped end's template (points ``uu``, radii ``rr``), or None."""
    nrow, ns = Gd.shape
    i_hi = np.clip(np.rint(rr - tg0 - 0.5).astype(int), 0, nrow - 1)
    i_lo = np.clip(np.rint(-rr - tg0 - 0.5).astype(int), 0, nrow - 1)
    offs = np.arange(-p.end_reach_px, p.end_reach_px + 1.0)
    # every shift at once: (shift, template point) column indices
    j = np.rint(s_t + offs[:, None] + scale * uu[None, :] - s[0]).astype(int)
    inb = (j >= 0) & (j < ns)
    jc = np.clip(j, 0, ns - 1)
    n_in = inb.sum(axis=1)
    cv_in = (colv[jc] * inb).sum(axis=1) / np.maximum(n_in, 1)
    sums = ((Gd[i_hi[None, :], jc] + Gd[i_lo[None, :], jc]) * inb).sum(axis=1)
    sc = np.where((n_in / uu.size >= p.end_cover) & (cv_in >= p.end_cover), sums, -np.inf)
    k = int(np.argmax(sc))
    if not np.isfinite(sc[k]):
        return None
    d = offs[k]
    if 0 < k < offs.size - 1 and np.isfinite(sc[k - 1]) and np.isfinite(sc[k + 1]):
        den = sc[k - 1] - 2 * sc[k] + sc[k + 1]
        if den < 0:
            d += float(np.clip(0.5 * (sc[k - 1] - sc[k + 1]) / den, -0.5, 0.5))
    return float(d)
