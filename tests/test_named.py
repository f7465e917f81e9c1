"""The model's named coefficients: the registry, per-case values in a batch, `fit --list`."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.cli import main
from pipeline.model.dynamics import immersion_tables
from pipeline.model.hydro import added_masses
from pipeline.model import Body, EntryState, HydroModel, simulate, simulate_batch
from pipeline.model.named import (COEFFICIENTS, coefficient_values, inactive, parse_assignments,
                                  parse_names, with_coefficients)

BODY = Body(2.0, 65.1, 1.08, 33.56)
ENTRIES = [EntryState.from_degrees(29.2, 59.93, 18.02, 25.43),
           EntryState.from_degrees(25.0, 55.0, 10.0, 10.0)]


def test_the_registry_names_the_hydromodel_defaults():
    # the registry's defaults are the model's defaults (Allen-Perkins 0.68 * 1.2, Cd0 0.15, 4/pi)
    assert coefficient_values(HydroModel()) == {n: c.default for n, c in COEFFICIENTS.items()}
    assert COEFFICIENTS["crossflow_cd"].default == pytest.approx(0.816)
    assert COEFFICIENTS["pileup"].default == pytest.approx(4 / np.pi)


@pytest.mark.parametrize("hydro", [HydroModel(), HydroModel(entry_model="wagner", base_term=True)])
def test_a_batch_of_coefficients_is_each_single_run_bit_for_bit(hydro):
    co = {"crossflow_cd": [0.5, 1.2], "axial_cd": [0.1, 0.3], "added_mass_scale": [0.8, 1.1],
          "pileup": [1.1, 1.5]}
    b = simulate_batch(BODY, ENTRIES, 0.08, 1e-4, hydro, 1.75, coefficients=co)
    for i in range(2):
        s = simulate(BODY, ENTRIES[i], 0.08, 1e-4,
                     with_coefficients(hydro, {k: v[i] for k, v in co.items()}), 1.75)
        for col in ("x_m", "y_m", "theta_deg", "radial_g", "axial_g"):
            assert np.array_equal(b[col][i], s[col]), col
    # and the coefficients change the motion
    d = simulate(BODY, ENTRIES[0], 0.08, 1e-4, hydro, 1.75)
    assert np.max(np.abs(d["theta_deg"] - b["theta_deg"][0])) > 0.5


def test_default_coefficient_columns_change_nothing():
    ref = simulate_batch(BODY, ENTRIES, 0.05, 1e-4)
    same = simulate_batch(BODY, ENTRIES, 0.05, 1e-4,
                          coefficients={n: [c.default] * 2 for n, c in COEFFICIENTS.items()})
    for col in ("x_m", "theta_deg", "radial_g"):
        assert np.array_equal(ref[col], same[col])


def test_added_mass_scale_leaves_the_buoyancy():
    # a horizontal body at rest, wholly under water: weight, buoyancy and its moment
    # (Eqs. 4-6) against the mass matrix with k times the added masses (Eq. 12):
    # [m + k l22, -k l26; -k l26, J + k l66] (dw, domega) = (-(m g - B), -g l26)
    e = EntryState(0.0, 0.0, 0.0, 0.0, nose_height_m=-1.0)
    h = HydroModel(viscous="none")
    l22, l26, l66 = added_masses(immersion_tables(BODY.shape), 0.0, BODY.length_m,
                                 BODY.cg_from_tail_m, 1000.0)
    rhs = np.array([-(BODY.mass_kg * 9.81 - 9.81 * l22), -9.81 * l26])
    for k in (1.0, 2.0):
        res = simulate(BODY, e, 0.001, 1e-4, with_coefficients(h, {"added_mass_scale": k}))
        mm = np.array([[BODY.mass_kg + k * l22, -k * l26],
                       [-k * l26, BODY.pitch_inertia_kgm2 + k * l66]])
        dw, dom = np.linalg.solve(mm, rhs)
        t = res["t_s"][1]
        assert res["w_ms"][1] / t == pytest.approx(dw, rel=1e-3)
        assert np.radians(res["omega_degs"][1]) / t == pytest.approx(dom, rel=1e-3)


def test_bad_coefficients_are_named():
    with pytest.raises(ValueError, match="unknown model coefficient 'drag'"):
        parse_names("crossflow_cd,drag")
    with pytest.raises(ValueError, match="named twice"):
        parse_names("axial_cd,axial_cd")
    with pytest.raises(ValueError, match="pileup must be in"):
        parse_assignments("pileup=0.5")
    with pytest.raises(ValueError, match="not NAME=VALUE"):
        parse_assignments("crossflow_cd")
    with pytest.raises(ValueError, match="axial_cd: 1 values for 2 cases"):
        simulate_batch(BODY, ENTRIES, 0.01, 1e-4, coefficients={"axial_cd": [0.1]})
    with pytest.raises(ValueError, match="added_mass_scale must be > 0"):
        HydroModel(added_mass_scale=0.0)
    assert inactive(HydroModel(), ["pileup", "crossflow_cd"]) == ["pileup"]


def test_fit_list_prints_one_coefficient_a_line(capsys):
    assert main(["fit", "--list"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [ln.split()[0] for ln in lines] == list(COEFFICIENTS)
    for ln, c in zip(lines, COEFFICIENTS.values()):
        name, default, unit, *desc = ln.split()
        assert float(default) == pytest.approx(c.default, rel=1e-5) and unit == c.unit and desc
