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


def test_cli_out_that_is_a_file(tmp_path, capsys):
    f = tmp_path / "a_file"
    f.write_text("x")
    rc = cli.main(["sweep", "--speed", "20", "--slope", "60", "--alpha", "0", "--out", str(f),
                   "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "--out exists and is not a folder" in err and "Traceback" not in err
    assert f.read_text() == "x"


def test_cli_parses_negative_lists():
    p = cli.build_parser()
    a = p.parse_args(["optimize", "--speed", "20", "--slope", "60", "--alpha", "-10,-5,0,5,10",
                      "--out", "x"])
    assert a.alpha == "-10,-5,0,5,10"
    a = p.parse_args(["sweep", "--speed", "20", "--slope", "60", "--omega", "-45,45", "--out", "x"])
    assert a.omega == "-45,45"


# ---------------------------------------------------------------------------
# against the dynamics model (fast settings: dt 1e-3 s, which the optimize
# command uses by default)

FAST = studies.StudySetup(speed_ms=20.0, slope_deg=60.0, dt_s=1e-3)
A_T, B_T = control.bounds_for_horizon(0.2)


def test_golden_and_brent_agree_on_the_model_and_zero_alpha_at_the_optimum():
    # issue targets: |golden - Brent| <= 2e-4 rad/s; |alpha(t_full)| < 0.05 deg at the optimum
    U = lambda w: float(studies.objective_batch(FAST, [10.0], [w], 0.2)[0])  # noqa: E731
    g = control.golden_section(U, A_T, B_T)
    b = control.brent_bounded(U, A_T, B_T)
    assert abs(g.x - b.x) <= 2e-4
    cs = studies.simulate_cases(FAST, [10.0], [math.degrees(g.x)], 0.2)
    assert math.isfinite(cs.t_full_s[0])
    assert abs(cs.alpha_full_deg[0]) < 0.05
    # the optimum is a minimum of the objective: moving off it by 0.05 rad/s costs alpha
    assert U(g.x + 0.05) > U(g.x) and U(g.x - 0.05) > U(g.x)


def test_two_stage_objective_equals_runs_to_T_and_pool_split_is_exact():
    a0 = np.array([-10.0, 0.0, 10.0, 0.0])
    w0 = np.array([3.0, 0.2, -2.4, 15.0])
    u = studies.objective_batch(FAST, a0, w0, 0.2)
    cs = studies.simulate_cases(FAST, a0, np.degrees(w0), 0.2)
    full = np.isfinite(cs.t_full_s)
    ref = control.objective_values(np.radians(np.nan_to_num(cs.alpha_full_deg)), full,
                                   np.radians(cs.alpha_deg[:, -1]))
    np.testing.assert_array_equal(u, ref)
    with studies.ObjectivePool(FAST, workers=2) as pool:
        np.testing.assert_array_equal(pool(a0, w0, 0.2, "immersion"), u)


def test_vertical_entry_mirror_symmetry():
    # Model notes: at theta = 90 deg the reflection x -> -x maps (alpha, omega) to
    # (-alpha, -omega), slope theta to 180 - theta; gravity and the flat surface are
    # invariant. Tolerance: round-off of the integration, 1e-9 relative to the signal.
    vert = studies.StudySetup(speed_ms=20.0, slope_deg=90.0, dt_s=1e-3)
    cs = studies.simulate_cases(vert, [5.0, -5.0, 0.0, 0.0], [20.0, -20.0, 30.0, -30.0], 0.15)
    for i, j in ((0, 1), (2, 3)):
        np.testing.assert_allclose(cs.x_m[j], -cs.x_m[i], atol=1e-9)
        np.testing.assert_allclose(cs.depth_m[j], cs.depth_m[i], atol=1e-9)
        np.testing.assert_allclose(cs.slope_deg[j] - 90.0, 90.0 - cs.slope_deg[i], atol=1e-7)
        np.testing.assert_allclose(cs.alpha_deg[j], -cs.alpha_deg[i], atol=1e-7)
        np.testing.assert_allclose(cs.omega_degs[j], -cs.omega_degs[i], atol=1e-6)
    # the check is not trivially about a straight drop
    assert abs(cs.x_m[0, -1]) > 0.02 and abs(cs.slope_deg[0, -1] - 90.0) > 1.0
    # the Eq. 26 study inherits the symmetry: omega*(-alpha0) = -omega*(alpha0)
    r = studies.run_optimize(vert, [5.0, -5.0], T_s=0.2, grid=0, brent=False, workers=1)
    assert r.golden[1].x == pytest.approx(-r.golden[0].x, abs=control.PAPER_TOL_RADS)


def test_mirror_symmetry_fully_immersed_without_gravity():
    # The study with gravity off, started 3 m under water (the free surface
    # plays no part): the reflection x -> -x maps slope 60 deg to 120 deg and
    # (alpha0, omega0) to (-alpha0, -omega0). Oracle: exact symmetry, to round-off.
    from pipeline import model

    body = model.Body(2.0, 65.1, 1.08, 33.56, g_ms2=0.0)
    a = studies.StudySetup(20.0, 60.0, dt_s=1e-3, body=body, nose_height_m=-3.0)
    b = studies.StudySetup(20.0, 120.0, dt_s=1e-3, body=body, nose_height_m=-3.0)
    ca = studies.simulate_cases(a, [10.0, 0.0, -5.0], [0.0, 30.0, -20.0], 0.15)
    cb = studies.simulate_cases(b, [-10.0, 0.0, 5.0], [0.0, -30.0, 20.0], 0.15)
    assert np.all(ca.extra["immersed_m"] == 2.0)      # fully immersed throughout
    np.testing.assert_allclose(cb.x_m, -ca.x_m, atol=1e-9)
    np.testing.assert_allclose(cb.depth_m, ca.depth_m, atol=1e-9)
    np.testing.assert_allclose(cb.slope_deg, 180.0 - ca.slope_deg, atol=1e-9)
    np.testing.assert_allclose(cb.alpha_deg, -ca.alpha_deg, atol=1e-9)
    np.testing.assert_allclose(cb.omega_degs, -ca.omega_degs, atol=1e-9)
    assert np.ptp(ca.slope_deg[0]) > 10.0                # the cases do pitch


@pytest.fixture(scope="module")
def alpha_sweep(tmp_path_factory):
    res = studies.run_sweep(FAST, "alpha", [0.0, 20.0, -20.0], t_end_s=0.2)
    out = tmp_path_factory.mktemp("sweep")
    written = studies.write_sweep(out, res)
    return res, out, written


def test_sweep_summary_matches_case_files(alpha_sweep):
    res, tmp_path, written = alpha_sweep
    assert all(p.exists() for p in written)
    summ = pd.read_csv(tmp_path / "summary.csv")
    assert list(summ.columns) == list(studies.SUMMARY_COLUMNS)
    assert len(summ) == 3
    for r in summ.itertuples(index=False):
        df = pd.read_csv(tmp_path / "cases" / f"{r.case}.csv")
        assert list(df.columns[:6]) == list(studies.CASE_COLUMNS)
        last = df.iloc[-1]
        # the CSVs hold 9 significant digits
        assert r.final_time_s == pytest.approx(last.t_s, rel=1e-8)
        assert r.final_slope_deg == pytest.approx(last.slope_deg, rel=1e-8)
        assert r.final_depth_m == pytest.approx(last.depth_m, rel=1e-8)
        assert r.horizontal_travel_m == pytest.approx(last.x_m - df.x_m.iloc[0], rel=1e-8)
        assert r.max_abs_alpha_deg == pytest.approx(df.alpha_deg.abs().max(), rel=1e-8)
        out = (df.slope_deg <= 0.0) | (df.slope_deg >= 90.0)
        assert bool(r.overturned) == bool(out.any())
        if r.overturned:
            k = int(np.argmax(out.to_numpy()))
            # the event time lies inside the step that ends at the first overturned sample
            assert df.t_s[k - 1] <= r.overturn_time_s <= df.t_s[k] + 1e-12
            way = "down" if df.slope_deg[k] >= 90.0 else "up"
            assert r.overturn_direction == way
        else:
            assert r.overturn_direction == "none" and math.isnan(r.overturn_time_s)
        if math.isfinite(r.full_immersion_time_s):
            assert r.alpha_full_deg == pytest.approx(
                np.interp(r.full_immersion_time_s, df.t_s, df.alpha_deg), abs=1e-6)
    # the study differs across cases: the +20 deg entry pitches nose-down past the vertical
    assert summ.set_index("alpha0_deg").loc[20.0, "overturn_direction"] == "down"


def test_outputs_are_deterministic(alpha_sweep, tmp_path):
    # a second run of the same study, written elsewhere, gives the same bytes
    res, a, _ = alpha_sweep
    res2 = studies.run_sweep(FAST, "alpha", [0.0, 20.0, -20.0], t_end_s=0.2)
    b = tmp_path / "b"
    studies.write_sweep(b, res2)
    for name in ("index.html", "report.pdf", "slope.png", "summary.csv", "provenance.json"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    html = (a / "index.html").read_text()
    assert "data:image/svg+xml;base64," in html and "src=\"http" not in html
    for name in ("index.html", "provenance.json", "summary.csv"):
        assert str(a) not in (a / name).read_text()


def test_optimize_cli_end_to_end(tmp_path, capsys):
    out = tmp_path / "opt"
    # the Brent cross-check on the model is test_golden_and_brent_agree_...; skipped here
    rc = cli.main(["optimize", "--speed", "20", "--slope", "60", "--alpha", "-10,10",
                   "--grid", "7", "--no-brent", "--out", str(out), "--quiet", "--workers", "2"])
    assert rc == 0
    t2 = pd.read_csv(out / "table2.csv")
    assert t2.alpha0_deg.tolist() == [-10.0, 10.0]
    assert t2.omega_brent_rads.isna().all() and (t2.brent_nfev == 0).all()
    assert (t2.alpha_full_deg.abs() < 0.05).all()
    # Table 2 target: within 0.15 rad/s of the paper mapped into the slope convention
    assert (t2.minus_paper_rads.abs() < 0.15).all()
    # Table 2 mapped: alpha0 = -10 deg (project) is the paper's +10 deg, -3.1377 rad/s
    assert t2.paper_omega_project_rads.tolist() == pytest.approx([3.1377, -2.3144])
    assert t2.paper_alpha0_deg.tolist() == [10.0, -10.0]
    for name in ("index.html", "report.pdf", "objective.png", "objective_grid.csv",
                 "summary.csv", "provenance.json", "cases/optimal_alpha0_-10deg.csv"):
        assert (out / name).exists(), name


def test_full_immersion_time_inside_the_step():
    # wetted_from = 0.3 - 2 t, clipped at 0: the exact crossing is t = 0.15 + 0.0037
    t = np.arange(0.0, 0.3001, 0.01)
    wf = np.maximum(0.3074 - 2.0 * t, 0.0)[None, :]
    model_t = np.array([0.16])           # the record at the end of the step, as reported
    got = studies.full_immersion_time(t, wf, model_t)
    assert got[0] == pytest.approx(0.1537, abs=1e-12)
    assert np.isnan(studies.full_immersion_time(t, wf, np.array([np.nan]))[0])


def test_objective_is_continuous_across_steps():
    # alpha0 = +10 deg, near its optimum: alpha changes by ~0.03 deg per 1e-3 s step
    # at full immersion, so an event snapped to the records would make the objective
    # jump by that much (measured: 0.022 deg) each time the event moves a step;
    # located inside the step, the objective changes by ~3.4e-3 deg per 1e-3 rad/s
    # sample, smoothly (measured variation of the increments: 6e-4 deg).
    U = lambda x: float(studies.objective_batch(FAST, [10.0], [x], 0.2)[0])  # noqa: E731
    w_opt = control.golden_section(U, A_T, B_T, tol=1e-3).x
    w = w_opt + np.linspace(-0.03, 0.03, 61)
    u = np.degrees(studies.objective_batch(FAST, np.full_like(w, 10.0), w, 0.2))
    i = int(np.argmin(u))
    assert 10 < i < 50
    assert np.all(np.diff(u[: i + 1]) < 0) and np.all(np.diff(u[i:]) > 0)  # unimodal scan
    step = np.median(np.abs(np.diff(u)))
    # increments vary smoothly: no jump of a sizeable fraction of an increment
    assert np.max(np.abs(np.diff(np.abs(np.diff(u))))) < 0.5 * step


def test_optimize_warns_when_the_grid_is_not_unimodal(monkeypatch):
    # A stand-in objective with two minima (|omega| = 8 rad/s) must raise the warning;
    # the re-simulation at the optimum still uses the model.
    def bimodal(setup, a0, w0, T_s, objective="immersion"):
        return np.abs(np.abs(np.atleast_1d(w0)) - 8.0)

    monkeypatch.setattr(studies.optimize, "objective_batch", bimodal)
    with pytest.warns(UserWarning, match="2 local minima"):
        r = studies.run_optimize(FAST, [0.0], grid=21, brent=False, workers=1, progress=False)
    assert r.table2.grid_unimodal.tolist() == [False]
    assert r.warnings and "local minima" in r.warnings[0]
    assert abs(abs(r.golden[0].x) - 8.0) <= control.PAPER_TOL_RADS
