"""The published experiment (Table 1 of the paper) against the model, no tuning.

Entry state and mass properties: the paper's model-verification section
(run.toml of the shipped run). Table 1's underwater camera X axis points
against the travel and its origin is arbitrary, so positions are compared as
displacements from the t = 0.02 s sample (model-notes, "What such a model
reaches").

Tolerances: the figures model-notes reports for a self-consistent formulation
(geometric wetted length 3.2 deg / 0.65 deg / 84 mm; dx_a = u dt 3.4 deg /
1.1 deg / 118 mm), read as upper bounds at their printed precision. Measured
here (docs/model.md): 3.200 deg / 0.652 deg / 84.0 mm and 3.258 deg /
0.851 deg / 116.6 mm.
"""

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline.config import load_run
from pipeline.model import Body, EntryState, HydroModel, simulate

RUN = Path(__file__).resolve().parents[1] / "data" / "raw" / "paper-30deg-0.7MPa"


def table1_figures(res, tab):
    """(slope RMS [deg], slope-change RMS [deg], CG RMS [mm]) of a SimResult vs Table 1."""
    t = tab["t_s"].to_numpy()
    th = res.at("theta_deg", t)
    ref = tab["slope_deg"].to_numpy()
    slope = math.sqrt(np.mean((th - ref) ** 2))
    change = math.sqrt(np.mean(((th - th[0]) - (ref - ref[0])) ** 2))
    x = res.at("x_m", t) * 1e3
    y = res.at("y_m", t) * 1e3
    dx_ref = -(tab["x_mm"].to_numpy() - tab["x_mm"].iloc[0])      # X runs against the travel
    dy_ref = tab["y_mm"].to_numpy() - tab["y_mm"].iloc[0]
    cg = math.sqrt(np.mean((x - x[0] - dx_ref) ** 2 + (y - y[0] - dy_ref) ** 2))
    return slope, change, cg


@pytest.fixture(scope="module")
def setup():
    cfg = load_run(RUN)
    v = cfg.vehicle
    body = Body(v.length_m, v.mass_kg, v.cg_from_tail_m, v.pitch_inertia_kgm2,
                water_density_kgm3=cfg.water.density_kgm3, g_ms2=cfg.water.g_ms2)
    es = cfg.reference.entry_state
    entry = EntryState(es["vx_ms"], es["vy_ms"], math.radians(es["theta_deg"]),
                       math.radians(es["omega_degs"]))
    tab = pd.read_csv(cfg.reference.table)
    return body, entry, tab


def test_shipped_run_holds_the_published_properties(setup):
    body, entry, tab = setup
    assert (body.mass_kg, body.cg_from_tail_m, body.pitch_inertia_kgm2) == (65.1, 1.08, 33.56)
    assert math.degrees(entry.alpha_rad) == pytest.approx(18.02, abs=0.01)
    assert len(tab) == 18 and tab["t_s"].iloc[0] == 0.02 and tab["slope_deg"].iloc[-1] == 93.74


def test_table1_geometric_wetted_length(setup):
    body, entry, tab = setup
    res = simulate(body, entry, t_end_s=0.15, dt_s=1e-4)
    slope, change, cg = table1_figures(res, tab)
    assert slope < 3.25          # model-notes: 3.2 deg
    assert change < 0.655        # model-notes: 0.65 deg
    assert cg < 84.5             # model-notes: 84 mm
    # the remaining slope error is mostly a constant offset (model-notes: ~2.5 deg
    # built in the first 20 ms): the model lags the measured slope at every sample
    th = res.at("theta_deg", tab["t_s"].to_numpy())
    assert np.all(th < tab["slope_deg"].to_numpy())


def test_table1_axial_wetted_length(setup):
    body, entry, tab = setup
    res = simulate(body, entry, t_end_s=0.15, dt_s=1e-4, hydro=HydroModel(wetted="axial"))
    slope, change, cg = table1_figures(res, tab)
    assert slope < 3.45          # model-notes: 3.4 deg
    assert change < 1.15         # model-notes: 1.1 deg
    assert cg < 118.5            # model-notes: 118 mm


@pytest.mark.parametrize("ahead_m", [0.55, 0.92])
def test_peak_radial_specific_force(setup, ahead_m):
    # model-notes: -24 to -27 g at 0.056-0.064 s for a sensor 0.55-0.92 m ahead of the
    # CG (geometric wetted length); the paper's Fig. 15 shows about -25 g near 0.07 s.
    # Measured: -23.9 g at 0.0639 s (0.55 m) and -26.7 g at 0.0561 s (0.92 m).
    body, entry, _ = setup
    res = simulate(body, entry, t_end_s=0.1, dt_s=1e-4,
                   sensor_from_tail_m=body.cg_from_tail_m + ahead_m)
    i = int(np.argmin(res["radial_g"]))
    assert -27.5 < res["radial_g"][i] < -23.5
    assert 0.0555 < res.t_s[i] < 0.0645


def test_table2_optimal_rates_worst_entry():
    # The paper's Table 2 (optimal initial pitch rate for zero alpha at full
    # immersion; V = 20 m/s, theta = 60 deg), mapped to the slope convention.
    # model-notes: worst entry 0.13 rad/s with the geometric wetted length and the
    # experiment's m, J, CG (objective |alpha| at full immersion). Measured:
    # 0.134 rad/s at alpha = +10 deg (slope convention), the others within 0.07.
    from scipy.optimize import minimize_scalar

    from pipeline.model import table2_in_slope_convention
    body = Body(2.0, 65.1, 1.08, 33.56)
    worst = 0.0
    for a, w_ref in zip(*table2_in_slope_convention()):
        def U(om):
            r = simulate(body, EntryState.from_degrees(20.0, 60.0, a, math.degrees(om)),
                         t_end_s=0.13, dt_s=2e-4)
            tf = r.events["t_full_s"]
            return abs(r.at("alpha_deg", tf)) if math.isfinite(tf) else 1e3
        res = minimize_scalar(U, bounds=(-math.pi / 0.2, math.pi / 0.2), method="bounded",
                              options={"xatol": 1e-4})
        assert res.fun < 1e-3                       # a true zero of alpha is reached
        worst = max(worst, abs(res.x - w_ref))
    assert worst < 0.135                            # model-notes: 0.13 rad/s
