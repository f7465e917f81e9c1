"""Tests of pipeline.kinematics (Eqs. 21-25).

Oracles: exact geometry (hand-computed poses) and exact ballistic kinematics
with seeded pixel noise. Tolerances are floating-point round-off unless stated.
"""

import numpy as np
import pytest

from pipeline.kinematics import cg_and_slope, slope_from_vector


def test_cg_paper_special_case():
    # Eq. 21 of the paper: CG = (1.08/2) head + (0.92/2) tail for L = 2 m, CG 1.08 m from the tail
    head = np.array([[1500.0, 300.0]])
    tail = np.array([[200.0, 1250.0]])
    cg, _ = cg_and_slope(head, tail, 1.08 / 2.0)
    expect = 1.08 / 2 * head + 0.92 / 2 * tail
    np.testing.assert_allclose(cg, expect, rtol=0, atol=1e-9)


@pytest.mark.parametrize("travel", [1, -1])
def test_slope_quadrants(travel):
    # tail at the origin; head placed at known angles below the direction of travel
    ang = np.array([0.0, 30.0, 59.93, 90.0, 120.0, 170.0])
    r = 2000.0
    head = np.stack([travel * r * np.cos(np.radians(ang)), -r * np.sin(np.radians(ang))], axis=1)
    _, slope = cg_and_slope(head, np.zeros_like(head), 0.54, travel)
    np.testing.assert_allclose(slope, ang, atol=1e-9)
    assert slope[0] == 0.0  # level is 0, not -180 (no negative zero)


def test_unwrap_past_180_and_nan_rows():
    ang = np.linspace(150.0, 220.0, 15)
    d = np.stack([np.cos(np.radians(ang)), -np.sin(np.radians(ang))], axis=1)
    d[4] = np.nan
    s = slope_from_vector(d[:, 0], d[:, 1], travel=1)
    assert np.isnan(s[4])
    good = np.isfinite(s)
    np.testing.assert_allclose(s[good], ang[good], atol=1e-9)


def test_single_pose_scalar_and_bad_args():
    cg, s = cg_and_slope([0.0, -2.0], [0.0, 0.0], 0.5, 1)
    assert s.shape == () and s == pytest.approx(90.0, abs=1e-12)
    np.testing.assert_allclose(cg, [0.0, -1.0])
    with pytest.raises(ValueError, match="travel"):
        cg_and_slope([1.0, 0.0], [0.0, 0.0], 0.5, 0)
    with pytest.raises(ValueError, match="cg_fraction"):
        cg_and_slope([1.0, 0.0], [0.0, 0.0], 1.5, 1)


# ----------------------------------------------------------------- Eqs. 23-25 regression
import functools  # noqa: E402
import math  # noqa: E402

from pipeline.errors import InputError  # noqa: E402
from pipeline.kinematics import (  # noqa: E402
    STATE_KEYS, ballistic_pose, entry_state_from_track, fit_ballistic, state_at_entry)

L_M, CG_M, G = 2.0, 1.08, 9.81
F = CG_M / L_M
# the paper's published entry state (Model verification section)
VX, VY, OMEGA_DEGS, THETA_DEG = 21.7, 19.48, 25.43, 59.93
WL_MM = 0.0


def truth_params(travel=1):
    """Exact ballistic parameters with t = 0 at the moment the nose reaches y = 0."""
    th = math.radians(THETA_DEG)
    e = np.array([travel * math.cos(th), -math.sin(th)])
    cg = np.array([0.3, WL_MM * 1e-3]) - (L_M - CG_M) * e
    return np.array([cg[0], VX, cg[1], VY, th, math.radians(OMEGA_DEGS), L_M])


def synthetic_track(seed, travel=1, sigma_mm=2.0, head_sigma_mult=1.0, t0=-0.5, t1=0.03,
                    fps=1000.0):
    """Exact ballistic kinematics sampled at every video frame, iid noise on the points.

    2 mm = 0.5 px at 4 mm/px (an on-shore camera of the synthetic runs).
    """
    rng = np.random.default_rng(seed)
    p = truth_params(travel)
    frame = np.arange(round(t0 * fps), round(t1 * fps) + 1) - round(t0 * fps)
    t = t0 + frame / fps
    h, tl, _, _ = ballistic_pose(p, t, F, travel, G)
    h = h * 1e3 + rng.normal(0.0, sigma_mm * head_sigma_mult, h.shape)
    tl = tl * 1e3 + rng.normal(0.0, sigma_mm, tl.shape)
    ok = np.ones(t.size, bool)
    truth = state_at_entry(p, WL_MM * 1e-3, F, travel, G, -0.1, 0.1)
    return t, frame, h, tl, ok, truth


def state(track, travel=1, sample_every=50, **kw):
    t, frame, h, tl, ok, _ = track
    return entry_state_from_track(t, frame, h, tl, ok, water_line_y_mm=WL_MM, travel=travel,
                                  sample_every=sample_every, length_m=L_M,
                                  cg_from_tail_m=CG_M, g_ms2=G, **kw)


def test_truth_is_the_published_state():
    truth = synthetic_track(0)[-1]
    # oracle: the paper's entry state, t_in = 0 by construction, alpha = 59.93 - atan(19.48/21.7)
    np.testing.assert_allclose(truth[[0, 3, 4, 5, 6]], [0.0, VX, VY, OMEGA_DEGS, THETA_DEG],
                               atol=1e-12)
    assert truth[7] == pytest.approx(THETA_DEG - math.degrees(math.atan(VY / VX)), abs=1e-12)


@pytest.mark.parametrize("travel", [1, -1])
def test_noiseless_recovers_truth(travel):
    # oracle: exact ballistic kinematics; tolerance: round-off of the least squares
    tr = synthetic_track(0, travel=travel, sigma_mm=0.0)
    out = state(tr, travel=travel)
    truth = tr[-1]
    got = np.array([out[k] for k in STATE_KEYS])
    np.testing.assert_allclose(got, truth, rtol=0, atol=1e-6)
    assert out["sampling"] == "paper" and out["sample_every"] == 50
    assert out["n_samples"] == 10  # t = -0.5, -0.45, ..., -0.05 s; at t = 0 the head is ON the line
    assert out["length_fit_mm"] == pytest.approx(2000.0, abs=1e-6)


@functools.lru_cache(maxsize=None)
def _errors_cached(n_seeds, items):
    return _errors_uncached(n_seeds, **dict(items))


def _errors(n_seeds, **kw):
    """Errors and reported std of the state over seeded tracks (cached per case)."""
    return _errors_cached(n_seeds, tuple(sorted(kw.items())))


def _errors_uncached(n_seeds, **kw):
    travel = kw.pop("travel", 1)
    sample_every = kw.pop("sample_every", 50)
    errs, sds = [], []
    for seed in range(n_seeds):
        tr = synthetic_track(seed, travel=travel, **kw)
        out = state(tr, travel=travel, sample_every=sample_every)
        errs.append([out[k] - v for k, v in zip(STATE_KEYS, tr[-1])])
        sds.append([out[f"{k}_std"] for k in STATE_KEYS])
    return np.array(errs), np.array(sds)


def test_accuracy_paper_sampling():
    # targets of the entry-state issue, paper sampling (every 50 frames at 1000 fps),
    # 0.5 px noise at 4 mm/px: the worst of 200 seeds must meet them
    err, _ = _errors(200)
    speed_true = math.hypot(VX, VY)
    k = {key: i for i, key in enumerate(STATE_KEYS)}
    speed = np.hypot(VX + err[:, k["vx_ms"]], VY + err[:, k["vy_ms"]])
    assert np.max(np.abs(speed - speed_true)) / speed_true < 0.005
    assert np.max(np.abs(err[:, k["theta_deg"]])) < 0.2
    assert np.max(np.abs(err[:, k["omega_degs"]])) < 2.0
    assert np.max(np.abs(err[:, k["t_in_s"]])) < 1e-3


@pytest.mark.parametrize("case", [dict(), dict(travel=-1), dict(head_sigma_mult=3.0)],
                         ids=["equal-noise", "travel-1", "head-3x-noisier"])
def test_reported_std_is_honest(case):
    # oracle: the truth of 200 seeded tracks. |error| < 2 std should hold in ~95 % of
    # cases (t distribution with 37 dof: 94.7 %); 200 seeds give +-1.6 % sampling scatter,
    # so each key must land in [0.90, 0.99], and the RMS error must match the mean std.
    err, sd = _errors(200, **case)
    cover = np.mean(np.abs(err) < 2 * sd, axis=0)
    ratio = np.sqrt(np.mean(err**2, axis=0)) / np.mean(sd, axis=0)
    for key, c, r in zip(STATE_KEYS, cover, ratio):
        assert 0.90 <= c <= 0.99, f"{key}: coverage {c:.3f}"
        assert 0.8 <= r <= 1.25, f"{key}: rms error / std = {r:.2f}"


def test_all_frames_is_more_precise():
    tr = synthetic_track(3, t0=-0.3)
    sparse, dense = state(tr), state(tr, all_frames=True)
    assert dense["sampling"] == "all_frames" and dense["n_samples"] == 300
    assert sparse["n_samples"] == 6
    for k in ("t_in_s", "vx_ms", "theta_deg", "omega_degs"):
        assert dense[f"{k}_std"] < 0.5 * sparse[f"{k}_std"]


def test_samples_after_entry_are_not_fitted():
    # after entry a tracker may report the visible end of the body at the water line;
    # those rows (head pinned 1 mm above the line) must be dropped by the t <= t_in refit
    t, frame, h, tl, ok, truth = synthetic_track(5, sigma_mm=0.0, t1=0.2)
    after = t > 0
    h[after, 1] = WL_MM + 1.0
    out = state((t, frame, h, tl, ok, truth))
    assert out["t_last_s"] <= 0.0
    assert out["t_in_s"] == pytest.approx(0.0, abs=1e-9)
    assert out["vy_ms"] == pytest.approx(VY, abs=1e-6)


def test_covariance_blocks_are_consistent():
    out = state(synthetic_track(7))
    c = np.array(out["cov"]["matrix"])
    assert out["cov"]["keys"] == list(STATE_KEYS)
    np.testing.assert_allclose(np.sqrt(np.diag(c)), [out[f"{k}_std"] for k in STATE_KEYS],
                               rtol=1e-12)
    np.testing.assert_allclose(c, c.T, rtol=0, atol=0)
    assert np.linalg.eigvalsh(c).min() > -1e-9 * np.abs(c).max()
    assert np.array(out["param_cov"]["matrix"]).shape == (7, 7)


def test_bad_inputs():
    tr = list(synthetic_track(1))
    # fewer samples than parameters
    with pytest.raises(InputError, match=r"2 usable samples .* need at least 3.*every ok frame"):
        state(synthetic_track(1, t0=-0.06))
    # all samples after the water line
    t, frame, h, tl, ok, truth = synthetic_track(1, t0=0.01, t1=0.2)
    with pytest.raises(InputError, match="at or below the water line"):
        state((t, frame, h, tl, ok, truth))
    # all before, crossing out of reach
    with pytest.raises(InputError, match="does not reach the water line .* within reach"):
        state(synthetic_track(1, t1=-0.3))
    # NaN rows marked ok
    h = tr[2].copy()
    h[100, 0] = np.nan
    with pytest.raises(InputError, match="1 ok rows hold NaN .*frame 100"):
        state((tr[0], tr[1], h, tr[3], tr[4], tr[5]))
    # the same NaN row not ok is fine
    ok = tr[4].copy()
    ok[100] = False
    assert state((tr[0], tr[1], h, tr[3], ok, tr[5]))["n_samples"] == 10


def test_fit_needs_three_samples():
    with pytest.raises(ValueError, match="need at least 3"):
        fit_ballistic([0.0, 0.1], np.zeros((2, 2)), np.ones((2, 2)), 0.5, 1, 9.81)


def _ar1_track(seed, phi, sigma_mm=2.0, t0=-0.3):
    """Noise-free truth + AR(1) tracking errors (frame-to-frame correlation phi)."""
    t, frame, h, tl, ok, truth = synthetic_track(seed, sigma_mm=0.0, t0=t0)
    rng = np.random.default_rng(seed + 1000)
    e = np.empty((t.size, 4))
    e[0] = rng.normal(0.0, sigma_mm, 4)
    w = rng.normal(0.0, sigma_mm * math.sqrt(1 - phi**2), (t.size, 4))
    for i in range(1, t.size):
        e[i] = phi * e[i - 1] + w[i]
    return t, frame, h + e[:, :2], tl + e[:, 2:], ok, truth


def test_serially_correlated_errors_inflate_the_covariance():
    # oracle: truth of 40 seeded dense tracks (200 frames) whose errors drift (AR(1), phi = 0.9 per
    # frame). Measured coverage of |error| < 2 std: 0.85-0.975 per key with the AR(1)
    # inflation, 0.275-0.40 without it.
    cover = {}
    for corr in (True, False):
        hits = []
        for seed in range(40):
            tr = _ar1_track(seed, 0.9, t0=-0.2)
            out = state(tr, all_frames=True, serial_correction=corr)
            hits.append([abs(out[k] - v) < 2 * out[f"{k}_std"]
                         for k, v in zip(STATE_KEYS, tr[-1])])
        cover[corr] = np.mean(hits, axis=0)
    assert cover[True].min() >= 0.8, cover[True]
    assert cover[False].max() <= 0.7, cover[False]


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=200, deadline=None)
@given(theta=st.floats(-179.0, 179.0), length=st.floats(0.1, 5000.0),
       f=st.floats(0.0, 1.0), x=st.floats(-1e4, 1e4), y=st.floats(-1e4, 1e4),
       travel=st.sampled_from([1, -1]))
def test_pose_round_trip(theta, length, f, x, y, travel):
    # oracle: a pose built from (tail, slope, length) is recovered exactly (Eqs. 21-22)
    tail = np.array([x, y])
    head = tail + length * np.array([travel * math.cos(math.radians(theta)),
                                     -math.sin(math.radians(theta))])
    cg, s = cg_and_slope(head, tail, f, travel)
    assert float(s) == pytest.approx(theta, abs=1e-9)
    np.testing.assert_allclose(np.hypot(*(cg - tail)), f * length, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(np.hypot(*(head - cg)), (1 - f) * length, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("name", ["paper", "steep", "shallow"])
def test_synthetic_run_truth_round_trip(name):
    # oracle: the synthetic-run generator's own truth (pipeline.synth: the on-shore rows
    # and truth/entry_state.json), independent code sharing only the conventions of
    # docs/formats.md; exact rows must give its entry state to round-off
    # ("steep" travels toward -x with a nose-up pitch rate).
    from pipeline.synth.runfolder import entry_state_json
    from pipeline.synth.scenarios import make_scenario, truth_rows

    sc = make_scenario(name, 0)
    cam = sc.camera("onshore")
    rows = truth_rows(sc, "onshore")
    col = {k: np.array([r[k] for r in rows]) for k in rows[0]}
    out = entry_state_from_track(
        col["t_s"], col["frame"], np.c_[col["head_x_mm"], col["head_y_mm"]],
        np.c_[col["tail_x_mm"], col["tail_y_mm"]], col["visible"] >= 0.999,
        water_line_y_mm=cam.water_line_y_mm, travel=cam.travel, sample_every=cam.sample_every,
        length_m=sc.length_m, cg_from_tail_m=sc.cg_from_tail_m, g_ms2=sc.g_ms2)
    truth = entry_state_json(sc)
    for k in STATE_KEYS:
        assert out[k] == pytest.approx(truth[k], abs=1e-8), k


def test_unwrap_is_not_thrown_by_one_reversed_sample():
    # oracle: a smooth slope sequence (10 deg steps through 360 deg) unwraps as
    # np.unwrap does; one sample measured the wrong way round (off by 180 deg)
    # stays off by 180 (or -180) but the samples after it are not moved by 360
    from pipeline.kinematics import _unwrap_finite

    smooth = np.radians(np.arange(0.0, 400.0, 10.0))
    wrapped = np.angle(np.exp(1j * smooth))
    assert np.allclose(_unwrap_finite(wrapped), smooth)
    bad = wrapped.copy()
    bad[7] = np.angle(np.exp(1j * (smooth[7] + np.pi)))
    out = _unwrap_finite(bad)
    assert np.allclose(np.delete(out, 7), np.delete(smooth, 7))
    assert abs(abs(out[7] - smooth[7]) - np.pi) < 1e-9
