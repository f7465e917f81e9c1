"""Water-entry dynamics of a slender body (the paper's Eqs. 1-20, corrected).

Pure numerics, SI units and radians inside; docs/model.md documents the
model, the sign convention and every correction to the paper.

Public API
----------
Body(length_m, mass_kg, cg_from_tail_m, pitch_inertia_kgm2, shape=None,
     water_density_kgm3=1000.0, g_ms2=9.81)          rigid body + water
Body.uniform(shape, density_kgm3, ...)                uniform body (Eqs. 2, 3, 20)
EntryState(vx_ms, vy_ms, theta_rad, omega_rads, x_m=0, y_m=0, nose_height_m=0)
EntryState.from_degrees(speed_ms, theta_deg, alpha_deg, omega_degs, ...)
HydroModel(wetted="geometric"|"axial", viscous="strip"|"table"|"none", table=None,
           overturn_alpha_deg=90.0, ...)
simulate(body, entry, t_end_s=0.15, dt_s=1e-4, hydro=None, sensor_from_tail_m=None)
    -> SimResult: .columns (sim.csv columns), .to_frame(), .events
       {"t_contact_s", "t_full_s", "t_overturn_s", "t_end_s"}, .overturned
simulate_batch(bodies, entries, ...) -> BatchResult: .columns[name] (N, n_records),
    .t_s (n_records,), .events[name] (N,), .overturned (N,), .case(i) -> SimResult
COLUMNS                                   the sim.csv column order
Shape, paper_radius                       the contour R(x) (Eq. 1)
CoefficientTable, default_coefficient_table   viscous tables (Eqs. 15-18)
aero_to_slope, slope_to_aero, table2_in_slope_convention   Table 2 convention map
G0 = 9.80665 (pipeline.constants)          loads are reported in g
"""

from pipeline.constants import G0
from pipeline.model.bodies import Body, EntryState, HydroModel
from pipeline.model.coefficients import CoefficientTable, default_coefficient_table
from pipeline.model.conventions import (aero_to_slope, slope_to_aero,
                                        table2_in_slope_convention)
from pipeline.model.geometry import Shape, paper_radius, uniform_mass_properties
from pipeline.model.immersion import ImmersionTables
from pipeline.model.integrate import (COLUMNS, EVENTS, BatchResult, SimResult, simulate,
                                      simulate_batch)

__all__ = [
    "Body", "EntryState", "HydroModel", "simulate", "simulate_batch", "SimResult",
    "BatchResult", "COLUMNS", "EVENTS", "G0", "Shape", "paper_radius",
    "uniform_mass_properties", "CoefficientTable", "ImmersionTables",
    "default_coefficient_table", "aero_to_slope", "slope_to_aero",
    "table2_in_slope_convention",
]
