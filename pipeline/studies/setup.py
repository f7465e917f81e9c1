"""What every case of a study shares, and the paper's Table 2 in the project's convention."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pipeline.config import RunConfig, Vehicle, Water
from pipeline.model.conventions import (TABLE2_ALPHA_AERO_DEG, TABLE2_OMEGA_AERO_RADS,
                                        table2_in_slope_convention)


#: The experiment vehicle (paper, "Model verification"; model notes erratum 2).
EXPERIMENT_VEHICLE = Vehicle(length_m=2.0, mass_kg=65.1, cg_from_tail_m=1.08,
                             pitch_inertia_kgm2=33.56)

#: Table 2 of the paper as printed: initial angle of attack [deg] -> optimal
#: initial pitch rate [rad/s], at 20 m/s and a 60 deg slope, in the paper's
#: aerodynamic convention (alpha > 0 nose above the velocity, rate > 0 nose-up).
#: The numbers live with the model's convention map (pipeline.model.conventions).
PAPER_TABLE2 = tuple(zip(TABLE2_ALPHA_AERO_DEG, TABLE2_OMEGA_AERO_RADS))
#: Default step of ``optimize`` [s] when no run folder sets one: the Eq. 26
#: searches need ~60 simulations per entry case; at 1e-3 s the optima of
#: Table 2 differ from their 1e-4 s values by at most 1.4e-4 rad/s, about the
#: search accuracy (measured, docs/studies.md).
OPTIMIZE_DT_S = 1e-3

#: The paper's d(omega*)/d(alpha0) [(rad/s)/deg], least squares through Table 2.
PAPER_SLOPE_RADS_PER_DEG = -0.273


def paper_table2_project() -> list[tuple[float, float]]:
    """Table 2 mapped into the project's slope convention: ``[(alpha0_deg, omega_rads)]``.

    The aerodynamic convention of Table 2 has alpha > 0 with the nose above
    the velocity and the rate > 0 nose-up; the project's has alpha > 0 with
    the nose below the velocity and omega > 0 nose-down. Both signs flip:
    (alpha, omega)_project = (-alpha, -omega)_paper
    (:func:`pipeline.model.table2_in_slope_convention`). The slope
    d(omega)/d(alpha) keeps its sign. Sorted by the project's alpha.
    """
    a, w = table2_in_slope_convention()
    return sorted(zip(a.tolist(), w.tolist()))


def paper_omega_project(alpha0_deg: float) -> float:
    """The paper's optimum [rad/s] for a project-convention alpha0 [deg]; NaN if not in Table 2."""
    for a, w in paper_table2_project():
        if abs(a - alpha0_deg) < 1e-9:
            return w
    return math.nan


def least_squares_slope(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Straight line ``y = s x + c`` by least squares; returns (s, c)."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    if x.size < 2:
        return math.nan, math.nan
    s, c = np.polyfit(x, y, 1)
    return float(s), float(c)


# ---------------------------------------------------------------------------
# setup


@dataclass(frozen=True)
class StudySetup:
    """What every case of a study shares.

    speed_ms [m/s], slope_deg [deg], dt_s [s]; vehicle and water as in run.toml.
    """

    speed_ms: float
    slope_deg: float
    vehicle: Vehicle = EXPERIMENT_VEHICLE
    water: Water = field(default_factory=Water)
    dt_s: float = 1e-4
    wetted: str = "geometric"
    source: str = "experiment vehicle (65.1 kg, CG 1.08 m from the tail, J 33.56 kg m^2, L 2 m)"
    body: object = None     # a pipeline.model.Body overriding vehicle/water (run shape tables)
    nose_height_m: float = 0.0   # nose tip above the free surface at t = 0 [m]; < 0: under water
    entry_model: str = "geometric"  # the nose's wetting at impact ([simulation] entry_model)
    base_term: bool = False         # the base term after full immersion ([simulation] base_term)

    def describe(self) -> dict:
        v = self.vehicle
        return {"speed_ms": self.speed_ms, "slope_deg": self.slope_deg, "dt_s": self.dt_s,
                "wetted": self.wetted, "vehicle": {"length_m": v.length_m, "mass_kg": v.mass_kg,
                "cg_from_tail_m": v.cg_from_tail_m,
                "pitch_inertia_kgm2": v.pitch_inertia_kgm2},
                "water": {"density_kgm3": self.water.density_kgm3, "g_ms2": self.water.g_ms2},
                "source": self.source,
                # the entry-phase options only when they differ from the paper's model
                **({"entry_model": self.entry_model} if self.entry_model != "geometric" else {}),
                **({"base_term": True} if self.base_term else {})}


def paper_slope_project() -> float:
    """Least-squares d(omega*)/d(alpha0) of Table 2 mapped [(rad/s)/deg] (= the paper's)."""
    t = paper_table2_project()
    return least_squares_slope([x for x, _ in t], [y for _, y in t])[0]


def make_setup(speed_ms: float, slope_deg: float, run: RunConfig | None = None, body=None,
               dt_s: float | None = None, wetted: str | None = None,
               default_dt_s: float = 1e-4) -> StudySetup:
    """The :class:`StudySetup` of a study: the experiment vehicle in fresh water, or a
    run's [vehicle], [water] and [simulation] (``body``: its model Body); ``dt_s`` and
    ``wetted`` override the step [s] and the wetted-length model."""
    vehicle, water, dt, wet, source = EXPERIMENT_VEHICLE, Water(), default_dt_s, "geometric", \
        StudySetup.source
    entry, base = "geometric", False
    if run is not None:
        vehicle, water = run.vehicle, run.water
        dt, wet = run.simulation.dt_s, run.simulation.wetted
        entry, base = run.simulation.entry_model, run.simulation.base_term
        source = f"run {run.name}"
    return StudySetup(speed_ms=float(speed_ms), slope_deg=float(slope_deg), vehicle=vehicle,
                      water=water, dt_s=float(dt if dt_s is None else dt_s),
                      wetted=wetted or wet, source=source, body=body, entry_model=entry,
                      base_term=base)
