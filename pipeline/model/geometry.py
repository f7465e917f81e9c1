"""Body shape of the vehicle (Eq. 1 of the paper, corrected).

Axial coordinate ``x`` [m] runs from the tail (x = 0, the centre of the flat
stern face) to the nose tip (x = L). The paper's body, L = 2 m:

- 0 <= x <= 0.225: truncated cone, R = 0.05 + (0.05/0.225) x (the paper's
  slope 0.2222 is this ratio rounded; the exact ratio keeps R continuous);
- 0.225 < x <= x_n = L - 0.1/tan 15 deg = 1.6268: cylinder, R = 0.1;
- x_n < x <= L: tangent ogive of radius r_t = 0.05/sin^2 15 deg = 0.7464 m,
  R = 0.1 + sqrt(r_t^2 - (x - x_n)^2) - r_t, which is 0 at the tip (erratum 1
  of docs/model.md: the paper writes ``r`` for ``r_t``).

A vehicle of another shape is given as a table of (x, R) points
(:meth:`Shape.from_table`); R is linearly interpolated between them.
"""

from __future__ import annotations

import numpy as np

PAPER_LENGTH_M = 2.0
_TAN15 = np.tan(np.radians(15.0))
_SIN15 = np.sin(np.radians(15.0))
R_MAX_M = 0.1                              # cylinder radius [m]
R_TAIL_M = 0.05                            # stern face radius [m]
X_CONE_END_M = 0.225                       # end of the tail cone [m from tail]
X_OGIVE_M = PAPER_LENGTH_M - R_MAX_M / _TAN15   # start of the ogive, 1.6268 m
R_OGIVE_M = 0.05 / (_SIN15 * _SIN15)       # ogive radius r_t, 0.7464 m


def paper_radius(x) -> np.ndarray:
    """Radius R(x) [m] of the paper's 2 m body (Eq. 1, corrected), vectorised.

    Parameters
    ----------
    x : array_like
        Axial station [m from the tail]. Outside (0, 2] the radius is 0.
    """
    x = np.asarray(x, dtype=float)
    r = np.zeros_like(x)
    cone = (x >= 0.0) & (x <= X_CONE_END_M)
    cyl = (x > X_CONE_END_M) & (x <= X_OGIVE_M)
    ogv = (x > X_OGIVE_M) & (x <= PAPER_LENGTH_M)
    r[cone] = R_TAIL_M + (R_MAX_M - R_TAIL_M) / X_CONE_END_M * x[cone]
    r[cyl] = R_MAX_M
    s = x[ogv] - X_OGIVE_M
    r[ogv] = R_MAX_M + np.sqrt(np.maximum(R_OGIVE_M**2 - s * s, 0.0)) - R_OGIVE_M
    return np.maximum(r, 0.0)


class Shape:
    """An axisymmetric body: radius as a function of the station from the tail.

    ``Shape.paper(length_m)`` is the paper's body scaled to ``length_m``
    (identity for 2 m); ``Shape.from_table(x, r)`` any other body.
    """

    def __init__(self, length_m: float, x_table: np.ndarray | None = None,
                 r_table: np.ndarray | None = None, name: str = "paper"):
        self.length_m = float(length_m)
        self.name = name
        self._x = None if x_table is None else np.asarray(x_table, float)
        self._r = None if r_table is None else np.asarray(r_table, float)

    @classmethod
    def paper(cls, length_m: float = PAPER_LENGTH_M) -> "Shape":
        return cls(length_m, name="paper")

    @classmethod
    def from_table(cls, x, r, name: str = "table") -> "Shape":
        x = np.asarray(x, float)
        r = np.asarray(r, float)
        if x.ndim != 1 or x.shape != r.shape or x.size < 2:
            raise ValueError("shape table needs two equal-length columns of at least 2 rows")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(r))):
            raise ValueError("shape table holds NaN or infinite values")
        if np.any(np.diff(x) <= 0):
            raise ValueError("shape table x must increase strictly")
        if abs(x[0]) > 1e-12:
            raise ValueError(f"shape table must start at the tail, x = 0 (got {x[0]:g})")
        if np.any(r < 0):
            raise ValueError("shape table radius must be >= 0")
        return cls(x[-1], x, r, name=name)

    def radius(self, x) -> np.ndarray:
        """R(x) [m] at stations x [m from the tail]; 0 outside the body."""
        x = np.asarray(x, dtype=float)
        if self._x is None:
            k = PAPER_LENGTH_M / self.length_m
            return paper_radius(x * k) / k
        r = np.interp(x, self._x, self._r)
        return np.where((x < 0) | (x > self.length_m), 0.0, r)

    @property
    def max_radius_m(self) -> float:
        if self._x is None:
            return R_MAX_M * self.length_m / PAPER_LENGTH_M
        return float(self._r.max())

    @property
    def breakpoints_m(self) -> np.ndarray:
        """Stations [m from the tail] where R(x) or its slope may jump.

        Quadrature and the immersion tables place nodes on them so that every
        sub-interval holds a smooth piece of the contour.
        """
        if self._x is None:
            k = self.length_m / PAPER_LENGTH_M
            return np.array([0.0, X_CONE_END_M * k, X_OGIVE_M * k, self.length_m])
        return self._x.copy()

    def _quad(self, f, n_gauss: int = 8) -> float:
        """Integral of f(x) over the body by Gauss-Legendre on each smooth piece."""
        xg, wg = np.polynomial.legendre.leggauss(n_gauss)
        bp = self.breakpoints_m
        total = 0.0
        for a, b in zip(bp[:-1], bp[1:]):
            # 32 panels per piece: the ogive's sqrt is smooth but steep near the tip
            edges = np.linspace(a, b, 33)
            lo, hi = edges[:-1, None], edges[1:, None]
            x = 0.5 * (hi + lo) + 0.5 * (hi - lo) * xg[None, :]
            total += float(np.sum(0.5 * (hi - lo) * wg[None, :] * f(x)))
        return total

    @property
    def volume_m3(self) -> float:
        """Displaced volume V = pi * int R^2 dx [m^3] (Eq. 2)."""
        return np.pi * self._quad(lambda x: self.radius(x) ** 2)

    @property
    def centroid_from_tail_m(self) -> float:
        """Centroid of the volume [m from the tail] (Eq. 3 for a uniform body)."""
        return np.pi * self._quad(lambda x: self.radius(x) ** 2 * x) / self.volume_m3

    @property
    def lateral_area_m2(self) -> float:
        """Lateral (wetted) surface S0 = 2 pi * int R dx [m^2] (Eq. 17; slender-body
        approximation that neglects the slope of the contour, and the stern face)."""
        return 2.0 * np.pi * self._quad(lambda x: self.radius(x))

    @property
    def planform_area_m2(self) -> float:
        """Projected side area int 2R dx [m^2] (reference of the crossflow drag)."""
        return 2.0 * self._quad(lambda x: self.radius(x))


def uniform_mass_properties(shape: Shape, density_kgm3: float) -> tuple[float, float, float]:
    """Mass, CG and pitch inertia of a body of uniform density (Eqs. 2, 3, 20).

    Eq. 20 is written with the water density rho_0; the inertia of the body
    needs the body's own density (erratum 3 of docs/model.md). Each section is
    a thin disc: dJ = rho pi R^2 (R^2/4 + (x - x_cg)^2) dx.

    Parameters
    ----------
    shape : Shape
    density_kgm3 : float   body density [kg/m^3]

    Returns
    -------
    (mass [kg], cg [m from the tail], pitch inertia about the CG [kg m^2])
    """
    if not density_kgm3 > 0:
        raise ValueError(f"density must be > 0, got {density_kgm3!r}")
    m = density_kgm3 * shape.volume_m3                          # Eq. 2
    x0 = shape.centroid_from_tail_m                             # Eq. 3
    j = density_kgm3 * np.pi * shape._quad(                     # Eq. 20 (body density)
        lambda x: shape.radius(x) ** 2 * (0.25 * shape.radius(x) ** 2 + (x - x0) ** 2))
    return float(m), float(x0), float(j)
