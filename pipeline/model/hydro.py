"""Hydrostatics, added masses and viscous coefficients of a partly wetted body.

Everything here is pure numerics on floats and numpy arrays (SI units).

Immersion integrals (Eqs. 4-6, 13, 14, 17)
------------------------------------------
The loads of a partly immersed slender body are strip integrals over the
wetted interval ``[a, b]`` of the axis (stations in metres from the tail):

- volume and its first moment:  pi int R^2 dx,  pi int R^2 x dx   (Eqs. 4-5)
- added masses about the CG:    lambda_22, lambda_26, lambda_66 =
  rho pi int R^2 (x - x_cg)^k dx,  k = 0, 1, 2   (Eq. 13, erratum 7:
  about the CG, not about the tail)
- wetted lateral area:          2 pi int R dx                     (Eq. 17)
- crossflow moments:            int R x^k dx, k = 0..3

:class:`ImmersionTables` tabulates the cumulative integrals
``F_{p,k}(x) = int_0^x R^p(s) s^k ds`` (p = 2, k = 0..2 and p = 1, k = 0..3)
once per shape, by 8-point Gauss-Legendre on every panel of a grid that has a
node on every break of the contour, and interpolates them with cubic Hermite
polynomials whose end slopes are the integrands themselves. One evaluation is
therefore O(1) (a bisection and a Horner step), vectorised over any array of
stations, and its derivative with respect to x is the integrand, which is what
the rate of change of the added masses needs (Eq. 14, erratum 8).

Viscous coefficient tables (Eqs. 15-18)
---------------------------------------
:class:`CoefficientTable` holds dimensional coefficients (erratum 9) on a
speed x angle-of-attack grid: ``cd_m2 = D / (rho V^2 / 2)``,
``cl_m2 = L / (rho V^2 / 2)``, ``mz_m3 = M / (rho V^2 / 2)`` for the FULLY
immersed body, in wind axes (drag along -V, lift across V; erratum 12), the
moment about the CG. A table used beside the added-mass terms of Eq. 12 must
hold VISCOUS PARTS ONLY (erratum 13); :func:`default_coefficient_table` is such
a table (slender-body viscous crossflow of Allen and Perkins plus a constant
axial drag). Sign conventions are those of docs/model.md (slope convention).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from pipeline.model._backend import NP
from pipeline.model.geometry import Shape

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

# the quantities of the immersion table, in this column order
Q_R2_0, Q_R2_1, Q_R2_2, Q_R1_0, Q_R1_1, Q_R1_2, Q_R1_3 = range(7)
_POWERS = ((2, 0), (2, 1), (2, 2), (1, 0), (1, 1), (1, 2), (1, 3))


def _horner(c: np.ndarray, t: np.ndarray, n: int, out: np.ndarray | None = None) -> np.ndarray:
    """Cubics in ``t`` (N,) with coefficient blocks ``c[0:n] .. c[3n:4n]`` (4n, N),
    lowest power first: Horner's scheme, in place (into ``out`` when given)."""
    f = np.multiply(c[3 * n:4 * n], t, out=out)
    f += c[2 * n:3 * n]
    f *= t
    f += c[n:2 * n]
    f *= t
    f += c[0:n]
    return f


def _cubic_rows(c: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The 7 cumulative integrals from their per-panel cubic coefficients c (28, N)
    at offsets t (N,) into the panels."""
    return _horner(c, t, 7)


def _r2_rows(c: np.ndarray, t: np.ndarray) -> np.ndarray:
    """R(x)^2, the derivative of the int R^2 row of :func:`_cubic_rows`."""
    return c[7 + Q_R2_0] + t * (2.0 * c[14 + Q_R2_0] + 3.0 * t * c[21 + Q_R2_0])


class ImmersionTables:
    """Cumulative strip integrals of a shape, interpolated in O(1).

    Parameters
    ----------
    shape : Shape
    panels : int   approximate number of grid panels along the body

    ``eval(x)`` returns an array ``(..., 7)`` of ``int_0^x R^p s^k ds`` for the
    (p, k) pairs of ``_POWERS``; ``eval_scalar(x)`` the same as a list of floats
    (fast path for one case); ``slope(x)`` / ``slope_scalar(x)`` the integrands
    at x (derivative of the interpolant).
    """

    def __init__(self, shape: Shape, panels: int = 2000):
        self.shape = shape
        self.length_m = float(shape.length_m)
        bp = np.asarray(shape.breakpoints_m, float)
        nodes = [bp[:1]]
        for a, b in zip(bp[:-1], bp[1:]):
            n = max(4, int(np.ceil(panels * (b - a) / self.length_m)))
            nodes.append(np.linspace(a, b, n + 1)[1:])
        x = np.concatenate(nodes)
        self.nodes = x
        xg, wg = np.polynomial.legendre.leggauss(8)
        lo, hi = x[:-1, None], x[1:, None]
        xq = 0.5 * (hi + lo) + 0.5 * (hi - lo) * xg[None, :]
        wq = 0.5 * (hi - lo) * wg[None, :]
        rq = shape.radius(xq)
        # the contour is sampled just inside each panel so that a jump of R
        # at a node (a table shape) takes the value of the panel's own side
        eps = 1e-12 * self.length_m
        r_lo = shape.radius(x[:-1] + eps)
        r_hi = shape.radius(x[1:] - eps)
        h = np.diff(x)
        cum = np.zeros((x.size, 7))
        coef = np.zeros((x.size - 1, 4, 7))
        for q, (p, k) in enumerate(_POWERS):
            seg = np.sum(wq * rq ** p * xq ** k, axis=1)
            cum[1:, q] = np.cumsum(seg)
            f0 = r_lo ** p * x[:-1] ** k
            f1 = r_hi ** p * x[1:] ** k
            d = seg / h
            coef[:, 0, q] = cum[:-1, q]
            coef[:, 1, q] = f0
            coef[:, 2, q] = (3.0 * d - 2.0 * f0 - f1) / h
            coef[:, 3, q] = (f0 + f1 - 2.0 * d) / (h * h)
        self.cumulative = cum
        self.coef = coef
        self.total = cum[-1].copy()
        self._nodes_list = x.tolist()
        self._coef_list = coef.tolist()
        self._total_list = self.total.tolist()
        self._r2_coef = coef[:, 1:, Q_R2_0].tolist()
        self.lateral_integral = float(self.total[Q_R1_0])   # int_0^L R dx [m^2]
        self.max_radius_m = float(shape.max_radius_m)
        self._n = x.size - 1
        # batch path: coefficients as rows (28, n) and a uniform look-up grid
        # that maps a station to its panel without a bisection
        self._coef_rows = np.ascontiguousarray(coef.reshape(x.size - 1, 28).T)
        self._coef_rows_r1 = np.ascontiguousarray(coef[:, :, Q_R1_0:].reshape(x.size - 1, 16).T)
        self._r2_ends = (float(coef[0, 1, Q_R2_0]),
                         float(self.section_r2(np.array([self.length_m]))[0]))
        h_min = float(np.min(h))
        m = int(np.ceil(self.length_m / h_min)) * 2
        self._lut = None
        if m <= 2_000_000:
            cells = np.arange(m + 1) * (self.length_m / m)
            lo = np.clip(np.searchsorted(x, cells, side="right") - 1, 0, self._n - 1)
            if np.all(np.diff(lo) <= 1):       # at most one node inside any cell
                self._lut = lo
                self._lut_scale = m / self.length_m
                self._lut_m = m
                # start of the next panel; +inf after the last so that i stays < n
                self._next_node = np.append(x[1:-1], np.inf)

    # -- vectorised ---------------------------------------------------------
    def _panel(self, x: np.ndarray) -> np.ndarray:
        """Panel index of stations x (already clipped to [0, L])."""
        if self._lut is None:
            return np.clip(np.searchsorted(self.nodes, x, side="right") - 1, 0, self._n - 1)
        # (a NaN station casts to a huge negative integer: clamp, the NaN propagates via t)
        k = np.maximum((x * self._lut_scale).astype(np.intp), 0)
        i = self._lut[k]
        return i + (x >= self._next_node[i])

    def eval_rows(self, x: np.ndarray, with_r2: bool = False, r1_only: bool = False):
        """Batch form of :meth:`eval` for a 1-D array x: rows (7, N).

        With ``with_r2`` also returns R(x)^2 (N,), the slope of int R^2. With
        ``r1_only`` only the rows int R x^k (Q_R1_0..Q_R1_3) are computed; the
        others are left undefined.
        """
        x = np.minimum(np.maximum(x, 0.0), self.length_m)
        lo, hi = x.min(initial=np.inf), x.max(initial=-np.inf)
        if lo >= self.length_m or hi <= 0.0:             # all at one end: no gather
            end = self.total if lo >= self.length_m else np.zeros(7)
            f = np.broadcast_to(end[:, None], (7, x.size))
            if not with_r2:
                return f
            r2_end = self._r2_ends[1] if lo >= self.length_m else self._r2_ends[0]
            return f, np.full(x.size, r2_end)
        i = self._panel(x)
        t = x - self.nodes[i]
        if r1_only:                                       # rows Q_R1_0..Q_R1_3 only
            c = np.take(self._coef_rows_r1, i, axis=1)    # (16, N)
            f = np.empty((7, x.size))
            _horner(c, t, 4, out=f[Q_R1_0:])
            return f
        c = np.take(self._coef_rows, i, axis=1)           # (28, N), contiguous rows
        f = _cubic_rows(c, t)
        if not with_r2:
            return f
        return f, _r2_rows(c, t)

    def eval_rows_and(self, x: np.ndarray, extra: np.ndarray):
        """:meth:`eval_rows` at x with R(x)^2, and the rows at a few more stations.

        Returns (f (7, N), r2 (N,), f_extra (7, K)); one panel search and one
        Horner pass serve both sets (same values as :meth:`eval_rows`). Without
        extra stations this is ``eval_rows(x, with_r2=True)`` and f_extra is None.
        """
        if extra.size == 0:
            f, r2 = self.eval_rows(x, with_r2=True)
            return f, r2, None
        n = x.size
        xx = np.concatenate((x, extra))
        np.maximum(xx, 0.0, out=xx)
        np.minimum(xx, self.length_m, out=xx)
        i = self._panel(xx)
        t = xx - self.nodes[i]
        c = np.take(self._coef_rows, i, axis=1)           # (28, N + K)
        f = _cubic_rows(c, t)
        return f[:, :n], _r2_rows(c[:, :n], t[:n]), f[:, n:]

    def _locate(self, x):
        x = np.clip(np.asarray(x, float), 0.0, self.length_m)
        i = np.clip(np.searchsorted(self.nodes, x, side="right") - 1, 0, self._n - 1)
        return x, i, x - self.nodes[i]

    def eval(self, x) -> np.ndarray:
        """Cumulative integrals at stations x [m from the tail] -> (..., 7)."""
        x, i, t = self._locate(x)
        c = self.coef[i]                                 # (..., 4, 7)
        t = t[..., None]
        return c[..., 0, :] + t * (c[..., 1, :] + t * (c[..., 2, :] + t * c[..., 3, :]))

    def slope(self, x) -> np.ndarray:
        """d/dx of :meth:`eval`: the integrands R^p x^k at x -> (..., 7)."""
        x, i, t = self._locate(x)
        c = self.coef[i]
        t = t[..., None]
        return c[..., 1, :] + t * (2.0 * c[..., 2, :] + 3.0 * t * c[..., 3, :])

    def section_r2(self, x) -> np.ndarray:
        """R(x)^2 [m^2] as the slope of the interpolated int R^2 (vectorised)."""
        x, i, t = self._locate(x)
        c = self.coef[i, :, Q_R2_0]
        return c[..., 1] + t * (2.0 * c[..., 2] + 3.0 * t * c[..., 3])

    # -- one case -----------------------------------------------------------
    def _locate_scalar(self, x: float):
        if x <= 0.0:
            return 0, 0.0
        if x >= self.length_m:
            return self._n - 1, self._nodes_list[-1] - self._nodes_list[-2]
        i = bisect.bisect_right(self._nodes_list, x) - 1
        if i >= self._n:
            i = self._n - 1
        return i, x - self._nodes_list[i]

    def eval_scalar(self, x: float) -> list[float]:
        if x <= 0.0:
            return [0.0] * 7
        if x >= self.length_m:
            return self._total_list
        i = bisect.bisect_right(self._nodes_list, x) - 1
        if i >= self._n:                                  # only a NaN station gets here
            return [math.nan] * 7
        t = x - self._nodes_list[i]
        c0, c1, c2, c3 = self._coef_list[i]
        # Horner, unrolled over the 7 quantities (this is the hot loop of one case)
        return [c0[0] + t * (c1[0] + t * (c2[0] + t * c3[0])),
                c0[1] + t * (c1[1] + t * (c2[1] + t * c3[1])),
                c0[2] + t * (c1[2] + t * (c2[2] + t * c3[2])),
                c0[3] + t * (c1[3] + t * (c2[3] + t * c3[3])),
                c0[4] + t * (c1[4] + t * (c2[4] + t * c3[4])),
                c0[5] + t * (c1[5] + t * (c2[5] + t * c3[5])),
                c0[6] + t * (c1[6] + t * (c2[6] + t * c3[6]))]

    def section_r2_scalar(self, x: float) -> float:
        i, t = self._locate_scalar(x)
        c = self._r2_coef[i]
        return c[0] + t * (2.0 * c[1] + 3.0 * t * c[2])

    def slope_scalar(self, x: float) -> list[float]:
        i, t = self._locate_scalar(x)
        _, c1, c2, c3 = self._coef_list[i]
        return [b + t * (2.0 * c + 3.0 * t * d) for b, c, d in zip(c1, c2, c3)]


def interval_integrals(tables: ImmersionTables, a, b) -> np.ndarray:
    """``int_a^b R^p x^k dx`` for the 7 (p, k) pairs -> (..., 7) (vectorised)."""
    return tables.eval(b) - tables.eval(a)


def about_cg(t_r2: tuple, x_cg) -> tuple:
    """Shift the moments ``int R^2 x^k`` (k = 0, 1, 2, about the tail) to the CG:
    returns ``int R^2 xi^k`` with xi = x - x_cg (binomial expansion)."""
    i0, i1, i2 = t_r2
    return i0, i1 - x_cg * i0, i2 - 2.0 * x_cg * i1 + x_cg * x_cg * i0


def added_masses(tables: ImmersionTables, a, b, x_cg, rho_kgm3):
    """Added masses of the wetted interval [a, b] about the CG (Eq. 13, corrected).

    Sectional added mass of a circle in crossflow: rho pi R^2.

    Returns (lambda_22 [kg], lambda_26 [kg m], lambda_66 [kg m^2]); lambda_11 = 0.
    """
    f = interval_integrals(tables, a, b)
    j0, j1, j2 = about_cg((f[..., Q_R2_0], f[..., Q_R2_1], f[..., Q_R2_2]), x_cg)
    k = rho_kgm3 * np.pi
    return k * j0, k * j1, k * j2                           # Eq. 13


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


# ---------------------------------------------------------------------------
# viscous coefficient tables
# ---------------------------------------------------------------------------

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
        import math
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


def crossflow_split(a, b, x_cg, w, omega, xp=NP):
    """Station [m from the tail] where the strip normal velocity s = w - omega xi
    changes sign, clipped to the wetted interval [a, b]."""
    r = -omega
    big = abs(r) > 1e-12
    r_safe = xp.where(big, r, 1.0)
    x0 = xp.where(big, x_cg - w / r_safe, -1e300)
    return xp.clip(x0, a, b)


def strip_viscous_loads(tables: ImmersionTables, a, b, x_cg, u, w, omega, rho_kgm3,
                        eta_cdc: float = ETA_CDC, cd0: float = AXIAL_CD0, xp=NP,
                        fa=None, fb=None, c=None, fc=None):
    """Viscous loads of the wetted interval [a, b] by strips.

    Allen-Perkins viscous crossflow with the local normal velocity of each
    strip, ``s(xi) = w - omega * xi`` (xi = x - x_cg; omega = d theta/dt in the
    slope convention): ``dF_y = -(1/2) rho eta Cdc 2R |s| s dxi`` and
    ``dM_ccw = xi dF_y``. Since s is linear in xi, ``int R |s| s xi^k`` is
    exact from the moments ``int R xi^j`` (j <= 3) on each side of the zero of
    s, so the loads cost O(1) table evaluations. Axial drag:
    ``F_x = -(1/2) rho Cd0 pi R_max^2 |u| u`` scaled by the wetted fraction of
    the lateral area (Eq. 17's linear wetted-area scaling).

    ``xp`` is the back-end (:data:`pipeline.model._backend.NP` for arrays of
    any shape, ``PY`` for floats); ``fa``, ``fb`` (and ``c``, ``fc``: the zero
    of s from :func:`crossflow_split` and the integrals there) optionally pass
    what the caller has already computed.

    Returns (F_x [N], F_y [N], M [N m]) in body axes (x to the nose, y the
    upward normal); M is positive in the sense that increases theta (nose down).
    """
    r = -omega                                            # counter-clockwise rate
    if c is None:
        c = crossflow_split(a, b, x_cg, w, omega, xp)
    if fa is None:
        fa = xp.integrals(tables, a)
    if fb is None:
        fb = xp.integrals(tables, b)
    if xp is NP or a < c < b:
        if fc is None:
            fc = xp.integrals(tables, c)
        pieces = ((a, c, fa, fc), (c, b, fc, fb))       # a zero-length piece adds 0
    else:                                                 # s keeps its sign on [a, b]
        pieces = ((a, b, fa, fb),)
    # with x from the tail, s = s0 + r x, s0 = w - r x_cg, so
    # int R s^2 = s0^2 B0 + 2 s0 r B1 + r^2 B2 and
    # int R s^2 xi = s0^2 B1 + 2 s0 r B2 + r^2 B3 - x_cg int R s^2, B_k = int R x^k
    s0 = w - r * x_cg
    k0 = s0 * s0
    k1 = 2.0 * s0 * r
    k2 = r * r
    fy = 0.0
    m_ccw = 0.0
    for lo, hi, f_lo, f_hi in pieces:
        b0 = f_hi[Q_R1_0] - f_lo[Q_R1_0]
        b1 = f_hi[Q_R1_1] - f_lo[Q_R1_1]
        b2 = f_hi[Q_R1_2] - f_lo[Q_R1_2]
        b3 = f_hi[Q_R1_3] - f_lo[Q_R1_3]
        sig = xp.sign(s0 + r * (0.5 * (lo + hi)))        # sign of s on this piece
        i0 = k0 * b0 + k1 * b1 + k2 * b2                 # int R s^2 dxi
        i1 = k0 * b1 + k1 * b2 + k2 * b3 - x_cg * i0     # int R s^2 xi dxi
        fy = fy - sig * i0
        m_ccw = m_ccw - sig * i1
    kc = rho_kgm3 * eta_cdc
    fy = kc * fy
    m_ccw = kc * m_ccw
    frac = (fb[Q_R1_0] - fa[Q_R1_0]) / tables.lateral_integral
    rmax = tables.max_radius_m
    fx = -0.5 * rho_kgm3 * cd0 * math.pi * rmax * rmax * xp.abs(u) * u * frac
    return fx, fy, -m_ccw


def default_coefficient_table(shape: Shape, x_cg_m: float, rho_kgm3: float = 1000.0,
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
