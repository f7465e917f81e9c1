"""Planar water-entry dynamics of a slender body (Eqs. 7-12, 19, corrected).

Frames and sign convention (one for the whole project; docs/model.md)
---------------------------------------------------------------------
- Earth frame: X horizontal, positive along the horizontal direction of
  travel; Y up. The free surface is the line Y = y_surface.
- Slope theta: angle of the body axis (tail -> nose) below the horizontal
  direction of travel, nose-down positive (the experiment starts at 59.93 deg).
  The nose direction is e_x = (cos theta, -sin theta).
- Body axes at the CG: x towards the nose, y the normal e_y = (sin theta,
  cos theta), which points up for |theta| < 90 deg (the paper's accelerometer
  Y axis, "up in the vertical plane").
- u, w: velocity of the CG along body x and y. Angle of attack
  alpha = atan2(w, u) = theta - gamma, with gamma = atan2(v_down, v_forward)
  the path angle below the horizontal; alpha > 0 when the nose is below the
  velocity.
- omega = d theta / dt (positive pitches the nose down); moments M are
  positive in the same sense. The counter-clockwise rate of the textbook
  Kirchhoff equations is r = -omega.

State vector (7 rows; each row a float or an (N,) array)
--------------------------------------------------------
``(x_m, y_m, theta_rad, u_ms, w_ms, omega_rads, xa_m)``; ``xa_m`` is the
wetted length integrated as dx_a/dt = u (the paper's option, ``wetted =
"axial"``); it is carried but unused with the default geometric wetted length.

Equations (Kirchhoff with time-varying added masses, lambda_11 = 0)
--------------------------------------------------------------------
With the added masses of the wetted part about the CG (Eq. 13, erratum 7):

    [ m    0          0        ] [du/dt    ]   [ -m omega w - omega (l22 w - l26 omega)         + X ]
    [ 0  m + l22     -l26      ] [dw/dt    ] = [  m omega u - dl22 w + dl26 omega                + Y ]
    [ 0   -l26     J + l66     ] [domega/dt]   [  dl26 w - dl66 omega + u (l22 w - l26 omega)    + M ]

(Eqs. 12 and 19 rewritten for omega = -r; the mass matrix carries the
added-mass accelerations and is solved every evaluation.) ``u l22 w`` in the
moment is the Munk moment, destabilising. dl = d lambda/dt from the rate of
immersion (Eq. 14, erratum 8). X, Y, M hold gravity and buoyancy projected on
the body axes (errata 4-5):

    X = (m g - B) sin theta,  Y = -(m g - B) cos theta,  M = -g cos(theta) l26,

where B = g l22 (rho pi int R^2 over the wetted part) acts at the wetted
centroid (so its moment about the CG is g l26 cos theta, nose up when the nose
is wet), plus the viscous loads.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from pipeline.model._backend import NP
from pipeline.model.geometry import Shape, uniform_mass_properties
from pipeline.model.hydro import (AXIAL_CD0, ETA_CDC, Q_R1_0, Q_R2_0, Q_R2_1, Q_R2_2,
                                  CoefficientTable, ImmersionTables, crossflow_split,
                                  strip_viscous_loads)

G0 = 9.80665                      # standard gravity [m/s^2]: loads are reported in g


@dataclass(frozen=True)
class Body:
    """Rigid slender body of revolution and the water it enters.

    Parameters
    ----------
    length_m : body length L [m]
    mass_kg : mass m [kg]
    cg_from_tail_m : CG station [m from the tail]
    pitch_inertia_kgm2 : pitch inertia about the CG J [kg m^2]
    shape : the contour R(x); default ``Shape.paper(length_m)``
    water_density_kgm3 : rho_0 [kg/m^3]
    g_ms2 : gravity [m/s^2] (0 switches gravity and buoyancy off)

    Measured properties (mass, CG, J) are used as given; they override the
    uniform-body values of Eqs. 2, 3, 20 (:meth:`uniform` computes those).
    """

    length_m: float
    mass_kg: float
    cg_from_tail_m: float
    pitch_inertia_kgm2: float
    shape: Shape | None = None
    water_density_kgm3: float = 1000.0
    g_ms2: float = 9.81

    def __post_init__(self):
        for name in ("length_m", "mass_kg", "cg_from_tail_m", "pitch_inertia_kgm2",
                     "water_density_kgm3", "g_ms2"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
                raise ValueError(f"{name} must be a number, got {v!r}")
            object.__setattr__(self, name, float(v))
        for name in ("length_m", "mass_kg", "pitch_inertia_kgm2", "water_density_kgm3"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
        if not (math.isfinite(self.g_ms2) and self.g_ms2 >= 0):
            raise ValueError(f"g_ms2 must be a finite number >= 0, got {self.g_ms2!r}")
        if not (math.isfinite(self.cg_from_tail_m) and 0 < self.cg_from_tail_m < self.length_m):
            raise ValueError(f"cg_from_tail_m must lie inside the body (0, {self.length_m:g}) m, "
                             f"got {self.cg_from_tail_m!r}")
        if self.shape is None:
            object.__setattr__(self, "shape", Shape.paper(self.length_m))
        elif abs(self.shape.length_m - self.length_m) > 1e-9 * self.length_m:
            raise ValueError(f"shape length {self.shape.length_m:g} m differs from "
                             f"length_m {self.length_m:g} m")

    @classmethod
    def uniform(cls, shape: Shape, density_kgm3: float, water_density_kgm3: float = 1000.0,
                g_ms2: float = 9.81) -> "Body":
        """A body of uniform density (Eqs. 2, 3 and 20 with the body density)."""
        m, xcg, j = uniform_mass_properties(shape, density_kgm3)
        return cls(shape.length_m, m, xcg, j, shape, water_density_kgm3, g_ms2)

    def with_(self, **changes) -> "Body":
        return replace(self, **changes)


@dataclass(frozen=True)
class EntryState:
    """Initial state at t = 0 (SI units, radians, slope convention).

    vx_ms : horizontal velocity along the travel [m/s]
    vy_ms : vertical velocity, DOWNWARD positive [m/s]
    theta_rad : slope below the horizontal direction of travel, nose down > 0
    omega_rads : d theta/dt [rad/s]
    x_m, y_m : CG position (default: origin at the CG at t = 0)
    nose_height_m : height of the nose tip above the free surface at t = 0
        (0: first contact at t = 0, the published entry state; > 0 starts in
        ballistic flight; < 0 starts with the nose under water)
    """

    vx_ms: float
    vy_ms: float
    theta_rad: float
    omega_rads: float
    x_m: float = 0.0
    y_m: float = 0.0
    nose_height_m: float = 0.0

    def __post_init__(self):
        for name in ("vx_ms", "vy_ms", "theta_rad", "omega_rads", "x_m", "y_m", "nose_height_m"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, (int, float, np.floating, np.integer))
                                           and math.isfinite(v)):
                raise ValueError(f"{name} must be a finite number, got {v!r}")
            object.__setattr__(self, name, float(v))        # plain floats: the fast path

    @classmethod
    def from_speed(cls, speed_ms: float, theta_rad: float, alpha_rad: float,
                   omega_rads: float, **kw) -> "EntryState":
        """From speed, slope, angle of attack and pitch rate (path angle
        gamma = theta - alpha below the horizontal)."""
        gamma = theta_rad - alpha_rad
        return cls(speed_ms * math.cos(gamma), speed_ms * math.sin(gamma), theta_rad,
                   omega_rads, **kw)

    @classmethod
    def from_degrees(cls, speed_ms: float, theta_deg: float, alpha_deg: float,
                     omega_degs: float, **kw) -> "EntryState":
        return cls.from_speed(speed_ms, math.radians(theta_deg), math.radians(alpha_deg),
                              math.radians(omega_degs), **kw)

    @property
    def speed_ms(self) -> float:
        return math.hypot(self.vx_ms, self.vy_ms)

    @property
    def path_angle_rad(self) -> float:
        """gamma = atan2(v_down, v_forward): path angle below the horizontal."""
        return math.atan2(self.vy_ms, self.vx_ms)

    @property
    def alpha_rad(self) -> float:
        """alpha = theta - gamma, wrapped to (-pi, pi]."""
        a = self.theta_rad - self.path_angle_rad
        return math.atan2(math.sin(a), math.cos(a))


@dataclass(frozen=True)
class HydroModel:
    """Choices of the hydrodynamic model.

    wetted : "geometric" (default: the wetted part is where the body axis is
        below the flat free surface) or "axial" (the paper's dx_a = u dt).
    viscous : "strip" (default: Allen-Perkins crossflow integrated by strips
        with the local normal velocity, plus axial drag), "table" (Eqs. 15-18
        with ``table``, wetted-area scaled) or "none".
    table : a viscous-only :class:`CoefficientTable` for ``viscous="table"``
        (default: :func:`pipeline.model.hydro.default_coefficient_table`).
    eta_cdc, cd0 : crossflow and axial drag constants of the strip model.
    overturn : criterion of the overturn event (docs/model.md): "slope"
        (default: the slope leaves the open interval ``overturn_slope_deg``,
        (0, 90) deg: the nose rises above the horizontal or pitches past the
        vertical; the paper's "slope angle exceeded the threshold", and the
        definition of the parametric studies) or "alpha" (|alpha| reaches
        ``overturn_alpha_deg``: the body moves broadside or tail first).
    added_mass : False switches every added-mass term off (tests).
    """

    wetted: str = "geometric"
    viscous: str = "strip"
    table: CoefficientTable | None = None
    eta_cdc: float = ETA_CDC
    cd0: float = AXIAL_CD0
    overturn: str = "slope"
    overturn_slope_deg: tuple = (0.0, 90.0)
    overturn_alpha_deg: float = 90.0
    added_mass: bool = True

    def __post_init__(self):
        if self.wetted not in ("geometric", "axial"):
            raise ValueError(f"wetted must be 'geometric' or 'axial', got {self.wetted!r}")
        if self.viscous not in ("strip", "table", "none"):
            raise ValueError(f"viscous must be 'strip', 'table' or 'none', got {self.viscous!r}")
        if self.table is not None and not self.table.viscous_only:
            raise ValueError("the coefficient table holds total steady loads; the dynamics "
                             "needs viscous parts only (subtract the potential part first)")
        if self.overturn not in ("slope", "alpha"):
            raise ValueError(f"overturn must be 'slope' or 'alpha', got {self.overturn!r}")
        lo, hi = self.overturn_slope_deg
        if not lo < hi:
            raise ValueError(f"overturn_slope_deg must be (low, high) with low < high, got "
                             f"{self.overturn_slope_deg!r}")
        if not 0 < self.overturn_alpha_deg <= 180:
            raise ValueError(f"overturn_alpha_deg must be in (0, 180], got {self.overturn_alpha_deg}")


@dataclass
class Params:
    """Numbers the right-hand side needs, as floats (one case) or (N,) arrays.

    Built by :func:`make_params`; ``tables`` and ``hydro`` are shared by all cases.
    """

    m: object
    j: object
    x_cg: object
    rho: object
    g: object
    y_surface: object
    length_m: float
    tables: ImmersionTables
    hydro: HydroModel
    table: CoefficientTable | None = None
    xi_c_full: object = 0.0
    extra: dict = field(default_factory=dict)

    def __post_init__(self):
        # per-case constants of the right-hand side, computed once
        self.kpi = self.rho * math.pi                 # sectional added mass / R^2
        self.mg = self.m * self.g
        self.x_cg2 = self.x_cg * self.x_cg


_TABLE_CACHE: dict[int, ImmersionTables] = {}


def immersion_tables(shape: Shape) -> ImmersionTables:
    """Immersion tables of a shape, built once per Shape object."""
    key = id(shape)
    t = _TABLE_CACHE.get(key)
    if t is None or t.shape is not shape:
        t = ImmersionTables(shape)
        _TABLE_CACHE[key] = t
    return t


def initial_state(body: Body, entry: EntryState) -> tuple[list[float], float]:
    """Body-axis state of an entry state and the free-surface level y_surface."""
    th = entry.theta_rad
    c, s = math.cos(th), math.sin(th)
    vx, vy_up = entry.vx_ms, -entry.vy_ms
    u = vx * c - vy_up * s                   # V . e_x, e_x = (cos th, -sin th)
    w = vx * s + vy_up * c                   # V . e_y, e_y = (sin th,  cos th)
    y_nose = entry.y_m - (body.length_m - body.cg_from_tail_m) * s
    y_surface = y_nose - entry.nose_height_m
    xa0 = 0.0
    if entry.nose_height_m < 0 and s > 0:
        xa0 = min(body.length_m, -entry.nose_height_m / s)
    return [entry.x_m, entry.y_m, th, u, w, entry.omega_rads, xa0], y_surface


def wetted_interval(state, p: Params, xp=NP, sin_th=None, cos_th=None):
    """Wetted interval [a, b] of the axis [m from the tail] and the rates of its ends.

    Geometric: the axis point at station x is at height
    y_cg - (x - x_cg) sin theta; it is wet below y_surface. For sin theta > 0
    (nose down) the wetted part is [x_c, L] with
    x_c = x_cg + (y_cg - y_surface) / sin theta, and
    dx_c/dt = (dY/dt - (x_c - x_cg) cos theta omega) / sin theta; for
    sin theta < 0 it is [0, x_c]. Axial: [L - x_a, L] with x_a from the state.

    Returns (a, b, da/dt, db/dt). ``sin_th``, ``cos_th`` optionally pass
    sin and cos of theta already computed.
    """
    x, y, th, u, w, om, xa = state
    L = p.length_m
    if xp is not NP and p.hydro.wetted == "geometric":
        return _wetted_interval_scalar(y, th, u, w, om, p)
    if p.hydro.wetted == "axial":
        xa_c = xp.clip(xa, 0.0, L)
        a = L - xa_c
        inside = (xa > 0.0) & (xa < L) if xp is NP else (0.0 < xa < L)
        da = xp.where(inside, -_xa_rate(state, p, xp), 0.0)
        return a, L + 0.0 * a, da, 0.0 * a
    s = xp.sin(th) if sin_th is None else sin_th
    c = xp.cos(th) if cos_th is None else cos_th
    tiny = 1e-9
    s_safe = xp.where(xp.abs(s) > tiny, s, xp.where(s < 0, -tiny, tiny))
    xc = p.x_cg + (y - p.y_surface) / s_safe
    ydot = -u * s + w * c
    xc_dot = (ydot - (xc - p.x_cg) * c * om) / s_safe
    inside = (xc > 0.0) & (xc < L) if xp is NP else (0.0 < xc < L)
    xcc = xp.clip(xc, 0.0, L)
    down = s_safe > 0                 # as the one-case path: sin theta = 0 counts as nose down
    a = xp.where(down, xcc, 0.0)
    b = xp.where(down, L, xcc)
    rate = xp.where(inside, xc_dot, 0.0)
    da = xp.where(down, rate, 0.0)
    db = xp.where(down, 0.0, rate)
    return a, b, da, db


def _wetted_interval_scalar(y, th, u, w, om, p: Params):
    """:func:`wetted_interval` (geometric) for one case on floats, with plain
    branches instead of ``where`` (the fast path; tests compare the two)."""
    L = p.length_m
    s = math.sin(th)
    if abs(s) <= 1e-9:
        s = -1e-9 if s < 0 else 1e-9
    c = math.cos(th)
    xc = p.x_cg + (y - p.y_surface) / s
    if xc <= 0.0 or xc >= L:
        xcc = 0.0 if xc <= 0.0 else L
        return (xcc, L, 0.0, 0.0) if s > 0 else (0.0, xcc, 0.0, 0.0)
    rate = (-u * s + w * c - (xc - p.x_cg) * c * om) / s
    return (xc, L, rate, 0.0) if s > 0 else (0.0, xc, 0.0, rate)


def _xa_rate(state, p: Params, xp=NP):
    """dx_a/dt = u while the nose is in contact (the paper's Eq. 14 option)."""
    x, y, th, u, w, om, xa = state
    y_nose = y - (p.length_m - p.x_cg) * xp.sin(th)
    if xp is NP:
        contact = (xa > 0.0) | (y_nose <= p.y_surface)
        grow = contact & (((xa < p.length_m) | (u < 0)) & ((xa > 0) | (u > 0)))
    else:
        contact = xa > 0.0 or y_nose <= p.y_surface
        grow = contact and ((xa < p.length_m or u < 0) and (xa > 0 or u > 0))
    return xp.where(grow, u, 0.0)


def derivative(t, state, p: Params, xp=NP):
    """Right-hand side d(state)/dt of the planar water-entry model.

    Parameters
    ----------
    t : time [s] (the model is autonomous; kept for the integrator's signature)
    state : 7 rows (see the module docstring), floats or (N,) arrays
    p : :class:`Params`
    xp : back-end, :data:`pipeline.model._backend.NP` or ``PY``

    Returns
    -------
    (derivative rows, aux) with aux = (wetted length [m], a, b).

    Raises
    ------
    ZeroDivisionError("singular mass matrix", case) when the mass matrix is
    not positive definite, FloatingPointError("non-finite ...", case) when its
    determinant is NaN; the integrator turns both into ModelError naming the
    time, the case and the state.
    """
    if xp is NP and _fast_batch(p) and np.ndim(state[0]) == 1:
        st = np.asarray(state, float)
        out = np.empty_like(st)
        aux = BatchRHS(p, st.shape[1])(st, out)
        return tuple(out), aux[:3]
    x, y, th, u, w, om, xa = state
    s = xp.sin(th)
    c = xp.cos(th)
    a, b, da, db = wetted_interval(state, p, xp, s, c)
    xcg = p.x_cg
    hv = p.hydro
    if hv.viscous == "strip":
        cs = crossflow_split(a, b, xcg, w, om, xp)
        fc = p.tables.eval_rows(cs, r1_only=True) if xp is NP else None
    fa, r2a = xp.integrals_r2(p.tables, a)
    fb, r2b = xp.integrals_r2(p.tables, b)
    # Eq. 13 about the CG: rho pi int R^2 xi^k, xi = x - x_cg (erratum 7)
    i0 = fb[Q_R2_0] - fa[Q_R2_0]
    i1 = fb[Q_R2_1] - fa[Q_R2_1]
    i2 = fb[Q_R2_2] - fa[Q_R2_2]
    kpi = p.kpi
    l22 = kpi * i0
    l26 = kpi * (i1 - xcg * i0)
    l66 = kpi * (i2 - 2.0 * xcg * i1 + p.x_cg2 * i0)
    # Eq. 14 (erratum 8): sectional added mass rho pi R^2 at the moving ends
    # of the wetted interval, times xi^k, times the rates of the ends
    xia = a - xcg
    xib = b - xcg
    ga = kpi * r2a * da
    gb = kpi * r2b * db
    dl22 = gb - ga
    dl26 = gb * xib - ga * xia
    dl66 = gb * xib * xib - ga * xia * xia
    # buoyancy (Eqs. 4-6; erratum 4: moment r x F) and gravity on body axes
    buoy = p.g * l22                                   # rho g pi int R^2
    net = p.mg - buoy
    fx = net * s
    fy = -net * c
    mth = -p.g * c * l26                                # nose up when the nose is wet
    # viscous loads
    if hv.viscous == "strip":
        vx_, vy_, vm_ = strip_viscous_loads(p.tables, a, b, xcg, u, w, om, p.rho,
                                            hv.eta_cdc, hv.cd0, xp, fa, fb, cs, fc)
        fx = fx + vx_
        fy = fy + vy_
        mth = mth + vm_
    elif hv.viscous == "table":
        vx_, vy_, vm_ = table_viscous_loads(p, fa, fb, u, w, xp)
        fx = fx + vx_
        fy = fy + vy_
        mth = mth + vm_
    if not hv.added_mass:
        l22 = l26 = l66 = dl22 = dl26 = dl66 = 0.0 * l22
    # Kirchhoff terms (Eq. 12 with omega = -r, lambda_11 = 0)
    p_y = l22 * w - l26 * om                            # fluid momentum across the axis
    rhs_u = -p.m * om * w - om * p_y + fx
    rhs_w = p.m * om * u - dl22 * w + dl26 * om + fy
    rhs_q = dl26 * w - dl66 * om + u * p_y + mth        # u * l22 * w: Munk moment
    m22 = p.m + l22
    m23 = -l26
    m33 = p.j + l66
    det = m22 * m33 - m23 * m23
    if not xp.all_positive(det):
        if xp is NP:
            nan = np.isnan(det)
            bad = int(np.argmax(nan)) if nan.any() else int(np.argmin(det))
            nan = bool(nan.any())
        else:
            bad, nan = 0, det != det
        if nan:
            raise FloatingPointError("non-finite state or loads", bad)
        raise ZeroDivisionError("singular mass matrix", bad)
    du = rhs_u / p.m
    dw = (m33 * rhs_w - m23 * rhs_q) / det
    dom = (m22 * rhs_q - m23 * rhs_w) / det
    dx = u * c + w * s
    dy = -u * s + w * c
    if hv.wetted == "axial":
        dxa = _xa_rate(state, p, xp)
    else:
        dxa = 0.0 * u
    return (dx, dy, om, du, dw, dom, dxa), (b - a, a, b)


def _fast_batch(p: Params) -> bool:
    hv = p.hydro
    return hv.wetted == "geometric" and hv.viscous == "strip" and hv.added_mass


class BatchRHS:
    """:func:`derivative` on numpy arrays of N cases, written for speed.

    The default model (geometric wetted length, strip viscous loads, added
    masses on) is evaluated with as few numpy calls as its equations allow:
    per-case constants are computed once here; when every case is nose down
    the wetted part ends at the tip, whose integrals are constants, so one
    table look-up serves an evaluation (:meth:`ImmersionTables.eval_rows_and`:
    the tail-side end of the wetted part, plus the zero of the strip normal
    velocity for the few cases where it lies inside the wetted part); the strip
    loads are integrated on one piece, and on two pieces only for those cases.
    The 3x3 mass matrix is solved in closed form (its first row is decoupled;
    the 2x2 block by Cramer's rule). Other model options go through
    the generic :func:`derivative`. The arithmetic is that of the generic
    code, reordered only where floating point gives the same result (tests
    compare the two and the one-case path to round-off).

    ``rhs(state, out)`` writes d(state)/dt of a (7, N) state into ``out``
    (7, N) and returns aux = (wetted length, a, b, sin theta, cos theta).
    """

    TINY = 1e-9

    def __init__(self, p: Params, n: int):
        hv = p.hydro
        self.p = p
        self.n = n
        self.fast = _fast_batch(p)
        one = np.ones(n)
        self.xcg = p.x_cg * one
        self.x2cg = 2.0 * self.xcg
        self.xcg2 = p.x_cg2 * one
        self.kpi = p.kpi * one
        self.m = p.m * one
        self.j = p.j * one
        self.g = p.g * one
        self.ng = -self.g
        self.mg = p.mg * one
        self.ys = p.y_surface * one
        rho = p.rho * one
        self.rho = rho
        self.kc = rho * hv.eta_cdc
        rmax = p.tables.max_radius_m
        # the product in the order of strip_viscous_loads: -0.5 rho cd0 pi rmax rmax
        self.kax = -0.5 * rho * hv.cd0 * math.pi * rmax * rmax
        tot = p.tables.total
        self.tot_r2 = tot[:Q_R1_0, None].copy()            # int_0^L R^2 x^k, (3, 1)
        self.tot_r1 = tot[Q_R1_0:, None].copy()            # int_0^L R x^k, (4, 1)
        self.lat = p.tables.lateral_integral

    def __call__(self, st, out):
        p = self.p
        if not self.fast:
            d, aux = derivative(0.0, st, p, NP)
            for k in range(7):
                out[k] = d[k]
            return aux + (np.sin(st[2]), np.cos(st[2]))
        L = p.length_m
        y, th, u, w, om = st[1], st[2], st[3], st[4], st[5]
        xcg = self.xcg
        s = np.sin(th)
        c = np.cos(th)
        # kinematics (out[0], out[1] = dx/dt, dy/dt)
        dx, dy = out[0], out[1]
        np.multiply(u, c, out=dx)
        dx += w * s
        np.multiply(w, c, out=dy)
        dy -= u * s
        out[2] = om
        # wetted interval [a, b] and the rates of its ends
        down = float(s.min()) > self.TINY
        if down:                                            # every case nose down: [x_c, L]
            q = y - self.ys
            q /= s
            xc = q
            xc += xcg
            xc_dot = xc - xcg
            xc_dot *= c
            xc_dot *= om
            np.subtract(dy, xc_dot, out=xc_dot)
            xc_dot /= s
            inside = (xc > 0.0) & (xc < L)
            a = np.minimum(np.maximum(xc, 0.0), L)
            da = np.where(inside, xc_dot, 0.0)
            b = L
        else:
            a, b, da, db = wetted_interval(st, p, NP, s, c)
        # zero of the strip normal velocity s(xi) = w - omega xi, clipped to [a, b]
        if float(np.abs(om).min()) > 1e-12:
            cs = w / om
            cs += xcg
            np.maximum(cs, a, out=cs)
            np.minimum(cs, b, out=cs)
        else:
            cs = crossflow_split(a, b, xcg, w, om, NP)
        # cases whose strip normal velocity changes sign inside the wetted part
        split = cs > a
        split &= cs < b
        k_ = np.flatnonzero(split)
        tables = p.tables
        fa, r2a, fc = tables.eval_rows_and(a, cs[k_])
        fr2, fa1 = fa[:Q_R1_0], fa[Q_R1_0:]
        if down:
            fb_r2, fb_r1 = self.tot_r2, self.tot_r1
        else:
            fb, r2b = tables.eval_rows(np.asarray(b, float), with_r2=True)
            fb_r2, fb_r1 = fb[:Q_R1_0], fb[Q_R1_0:]
        # Eq. 13 about the CG (erratum 7)
        ii = fb_r2 - fr2
        i0, i1, i2 = ii[0], ii[1], ii[2]
        kpi = self.kpi
        l22 = kpi * i0
        l26 = i1 - xcg * i0
        l26 *= kpi
        l66 = i2 - self.x2cg * i1
        l66 += self.xcg2 * i0
        l66 *= kpi
        # Eq. 14 (erratum 8)
        xia = a - xcg
        ga = kpi * r2a
        ga *= da
        if down:                                            # the tip end does not move
            g1 = ga * xia
            dl22 = -ga
            dl26 = -g1
            g1 *= xia
            dl66 = np.negative(g1, out=g1)
        else:
            xib = b - xcg
            gb = kpi * r2b * db
            dl22 = gb - ga
            dl26 = gb * xib - ga * xia
            dl66 = gb * xib * xib - ga * xia * xia
        # buoyancy and gravity on body axes (errata 4-5)
        net = self.g * l22
        np.subtract(self.mg, net, out=net)
        fx = net * s
        fy = net * c
        np.negative(fy, out=fy)
        mth = self.ng * c
        mth *= l26
        # strip viscous loads (strip_viscous_loads): one piece [a, b] where the strip
        # normal velocity keeps its sign; the cases where it changes sign inside the
        # wetted part (usually few) are redone on two pieces by strip_viscous_loads
        r = -om
        s0 = w - r * xcg
        k0 = s0 * s0
        k1 = 2.0 * s0 * r
        k2 = r * r
        bb = fb_r1 - fa1
        b0, b1, b2, b3 = bb[0], bb[1], bb[2], bb[3]
        sig = a + b
        sig *= 0.5
        sig *= r
        sig += s0
        np.sign(sig, out=sig)
        t0 = k0 * b0
        t0 += k1 * b1
        t0 += k2 * b2                                       # int R s^2 dxi
        t1 = k0 * b1
        t1 += k1 * b2
        t1 += k2 * b3
        t1 -= xcg * t0                                      # int R s^2 xi dxi
        t0 *= sig
        t1 *= sig
        kc = self.kc
        t0 *= kc
        vy = np.negative(t0, out=t0)                        # F_y = -kc sig i0
        vm = t1
        vm *= kc                                            # M = -M_ccw = kc sig i1
        if k_.size:                                         # two pieces, [a, c] and [c, b]
            ck = cs[k_]
            fck = fc[Q_R1_0:]
            fbk = fb_r1 if down else fb_r1[:, k_]
            bk = np.empty((4, 2, k_.size))
            np.subtract(fck, fa1[:, k_], out=bk[:, 0])
            np.subtract(fbk, fck, out=bk[:, 1])
            lhk = np.empty((2, k_.size))
            np.add(a[k_], ck, out=lhk[0])
            np.add(ck, b if down else b[k_], out=lhk[1])
            lhk *= 0.5
            lhk *= r[k_]
            lhk += s0[k_]
            sgk = np.sign(lhk, out=lhk)
            k0k, k1k, k2k = k0[k_], k1[k_], k2[k_]
            u0 = k0k * bk[0]
            u0 += k1k * bk[1]
            u0 += k2k * bk[2]
            u1 = k0k * bk[1]
            u1 += k1k * bk[2]
            u1 += k2k * bk[3]
            u1 -= xcg[k_] * u0
            u0 *= sgk
            u1 *= sgk
            kck = kc[k_]
            vy[k_] = -(kck * (u0[0] + u0[1]))
            vm[k_] = kck * (u1[0] + u1[1])
        fy += vy
        mth += vm
        frac = fb_r1[0] - fa1[0]
        frac /= self.lat
        vx = self.kax * np.abs(u)
        vx *= u
        vx *= frac
        fx += vx
        # Kirchhoff terms (Eq. 12 with omega = -r, lambda_11 = 0)
        p_y = l22 * w
        p_y -= l26 * om
        mo = self.m * om
        rhs_u = mo * w
        rhs_u += om * p_y
        np.negative(rhs_u, out=rhs_u)
        rhs_u += fx
        rhs_w = mo * u
        rhs_w -= dl22 * w
        rhs_w += dl26 * om
        rhs_w += fy
        rhs_q = dl26 * w
        rhs_q -= dl66 * om
        rhs_q += u * p_y
        rhs_q += mth
        # closed-form solve: du = rhs_u / m; 2x2 block [m22 -l26; -l26 m33] by Cramer
        m22 = self.m + l22
        m33 = self.j + l66
        det = m22 * m33
        det -= l26 * l26
        dmin = float(det.min())
        if not dmin > 0:
            nan = np.isnan(det)
            if nan.any():
                raise FloatingPointError("non-finite state or loads", int(np.argmax(nan)))
            raise ZeroDivisionError("singular mass matrix", int(np.argmin(det)))
        np.divide(rhs_u, self.m, out=out[3])
        dw = out[4]
        np.multiply(m33, rhs_w, out=dw)
        dw += l26 * rhs_q
        dw /= det
        dom = out[5]
        np.multiply(m22, rhs_q, out=dom)
        dom += l26 * rhs_w
        dom /= det
        out[6] = 0.0
        return (b - a, a, b, s, c)


def table_viscous_loads(p: Params, fa, fb, u, w, xp=NP):
    """Viscous loads from a coefficient table (Eqs. 15-18, corrected).

    Full-immersion wind-axis coefficients at (V, alpha) are turned into body
    axes (erratum 12): F = q (-Cd V_hat + Cl p_hat), V_hat = (cos a, sin a),
    p_hat = (sin a, -cos a). During partial immersion every load is scaled by
    the wetted fraction S/S0 of the lateral area (Eq. 17) and the force's line
    of action moves with the centroid of the wetted lateral area: the moment is
    (S/S0) [M_full + F_y,full (xi_c,wet - xi_c,full)] (nose-down sense), which
    equals Eq. 18 at full immersion and so removes the jump of erratum 11.
    """
    vv = xp.sqrt(u * u + w * w)
    al = xp.atan2(w, u)
    cd, cl, mz = xp.lookup(p.table, vv, al)
    q = 0.5 * p.rho * vv * vv
    ca = xp.cos(al)
    sa = xp.sin(al)
    fx = q * (-cd * ca + cl * sa)
    fy = q * (-cd * sa - cl * ca)
    r0 = fb[Q_R1_0] - fa[Q_R1_0]
    r1 = fb[Q_R1_0 + 1] - fa[Q_R1_0 + 1]
    frac = r0 / p.tables.lateral_integral
    xi_wet = xp.where(r0 > 0, r1 / xp.where(r0 > 0, r0, 1.0), 0.0) - p.x_cg
    # lateral-area centroid shift; the force along y at xi gives a nose-down moment -xi F_y
    m = q * mz - fy * (xi_wet - p.xi_c_full)
    return fx * frac, fy * frac, m * frac


def make_params(bodies, entries, hydro: HydroModel, xp=NP):
    """Params and initial state rows for one case (xp = PY) or N cases (NP).

    bodies : a Body or a sequence of N Bodies sharing one Shape object
    entries : an EntryState or a sequence of N
    """
    single = xp is not NP
    if single:
        bodies, entries = [bodies], [entries]
    n = len(entries)
    if isinstance(bodies, Body):
        bodies = [bodies] * n
    if len(bodies) != n:
        raise ValueError(f"{len(bodies)} bodies for {n} entry states")
    shape = bodies[0].shape
    length = bodies[0].length_m
    for bd in bodies:
        if bd.shape is not shape and not (bd.shape.name == "paper" and shape.name == "paper"
                                          and bd.length_m == length):
            raise ValueError("all cases of a batch must share one body shape")
    tables = immersion_tables(shape)
    rows, ys = [], []
    for bd, en in zip(bodies, entries):
        r, ysurf = initial_state(bd, en)
        rows.append(r)
        ys.append(ysurf)
    table = None
    if hydro.viscous == "table":
        table = hydro.table
        if table is None:
            from pipeline.model.hydro import default_coefficient_table
            table = default_coefficient_table(shape, bodies[0].cg_from_tail_m,
                                              bodies[0].water_density_kgm3, tables=tables)
    f = tables.total
    xi_c_full = [float(f[Q_R1_0 + 1] / f[Q_R1_0]) - bd.cg_from_tail_m for bd in bodies]

    def col(vals):
        return vals[0] if single else np.asarray(vals, float)

    p = Params(
        m=col([bd.mass_kg for bd in bodies]),
        j=col([bd.pitch_inertia_kgm2 for bd in bodies]),
        x_cg=col([bd.cg_from_tail_m for bd in bodies]),
        rho=col([bd.water_density_kgm3 for bd in bodies]),
        g=col([bd.g_ms2 for bd in bodies]),
        y_surface=col(ys),
        length_m=float(length),
        tables=tables,
        hydro=hydro,
        table=table,
        xi_c_full=col(xi_c_full),
    )
    state = rows[0] if single else [np.array(c, float) for c in zip(*rows)]
    return p, state


def specific_force_g(state, deriv, p: Params, sensor_xi_m, xp=NP):
    """Specific force at a body station in body axes, in g (G0 = 9.80665).

    The station is sensor_xi_m ahead of the CG. Its acceleration in body axes
    is a = (du/dt + omega w - omega^2 xi,  dw/dt - omega u - (domega/dt) xi)
    (rigid-body kinematics with the counter-clockwise rate r = -omega); an
    accelerometer reads a - g_vec with g_vec = (g sin theta, -g cos theta) in
    body axes. Returns (axial_g, radial_g); radial is along the body's upward
    normal (the paper's Y axis).
    """
    x, y, th, u, w, om, xa = state
    dx, dy, dth, du, dw, dom, dxa = deriv
    ax = du + om * w - om * om * sensor_xi_m - p.g * xp.sin(th)
    ay = dw - om * u - dom * sensor_xi_m + p.g * xp.cos(th)
    return ax / G0, ay / G0
