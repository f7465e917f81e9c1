"""Under-water truth from the project's own model (``synth --physics-truth``).

The kinematic truths of :mod:`pipeline.synth.kinematics` never integrate an
equation of motion, so nothing in them can be recovered by a model fit. This
one does: the water-entry model (:func:`pipeline.model.simulate`) with named
coefficients set to given values (:mod:`pipeline.model.named`), from the
scenario's exact entry state, with the surface at Y = 0 and the nose tip at
the origin at t = 0. The one module of the synthetic runs that uses the
simulator: every other truth is kinematic, so that a validation against them
is not circular; this one exists so that a fit has something to recover. The
simulated CG path and slope, on the integrator's
0.1 ms grid, are interpolated by quintic splines (the form of every Truth),
so the rendered footage, the per-frame truth and the accelerometer log all
follow the model.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import BSpline, make_interp_spline

from pipeline.model import Body, EntryState as ModelEntry, HydroModel, simulate
from pipeline.model.named import with_coefficients
from pipeline.synth.kinematics import SPLINE_K, EntryState, Truth

PHYSICS_DT_S = 1e-4        # the runs' own step (run.toml [simulation] dt_s)
PHYSICS_T_END_S = 0.25     # past every camera window


def physics_hydro(coefficients: dict[str, float]) -> HydroModel:
    """The model a physics truth is made with: the defaults, the given named
    coefficients, and Wagner's entry model when the pile-up factor is one of them."""
    base = HydroModel(entry_model="wagner") if "pileup" in coefficients else HydroModel()
    return with_coefficients(base, coefficients)


def physics_truth(entry: EntryState, shape, mass_kg: float, cg_from_tail_m: float,
                  pitch_inertia_kgm2: float, density_kgm3: float, g_ms2: float,
                  coefficients: dict[str, float], t_end_s: float = PHYSICS_T_END_S,
                  dt_s: float = PHYSICS_DT_S) -> Truth:
    """Truth of the model with ``coefficients`` from ``entry`` (synthetic entry state:
    vx, vy downward [m/s], omega [deg/s], theta [deg]) for the scenario's body
    (shape, mass [kg], CG [m from the tail], pitch inertia [kg m^2]) in water
    of density [kg/m^3] under gravity [m/s^2].

    t <= 0 stays the exact ballistic flight of :class:`Truth`; t >= 0 is the
    simulation, which starts from that flight's state at the entry.
    """
    body = Body(shape.length_m, mass_kg, cg_from_tail_m, pitch_inertia_kgm2, shape,
                density_kgm3, g_ms2)
    d = body.length_m - body.cg_from_tail_m
    th = math.radians(entry.theta_deg)
    start = ModelEntry(entry.vx_ms, entry.vy_ms, th, math.radians(entry.omega_degs),
                       x_m=-d * math.cos(th), y_m=d * math.sin(th), nose_height_m=0.0)
    res = simulate(body, start, t_end_s=t_end_s, dt_s=dt_s, hydro=physics_hydro(coefficients))
    t = res["t_s"]
    splines = []
    for col, scale in (("x_m", 1.0), ("y_m", 1.0), ("theta_deg", math.pi / 180.0)):
        s = make_interp_spline(t, np.asarray(res[col], float) * scale, k=SPLINE_K)
        splines.append(BSpline(s.t, s.c, s.k, extrapolate=True))
    return Truth(entry, body.length_m, body.cg_from_tail_m, body.g_ms2, *splines)
