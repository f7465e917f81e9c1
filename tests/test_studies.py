"""Parametric studies and Eq. 26 against the dynamics model.

Oracles: the issue's targets (golden vs Brent within 2e-4 rad/s; |alpha| at
full immersion under 0.05 deg at the optimum); the sweep summary against its
own per-case files; mirror symmetry of a vertical entry (model notes,
"Symmetries worth testing": the free surface and gravity are invariant under
the reflection about the vertical); the paper's Table 2 sign mapping.
"""

import math

import numpy as np
import pandas as pd
import pytest

from pipeline import cli, studies
from pipeline.model import control

# ---------------------------------------------------------------------------
# no model needed


def test_paper_table2_mapping_flips_both_signs():
    # Table 2 as printed (aerodynamic convention): alpha -10 deg -> +2.3144 rad/s
    t = dict(studies.paper_table2_project())
    assert t[10.0] == pytest.approx(-2.3144)
    assert t[-10.0] == pytest.approx(3.1377)
    assert t[0.0] == pytest.approx(0.2468)
    # the least-squares slope keeps its sign: -0.273 (rad/s)/deg, 3 digits as printed
    assert studies.paper_slope_project() == pytest.approx(studies.PAPER_SLOPE_RADS_PER_DEG, abs=5e-4)


def test_entry_velocity_slope_convention():
    # gamma = theta - alpha: a nose below the velocity (alpha > 0) means a shallower path
    vx, vy = studies.entry_velocity(20.0, 60.0, np.array([0.0, 10.0]))
    assert math.degrees(math.atan2(vy[0], vx[0])) == pytest.approx(60.0)
    assert math.degrees(math.atan2(vy[1], vx[1])) == pytest.approx(50.0)
    assert np.hypot(vx, vy) == pytest.approx([20.0, 20.0])


def test_overturn_index_thresholds():
    s = np.array([[60, 70, 89.9, 90.1, 95], [60, 30, 5, -1, -10], [60, 61, 62, 63, 64]])
    assert studies.overturn_index(s).tolist() == [3, 3, -1]


@pytest.mark.parametrize("argv, message", [
    (["sweep", "--speed", "20", "--slope", "60", "--alpha", "0,x"], "--alpha: 'x' is not a number"),
    (["sweep", "--speed", "20", "--slope", "60", "--omega", "1,,2"], "--omega: expected a comma"),
    (["sweep", "--speed", "20", "--slope", "60", "--alpha", "0,nan"], "not a finite number"),
    (["sweep", "--speed", "20", "--slope", "60", "--alpha", "5,5"], "values repeat"),
    (["sweep", "--speed", "-1", "--slope", "60", "--alpha", "0"], "--speed: the entry speed"),
    (["sweep", "--speed", "20", "--slope", "200", "--alpha", "0"], "--slope: the slope angle"),
    (["sweep", "--speed", "20", "--slope", "60", "--alpha", "0", "--dt", "0"], "--dt: the step"),
    (["sweep", "--speed", "20", "--slope", "60", "--alpha", "95"], "within (-90, 90)"),
    (["sweep", "--speed", "20", "--slope", "60", "--alpha", "0", "--t-end", "-1"], "--t-end"),
    (["optimize", "--speed", "20", "--slope", "60", "--alpha", "-10,-5", "--T", "0"], "--T: the horizon"),
    (["optimize", "--speed", "20", "--slope", "60", "--alpha", "-10,-5", "--grid", "2"], "--grid"),
    (["optimize", "--speed", "20", "--slope", "60", "--alpha", "0", "--run", "no/such/run"], "no/such/run: run configuration not found"),
])
def test_cli_bad_input_exits_2_without_output(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    rc = cli.main(argv + ["--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2
    assert message in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()


def test_cli_parses_negative_lists():
    p = cli.build_parser()
    a = p.parse_args(["optimize", "--speed", "20", "--slope", "60", "--alpha", "-10,-5,0,5,10",
                      "--out", "x"])
    assert a.alpha == "-10,-5,0,5,10"
    a = p.parse_args(["sweep", "--speed", "20", "--slope", "60", "--omega", "-45,45", "--out", "x"])
    assert a.omega == "-45,45"
