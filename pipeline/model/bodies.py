"""The body, its entry state and the choices of the hydrodynamic model.

Units SI, angles in radians, the slope convention of docs/model.md: theta is
the slope of the axis below the horizontal direction of travel (nose down
positive), vy is downward positive, omega = d theta/dt.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from pipeline.constants import G_MS2, WATER_DENSITY_KGM3
from pipeline.model.coefficients import CoefficientTable
from pipeline.model.geometry import Shape, uniform_mass_properties
from pipeline.model.hydro import AXIAL_CD0, ETA_CDC
from pipeline.model.impact import PILEUP_BOUNDS, PILEUP_CONE

ENTRY_MODELS = ("geometric", "wagner")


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
    water_density_kgm3: float = WATER_DENSITY_KGM3
    g_ms2: float = G_MS2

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
    def uniform(cls, shape: Shape, density_kgm3: float,
                water_density_kgm3: float = WATER_DENSITY_KGM3, g_ms2: float = G_MS2) -> "Body":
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
    entry_model : "geometric" (default: the wetted length of the nose is its
        geometric intersection with the undisturbed surface) or "wagner" (the
        nose wets ``pileup`` times faster, Wagner's pile-up;
        :mod:`pipeline.model.impact`).
    pileup : pile-up factor of the "wagner" entry model (default 4/pi, the
        cone; 1 is von Karman, pi/2 the 2-D wedge).
    base_term : True keeps the slender-body base term of the truncated stern
        after full immersion (:func:`pipeline.model.impact.base_loads`).
    added_mass_scale : multiplier of the sectional added mass rho pi R^2 in
        every added-mass term (Eqs. 13-14 and the base term), not in the
        buoyancy (default 1, the circle of strip theory).

    The numeric fields eta_cdc, cd0, added_mass_scale and pileup are the
    model's named coefficients (:mod:`pipeline.model.named`).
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
    entry_model: str = "geometric"
    pileup: float = PILEUP_CONE
    base_term: bool = False
    added_mass_scale: float = 1.0

    def __post_init__(self):
        for name in ("eta_cdc", "cd0", "added_mass_scale"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        if self.added_mass_scale <= 0:
            raise ValueError(f"added_mass_scale must be > 0, got {self.added_mass_scale!r}")
        if self.entry_model not in ENTRY_MODELS:
            raise ValueError(f"entry_model must be 'geometric' or 'wagner', got {self.entry_model!r}")
        lo, hi = PILEUP_BOUNDS
        if not (math.isfinite(self.pileup) and lo <= self.pileup <= hi):
            raise ValueError(f"pileup must be a factor in [{lo:g}, {hi:g}], got {self.pileup!r}")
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
