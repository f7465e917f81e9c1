"""Viscous coefficient tables of the fully immersed body (Eqs. 15-18, corrected).

:class:`CoefficientTable` holds dimensional coefficients (erratum 9) on a
speed x angle-of-attack grid: ``cd_m2 = D / (rho V^2 / 2)``,
``cl_m2 = L / (rho V^2 / 2)``, ``mz_m3 = M / (rho V^2 / 2)`` for the FULLY
immersed body, in wind axes (drag along -V, lift across V; erratum 12), the
moment about the CG. A table used beside the added-mass terms of Eq. 12 must
hold VISCOUS PARTS ONLY (erratum 13); :func:`default_coefficient_table` is such
a table (slender-body viscous crossflow of Allen and Perkins plus a constant
axial drag). :func:`table_viscous_loads` turns a table into the loads of a
partly wetted body. Sign conventions are those of docs/model.md (slope
convention).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from pipeline.constants import WATER_DENSITY_KGM3
from pipeline.model._backend import NP
from pipeline.model.geometry import Shape
from pipeline.model.hydro import AXIAL_CD0, ETA_CDC, strip_viscous_loads
from pipeline.model.immersion import Q_R1_0, ImmersionTables

PAPER_SPEEDS_MS = (1.0, 5.0, 10.0, 20.0)
PAPER_ALPHAS_DEG = tuple(float(a) for a in range(0, 91, 10))


@dataclass(frozen=True)
class CoefficientTable:
    """Dimensional viscous coefficients of the fully immersed body (Eqs. 15-16).

    Attributes
    ----------
    speeds_ms : (n_v,) increasing speeds [m/s]
    alphas_deg : (n_a,) increasing angles of attack, from 0 to 90 deg
    cd_m2, cl_m2 : (n_v, n_a) drag and lift over (rho V^2 / 2) [m^2], wind axes
    mz_m3 : (n_v, n_a) pitching moment about the CG over (rho V^2 / 2) [m^3],
        positive in the sense that increases the slope theta (nose down)
    viscous_only : True when the table holds viscous parts only (required
        beside the added-mass terms; erratum 13)

    Conventions (slope convention, docs/model.md): alpha > 0 when the nose is
    below the velocity. Drag acts along -V. Lift acts along
    p = (sin a, -cos a) in body axes (x to the nose, y the upward normal), i.e.
    across V towards the side that turns the velocity back onto the axis for
    alpha > 0. Outside 0..90 deg: Cd(-a) = Cd(a), Cl(-a) = -Cl(a),
    mz(-a) = -mz(a); Cd(180-a) = Cd(a), Cl(180-a) = -Cl(a), mz(180-a) = mz(a)
    (fore-aft symmetric crossflow; documented approximation for tail-first
    motion). Speeds outside the grid take the nearest column (no extrapolation).
    """

    speeds_ms: np.ndarray
    alphas_deg: np.ndarray
    cd_m2: np.ndarray
    cl_m2: np.ndarray
    mz_m3: np.ndarray
    viscous_only: bool = True
    source: str = ""

    def __post_init__(self):
        v = np.asarray(self.speeds_ms, float)
        a = np.asarray(self.alphas_deg, float)
        for name in ("cd_m2", "cl_m2", "mz_m3"):
            arr = np.asarray(getattr(self, name), float)
            if arr.shape != (v.size, a.size):
                raise ValueError(f"{name} must have shape ({v.size}, {a.size}), got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} holds NaN or infinite values")
            object.__setattr__(self, name, arr)
        if v.size < 1 or a.size < 2:
            raise ValueError("a coefficient table needs at least 1 speed and 2 angles")
        if np.any(np.diff(v) <= 0) or np.any(np.diff(a) <= 0):
            raise ValueError("table speeds and angles must increase strictly")
        if np.any(v <= 0):
            raise ValueError("table speeds must be > 0")
        if abs(a[0]) > 1e-9 or abs(a[-1] - 90.0) > 1e-9:
            raise ValueError(f"table angles must run from 0 to 90 deg, got {a[0]:g}..{a[-1]:g}")
        object.__setattr__(self, "speeds_ms", v)
        object.__setattr__(self, "alphas_deg", a)
        object.__setattr__(self, "_lists", (v.tolist(), np.radians(a).tolist(),
                       self.cd_m2.tolist(), self.cl_m2.tolist(), self.mz_m3.tolist()))

    @classmethod
    def from_rows(cls, speed_ms, alpha_deg, cd_m2, cl_m2, mz_m3, **kw) -> "CoefficientTable":
        """Build from long-format rows (one row per grid point, any order).

        Raises ValueError if the rows do not fill a complete speed x alpha grid
        exactly once.
        """
        cols = [np.asarray(c, float).ravel() for c in (speed_ms, alpha_deg, cd_m2, cl_m2, mz_m3)]
        n = cols[0].size
        if any(c.size != n for c in cols) or n == 0:
            raise ValueError("coefficient rows must be non-empty columns of equal length")
        for c in cols:
            if not np.all(np.isfinite(c)):
                raise ValueError("coefficient rows hold NaN or infinite values")
        v = np.unique(cols[0])
        a = np.unique(cols[1])
        if n != v.size * a.size:
            raise ValueError(f"rows do not form a full grid: {n} rows for {v.size} speeds "
                             f"x {a.size} angles")
        grid = np.full((3, v.size, a.size), np.nan)
        iv = np.searchsorted(v, cols[0])
        ia = np.searchsorted(a, cols[1])
        seen = np.zeros((v.size, a.size), bool)
        for r in range(n):
            if seen[iv[r], ia[r]]:
                raise ValueError(f"duplicate grid point speed {cols[0][r]:g} m/s, "
                                 f"alpha {cols[1][r]:g} deg")
            seen[iv[r], ia[r]] = True
            grid[:, iv[r], ia[r]] = cols[2][r], cols[3][r], cols[4][r]
        return cls(v, a, grid[0], grid[1], grid[2], **kw)

    def to_rows(self) -> dict[str, np.ndarray]:
        """Long-format columns (the CSV format of docs/model.md)."""
        vv, aa = np.meshgrid(self.speeds_ms, self.alphas_deg, indexing="ij")
        return {"speed_ms": vv.ravel(), "alpha_deg": aa.ravel(), "cd_m2": self.cd_m2.ravel(),
                "cl_m2": self.cl_m2.ravel(), "mz_m3": self.mz_m3.ravel()}

    def lookup(self, speed_ms, alpha_rad):
        """Bilinear interpolation with the odd/even extensions (vectorised).

        Returns (cd [m^2], cl [m^2], mz [m^3]) at any speed and angle [rad].
        """
        v = np.asarray(speed_ms, float)
        a = np.asarray(alpha_rad, float)
        a = np.arctan2(np.sin(a), np.cos(a))            # wrap to (-pi, pi]
        sgn = np.where(a < 0, -1.0, 1.0)
        aa = np.abs(a)
        back = aa > 0.5 * np.pi
        aa = np.where(back, np.pi - aa, aa)
        ag = np.radians(self.alphas_deg)
        ia = np.clip(np.searchsorted(ag, aa, side="right") - 1, 0, ag.size - 2)
        ta = np.clip((aa - ag[ia]) / (ag[ia + 1] - ag[ia]), 0.0, 1.0)
        vs = self.speeds_ms
        if vs.size == 1:
            iv = np.zeros(v.shape, int)
            tv = np.zeros(v.shape)
            iv1 = iv
        else:
            vc = np.clip(v, vs[0], vs[-1])
            iv = np.clip(np.searchsorted(vs, vc, side="right") - 1, 0, vs.size - 2)
            tv = (vc - vs[iv]) / (vs[iv + 1] - vs[iv])
            iv1 = iv + 1
        out = []
        for tab in (self.cd_m2, self.cl_m2, self.mz_m3):
            lo = tab[iv, ia] * (1 - ta) + tab[iv, ia + 1] * ta
            hi = tab[iv1, ia] * (1 - ta) + tab[iv1, ia + 1] * ta
            out.append(lo * (1 - tv) + hi * tv)
        cd, cl, mz = out
        cl = cl * sgn * np.where(back, -1.0, 1.0)
        mz = mz * sgn
        return cd, cl, mz

    def lookup_scalar(self, speed_ms: float, alpha_rad: float):
        """:meth:`lookup` for one case, on Python floats (fast path)."""
        vs, ag, cdt, clt, mzt = self._lists
        a = math.atan2(math.sin(alpha_rad), math.cos(alpha_rad))
        sgn = -1.0 if a < 0 else 1.0
        aa = abs(a)
        back = aa > 0.5 * math.pi
        if back:
            aa = math.pi - aa
        ia = min(max(bisect.bisect_right(ag, aa) - 1, 0), len(ag) - 2)
        ta = min(max((aa - ag[ia]) / (ag[ia + 1] - ag[ia]), 0.0), 1.0)
        if len(vs) == 1:
            iv, iv1, tv = 0, 0, 0.0
        else:
            vc = min(max(speed_ms, vs[0]), vs[-1])
            iv = min(max(bisect.bisect_right(vs, vc) - 1, 0), len(vs) - 2)
            iv1 = iv + 1
            tv = (vc - vs[iv]) / (vs[iv1] - vs[iv])
        res = []
        for tab in (cdt, clt, mzt):
            lo = tab[iv][ia] * (1 - ta) + tab[iv][ia + 1] * ta
            hi = tab[iv1][ia] * (1 - ta) + tab[iv1][ia + 1] * ta
            res.append(lo * (1 - tv) + hi * tv)
        cd, cl, mz = res
        cl = cl * sgn * (-1.0 if back else 1.0)
        return cd, cl, mz * sgn


def default_coefficient_table(shape: Shape, x_cg_m: float, rho_kgm3: float = WATER_DENSITY_KGM3,
                              speeds_ms=PAPER_SPEEDS_MS, alphas_deg=PAPER_ALPHAS_DEG,
                              eta_cdc: float = ETA_CDC, cd0: float = AXIAL_CD0,
                              tables: ImmersionTables | None = None) -> CoefficientTable:
    """The shipped viscous table: slender-body viscous crossflow + axial drag.

    For the fully immersed body at zero pitch rate, speed V and angle alpha:
    normal force N = q eta Cdc sin^2(a) int 2R dx (Allen & Perkins 1951),
    axial force A = q Cd0 pi R_max^2 cos^2(a), moment about the CG
    M = -q eta Cdc sin^2(a) int 2R (x - x_cg) dx (nose-down positive), with
    q = rho V^2 / 2; then Cd = (A cos a + N sin a) / q, Cl = (N cos a - A sin a) / q,
    mz = M / q. VISCOUS PARTS ONLY: the potential (Munk) moment and lift are
    produced by the added-mass terms of the dynamics and must not be in the
    table (erratum 13). Reynolds-number effects are neglected, so every speed
    column is the same (the paper's grid is kept so a user's CFD table drops in).
    """
    tables = tables or ImmersionTables(shape)
    v = np.asarray(speeds_ms, float)
    a = np.radians(np.asarray(alphas_deg, float))
    vv, aa = np.meshgrid(v, a, indexing="ij")
    u = vv * np.cos(aa)
    w = vv * np.sin(aa)
    fx, fy, m = strip_viscous_loads(tables, np.zeros_like(u), np.full_like(u, shape.length_m),
                                    x_cg_m, u, w, np.zeros_like(u), rho_kgm3, eta_cdc, cd0)
    q = 0.5 * rho_kgm3 * vv ** 2
    # body (fx, fy) -> wind axes: drag along -V, lift along p = (sin a, -cos a)
    cd = -(fx * np.cos(aa) + fy * np.sin(aa)) / q
    cl = (fx * np.sin(aa) - fy * np.cos(aa)) / q
    mz = m / q
    return CoefficientTable(v, np.asarray(alphas_deg, float), cd, cl, mz, viscous_only=True,
                            source=f"slender-body viscous crossflow (Allen-Perkins, "
                                   f"eta*Cdc = {eta_cdc:g}) + axial Cd0 = {cd0:g}")


def munk_moment_coefficient(shape: Shape, alphas_deg):
    """Potential (Munk) steady moment of the fully immersed body over q [m^3].

    M = (lambda_22 - lambda_11) u w = lambda_22 V^2 sin a cos a (destabilising,
    nose-down positive for alpha > 0); over q = rho V^2 / 2 it is
    2 pi int R^2 dx sin a cos a. This is the part a steady CFD moment holds on
    top of the viscous table (erratum 13); it is not used by the dynamics,
    which produces it from the added masses.
    """
    a = np.radians(np.asarray(alphas_deg, float))
    return 2.0 * shape.volume_m3 * np.sin(a) * np.cos(a)


def table_viscous_loads(p, fa, fb, u, w, xp=NP):
    """Viscous loads from a coefficient table (Eqs. 15-18, corrected).

    p : the dynamics' Params (``table``, ``rho`` [kg/m^3], ``x_cg`` [m from
    the tail], ``xi_c_full`` [m], ``tables``); fa, fb : immersion integrals at
    the ends of the wetted interval; u, w : body-axis velocity [m/s].
    Returns (F_x [N], F_y [N], M [N m], nose-down positive) in body axes.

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
