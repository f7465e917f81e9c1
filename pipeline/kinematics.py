"""Rigid-body kinematics of the on-shore track: Eqs. 21-25 of the source paper.

Conventions (``docs/formats.md``, ``docs/entry-state.md``):

- world frame of a camera: x to the right, y up, millimetres at the boundary
  (track columns ``*_mm``), metres inside;
- head = nose tip, tail = centre of the flat stern face; the CG lies on the
  tail->head segment at ``cg_fraction = cg_from_tail_m / length_m``;
- slope: angle of the tail->head vector below the horizontal direction of
  travel (``travel = +1`` moves toward +x, ``-1`` toward -x), unwrapped along a
  sequence: 0 = level, 90 = nose straight down, > 90 = past vertical.

References
----------
.. [1] The source paper, "Experiment data processing", Eqs. 21-25.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pipeline.errors import InputError


def slope_from_vector(dx, dy, travel: int = 1, unwrap: bool = True) -> np.ndarray:
    """Slope angle [deg] of the tail->head vector (dx, dy) (Eq. 22 with atan2).

    Parameters
    ----------
    dx, dy : array_like
        Head minus tail, world frame (y up), any common length unit.
    travel : int
        +1 if the body travels toward +x, -1 toward -x.
    unwrap : bool
        Unwrap along axis 0 so that the sequence is continuous (NaN entries are
        skipped and stay NaN). The first finite sample is in (-180, 180].

    Returns
    -------
    slope_deg : ndarray
        Angle below the horizontal direction of travel [deg]; 90 = nose down.
    """
    if travel not in (1, -1):
        raise ValueError(f"travel must be +1 or -1, got {travel!r}")
    dx = np.asarray(dx, dtype=float)
    dy = np.asarray(dy, dtype=float)
    # Eq. 22: theta = atan(dY / dX); atan2 keeps the quadrant, and the sign flips
    # make it "below the direction of travel" (nose-down positive).
    ang = np.arctan2(0.0 - dy, travel * dx)  # 0.0 - dy: no -0.0, so level = 0 not -180
    if unwrap and ang.ndim >= 1 and ang.shape[0] > 1:
        ang = _unwrap_finite(ang)
    return np.degrees(ang)


def _unwrap_finite(ang: np.ndarray, ref_len: int = 3) -> np.ndarray:
    """Unwrap along axis 0, skipping NaN entries (they stay NaN).

    Each finite sample is moved by a multiple of 2 pi to lie within pi of the
    median of the last ``ref_len`` unwrapped samples (``np.unwrap`` uses the
    last one alone): on a smooth sequence the result is the same, but one
    sample measured the wrong way round (off by about pi) no longer shifts
    every later sample by 2 pi.
    """
    out = np.array(ang, dtype=float, copy=True)
    flat = out.reshape(out.shape[0], -1)
    two_pi = 2.0 * np.pi
    for j in range(flat.shape[1]):
        col = flat[:, j]
        done: list[float] = []
        for i in np.flatnonzero(np.isfinite(col)):
            if done:
                ref = float(np.median(done[-ref_len:]))
                col[i] += two_pi * np.round((ref - col[i]) / two_pi)
            done.append(float(col[i]))
    return flat.reshape(out.shape)


def cg_and_slope(head_xy, tail_xy, cg_fraction: float, travel: int = 1,
                 unwrap: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """CG position (Eq. 21) and slope angle (Eq. 22) from head and tail points.

    Parameters
    ----------
    head_xy, tail_xy : array_like, shape (..., 2)
        Nose tip and stern-face centre, world frame (y up), any common unit
        (the result has the same unit). A sequence is stacked along axis 0.
    cg_fraction : float
        ``cg_from_tail_m / length_m``: where the CG lies on tail->head, 0..1.
        The paper's Eq. 21, ``(1.08/2) head + (0.92/2) tail``, is the case
        ``cg_fraction = 1.08 / 2``.
    travel : int
        +1 if the body travels toward +x, -1 toward -x.
    unwrap : bool
        Unwrap the slope along axis 0 (NaN rows skipped).

    Returns
    -------
    cg_xy : ndarray, shape (..., 2)
        CG position, same unit as the inputs.
    slope_deg : ndarray, shape (...)
        Slope angle below the horizontal direction of travel [deg].
    """
    head = np.asarray(head_xy, dtype=float)
    tail = np.asarray(tail_xy, dtype=float)
    if head.shape != tail.shape or head.shape[-1:] != (2,):
        raise ValueError(f"head_xy and tail_xy must have the same shape (..., 2), "
                         f"got {head.shape} and {tail.shape}")
    f = float(cg_fraction)
    if not 0.0 <= f <= 1.0:
        raise ValueError(f"cg_fraction must lie in 0..1, got {f}")
    cg = tail + f * (head - tail)  # Eq. 21: f * head + (1 - f) * tail
    d = head - tail
    slope = slope_from_vector(d[..., 0], d[..., 1], travel=travel, unwrap=unwrap)
    return cg, slope


# --------------------------------------------------------------------------- Eqs. 23-25

#: fitted parameters, SI: Eqs. 23-25 plus the apparent head-tail distance
PARAM_NAMES = ("X0_m", "vx_ms", "Y0_m", "vy0_ms", "theta0_rad", "omega_rads", "length_m")
#: entry-state keys, in the order of the state covariance (``docs/entry-state.md``)
STATE_KEYS = ("t_in_s", "x_mm", "y_mm", "vx_ms", "vy_ms", "omega_degs", "theta_deg", "alpha_deg")


@dataclass(frozen=True)
class BallisticFit:
    """Least-squares fit of Eqs. 23-25 to head and tail points.

    Model (SI; t on the track's clock; travel = +1 or -1; f = cg_fraction)::

        X_cg(t) = X0 + travel * vx * t                  (Eq. 23)
        Y_cg(t) = Y0 - vy0 * t - g t^2 / 2              (Eq. 24)
        theta(t) = theta0 + omega * t                   (Eq. 25)
        head = cg + (1 - f) * l * e(theta),  tail = cg - f * l * e(theta),
        e(theta) = (travel * cos theta, -sin theta)

    ``vx`` is the speed along the direction of travel, ``vy0`` is positive
    downward, ``l`` the apparent head-tail distance (so that the CG is Eq. 21
    of the measured points whatever the camera scale error).

    Attributes
    ----------
    params : ndarray (7,)      see :data:`PARAM_NAMES`
    cov : ndarray (7, 7)       parameter covariance, ``s^2 (J^T J)^-1``
    sigma_m : float            residual standard deviation per coordinate [m], unweighted
    dof : int                  4 n - 7
    n_samples : int
    rho_lag1 : float           lag-1 autocorrelation of the weighted residuals
    inflation : float          factor applied to the covariance for it (1 = none)
    rms_head_m, rms_tail_m : float   RMS of the point residuals [m]
    t_s : ndarray              sample times used [s]
    cg_fraction, travel, g_ms2 : the model's constants
    """

    params: np.ndarray
    cov: np.ndarray
    sigma_m: float
    dof: int
    n_samples: int
    rho_lag1: float
    inflation: float
    rms_head_m: float
    rms_tail_m: float
    t_s: np.ndarray
    cg_fraction: float
    travel: int
    g_ms2: float


def ballistic_pose(params, t, cg_fraction: float, travel: int, g_ms2: float):
    """Head, tail and CG [m] and slope [rad] at times t from Eqs. 23-25.

    Returns (head_xy, tail_xy, cg_xy, theta_rad), points of shape (..., 2).
    """
    x0, vx, y0, vy0, th0, om, ln = np.asarray(params, dtype=float)
    t = np.asarray(t, dtype=float)
    cg = np.stack([x0 + travel * vx * t,                       # Eq. 23
                   y0 - vy0 * t - 0.5 * g_ms2 * t * t], -1)    # Eq. 24
    th = th0 + om * t                                          # Eq. 25
    e = np.stack([travel * np.cos(th), -np.sin(th)], -1)
    head = cg + ((1.0 - cg_fraction) * ln) * e
    tail = cg - (cg_fraction * ln) * e
    return head, tail, cg, th


def _initial_guess(t, head, tail, f, travel, g):
    """The paper's separate straight-line fits of Eqs. 23-25 on CG and slope."""
    cg, slope_deg = cg_and_slope(head, tail, f, travel)
    a = np.stack([np.ones_like(t), t], 1)
    (x0, vxs), *_ = np.linalg.lstsq(a, cg[:, 0], rcond=None)
    (y0, mvy), *_ = np.linalg.lstsq(a, cg[:, 1] + 0.5 * g * t * t, rcond=None)
    (th0, om), *_ = np.linalg.lstsq(a, np.radians(slope_deg), rcond=None)
    ln = float(np.median(np.hypot(*(head - tail).T)))
    return np.array([x0, travel * vxs, y0, -mvy, th0, om, ln])


def ballistic_jacobian(p: np.ndarray, t: np.ndarray, f: float, tr: int) -> np.ndarray:
    """d(head x, head y, tail x, tail y)/d(parameters) of Eqs. 23-25 at times ``t``, (4n, 7)."""
    n = t.size
    ln = p[6]
    th = p[4] + p[5] * t
    c, s = np.cos(th), np.sin(th)
    j = np.zeros((n, 4, 7))
    for k, lever in ((0, (1.0 - f)), (1, -f)):   # head (k=0), tail (k=1)
        ix, iy = 2 * k, 2 * k + 1
        j[:, ix, 0] = 1.0
        j[:, ix, 1] = tr * t
        j[:, iy, 2] = 1.0
        j[:, iy, 3] = -t
        # d/dtheta of lever*l*(tr cos, -sin) = lever*l*(-tr sin, -cos)
        j[:, ix, 4] = -lever * ln * tr * s
        j[:, iy, 4] = -lever * ln * c
        j[:, ix, 5] = j[:, ix, 4] * t
        j[:, iy, 5] = j[:, iy, 4] * t
        j[:, ix, 6] = lever * tr * c
        j[:, iy, 6] = -lever * s
    return j.reshape(4 * n, 7)


def serial_inflation(rs: np.ndarray, n: int, correct: bool = True) -> tuple[float, float]:
    """(lag-1 autocorrelation, covariance inflation) of weighted residuals (n, 4).

    Serially correlated tracking errors (a slow drift from frame to frame) make
    s^2 (J^T W J)^-1 too optimistic. The lag-1 autocorrelation is pooled over
    the 4 coordinates; when it is significant (> 2 / sqrt(n)), the covariance
    is scaled by the AR(1) variance inflation (1 + rho) / (1 - rho) = n / n_eff,
    capped at n (one independent sample)."""
    ss = float(np.sum(rs * rs))
    rho = float(np.sum(rs[1:] * rs[:-1]) / ss) if n > 2 and ss > 0.0 else 0.0
    inflation = 1.0
    if correct and rho > 2.0 / math.sqrt(n):
        inflation = min((1.0 + rho) / max(1.0 - rho, 1e-12), float(n))
    return rho, inflation


def _reweighted_fit(resid, jac, p, n: int, per_point_noise: bool, noise_passes: int):
    """Levenberg-Marquardt fit of the weighted residuals; with ``per_point_noise``
    one weight per point type (head, tail) from the groups' own residuals
    (feasible generalised least squares, ``noise_passes`` passes). (p, r, w)."""
    from scipy.optimize import least_squares

    group = np.tile(np.array([0, 0, 1, 1]), n)
    w = np.ones(4 * n)
    sig = np.ones(2)
    for _ in range(noise_passes if per_point_noise else 1):
        sol = least_squares(lambda q: w * resid(q), p, jac=lambda q: w[:, None] * jac(q),
                            method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
        p = sol.x
        r = resid(p)
        jw = w[:, None] * jac(p)
        if not np.isfinite(jw).all() or np.linalg.cond(jw.T @ jw) > 1e14:
            raise ValueError("singular fit: the samples do not determine Eqs. 23-25 "
                             "(all at one time?)")
        if not per_point_noise:
            break
        # leverages split the 7 parameters' share of the degrees of freedom between groups
        q_, _ = np.linalg.qr(jw)
        lev = np.sum(q_ * q_, axis=1)
        for k in (0, 1):
            m = group == k
            dof_k = max(float(m.sum() - lev[m].sum()), 1.0)
            sig[k] = math.sqrt(float(r[m] @ r[m]) / dof_k)
        if sig.min() <= 0:
            break
        w = 1.0 / sig[group]
    return p, r, w


def fit_ballistic(t_s, head_xy_m, tail_xy_m, cg_fraction: float, travel: int,
                  g_ms2: float, per_point_noise: bool = True,
                  noise_passes: int = 3, serial_correction: bool = True) -> BallisticFit:
    """Fit Eqs. 23-25 (gravity known, no drag) to measured head and tail points.

    All 4 n coordinates enter one least-squares problem (the tracker's pixel
    noise is on the points, not on the derived CG and slope, which share it);
    the paper's straight-line fits of CG and slope give the starting point.
    With ``per_point_noise`` the head and the tail each get their own noise
    level, estimated from their residuals (degrees of freedom split by the
    leverages) and used as weights, a few passes (feasible generalised least
    squares); otherwise all coordinates weigh the same. The parameter
    covariance is ``s^2 (J^T W J)^-1`` with ``s^2 = RSS_w / (4 n - 7)``, scaled
    up when the residuals are serially correlated (``serial_correction``: lag-1
    autocorrelation rho > 2 / sqrt(n) -> factor (1 + rho) / (1 - rho), at most n).

    Parameters
    ----------
    t_s : array (n,)            sample times [s]
    head_xy_m, tail_xy_m : array (n, 2)   nose tip and stern centre [m], y up
    cg_fraction : float         cg_from_tail / length
    travel : int                +1 or -1
    g_ms2 : float               gravity [m/s^2]

    Raises
    ------
    ValueError
        Fewer than 3 samples, non-finite input, or a singular fit.
    """
    t = np.asarray(t_s, dtype=float)
    head = np.asarray(head_xy_m, dtype=float)
    tail = np.asarray(tail_xy_m, dtype=float)
    n = t.size
    if n < 3:
        raise ValueError(f"{n} samples: need at least 3 (2 parameters per equation "
                         f"of Eqs. 23-25, plus 1 for the residual)")
    if head.shape != (n, 2) or tail.shape != (n, 2):
        raise ValueError("head_xy_m and tail_xy_m must have shape (n, 2)")
    if not (np.isfinite(t).all() and np.isfinite(head).all() and np.isfinite(tail).all()):
        raise ValueError("non-finite sample times or points")
    f, tr, g = float(cg_fraction), int(travel), float(g_ms2)
    obs = np.concatenate([head, tail], axis=1).ravel()  # per sample: hx, hy, tx, ty

    def resid(p):
        h, tl, _, _ = ballistic_pose(p, t, f, tr, g)
        return np.concatenate([h, tl], axis=1).ravel() - obs

    def jac(p):
        return ballistic_jacobian(p, t, f, tr)

    p = _initial_guess(t, head, tail, f, tr, g)
    # one weight per point type (head, tail): the nose tip and the stern face
    # are located with different precision; the weights come from the groups'
    # own residuals (feasible generalised least squares, a few passes).
    p, r, w = _reweighted_fit(resid, jac, p, n, per_point_noise, noise_passes)
    dof = 4 * n - 7
    rw = w * r
    jw = w[:, None] * jac(p)
    s2 = float(rw @ rw) / dof  # ~1 after reweighting; the scale when unweighted
    cov = s2 * np.linalg.inv(jw.T @ jw)
    cov = 0.5 * (cov + cov.T)
    # Serially correlated tracking errors (a slow drift from frame to frame) make
    # s^2 (J^T W J)^-1 too optimistic. Lag-1 autocorrelation of the weighted
    # residuals, pooled over the 4 coordinates; when it is significant
    # (> 2 / sqrt(n)), the covariance is scaled by the AR(1) variance inflation
    # (1 + rho) / (1 - rho) = n / n_eff, capped at n (one independent sample).
    rho, inflation = serial_inflation(rw.reshape(n, 4), n, serial_correction)
    cov = cov * inflation
    rr = r.reshape(n, 4)
    return BallisticFit(params=p, cov=cov, sigma_m=float(np.sqrt(np.mean(r * r) * 4 * n / dof)),
                        dof=dof, n_samples=n, rho_lag1=rho, inflation=inflation,
                        rms_head_m=float(np.sqrt(np.mean(rr[:, :2] ** 2) * 2)),
                        rms_tail_m=float(np.sqrt(np.mean(rr[:, 2:] ** 2) * 2)),
                        t_s=t, cg_fraction=f, travel=tr, g_ms2=g)


def head_crossing_time(params, water_line_y_m: float, cg_fraction: float, travel: int,
                       g_ms2: float, t_lo_s: float, t_hi_s: float) -> float | None:
    """First time in [t_lo, t_hi] the fitted head descends through the water line.

    Solves ``head_y(t) = water_line_y`` (Eqs. 23-25 for the nose tip) with a
    grid scan for the first downward sign change and Brent's method on it.
    Returns None if the fitted head does not reach the line in the interval.
    """
    from scipy.optimize import brentq

    def hy(t):
        return ballistic_pose(params, t, cg_fraction, travel, g_ms2)[0][..., 1] - water_line_y_m

    grid = np.linspace(t_lo_s, t_hi_s, 401)
    v = hy(grid)
    idx = np.nonzero((v[:-1] > 0.0) & (v[1:] <= 0.0))[0]
    if idx.size == 0:
        return None
    i = int(idx[0])
    if v[i + 1] == 0.0:
        return float(grid[i + 1])
    return float(brentq(hy, grid[i], grid[i + 1], xtol=1e-15, rtol=4 * np.finfo(float).eps,
                        maxiter=200))


def state_at_entry(params, water_line_y_m: float, cg_fraction: float, travel: int,
                   g_ms2: float, t_lo_s: float, t_hi_s: float) -> np.ndarray | None:
    """Entry state vector in the order of :data:`STATE_KEYS` (project units).

    t_in from :func:`head_crossing_time`; then vx, vy = vy0 + g t_in (downward
    positive), omega, theta(t_in) (Eq. 25), alpha = theta - atan(vy / vx) in
    the slope convention, and the CG (Eqs. 23-24) at t_in.
    """
    t_in = head_crossing_time(params, water_line_y_m, cg_fraction, travel, g_ms2,
                              t_lo_s, t_hi_s)
    if t_in is None:
        return None
    x0, vx, y0, vy0, th0, om, _ = np.asarray(params, dtype=float)
    vy = vy0 + g_ms2 * t_in
    theta = th0 + om * t_in
    alpha = theta - math.atan2(vy, vx)
    _, _, cg, _ = ballistic_pose(params, t_in, cg_fraction, travel, g_ms2)
    return np.array([t_in, cg[0] * 1e3, cg[1] * 1e3, vx, vy, math.degrees(om),
                     math.degrees(theta), math.degrees(alpha)])


def entry_state_covariance(fit: BallisticFit, water_line_y_m: float, t_lo_s: float,
                           t_hi_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Entry state and its covariance, propagating the fit's covariance.

    The Jacobian of the state with respect to the parameters includes the
    dependence of t_in on them (the crossing is re-solved for each perturbed
    parameter set: central differences with steps of 1e-4 standard
    deviations). Returns (state (8,), cov (8, 8)) in :data:`STATE_KEYS` order.
    """
    args = (water_line_y_m, fit.cg_fraction, fit.travel, fit.g_ms2, t_lo_s, t_hi_s)
    s0 = state_at_entry(fit.params, *args)
    if s0 is None:
        raise ValueError("the fitted head does not reach the water line in reach")
    sd = np.sqrt(np.clip(np.diag(fit.cov), 0.0, None))
    jm = np.zeros((s0.size, fit.params.size))
    for i in range(fit.params.size):
        h = 1e-4 * sd[i] if sd[i] > 0 else 1e-9 * max(1.0, abs(fit.params[i]))
        dp = np.zeros_like(fit.params)
        dp[i] = h
        sp = state_at_entry(fit.params + dp, *args)
        sm = state_at_entry(fit.params - dp, *args)
        if sp is None or sm is None:
            raise ValueError("the water-line crossing is at the edge of reach; "
                             "its uncertainty cannot be propagated")
        jm[:, i] = (sp - sm) / (2 * h)
    cov = jm @ fit.cov @ jm.T
    return s0, 0.5 * (cov + cov.T)


# --------------------------------------------------------------------------- track -> state

#: track columns the entry state needs (``docs/formats.md``)
TRACK_COLUMNS = ("t_s", "frame", "head_x_mm", "head_y_mm", "tail_x_mm", "tail_y_mm", "ok")


def select_samples(frame, ok, sample_every: int, all_frames: bool) -> tuple[np.ndarray, str, int]:
    """Which track rows the regression uses.

    Default, as the paper: every ``sample_every``-th video frame counted from
    the track's first frame (a track already sampled that sparsely is used as
    it is); ``all_frames``: every ``ok`` frame. Returns (mask, sampling name,
    frame step between the samples).
    """
    frame = np.asarray(frame, dtype=np.int64)
    ok = np.asarray(ok, dtype=bool)
    if all_frames or sample_every <= 1:
        step = int(np.median(np.diff(frame))) if frame.size > 1 else 1
        return ok.copy(), "all_frames", max(step, 1)
    step = int(np.median(np.diff(frame))) if frame.size > 1 else sample_every
    if step >= sample_every:
        return ok.copy(), "paper", step
    return ok & ((frame - frame[0]) % sample_every == 0), "paper", int(sample_every)


def _checked_track(t, fr, head, tail, ok, source: str) -> np.ndarray:
    """The frame column as integers, or a one-line error: no rows, NaN in an ok row
    or the frames, frames or times not increasing."""
    if t.size == 0:
        raise InputError(f"{source}: the track has no rows")
    vals = np.column_stack([t, head, tail])
    bad = ok & ~np.isfinite(vals).all(axis=1)
    if bad.any():
        rows = np.nonzero(bad)[0]
        raise InputError(f"{source}: {rows.size} ok rows hold NaN or infinite values "
                         f"(first at frame {fr[rows[0]]})")
    if not np.isfinite(fr.astype(float)).all():
        raise InputError(f"{source}: NaN in the frame column")
    fr = fr.astype(np.int64)
    if np.any(np.diff(fr) <= 0) or np.any(np.diff(t) <= 0):
        raise InputError(f"{source}: frames and times must increase from row to row")
    return fr


def _fit_until_stable(t, head, tail, use, f, travel, g_ms2, wl, water_line_y_mm,
                      reach_intervals, reach_fraction, serial_correction, source):
    """Fit Eqs. 23-25, drop the samples after the fitted water-line crossing, refit
    until the set is stable; (fit, t_lo, t_hi) of the crossing's search window."""
    for _ in range(5):
        tu = t[use]
        dt = float(np.median(np.diff(tu)))
        t_lo = float(tu[0])
        t_hi = float(tu[-1] + max(reach_intervals * dt, reach_fraction * (tu[-1] - tu[0])))
        try:
            fit = fit_ballistic(tu, head[use], tail[use], f, travel, g_ms2,
                                serial_correction=serial_correction)
        except ValueError as exc:
            raise InputError(f"{source}: {exc}") from None
        t_in = head_crossing_time(fit.params, wl, f, travel, g_ms2, t_lo, t_hi)
        if t_in is None:
            hy = ballistic_pose(fit.params, tu[-1], f, travel, g_ms2)[0][1] * 1e3
            raise InputError(f"{source}: the fitted head does not reach the water line "
                             f"y = {water_line_y_mm:g} mm within reach (t <= {t_hi:.4f} s; "
                             f"last sample at t = {tu[-1]:.4f} s with the head at "
                             f"y = {hy:.1f} mm)")
        keep = use & (t <= t_in)
        if np.array_equal(keep, use):
            break
        if keep.sum() < 3:
            raise InputError(f"{source}: only {int(keep.sum())} samples before the fitted "
                             f"water-line crossing at t = {t_in:.4f} s, need at least 3")
        use = keep
    return fit, t_lo, t_hi


def _state_summary(fit: "BallisticFit", state, cov, sampling: str, step: int,
                   g_ms2: float) -> dict:
    """The entry state with its standard deviations and the fit's figures (a JSON mapping)."""
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    out: dict = {}
    for k, v, s in zip(STATE_KEYS, state, sd):
        out[k] = float(v)
        out[f"{k}_std"] = float(s)
    out.update({
        "n_samples": int(fit.n_samples),
        "residual_rms_mm": fit.sigma_m * 1e3,
        "residual_rms_head_mm": fit.rms_head_m * 1e3,
        "residual_rms_tail_mm": fit.rms_tail_m * 1e3,
        "residual_lag1_autocorrelation": fit.rho_lag1,
        "covariance_inflation": fit.inflation,
        "sampling": sampling,
        "sample_every": int(step),
        "t_first_s": float(fit.t_s[0]),
        "t_last_s": float(fit.t_s[-1]),
        "length_fit_mm": float(fit.params[6] * 1e3),
        "g_ms2": float(g_ms2),
        "cov": {"keys": list(STATE_KEYS), "matrix": cov.tolist()},
        "param_cov": {"keys": list(PARAM_NAMES), "values": fit.params.tolist(),
                      "matrix": fit.cov.tolist()},
    })
    return out


def entry_state_from_track(t_s, frame, head_xy_mm, tail_xy_mm, ok, *, water_line_y_mm: float,
                           travel: int, sample_every: int, length_m: float,
                           cg_from_tail_m: float, g_ms2: float, all_frames: bool = False,
                           source: str = "track", reach_intervals: float = 2.0,
                           reach_fraction: float = 0.25, serial_correction: bool = True) -> dict:
    """Entry state with uncertainties from an on-shore track (Eqs. 21-25).

    Steps: select the samples (:func:`select_samples`), keep those whose head
    is above the water line, fit Eqs. 23-25 (:func:`fit_ballistic`), find the
    moment the fitted head reaches the water line, drop samples after it and
    refit until the set is stable, then propagate the fit's covariance to the
    state (:func:`entry_state_covariance`). The crossing must lie between the
    first sample and the last plus the larger of ``reach_intervals`` sample
    intervals and ``reach_fraction`` of the samples' time span ("in reach").

    Parameters
    ----------
    t_s, frame : array (n,)            time [s] and video frame of each row
    head_xy_mm, tail_xy_mm : (n, 2)    points in the camera's world frame [mm]
    ok : array (n,) of bool            the tracker's verdict per row
    water_line_y_mm, travel, sample_every : the camera's [camera.onshore] keys
    length_m, cg_from_tail_m : the vehicle
    g_ms2 : gravity [m/s^2]
    source : name used in error messages (the track file)

    Returns
    -------
    dict
        ``t_in_s, x_mm, y_mm, vx_ms, vy_ms, omega_degs, theta_deg, alpha_deg``,
        each followed by ``*_std``; ``n_samples``, residual RMS, the sampling,
        the state covariance ``cov`` and the parameter covariance ``param_cov``.

    Raises
    ------
    InputError
        NaN in an ok row, too few samples, no sample above the water line, or
        no crossing of the water line within reach.
    """
    t = np.asarray(t_s, dtype=float)
    fr = np.asarray(frame)
    head = np.asarray(head_xy_mm, dtype=float) * 1e-3
    tail = np.asarray(tail_xy_mm, dtype=float) * 1e-3
    ok = np.asarray(ok, dtype=bool)
    wl = float(water_line_y_mm) * 1e-3
    f = float(cg_from_tail_m) / float(length_m)
    fr = _checked_track(t, fr, head, tail, ok, source)
    sel, sampling, step = select_samples(fr, ok, int(sample_every), all_frames)
    n_ok = int(ok.sum())
    air = sel & (head[:, 1] > wl)
    how = "ok" if sampling == "all_frames" else f"ok, every {step} frames"
    if sel.any() and not air.any():
        raise InputError(f"{source}: all {int(sel.sum())} selected samples ({how}) are at or "
                         f"below the water line y = {water_line_y_mm:g} mm: no air "
                         f"trajectory before the crossing")
    use = air.copy()
    if use.sum() < 3:
        hint = (" (every ok frame would give more samples)" if sampling == "paper" and n_ok >= 3
                else "")
        raise InputError(f"{source}: {int(use.sum())} usable samples ({how}, head above the "
                         f"water line), need at least 3 for the 2 parameters per equation of "
                         f"Eqs. 23-25 plus a residual{hint}")
    fit, t_lo, t_hi = _fit_until_stable(t, head, tail, use, f, travel, g_ms2, wl,
                                        water_line_y_mm, reach_intervals, reach_fraction,
                                        serial_correction, source)
    try:
        state, cov = entry_state_covariance(fit, wl, t_lo, t_hi)
    except ValueError as exc:
        raise InputError(f"{source}: {exc}") from None
    return _state_summary(fit, state, cov, sampling, step, g_ms2)
