"""Hydrostatic, added-mass and viscous strip loads of a partly wetted body.

Pure numerics on floats or numpy arrays (SI units). Every function takes the
immersion integrals of the wetted interval ``[a, b]`` of the axis (stations
in metres from the tail; :class:`pipeline.model.immersion.ImmersionTables`)
and is written once for both back-ends of :mod:`pipeline.model._backend`:
Python floats for one case, numpy arrays for N cases.

- added masses about the CG, lambda_22, lambda_26, lambda_66 =
  rho pi int R^2 (x - x_cg)^k dx, k = 0, 1, 2 (Eq. 13, erratum 7: about the
  CG, not about the tail), and their rates (Eq. 14, erratum 8);
- buoyancy and gravity on the body axes (Eqs. 4-6 and 19, errata 4-5);
- viscous crossflow by strips (Allen & Perkins 1951) and axial drag;
- volume, buoyancy centre and wetted lateral area 2 pi int R dx (Eq. 17).
"""

from __future__ import annotations

import math

import numpy as np

from pipeline.model._backend import NP
from pipeline.model.immersion import (Q_R1_0, Q_R1_1, Q_R1_2, Q_R1_3, Q_R2_0, Q_R2_1, Q_R2_2,
                                      ImmersionTables)

# Allen & Perkins (1951), NACA Report 1048: viscous crossflow on an inclined
# body of revolution, dF/dx = eta * Cdc * 2R * (1/2) rho (V sin a)^2.
# eta: ratio of the drag of a finite cylinder to the infinite one, 0.68 for a
# fineness ratio L/D = 10 (their Fig. 4 / Hoerner, Fluid-Dynamic Drag, 3-16);
# Cdc: drag coefficient of an infinite circular cylinder in subcritical
# crossflow, 1.2.
ALLEN_PERKINS_ETA = 0.68
CROSSFLOW_CD = 1.2
ETA_CDC = ALLEN_PERKINS_ETA * CROSSFLOW_CD
# Axial drag coefficient of the body at zero incidence, referred to the
# maximum cross-section pi R_max^2 (ogive nose, blunt truncated stern; the
# order of magnitude of Hoerner's data for fineness ratio 10 with base drag).
AXIAL_CD0 = 0.15


def interval_integrals(tables: ImmersionTables, a, b) -> np.ndarray:
    """``int_a^b R^p x^k dx`` for the 7 (p, k) pairs -> (..., 7) (vectorised)."""
    return tables.eval(b) - tables.eval(a)


def added_masses_about_cg(i_r2, x_cg, kpi):
    """Added masses of the wetted part about the CG (Eq. 13, erratum 7).

    i_r2 : (int R^2, int R^2 x, int R^2 x^2) over the wetted interval, x from
        the tail [m^3, m^4, m^5]
    x_cg : CG station [m from the tail]
    kpi : rho pi [kg/m^3], the sectional added mass of a circle over R^2

    Returns (lambda_22 [kg], lambda_26 [kg m], lambda_66 [kg m^2]) =
    rho pi int R^2 xi^k, xi = x - x_cg (binomial shift); lambda_11 = 0.
    """
    i0, i1, i2 = i_r2
    return kpi * i0, kpi * (i1 - x_cg * i0), kpi * (i2 - 2.0 * x_cg * i1 + x_cg * x_cg * i0)


def added_mass_rates(r2_a, da, r2_b, db, xi_a, xi_b, kpi):
    """Rates of the added masses (Eq. 14, erratum 8).

    The sectional added mass rho pi R^2 at each moving end of the wetted
    interval, times xi^k (k = 0, 1, 2), times the rate of that end:
    d lambda / dt = g_b xi_b^k - g_a xi_a^k with g = rho pi R^2 dx/dt.

    r2_a, r2_b : R^2 at the ends [m^2]; da, db : rates of the ends [m/s];
    xi_a, xi_b : ends about the CG [m]; kpi : rho pi [kg/m^3].
    Returns (d lambda_22 [kg/s], d lambda_26 [kg m/s], d lambda_66 [kg m^2/s]).
    """
    ga = kpi * r2_a * da
    gb = kpi * r2_b * db
    return gb - ga, gb * xi_b - ga * xi_a, gb * xi_b * xi_b - ga * xi_a * xi_a


def added_masses(tables: ImmersionTables, a, b, x_cg, rho_kgm3):
    """Added masses of the wetted interval [a, b] about the CG (Eq. 13, corrected).

    Sectional added mass of a circle in crossflow: rho pi R^2.

    Returns (lambda_22 [kg], lambda_26 [kg m], lambda_66 [kg m^2]); lambda_11 = 0.
    """
    f = interval_integrals(tables, a, b)
    return added_masses_about_cg((f[..., Q_R2_0], f[..., Q_R2_1], f[..., Q_R2_2]), x_cg,
                                 rho_kgm3 * np.pi)


def gravity_buoyancy_loads(mg, g, l22, l26, sin_th, cos_th):
    """Gravity and buoyancy on the body axes (Eqs. 4-6 and 19, errata 4-5).

    mg : weight [N]; g : gravity [m/s^2]; l22, l26 : added masses of the wetted
    part [kg, kg m] (rho pi int R^2 xi^k, so the buoyancy is B = g l22 and its
    moment about the CG g l26 cos theta); sin_th, cos_th : of the slope theta.

    Returns (X [N], Y [N], M [N m]): X = (m g - B) sin theta,
    Y = -(m g - B) cos theta, M = -g l26 cos theta (nose-down positive: the
    buoyancy of a wet nose lifts it, erratum 4).
    """
    net = mg - g * l22
    return net * sin_th, -net * cos_th, -g * cos_th * l26


def buoyancy(tables: ImmersionTables, a, b, rho_kgm3, g_ms2):
    """Buoyant force and its centre for the wetted interval [a, b] (Eqs. 4-5).

    Returns (B [N], x_b [m from the tail]; NaN where nothing is wetted).
    """
    f = interval_integrals(tables, a, b)
    vol = np.pi * f[..., Q_R2_0]
    with np.errstate(invalid="ignore", divide="ignore"):
        xb = np.where(vol > 0, np.pi * f[..., Q_R2_1] / np.where(vol > 0, vol, 1.0), np.nan)
    return rho_kgm3 * g_ms2 * vol, xb


def wetted_area(tables: ImmersionTables, a, b):
    """Wetted lateral area S = 2 pi int_a^b R dx [m^2] (Eq. 17, erratum 10)."""
    f = interval_integrals(tables, a, b)
    return 2.0 * np.pi * f[..., Q_R1_0]


def crossflow_split(a, b, x_cg, w, omega, xp=NP):
    """Station [m from the tail] where the strip normal velocity s = w - omega xi
    changes sign, clipped to the wetted interval [a, b]."""
    r = -omega
    big = abs(r) > 1e-12
    r_safe = xp.where(big, r, 1.0)
    x0 = xp.where(big, x_cg - w / r_safe, -1e300)
    return xp.clip(x0, a, b)


def _crossflow_piece(k, s0, r, x_cg, lo, hi, f_lo, f_hi, xp):
    """(int R |s| s dx, int R |s| s xi dx) over [lo, hi], where s keeps its sign.

    With x from the tail, s = s0 + r x (s0 = w - r x_cg), so with
    B_j = int R x^j:  int R s^2 = s0^2 B0 + 2 s0 r B1 + r^2 B2 and
    int R s^2 xi = s0^2 B1 + 2 s0 r B2 + r^2 B3 - x_cg int R s^2;
    k = (s0^2, 2 s0 r, r^2) [m^2/s^2, m/s^2, 1/s^2]. Units m^4/s^2, m^5/s^2.
    """
    k0, k1, k2 = k
    b0 = f_hi[Q_R1_0] - f_lo[Q_R1_0]
    b1 = f_hi[Q_R1_1] - f_lo[Q_R1_1]
    b2 = f_hi[Q_R1_2] - f_lo[Q_R1_2]
    b3 = f_hi[Q_R1_3] - f_lo[Q_R1_3]
    i0 = k0 * b0 + k1 * b1 + k2 * b2
    i1 = k0 * b1 + k1 * b2 + k2 * b3 - x_cg * i0
    sig = xp.sign(s0 + r * (0.5 * (lo + hi)))            # sign of s on the piece
    return sig * i0, sig * i1


def strip_viscous_loads(tables: ImmersionTables, a, b, x_cg, u, w, omega, rho_kgm3,
                        eta_cdc: float = ETA_CDC, cd0: float = AXIAL_CD0, xp=NP,
                        fa=None, fb=None):
    """Viscous loads of the wetted interval [a, b] by strips.

    Allen-Perkins viscous crossflow with the local normal velocity of each
    strip, ``s(xi) = w - omega * xi`` (xi = x - x_cg [m]; omega = d theta/dt
    [rad/s] in the slope convention; u, w [m/s]):
    ``dF_y = -(1/2) rho eta Cdc 2R |s| s dxi`` and ``dM_ccw = xi dF_y``. Since
    s is linear in xi, ``int R |s| s xi^k`` is exact from the moments
    ``int R xi^j`` (j <= 3) on each side of the zero of s
    (:func:`crossflow_split`): one piece where s keeps its sign on [a, b], two
    for the cases where it changes sign inside. Axial drag:
    ``F_x = -(1/2) rho Cd0 pi R_max^2 |u| u`` scaled by the wetted fraction of
    the lateral area (Eq. 17's linear wetted-area scaling).

    ``xp`` is the back-end (:data:`pipeline.model._backend.NP` for arrays of
    any shape, ``PY`` for floats); ``fa``, ``fb`` optionally pass the
    integrals at a and b when the caller has them.

    Returns (F_x [N], F_y [N], M [N m]) in body axes (x to the nose, y the
    upward normal); M is positive in the sense that increases theta (nose down).
    """
    r = -omega                                            # counter-clockwise rate
    c = crossflow_split(a, b, x_cg, w, omega, xp)
    if fa is None:
        fa = xp.integrals(tables, a)
    if fb is None:
        fb = xp.integrals(tables, b)
    s0 = w - r * x_cg
    k = (s0 * s0, 2.0 * s0 * r, r * r)
    j0, j1 = _crossflow_piece(k, s0, r, x_cg, a, b, fa, fb, xp)
    split = xp.cases_where(a, c, b)                       # s changes sign inside (a, b)
    if split is not None:
        sub = xp.sub
        ks = [sub(q, split) for q in k]
        s0s, rs, xs, cs = sub(s0, split), sub(r, split), sub(x_cg, split), sub(c, split)
        fc = xp.integrals_r1(tables, cs)
        fa_s, fb_s = xp.sub_rows(fa, split), xp.sub_rows(fb, split)
        lo0, lo1 = _crossflow_piece(ks, s0s, rs, xs, sub(a, split), cs, fa_s, fc, xp)
        hi0, hi1 = _crossflow_piece(ks, s0s, rs, xs, cs, sub(b, split), fc, fb_s, xp)
        j0 = xp.put(j0, split, lo0 + hi0)
        j1 = xp.put(j1, split, lo1 + hi1)
    kc = rho_kgm3 * eta_cdc
    frac = (fb[Q_R1_0] - fa[Q_R1_0]) / tables.lateral_integral
    rmax = tables.max_radius_m
    fx = -0.5 * rho_kgm3 * cd0 * math.pi * rmax * rmax * xp.abs(u) * u * frac
    return fx, -(kc * j0), kc * j1
