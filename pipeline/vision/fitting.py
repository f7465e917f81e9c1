"""Robust fitting helpers shared by the on-shore and the under-water measurement.

Medians without NaN handling (the same values as ``np.median``, fewer
steps), a Huber-weighted straight line, and the Gauss-Newton fit of the
body's known width profile (:func:`fit_profile`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# mean absolute deviation -> sigma for Gaussian noise (sqrt(pi / 2))
MEAN_ABS_TO_SIGMA = 1.2533


@dataclass(frozen=True)
class LineFitTuning:
    """Huber weights of :func:`line_fit`."""

    huber_k: float = 1.5          # residuals above k * scale are down-weighted
    scale_floor: float = 0.05     # [px] added to the residual scale (noise-free data)


@dataclass(frozen=True)
class GaussNewtonTuning:
    """The width-profile fit (:func:`fit_profile`): windows, weights, step limits."""

    min_columns: int = 10             # fewer valid columns: nothing to fit
    max_iter: int = 10                # iterations from the template's start
    window: tuple[float, float] = (-0.2, 1.2)    # columns used, [lengths] from the tail
    cost_window: tuple[float, float] = (-0.1, 1.1)  # columns of the cost, [lengths]
    huber_k: float = 2.0              # residuals above k * MAD are down-weighted
    mad_floor: float = 1e-3           # [px] added to the residual scale
    mad_update_iter: int = 3          # the residual scale is measured again here
    ridge: float = 1e-9               # regularisation of the 3 x 3 normal equations
    max_step: tuple[float, float, float] = (5.0, 0.05, 0.3)  # |d s_tail| [px], |d scale|, |d amp|
    converged: tuple[float, float] = (2e-3, 1e-5)  # |d s_tail| [px], |d scale| ...
    min_iter: int = 2                 # ... after at least this many iterations
    cost_clip: float = 0.25           # residual clip of the cost [body diameters]


LINE_FIT = LineFitTuning()
GAUSS_NEWTON = GaussNewtonTuning()


def median1d(x: np.ndarray):
    """``np.median`` of a 1-D array without NaN, the same value, fewer steps.

    The middle order statistic (odd size) or the mean of the two middle ones
    in the array's own precision (even size), as ``np.median`` computes it.
    """
    n = x.size
    m = n // 2
    if n % 2:
        return np.partition(x, m)[m]
    p = np.partition(x, (m - 1, m))
    return (p[m - 1] + p[m]) / 2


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


def line_fit(s: np.ndarray, y: np.ndarray, wts: np.ndarray) -> tuple[float, float]:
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
        scale = MEAN_ABS_TO_SIGMA * float(np.mean(r[pos])) + LINE_FIT.scale_floor
        ww = wts * np.minimum(1.0, LINE_FIT.huber_k * scale / np.maximum(r, 1e-12))
    return float(a), float(b)


@dataclass
class ProfileFit:
    s_tail: float
    scale: float
    amp: float
    cost: float
    rms: float
    n: int


def fit_profile(body, s: np.ndarray, w: np.ndarray, valid: np.ndarray,
                reverse: bool, fix_scale: bool, init: tuple[float, float, float] | None = None,
                max_iter: int = GAUSS_NEWTON.max_iter,
                col_w: np.ndarray | None = None) -> ProfileFit | None:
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
    if sv.size < GAUSS_NEWTON.min_columns:
        return None
    L = body.length_px
    if init is not None:
        st0 = -init[0] if reverse else init[0]
        cw = None if col_w is None else (col_w[::-1] if reverse else col_w)[valid]
        return gauss_newton(body, sv, wv, np.array([st0, init[1], init[2]]), fix_scale, reverse,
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
    return gauss_newton(body, sv, wv, np.array([st, 1.0, 1.0]), fix_scale, reverse)


_RIDGE3 = GAUSS_NEWTON.ridge * np.eye(3)


def gauss_newton(body, sv: np.ndarray, wv: np.ndarray, p: np.ndarray,
                 fix_scale: bool, reverse: bool, max_iter: int = GAUSS_NEWTON.max_iter,
                 col_w: np.ndarray | None = None) -> ProfileFit | None:
    """Huber-weighted Gauss-Newton on (s_tail, scale, amp) from the start ``p``.

    ``sv``, ``wv`` are the valid strip stations and widths [px] (head toward
    +s), ``col_w`` optional column weights; ``body`` a
    :class:`pipeline.vision.body.BodyModel`. None when the normal equations
    are singular.
    """
    g_ = GAUSS_NEWTON
    L = body.length_px
    cw = np.ones_like(wv) if col_w is None else col_w
    # only the columns near the body matter; the rest is background
    near0 = (sv > p[0] + g_.window[0] * L) & (sv < p[0] + g_.window[1] * L)
    if near0.sum() >= g_.min_columns:
        sv, wv, cw = sv[near0], wv[near0], cw[near0]
    wts = cw
    mad = None
    s0_max, sc_max, amp_max = g_.max_step
    for it in range(max_iter):
        u = (sv - p[0]) / p[1]
        W, dW = body.width_and_slope(u)
        r = wv - p[2] * p[1] * W
        if it >= 1:
            if mad is None or it == g_.mad_update_iter:
                # mean absolute residual: 0.80 sigma for Gaussian noise, no sort
                mad = MEAN_ABS_TO_SIGMA * float(np.abs(r).sum() / r.size) + g_.mad_floor
            wts = cw * np.minimum(1.0, (g_.huber_k * mad) / np.maximum(np.abs(r), 1e-12))
        J = np.empty((3, u.size))
        np.multiply(-p[2], dW, out=J[0])
        if fix_scale:
            J[1] = 0.0
        else:
            np.multiply(p[2], W - u * dW, out=J[1])
        np.multiply(p[1], W, out=J[2])
        Jw = J * wts
        A = Jw @ J.T + _RIDGE3
        if fix_scale:
            A[1, 1] = 1.0
        g = Jw @ r
        try:
            d = np.linalg.solve(A, g)
        except np.linalg.LinAlgError:
            return None
        # step limits (scalars: min/max, not np.clip)
        dp = np.array([min(max(d[0], -s0_max), s0_max), min(max(d[1], -sc_max), sc_max),
                       min(max(d[2], -amp_max), amp_max)])
        p = p + dp
        if abs(dp[0]) < g_.converged[0] and abs(dp[1]) < g_.converged[1] and it >= g_.min_iter:
            break
    return _profile_fit(body, sv, wv, p, reverse)


def _profile_fit(body, sv: np.ndarray, wv: np.ndarray, p: np.ndarray,
                 reverse: bool) -> ProfileFit:
    """The fit's robust cost and RMS over the columns the body covers plus a margin."""
    L = body.length_px
    u = (sv - p[0]) / p[1]
    r = wv - p[2] * p[1] * body.width(u)
    near = (u > GAUSS_NEWTON.cost_window[0] * L) & (u < GAUSS_NEWTON.cost_window[1] * L)
    rn = r[near] if near.any() else r
    rn2 = rn ** 2
    rms = float(np.sqrt(rn2.sum() / rn2.size))    # (sum / size: np.mean's own steps)
    clip = GAUSS_NEWTON.cost_clip * 2 * body.r_max_px
    costv = float(np.minimum(rn2, clip ** 2).sum() / rn2.size)
    st = p[0]
    if reverse:
        st = -st
    return ProfileFit(float(st), float(p[1]), float(p[2]), costv, rms, int(near.sum()))
