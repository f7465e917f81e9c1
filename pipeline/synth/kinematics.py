"""Ground-truth kinematics of a synthetic run (never the project's simulator).

Global frame: ``X`` [m] horizontal in the direction of travel, ``Y`` [m] up,
the undisturbed free surface at ``Y = 0``; the nose tip reaches the surface at
``t = 0`` at ``X = 0``. ``theta`` [rad] is the slope of the body axis below the
direction of travel (nose-down positive, unwrapped), ``omega = dtheta/dt``.
The body axis unit vector (tail to nose) is ``e_x = (cos theta, -sin theta)``
and the body "up" normal is ``e_y = (sin theta, cos theta)``.

- ``t <= 0`` (air): exact ballistic flight of the CG and a constant pitch
  rate (Eqs. 23-25 of the paper hold exactly):
  ``X = X_e + v_x t``, ``Y = Y_e - v_y t - g t^2 / 2``, ``theta = theta_e + omega_e t``.
- ``t >= 0`` (water): a smooth kinematic path (quintic B-splines of X, Y and
  theta in time) that starts with the same position, velocity, slope and pitch
  rate as the air flight. Two ways to build it:
  :func:`fit_table_path` (a penalised least-squares curve through a published
  table of slope and CG position, e.g. the paper's Table 1) and
  :func:`decelerating_path` (a plausible decelerating, pitching path from a few
  parameters). Neither integrates any equation of motion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import BSpline, make_interp_spline

SPLINE_K = 5  # quintic: continuous acceleration and jerk under water


@dataclass(frozen=True)
class EntryState:
    """State when the nose tip reaches the free surface (t = 0).

    ``vx_ms`` along the travel (> 0), ``vy_ms`` downward (> 0), ``omega_degs``
    rate of increase of the slope, ``theta_deg`` slope below the travel.
    """

    vx_ms: float
    vy_ms: float
    omega_degs: float
    theta_deg: float

    @property
    def gamma_deg(self) -> float:
        """Path angle below the horizontal, atan(v_down / v_horizontal)."""
        return math.degrees(math.atan2(self.vy_ms, self.vx_ms))

    @property
    def alpha_deg(self) -> float:
        """Angle of attack alpha = theta - gamma (nose below the velocity > 0)."""
        return self.theta_deg - self.gamma_deg


def _basis(knots: np.ndarray, k: int, t: np.ndarray, nu: int) -> np.ndarray:
    """Matrix B[i, j] = d^nu/dt^nu of B-spline basis j at t[i]."""
    n = len(knots) - k - 1
    out = np.empty((len(t), n))
    for j in range(n):
        c = np.zeros(n)
        c[j] = 1.0
        s = BSpline(knots, c, k, extrapolate=True)
        out[:, j] = s(t, nu)
    return out


def _clamped_knots(t_end: float, n_int: int, k: int = SPLINE_K) -> np.ndarray:
    inner = np.linspace(0.0, t_end, n_int + 1)
    return np.concatenate([np.zeros(k), inner, np.full(k, t_end)])


@dataclass
class Truth:
    """Exact kinematics of the CG and the slope, for any time t [s from entry].

    ``length_m`` and ``cg_from_tail_m`` place the nose and the tail on the axis.
    Under water the three splines are extrapolated past their end if needed.
    """

    entry: EntryState
    length_m: float
    cg_from_tail_m: float
    g_ms2: float
    spline_x: BSpline   # X(t) [m], t >= 0
    spline_y: BSpline   # Y(t) [m]
    spline_th: BSpline  # theta(t) [rad]

    @property
    def cg_entry_m(self) -> tuple[float, float]:
        """CG position (X_e, Y_e) [m] at entry (nose tip at the origin)."""
        th = math.radians(self.entry.theta_deg)
        d = self.length_m - self.cg_from_tail_m
        return -d * math.cos(th), d * math.sin(th)

    def state(self, t) -> dict[str, np.ndarray]:
        """CG position/velocity/acceleration [m, m/s, m/s^2] and theta [rad] with
        its first two derivatives, at times ``t`` [s from entry], vectorised."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        e = self.entry
        xe, ye = self.cg_entry_m
        th0 = math.radians(e.theta_deg)
        w0 = math.radians(e.omega_degs)
        g = self.g_ms2
        air = t <= 0.0
        ta = np.where(air, t, 0.0)
        tw = np.where(air, 0.0, t)
        out = {}
        # Eqs. 23-25 (air), spline (water)
        out["x"] = np.where(air, xe + e.vx_ms * ta, self.spline_x(tw))
        out["y"] = np.where(air, ye - e.vy_ms * ta - 0.5 * g * ta * ta, self.spline_y(tw))
        out["vx"] = np.where(air, e.vx_ms, self.spline_x(tw, 1))
        out["vy"] = np.where(air, -e.vy_ms - g * ta, self.spline_y(tw, 1))
        out["ax"] = np.where(air, 0.0, self.spline_x(tw, 2))
        out["ay"] = np.where(air, -g, self.spline_y(tw, 2))
        out["theta"] = np.where(air, th0 + w0 * ta, self.spline_th(tw))
        out["omega"] = np.where(air, w0, self.spline_th(tw, 1))
        out["omega_dot"] = np.where(air, 0.0, self.spline_th(tw, 2))
        return out

    def points(self, t, station_m) -> tuple[np.ndarray, np.ndarray]:
        """Global (X, Y) [m] of the axis station ``station_m`` [m from the tail]."""
        s = self.state(t)
        d = station_m - self.cg_from_tail_m
        return s["x"] + d * np.cos(s["theta"]), s["y"] - d * np.sin(s["theta"])

    def specific_force(self, t, station_m: float) -> tuple[np.ndarray, np.ndarray]:
        """Specific force [m/s^2] at an axis station, in body axes (x to the nose,
        y up in the plane of motion): f = a_station - g_vec.

        a_station = a_cg + xi (-omega_dot e_y - omega^2 e_x), xi = station - CG
        (rigid rotation; the nose-down pitch acceleration points along -e_y).
        """
        s = self.state(t)
        xi = station_m - self.cg_from_tail_m
        c, sn = np.cos(s["theta"]), np.sin(s["theta"])
        fx_g = s["ax"]
        fy_g = s["ay"] + self.g_ms2  # minus gravity (0, -g)
        along = fx_g * c - fy_g * sn - xi * s["omega"] ** 2
        across = fx_g * sn + fy_g * c - xi * s["omega_dot"]
        return along, across


def _entry_xy(entry: EntryState, length_m: float, cg_from_tail_m: float):
    th = math.radians(entry.theta_deg)
    d = length_m - cg_from_tail_m
    return -d * math.cos(th), d * math.sin(th)


def _solve_penalised(a: np.ndarray, b: np.ndarray, p: np.ndarray, lam: float,
                     c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """min |A z - b|^2 + lam |P z|^2 subject to C z = d (KKT system).

    ``lam`` multiplies the rows of P (a scalar or one weight per row)."""
    lam = np.broadcast_to(np.asarray(lam, float), (p.shape[0],))
    h = a.T @ a + p.T @ (lam[:, None] * p)
    n, m = h.shape[0], c.shape[0]
    kkt = np.zeros((n + m, n + m))
    kkt[:n, :n] = 2 * h
    kkt[:n, n:] = c.T
    kkt[n:, :n] = c
    rhs = np.concatenate([2 * a.T @ b, d])
    return np.linalg.solve(kkt, rhs)[:n]


@dataclass(frozen=True)
class TableFit:
    """A fitted path and how it meets the table it was fitted to."""

    truth: Truth
    x_offset_mm: float   # camera x of global X = 0 (table x = x_offset - travel... see fit)
    y_offset_mm: float   # camera y of the free surface (global Y = 0)
    slope_rms_deg: float
    cg_rms_mm: float

    def to_dict(self) -> dict:
        """The fit as plain numbers (floats round-trip exactly through JSON)."""
        tr = self.truth
        return {
            "spline_degree": int(tr.spline_x.k),
            "knots_s": [float(v) for v in tr.spline_x.t],
            "x_m": [float(v) for v in tr.spline_x.c],
            "y_m": [float(v) for v in tr.spline_y.c],
            "theta_rad": [float(v) for v in tr.spline_th.c],
            "x_offset_mm": float(self.x_offset_mm), "y_offset_mm": float(self.y_offset_mm),
            "slope_rms_deg": float(self.slope_rms_deg), "cg_rms_mm": float(self.cg_rms_mm),
        }

    @classmethod
    def from_dict(cls, d: dict, entry: EntryState, length_m: float, cg_from_tail_m: float,
                  g_ms2: float) -> "TableFit":
        """The fit written by :meth:`to_dict`, bit for bit."""
        k = int(d["spline_degree"])
        t = np.asarray(d["knots_s"], float)
        spl = [BSpline(t, np.asarray(d[key], float), k, extrapolate=True)
               for key in ("x_m", "y_m", "theta_rad")]
        truth = Truth(entry, length_m, cg_from_tail_m, g_ms2, *spl)
        return cls(truth, float(d["x_offset_mm"]), float(d["y_offset_mm"]),
                   float(d["slope_rms_deg"]), float(d["cg_rms_mm"]))


def fit_table_path(entry: EntryState, length_m: float, cg_from_tail_m: float, g_ms2: float,
                   t_s: np.ndarray, slope_deg: np.ndarray, x_mm: np.ndarray, y_mm: np.ndarray,
                   travel: int = -1, t_end_s: float = 0.2, n_intervals: int = 20,
                   smooth: float = 1e-9, tail_accel: float = 1e-5,
                   accel_continuous: bool = True,
                   smooth_theta: float | None = 1e-10) -> TableFit:
    """Smooth under-water path through a table of slope and CG position.

    The table's camera frame has ``x_mm = x_off + travel * 1000 X`` and
    ``y_mm = y_off + 1000 Y`` with unknown offsets (its origin is arbitrary);
    the offsets are fitted with the curve. Constraints at t = 0: position,
    velocity, slope and pitch rate of the air flight (so the path is continuous
    with it). Objective: squared residuals at the table rows plus ``smooth``
    times the integral of the squared jerk (third derivative), plus
    ``tail_accel`` times the integral of the squared acceleration past the last
    row, which keeps the continuation tame (near-constant velocity and pitch
    rate rather than an extrapolated acceleration).
    """
    k = SPLINE_K
    knots = _clamped_knots(t_end_s, n_intervals, k)
    t_s = np.asarray(t_s, float)
    grid = np.linspace(0.0, t_end_s, 40 * n_intervals + 1)
    w = math.sqrt(grid[1] - grid[0])
    a = _basis(knots, k, t_s, 0)
    past = grid > t_s.max()
    p = np.vstack([w * _basis(knots, k, grid, 3), w * _basis(knots, k, grid[past], 2)])
    lam = np.concatenate([np.full(len(grid), smooth), np.full(int(past.sum()), tail_accel)])
    k_th = smooth_theta / smooth if smooth_theta is not None else 1.0
    zero = np.array([0.0])
    c = np.vstack([_basis(knots, k, zero, nu) for nu in range(3 if accel_continuous else 2)])
    nc = c.shape[0]
    n = a.shape[1]
    xe, ye = _entry_xy(entry, length_m, cg_from_tail_m)
    ones = np.ones((len(t_s), 1))

    def fit_with_offset(vals_m, sign, z0, v0, a0):
        # unknowns: spline coefficients (n) and the offset [m]; vals = off + sign * X(t)
        aa = np.hstack([sign * a, ones])
        pp = np.hstack([p, np.zeros((p.shape[0], 1))])
        cc = np.hstack([c, np.zeros((nc, 1))])
        z = _solve_penalised(aa, vals_m, pp, lam, cc, np.array([z0, v0, a0][:nc]))
        return z[:n], z[n]

    cx, offx = fit_with_offset(np.asarray(x_mm, float) / 1000.0, float(travel), xe, entry.vx_ms, 0.0)
    cy, offy = fit_with_offset(np.asarray(y_mm, float) / 1000.0, 1.0, ye, -entry.vy_ms, -g_ms2)
    th = np.radians(np.asarray(slope_deg, float))
    cth = _solve_penalised(a, th, p, lam * k_th, c,
                           np.array([math.radians(entry.theta_deg), math.radians(entry.omega_degs),
                                     0.0][:nc]))
    truth = Truth(entry, length_m, cg_from_tail_m, g_ms2,
                  BSpline(knots, cx, k, extrapolate=True),
                  BSpline(knots, cy, k, extrapolate=True),
                  BSpline(knots, cth, k, extrapolate=True))
    s = truth.state(t_s)
    rx = offx * 1000 + travel * 1000 * s["x"] - x_mm
    ry = offy * 1000 + 1000 * s["y"] - y_mm
    rs = np.degrees(s["theta"]) - slope_deg
    return TableFit(truth, offx * 1000.0, offy * 1000.0,
                    float(np.sqrt(np.mean(rs**2))), float(np.sqrt(np.mean(rx**2 + ry**2))))


def _smooth_step(u: np.ndarray, p: int = 2) -> np.ndarray:
    """1 - exp(-u^p): zero value and zero derivatives below order p at u = 0, tends to 1."""
    return 1.0 - np.exp(-u**p)


def decelerating_path(entry: EntryState, length_m: float, cg_from_tail_m: float, g_ms2: float,
                      tau_speed_s: float = 0.12, d_gamma_deg: float = 20.0,
                      tau_gamma_s: float = 0.05, d_theta_deg: float = 30.0,
                      tau_theta_s: float = 0.05, tau_rise_s: float = 0.008,
                      t_end_s: float = 0.25) -> Truth:
    """Plausible decelerating, pitching under-water path (kinematic, no dynamics).

    Under-water targets: speed V0 / (1 + t / tau_speed), path angle
    gamma0 + d_gamma (1 - exp(-(t/tau_gamma)^2)). The path blends from the
    ballistic continuation (dV/dt = g sin gamma, dgamma/dt = g cos gamma / V at
    entry) into them with the weight w = 1 - exp(-(t/tau_rise)^2), so the
    acceleration is continuous at the entry and the water loads build over a few
    ms. Slope theta0 + omega0 t + d_theta (1 - exp(-(t/tau_theta)^3)) keeps the
    pitch rate and a zero pitch acceleration at entry. The velocity V (cos gamma,
    -sin gamma) is interpolated by quintic splines on a 0.1 ms grid and
    integrated exactly (spline antiderivative) from the entry position.
    """
    t = np.linspace(0.0, t_end_s, int(round(t_end_s / 1e-4)) + 1)
    v0 = math.hypot(entry.vx_ms, entry.vy_ms)
    g0 = math.radians(entry.gamma_deg)
    w = _smooth_step(t / tau_rise_s, 2)
    speed = ((1 - w) * (v0 + g_ms2 * math.sin(g0) * t) + w * v0 / (1.0 + t / tau_speed_s))
    gam = ((1 - w) * (g0 + g_ms2 * math.cos(g0) / v0 * t)
           + w * (g0 + math.radians(d_gamma_deg) * _smooth_step(t / tau_gamma_s, 2)))
    th = (math.radians(entry.theta_deg) + math.radians(entry.omega_degs) * t
          + math.radians(d_theta_deg) * _smooth_step(t / tau_theta_s, 3))
    xe, ye = _entry_xy(entry, length_m, cg_from_tail_m)
    vx = make_interp_spline(t, speed * np.cos(gam), k=SPLINE_K)
    vy = make_interp_spline(t, -speed * np.sin(gam), k=SPLINE_K)
    sx = vx.antiderivative()
    sy = vy.antiderivative()
    sx = BSpline(sx.t, sx.c + xe, sx.k, extrapolate=True)  # B-spline partition of unity
    sy = BSpline(sy.t, sy.c + ye, sy.k, extrapolate=True)
    sth = make_interp_spline(t, th, k=SPLINE_K)
    sth = BSpline(sth.t, sth.c, sth.k, extrapolate=True)
    return Truth(entry, length_m, cg_from_tail_m, g_ms2, sx, sy, sth)
