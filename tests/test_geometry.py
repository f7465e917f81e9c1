"""Body contour (Eq. 1, corrected) and the uniform-body mass properties (Eqs. 2, 3, 20)."""

import numpy as np
import pytest
from scipy.integrate import quad

from pipeline.model.geometry import (R_OGIVE_M, X_OGIVE_M, Shape, paper_radius,
                                     uniform_mass_properties)


def test_paper_radius_continuous_and_closed():
    # erratum 1 (docs/model.md): with r = r_t and the exact cone slope, R is
    # continuous at both joints and 0 at the nose tip
    eps = 1e-9
    for xj in (0.225, X_OGIVE_M):
        assert paper_radius(xj - eps) == pytest.approx(paper_radius(xj + eps), abs=1e-8)
    assert paper_radius(0.0) == pytest.approx(0.05)
    assert paper_radius(2.0) == pytest.approx(0.0, abs=1e-12)
    assert R_OGIVE_M == pytest.approx(0.05 / np.sin(np.radians(15)) ** 2)
    assert X_OGIVE_M == pytest.approx(2 - 0.1 / np.tan(np.radians(15)))
    # the ogive is tangent to the cylinder; the chord from its shoulder to the tip
    # makes 15 deg with the axis (the paper's 30 deg vertex angle), and the
    # tangent ogive's own tip half-angle is asin(L_n / r_t) = 30 deg
    h = 1e-6
    assert (paper_radius(X_OGIVE_M + h) - 0.1) / h == pytest.approx(0.0, abs=1e-4)
    assert 0.1 / (2.0 - X_OGIVE_M) == pytest.approx(np.tan(np.radians(15)), rel=1e-12)
    assert (paper_radius(2.0 - h) - 0.0) / h == pytest.approx(np.tan(np.radians(30)), rel=1e-3)


def test_paper_volume_against_quad():
    # oracle: scipy quad of pi R^2 on each smooth piece; the paper's "0.052"
    # rounds the 0.0545 m^3 of Eq. 1 (erratum 2)
    pieces = [(0, 0.225), (0.225, X_OGIVE_M), (X_OGIVE_M, 2.0)]
    v = sum(quad(lambda x: np.pi * paper_radius(x) ** 2, a, b, epsabs=1e-14, epsrel=1e-13)[0]
            for a, b in pieces)
    shape = Shape.paper()
    assert shape.volume_m3 == pytest.approx(v, rel=1e-10)
    assert shape.volume_m3 == pytest.approx(0.0545, abs=5e-5)
    s0 = sum(quad(lambda x: 2 * np.pi * paper_radius(x), a, b, epsabs=1e-14)[0] for a, b in pieces)
    assert shape.lateral_area_m2 == pytest.approx(s0, rel=1e-10)


def test_uniform_cylinder_closed_form():
    # oracle: solid cylinder, V = pi R^2 L, x_cg = L/2, J = m (R^2/4 + L^2/12)
    L, R, rho = 1.5, 0.08, 2700.0
    cyl = Shape.from_table([0.0, L], [R, R])
    m, xcg, j = uniform_mass_properties(cyl, rho)
    m_exact = rho * np.pi * R ** 2 * L
    assert m == pytest.approx(m_exact, rel=1e-12)
    assert xcg == pytest.approx(L / 2, rel=1e-12)
    assert j == pytest.approx(m_exact * (R ** 2 / 4 + L ** 2 / 12), rel=1e-12)


def test_uniform_cone_closed_form():
    # oracle: solid cone with its apex at x = L, base radius R at x = 0:
    # V = pi R^2 L / 3, centroid L/4 from the base
    L, R = 1.0, 0.2
    cone = Shape.from_table([0.0, L], [R, 0.0])
    m, xcg, _ = uniform_mass_properties(cone, 1.0)
    assert m == pytest.approx(np.pi * R ** 2 * L / 3, rel=1e-12)
    assert xcg == pytest.approx(L / 4, rel=1e-12)


def test_uniform_paper_body_matches_notes():
    # model-notes erratum 2: a uniform body of the mean density 1252 kg/m^3 has its
    # CG 0.962 m from the stern and J 17.7 kg m^2 (the measured body: 1.08 m, 33.56)
    m, xcg, j = uniform_mass_properties(Shape.paper(), 1252.0)
    assert xcg == pytest.approx(0.962, abs=5e-4)
    assert j == pytest.approx(17.7, abs=0.05)
    assert m == pytest.approx(1252.0 * 0.05454, rel=1e-3)


def test_scaled_paper_shape():
    s = Shape.paper(4.0)
    assert s.radius(2.0) == pytest.approx(2 * paper_radius(1.0))
    assert s.max_radius_m == pytest.approx(0.2)
    assert s.volume_m3 == pytest.approx(8 * Shape.paper().volume_m3, rel=1e-10)
    assert list(s.breakpoints_m) == pytest.approx([0, 0.45, 2 * X_OGIVE_M, 4.0])


@pytest.mark.parametrize("x, r, msg", [
    ([0, 1], [0.1], "equal-length"),
    ([0, 1, 1], [0.1, 0.1, 0.0], "increase"),
    ([0.1, 1], [0.1, 0.0], "tail"),
    ([0, 1], [-0.1, 0.0], ">= 0"),
    ([0, np.nan], [0.1, 0.0], "NaN"),
])
def test_shape_table_rejects_bad_input(x, r, msg):
    with pytest.raises(ValueError, match=msg):
        Shape.from_table(x, r)


def test_uniform_mass_properties_rejects_bad_density():
    with pytest.raises(ValueError, match="density"):
        uniform_mass_properties(Shape.paper(), -1.0)
