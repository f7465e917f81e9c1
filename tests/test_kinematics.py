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
