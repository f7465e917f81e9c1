"""Comparison metrics and V&V 20 arithmetic on hand-made fixtures with known answers."""

import math

import numpy as np
import pytest

from pipeline import compare, uncertainty

# A straight simulated path: 20 m/s along the travel, 10 m/s down, slope 60 + 100 t deg.
T = np.linspace(0.0, 0.15, 1501)
SIM_X = 20.0 * T
SIM_Y = -10.0 * T
SIM_TH = 60.0 + 100.0 * T
TD = np.arange(0.02, 0.105 + 1e-9, 0.005)


def _data(travel=-1, x0=1600.0, y0=1500.0, slope_offset=0.0, bump_mm=None):
    """Data in a camera frame whose X runs with `travel`, origin (x0, y0) arbitrary."""
    x = x0 + travel * 20.0 * (TD - TD[0]) * 1000.0
    y = y0 - 10.0 * (TD - TD[0]) * 1000.0
    if bump_mm is not None:
        y = y + bump_mm
    return TD, x, y, 60.0 + 100.0 * TD + slope_offset


def test_identical_path_against_travel_gives_zero_error():
    # exact oracle: data are the simulation seen from a camera with X against the travel
    t, x, y, th = _data(travel=-1)
    r = compare.compare_trajectory(T, SIM_X, SIM_Y, SIM_TH, t, x, y, th, travel=-1)
    assert r["n"] == TD.size
    assert r["slope_rms_deg"] == pytest.approx(0.0, abs=1e-9)
    assert r["cg_rms_mm"] == pytest.approx(0.0, abs=1e-6)
    assert r["cg_max_mm"] == pytest.approx(0.0, abs=1e-6)


def test_wrong_travel_sign_is_visible():
    t, x, y, th = _data(travel=-1)
    r = compare.compare_trajectory(T, SIM_X, SIM_Y, SIM_TH, t, x, y, th, travel=+1)
    # X displacement doubles: error = 2 * 20 m/s * (t - t0), RMS over the 17 later samples
    expected = math.sqrt(np.mean((2 * 20.0 * (TD[1:] - TD[0]) * 1000.0) ** 2))
    assert r["cg_rms_mm"] == pytest.approx(expected, rel=1e-9)
    assert compare.infer_travel(T, SIM_X, t, x) == -1


def test_constant_slope_offset_rms_and_change():
    # a constant 2.5 deg offset: slope RMS = max = 2.5, slope-change RMS = 0 (exact)
    t, x, y, th = _data(slope_offset=-2.5)
    r = compare.compare_trajectory(T, SIM_X, SIM_Y, SIM_TH, t, x, y, th, travel=-1)
    assert r["slope_rms_deg"] == pytest.approx(2.5, abs=1e-9)
    assert r["slope_max_deg"] == pytest.approx(2.5, abs=1e-9)
    assert r["slope_mean_deg"] == pytest.approx(2.5, abs=1e-9)
    assert r["slope_change_rms_deg"] == pytest.approx(0.0, abs=1e-9)


def test_cg_single_outlier_rms_and_max():
    bump = np.zeros(TD.size)
    bump[5] = 30.0  # one sample 30 mm high; origin sample untouched
    t, x, y, th = _data(bump_mm=bump)
    r = compare.compare_trajectory(T, SIM_X, SIM_Y, SIM_TH, t, x, y, th, travel=-1)
    assert r["cg_max_mm"] == pytest.approx(30.0, abs=1e-6)
    assert r["cg_rms_mm"] == pytest.approx(30.0 / math.sqrt(TD.size - 1), rel=1e-6)


def test_time_shift_and_samples_outside():
    t, x, y, th = _data()
    # data timed 5 ms late on the camera clock: shifting by 5 ms restores the exact match
    r = compare.compare_trajectory(T, SIM_X, SIM_Y, SIM_TH, t + 0.005, x, y, th,
                                   travel=-1, t_shift_s=0.005)
    assert r["slope_rms_deg"] == pytest.approx(0.0, abs=1e-9)
    t2 = np.append(t, 0.5)  # beyond the simulated span
    r2 = compare.compare_trajectory(T, SIM_X, SIM_Y, SIM_TH, t2, np.append(x, 0),
                                    np.append(y, 0), np.append(th, 0), travel=-1)
    assert r2["n_outside"] == 1 and r2["n"] == TD.size


def test_nan_rows_dropped_and_bad_travel():
    t, x, y, th = _data()
    th = th.copy()
    th[3] = np.nan
    r = compare.compare_trajectory(T, SIM_X, SIM_Y, SIM_TH, t, x, y, th, travel=-1)
    assert r["n"] == TD.size - 1
    with pytest.raises(ValueError, match="travel"):
        compare.compare_trajectory(T, SIM_X, SIM_Y, SIM_TH, t, x, y, th, travel=0)


def test_slopes_on_the_median_branch_and_flipped_samples_dropped():
    # one sample with nose and tail swapped (180 deg off) is dropped, one a turn off is put
    # back on the branch: the rest is the exact match again
    t, x, y, th = _data()
    th = th.copy()
    th[4] += 180.0
    th[9] -= 360.0
    r = compare.compare_trajectory(T, SIM_X, SIM_Y, SIM_TH, t, x, y, th, travel=-1)
    assert r["n"] == TD.size - 1 and r["n_flipped"] == 1
    assert r["slope_rms_deg"] == pytest.approx(0.0, abs=1e-9)
    assert r["cg_rms_mm"] == pytest.approx(0.0, abs=1e-6)
    # the fit aligns a track with the same function: the same samples, bit for bit
    from pipeline.calibration.problem import aligned_track
    ta, tha, dxa, dya = aligned_track(t, x, y, th, -1, 0.0, T[-1])
    s = r["series"]
    assert (ta.tolist(), tha.tolist(), dxa.tolist(), dya.tolist()) == (
        s["t_s"], s["slope_data_deg"], s["dx_data_mm"], s["dy_data_mm"])
    # slopes already on the branch come back unchanged, and nothing is reported dropped
    t, x, y, th = _data()
    a = compare.aligned_samples(t, x, y, th, -1, 0.0, T[0], T[-1])
    assert np.array_equal(a["slope_deg"], th) and a["n_flipped"] == 0
    assert "n_flipped" not in compare.compare_trajectory(T, SIM_X, SIM_Y, SIM_TH, t, x, y, th,
                                                         travel=-1)


def test_peak_and_peak_comparison():
    t = np.linspace(0, 0.15, 151)
    radial = -25.0 * np.exp(-((t - 0.07) / 0.01) ** 2)
    v, tp = compare.find_peak(t, radial, sign=-1)
    assert v == pytest.approx(-25.0) and tp == pytest.approx(0.07)
    p = compare.compare_peak(-20.0, 0.06, -25.0, 0.07)
    # S - D = +5 g, relative 5/25 = 0.2, time -10 ms
    assert p["error_g"] == pytest.approx(5.0)
    assert p["rel_error"] == pytest.approx(0.2)
    assert p["time_error_s"] == pytest.approx(-0.01)


def test_entry_state_comparison():
    meas = {"vx_ms": 21.8, "vx_ms_std": 0.2, "theta_deg": 59.0, "theta_deg_std": 0.3}
    pub = {"vx_ms": 21.7, "theta_deg": 59.93, "vy_ms": 19.48}
    r = compare.compare_entry_state(meas, pub)
    assert set(r["keys"]) == {"vx_ms", "theta_deg"}
    assert r["keys"]["vx_ms"]["z"] == pytest.approx(0.5)
    assert r["keys"]["theta_deg"]["z"] == pytest.approx(-3.1)
    assert r["max_abs_z"] == pytest.approx(3.1)
    assert r["within_1std"] == 1 and r["within_2std"] == 1


def test_tolerances_verdict():
    comp = {
        "trajectory": {"reference": {"slope_rms_deg": 3.0, "cg_rms_mm": 130.0},
                       "track": {"slope_rms_deg": 5.0, "cg_rms_mm": 50.0}},
        "peaks": {"reference": {"radial": compare.compare_peak(-20.0, 0.06, -25.0, 0.07)}},
    }
    tol = {"slope_rms_deg": 4.0, "cg_rms_mm": 120.0, "peak_radial_rel": 0.25,
           "peak_time_s": 0.02, "unknown_thing": 1.0}
    v = compare.evaluate_tolerances(comp, tol)
    by = {c["name"]: c["passed"] for c in v["checks"]}
    assert by == {"reference.slope_rms_deg": True, "track.slope_rms_deg": False,
                  "reference.cg_rms_mm": False, "track.cg_rms_mm": True,
                  "reference.radial.rel_error": True, "reference.radial.time_error_s": True}
    assert v["passed"] is False
    assert v["not_evaluated"] == ["unknown_thing"]


# ---- V&V 20 arithmetic (ASME V&V 20-2009, Eq. 5-1: root sum of squares) ----

def test_vv20_root_sum_square():
    r = uncertainty.vv20(10.0, 7.0, 0.0, 1.2, 1.6)  # 3-4-5 scaled: u_val = 2.0
    assert r["E"] == pytest.approx(3.0)
    assert r["u_val"] == pytest.approx(2.0)
    assert r["model_error_interval"] == pytest.approx([-1.0, 7.0])
    assert r["within"] is True
    assert uncertainty.vv20(10.0, 5.0, 0, 1.2, 1.6)["within"] is False


def test_vv20_series_and_richardson():
    s = uncertainty.vv20_series([1.0, 2.0, 3.0], [1.0, 2.5, 6.0], 0.0, [0.1, 0.2, 0.3], 0.0)
    assert s["E"] == pytest.approx([0.0, -0.5, -3.0])
    assert s["fraction_within"] == pytest.approx(1 / 3)
    # RK4 (p = 4): |S_h - S_2h| / 15
    assert uncertainty.richardson_uncertainty(1.0, 1.15) == pytest.approx(0.01)


def test_sample_entry_states_moments():
    mean = [21.7, 19.48, 25.43, 59.93]
    cov = np.diag([0.1, 0.2, 2.0, 0.05]) ** 2
    cov[0, 1] = cov[1, 0] = 0.5 * 0.1 * 0.2
    x = uncertainty.sample_entry_states(mean, cov, 20000, seed=1)
    # sample mean and covariance within a few standard errors of the oracle
    assert np.allclose(x.mean(0), mean, atol=4 * np.sqrt(np.diag(cov) / 20000))
    c = np.cov(x.T)
    assert c[0, 1] / np.sqrt(c[0, 0] * c[1, 1]) == pytest.approx(0.5, abs=0.03)
    assert np.sqrt(c[2, 2]) == pytest.approx(2.0, rel=0.03)
    same = uncertainty.sample_entry_states(mean, cov, 5, seed=1)
    assert np.array_equal(same, uncertainty.sample_entry_states(mean, cov, 5, seed=1))
    with pytest.raises(ValueError, match="positive semi-definite"):
        uncertainty.sample_entry_states([0, 0], [[1, 2], [2, 1]], 3)


def test_scatter_about_fit_recovers_noise():
    rng = np.random.default_rng(3)
    t = np.linspace(0, 1, 400)
    y = 1 + 2 * t - 3 * t**2 + t**3 + rng.normal(0, 0.3, t.size)
    assert uncertainty.scatter_about_fit(t, y) == pytest.approx(0.3, rel=0.1)
    assert math.isnan(uncertainty.scatter_about_fit(t[:3], y[:3]))
