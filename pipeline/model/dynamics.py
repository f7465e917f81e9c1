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
is wet), plus the viscous loads, and with ``HydroModel.base_term`` the
slender-body base term of the stern after full immersion
(:func:`pipeline.model.impact.base_loads`). ``HydroModel.entry_model =
"wagner"`` lengthens the wetted part of the nose by Wagner's pile-up
(:func:`pipeline.model.impact.pileup_wetted_length`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pipeline.constants import G0
from pipeline.model._backend import NP
from pipeline.model.bodies import Body, EntryState, HydroModel
from pipeline.model.coefficients import (CoefficientTable, default_coefficient_table,
                                         table_viscous_loads)
from pipeline.model.geometry import Shape
from pipeline.model.hydro import (added_mass_rates, added_masses_about_cg,
                                  gravity_buoyancy_loads, strip_viscous_loads)
from pipeline.model.immersion import Q_R1_0, Q_R2_0, Q_R2_1, Q_R2_2, ImmersionTables
from pipeline.model.impact import base_loads, nose_length, pileup_wetted_length

__all__ = ["G0", "Body", "EntryState", "HydroModel", "Params", "make_params", "derivative",
           "wetted_interval", "kirchhoff_accelerations", "specific_force_g",
           "table_viscous_loads", "immersion_tables", "initial_state"]


@dataclass
class Params:
    """Numbers the right-hand side needs, as floats (one case) or (N,) arrays.

    m [kg], j [kg m^2] about the CG, x_cg [m from the tail], rho [kg/m^3],
    g [m/s^2], y_surface [m], length_m [m], xi_c_full [m]: centroid of the
    lateral area ahead of the CG. Built by :func:`make_params`; ``tables`` and
    ``hydro`` are shared by all cases. The named coefficients
    (:mod:`pipeline.model.named`) may differ per case: eta_cdc and cd0 (strip
    viscous loads), added_mass_scale, pileup (Wagner factor);
    a value every case shares is a float.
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
    eta_cdc: object = None
    cd0: object = None
    added_mass_scale: object = None
    pileup: object = None
    extra: dict = field(default_factory=dict)

    def __post_init__(self):
        h = self.hydro
        for name, value in (("eta_cdc", h.eta_cdc), ("cd0", h.cd0),
                            ("added_mass_scale", h.added_mass_scale), ("pileup", h.pileup)):
            if getattr(self, name) is None:
                setattr(self, name, float(value))
        # per-case constants of the right-hand side, computed once
        self.kpi = self.rho * math.pi                 # sectional added mass / R^2 (buoyancy)
        # the added-mass scale enters only when some case differs from 1: the
        # default runs keep their operations and their bits
        self.scaled_am = not (isinstance(self.added_mass_scale, float)
                               and self.added_mass_scale == 1.0)
        self.mg = self.m * self.g
        self.r2_base = self.tables.section_r2_scalar(0.0)       # R_b^2 of the stern [m^2]
        self.l_nose = nose_length(self.tables.shape) if self.hydro.entry_model == "wagner" else 0.0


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


def wetted_interval(state, p: Params, xp=NP, sin_th=None, cos_th=None, dy=None):
    """Wetted interval [a, b] of the axis [m from the tail] and the rates of its ends [m/s].

    Geometric: the axis point at station x is at height
    y_cg - (x - x_cg) sin theta; it is wet below y_surface. For sin theta > 0
    (nose down) the wetted part is [x_c, L] with
    x_c = x_cg + (y_cg - y_surface) / sin theta, and
    dx_c/dt = (dY/dt - (x_c - x_cg) cos theta omega) / sin theta; for
    sin theta < 0 it is [0, x_c]. Axial: [L - x_a, L] with x_a from the state.

    Returns (a, b, da/dt, db/dt). ``sin_th``, ``cos_th`` and ``dy`` (dY/dt)
    optionally pass what the caller has already computed.
    """
    x, y, th, u, w, om, xa = state
    L = p.length_m
    if p.hydro.wetted == "axial":
        a = L - xp.clip(xa, 0.0, L)
        da = xp.where(xp.inside(xa, 0.0, L), -_xa_rate(state, p, xp), 0.0)
        return a, L + 0.0 * a, da, 0.0 * a
    s = xp.sin(th) if sin_th is None else sin_th
    c = xp.cos(th) if cos_th is None else cos_th
    if dy is None:
        dy = w * c - u * s
    s = xp.away_from_zero(s, 1e-9)
    xc = p.x_cg + (y - p.y_surface) / s
    rate = xp.where(xp.inside(xc, 0.0, L), (dy - (xc - p.x_cg) * c * om) / s, 0.0)
    xc = xp.clip(xc, 0.0, L)
    down = s > 0                                   # sin theta = 0 counts as nose down
    if p.hydro.entry_model == "wagner":            # pile-up on the nose (nose-down entry)
        lw, dlw = pileup_wetted_length(L - xc, -rate, p.pileup, p.l_nose, xp)
        xc_w = xp.clip(L - lw, 0.0, L)
        rate_w = xp.where(xp.inside(L - lw, 0.0, L), -dlw, 0.0)
        xc = xp.where(down, xc_w, xc)
        rate = xp.where(down, rate_w, rate)
    # (choose: with every case nose down, b = L and db/dt = 0 stay numbers)
    return xp.choose(down, (xc, L, rate, 0.0), (0.0, xc, 0.0, rate))


def _xa_rate(state, p: Params, xp=NP):
    """dx_a/dt = u [m/s] while the nose is in contact (the paper's Eq. 14 option)."""
    x, y, th, u, w, om, xa = state
    y_nose = y - (p.length_m - p.x_cg) * xp.sin(th)
    if xp.batch:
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
    x, y, th, u, w, om, xa = state
    s = xp.sin(th)
    c = xp.cos(th)
    dx = u * c + w * s                                  # kinematics
    dy = w * c - u * s
    a, b, da, db = wetted_interval(state, p, xp, s, c, dy)
    hv = p.hydro
    fa, r2a = xp.integrals_r2(p.tables, a)
    fb, r2b = xp.integrals_r2(p.tables, b)
    xcg = p.x_cg
    i_r2 = (fb[Q_R2_0] - fa[Q_R2_0], fb[Q_R2_1] - fa[Q_R2_1], fb[Q_R2_2] - fa[Q_R2_2])
    l22, l26, l66 = added_masses_about_cg(i_r2, xcg, p.kpi)                     # Eq. 13
    dl22, dl26, dl66 = added_mass_rates(r2a, da, r2b, db, a - xcg, b - xcg, p.kpi)   # Eq. 14
    fx, fy, mth = gravity_buoyancy_loads(p.mg, p.g, l22, l26, s, c)            # Eqs. 4-6, 19
    if p.scaled_am:                 # added-mass scale: every added-mass term, not the buoyancy
        k = p.added_mass_scale
        l22, l26, l66, dl22, dl26, dl66 = (k * v for v in (l22, l26, l66, dl22, dl26, dl66))
    if hv.viscous != "none":
        if hv.viscous == "strip":
            vx, vy, vm = strip_viscous_loads(p.tables, a, b, xcg, u, w, om, p.rho, p.eta_cdc,
                                             p.cd0, xp, fa, fb)
        else:
            vx, vy, vm = table_viscous_loads(p, fa, fb, u, w, xp)              # Eqs. 15-18
        fx = fx + vx
        fy = fy + vy
        mth = mth + vm
    if hv.base_term and hv.added_mass:                 # full immersion: the stern's base term
        by, bm = base_loads(p.r2_base, u, w, om, xcg,
                            p.kpi * p.added_mass_scale if p.scaled_am else p.kpi)
        full = (a <= 0.0) & (b >= p.length_m) if xp.batch else (a <= 0.0 and b >= p.length_m)
        fy = fy + xp.where(full, by, 0.0)
        mth = mth + xp.where(full, bm, 0.0)
    if not hv.added_mass:
        l22 = l26 = l66 = dl22 = dl26 = dl66 = 0.0 * l22
    du, dw, dom = kirchhoff_accelerations(p.m, p.j, (l22, l26, l66), (dl22, dl26, dl66),
                                          u, w, om, (fx, fy, mth), xp)
    dxa = _xa_rate(state, p, xp) if hv.wetted == "axial" else 0.0 * u
    return (dx, dy, om, du, dw, dom, dxa), (b - a, a, b)


def kirchhoff_accelerations(m, j, lam, dlam, u, w, om, loads, xp=NP):
    """Accelerations of Kirchhoff's equations with time-varying added masses
    (Eq. 12 corrected and Eq. 19, written for omega = -r; lambda_11 = 0).

    m [kg], j [kg m^2] : mass and pitch inertia about the CG
    lam = (l22 [kg], l26 [kg m], l66 [kg m^2]), dlam their rates (Eq. 14)
    u, w [m/s], om [rad/s] : body-axis velocity and pitch rate
    loads = (X [N], Y [N], M [N m]) : gravity, buoyancy and viscous loads

    The added-mass accelerations are in the mass matrix (erratum 6), solved in
    closed form: its first row is decoupled, the 2x2 block by Cramer's rule.
    ``u * p_y`` in the moment holds the Munk moment u l22 w (destabilising).
    Returns (du/dt [m/s^2], dw/dt [m/s^2], domega/dt [rad/s^2]).
    """
    l22, l26, l66 = lam
    dl22, dl26, dl66 = dlam
    fx, fy, mth = loads
    p_y = l22 * w - l26 * om                            # fluid momentum across the axis
    rhs_u = -m * om * w - om * p_y + fx
    rhs_w = m * om * u - dl22 * w + dl26 * om + fy
    rhs_q = dl26 * w - dl66 * om + u * p_y + mth
    m22 = m + l22                                       # the block [m22, -l26; -l26, m33]
    m33 = j + l66
    det = m22 * m33 - l26 * l26
    if not xp.all_positive(det):
        bad = xp.first_bad(det)
        if math.isnan(float(xp.take(det, bad))):
            raise FloatingPointError("non-finite state or loads", bad)
        raise ZeroDivisionError("singular mass matrix", bad)
    return rhs_u / m, (m33 * rhs_w + l26 * rhs_q) / det, (m22 * rhs_q + l26 * rhs_w) / det


def make_params(bodies, entries, hydro: HydroModel, xp=NP, coefficients=None):
    """Params and initial state rows for one case (xp = PY) or N cases (NP).

    bodies : a Body or a sequence of N Bodies sharing one Shape object
    entries : an EntryState or a sequence of N
    coefficients : optional {name: N values} of named coefficients
        (:mod:`pipeline.model.named`) that differ per case; the others are
        ``hydro``'s. ValueError on an unknown name, a wrong length or a value
        out of its range.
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
            table = default_coefficient_table(shape, bodies[0].cg_from_tail_m,
                                              bodies[0].water_density_kgm3, tables=tables)
    f = tables.total
    xi_c_full = [float(f[Q_R1_0 + 1] / f[Q_R1_0]) - bd.cg_from_tail_m for bd in bodies]

    def col(vals, per_case=False):
        # a number shared by every case stays a float: fewer array operations, same values
        if single or (not per_case and all(v == vals[0] for v in vals)):
            return float(vals[0])
        return np.asarray(vals, float)

    per_case = _coefficient_columns(coefficients, n, col)
    p = Params(
        m=col([bd.mass_kg for bd in bodies]),
        j=col([bd.pitch_inertia_kgm2 for bd in bodies]),
        x_cg=col([bd.cg_from_tail_m for bd in bodies]),
        rho=col([bd.water_density_kgm3 for bd in bodies]),
        g=col([bd.g_ms2 for bd in bodies]),
        y_surface=col(ys, per_case=True),
        length_m=float(length),
        tables=tables,
        hydro=hydro,
        table=table,
        xi_c_full=col(xi_c_full),
        **per_case,
    )
    state = rows[0] if single else [np.array(c, float) for c in zip(*rows)]
    return p, state


def _coefficient_columns(coefficients, n: int, col) -> dict:
    """{Params field: column} of the per-case named coefficients."""
    from pipeline.model.named import coefficient

    out = {}
    for name, vals in (coefficients or {}).items():
        c = coefficient(name)
        vals = np.atleast_1d(np.asarray(vals, float))
        if vals.shape != (n,):
            raise ValueError(f"coefficient {name}: {vals.size} values for {n} cases")
        out[c.field] = col([c.check(float(v)) for v in vals])
    return out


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
