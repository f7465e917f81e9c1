"""Cumulative strip integrals of a body of revolution, interpolated in O(1).

The loads of a partly immersed slender body are strip integrals over the
wetted interval ``[a, b]`` of the axis (stations in metres from the tail):
volume and its first moment pi int R^2 x^k (Eqs. 4-5), the added masses
rho pi int R^2 (x - x_cg)^k (Eq. 13), the wetted lateral area 2 pi int R
(Eq. 17) and the crossflow moments int R x^k, k = 0..3.

:class:`ImmersionTables` tabulates the cumulative integrals
``F_{p,k}(x) = int_0^x R^p(s) s^k ds`` (p = 2, k = 0..2 and p = 1, k = 0..3)
once per shape, by 8-point Gauss-Legendre on every panel of a grid that has a
node on every break of the contour, and interpolates them with cubic Hermite
polynomials whose end slopes are the integrands themselves. One evaluation is
therefore O(1) (a panel look-up and a Horner step), vectorised over any array
of stations, and its derivative with respect to x is the integrand, which is
what the rate of change of the added masses needs (Eq. 14, erratum 8).
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from pipeline.model.geometry import Shape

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
        self._zeros_list = [0.0] * 7
        self._r2_end_scalars = (self.section_r2_scalar(0.0), self.section_r2_scalar(self.length_m))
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
        """:meth:`eval` for one station on Python floats (the one-case path)."""
        return self.eval_scalar_r2(x)[0]

    def eval_scalar_r2(self, x: float) -> tuple[list[float], float]:
        """(:meth:`eval_scalar`, :meth:`section_r2_scalar`) at x with one panel
        search (the same numbers)."""
        if x <= 0.0:
            return self._zeros_list, self._r2_end_scalars[0]
        if x >= self.length_m:
            return self._total_list, self._r2_end_scalars[1]
        i = bisect.bisect_right(self._nodes_list, x) - 1
        if i >= self._n:                                  # only a NaN station gets here
            return [math.nan] * 7, math.nan
        t = x - self._nodes_list[i]
        c0, c1, c2, c3 = self._coef_list[i]
        return ([c0[0] + t * (c1[0] + t * (c2[0] + t * c3[0])),
                 c0[1] + t * (c1[1] + t * (c2[1] + t * c3[1])),
                 c0[2] + t * (c1[2] + t * (c2[2] + t * c3[2])),
                 c0[3] + t * (c1[3] + t * (c2[3] + t * c3[3])),
                 c0[4] + t * (c1[4] + t * (c2[4] + t * c3[4])),
                 c0[5] + t * (c1[5] + t * (c2[5] + t * c3[5])),
                 c0[6] + t * (c1[6] + t * (c2[6] + t * c3[6]))],
                c1[0] + t * (2.0 * c2[0] + 3.0 * t * c3[0]))

    def section_r2_scalar(self, x: float) -> float:
        i, t = self._locate_scalar(x)
        c = self._r2_coef[i]
        return c[0] + t * (2.0 * c[1] + 3.0 * t * c[2])

    def slope_scalar(self, x: float) -> list[float]:
        i, t = self._locate_scalar(x)
        _, c1, c2, c3 = self._coef_list[i]
        return [b + t * (2.0 * c + 3.0 * t * d) for b, c, d in zip(c1, c2, c3)]
