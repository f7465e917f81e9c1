"""Immersion integrals (Eqs. 4-6, 13, 14, 17) and viscous coefficient tables (Eqs. 15-18)."""

import numpy as np
import pytest
from scipy.integrate import quad

from pipeline.model._backend import NP, PY
from pipeline.model.geometry import X_OGIVE_M, Shape, paper_radius
from pipeline.model.coefficients import (CoefficientTable, default_coefficient_table,
                                         munk_moment_coefficient)
from pipeline.model.hydro import added_masses, buoyancy, strip_viscous_loads, wetted_area
from pipeline.model.immersion import ImmersionTables

SHAPE = Shape.paper()
TABLES = ImmersionTables(SHAPE)
X_CG = 1.08
RHO = 1000.0
BREAKS = (0.225, X_OGIVE_M)


def _quad(f, a, b):
    pts = [a] + [x for x in BREAKS if a < x < b] + [b]
    return sum(quad(f, lo, hi, epsabs=0, epsrel=1e-11, limit=200)[0]
               for lo, hi in zip(pts[:-1], pts[1:]))


@pytest.mark.parametrize("xa", [0.05, 0.2, 0.37, 0.9, 1.5, 1.8, 2.0])
def test_added_masses_buoyancy_area_against_quad(xa):
    # oracle: scipy quad of the strip integrands over the wetted part [L - xa, L];
    # tolerance 1e-6 relative (issue 2)
    a, b = 2.0 - xa, 2.0
    R = paper_radius
    l22, l26, l66 = added_masses(TABLES, a, b, X_CG, RHO)
    k = RHO * np.pi
    assert l22 == pytest.approx(k * _quad(lambda x: R(x) ** 2, a, b), rel=1e-6)
    assert l26 == pytest.approx(k * _quad(lambda x: R(x) ** 2 * (x - X_CG), a, b), rel=1e-6)
    assert l66 == pytest.approx(k * _quad(lambda x: R(x) ** 2 * (x - X_CG) ** 2, a, b), rel=1e-6)
    B, xb = buoyancy(TABLES, a, b, RHO, 9.81)
    vol = np.pi * _quad(lambda x: R(x) ** 2, a, b)
    assert B == pytest.approx(RHO * 9.81 * vol, rel=1e-6)
    assert xb == pytest.approx(np.pi * _quad(lambda x: R(x) ** 2 * x, a, b) / vol, rel=1e-6)
    S = wetted_area(TABLES, a, b)
    assert S == pytest.approx(2 * np.pi * _quad(R, a, b), rel=1e-6)


@pytest.mark.parametrize("a, b", [(0.0, 2.0), (0.3, 2.0), (0.0, 0.7), (0.5, 1.25)])
def test_added_masses_of_a_cylinder_are_the_strip_theory_values(a, b):
    # oracle: Eq. 13 (erratum 7) for a cylinder of radius R wetted on [a, b], with the
    # sectional added mass of a circle rho pi R^2 (Newman, Marine Hydrodynamics, 1977,
    # ch. 4): lambda_22 = rho pi R^2 (b - a), lambda_26 = rho pi R^2 [xi^2 / 2]_a^b,
    # lambda_66 = rho pi R^2 [xi^3 / 3]_a^b with xi = x - x_cg. The tables reproduce
    # R^2 x^k (degree <= 2) exactly, so the tolerance is round-off, 1e-12 relative.
    R = 0.1
    tables = ImmersionTables(Shape.from_table([0.0, 2.0], [R, R], name="cylinder"))
    l22, l26, l66 = added_masses(tables, a, b, X_CG, RHO)
    k = RHO * np.pi * R * R
    xa, xb = a - X_CG, b - X_CG
    assert l22 == pytest.approx(k * (b - a), rel=1e-12)
    assert l26 == pytest.approx(k * (xb ** 2 - xa ** 2) / 2.0, rel=1e-12, abs=1e-12)
    assert l66 == pytest.approx(k * (xb ** 3 - xa ** 3) / 3.0, rel=1e-12)


def test_nothing_wetted_gives_zero_and_nan_centre():
    l22, l26, l66 = added_masses(TABLES, 2.0, 2.0, X_CG, RHO)
    assert (l22, l26, l66) == (0.0, 0.0, 0.0)
    B, xb = buoyancy(TABLES, 2.0, 2.0, RHO, 9.81)
    assert B == 0.0 and np.isnan(xb)


def test_scalar_rows_and_array_paths_agree():
    x = np.array([0.0, 1e-4, 0.1, 0.225, 0.3, 1.2, X_OGIVE_M, 1.7, 1.99999, 2.0])
    full = TABLES.eval(x)
    rows, r2 = TABLES.eval_rows(x, with_r2=True)
    assert np.allclose(rows.T, full, rtol=0, atol=1e-15)
    for xi, ref in zip(x, full):
        assert np.allclose(TABLES.eval_scalar(float(xi)), ref, rtol=0, atol=1e-15)
    # the interpolant's slope is the integrand: R^2 to 1e-9 m^2 away from the kinks
    xs = np.linspace(0.01, 1.99, 397)
    assert np.allclose(TABLES.section_r2(xs), paper_radius(xs) ** 2, atol=1e-9)
    assert np.allclose([TABLES.section_r2_scalar(float(v)) for v in xs], paper_radius(xs) ** 2,
                       atol=1e-9)


def test_strip_crossflow_against_quadrature():
    # oracle: quad of -rho eta Cdc R |s| s (and xi times it) with s = w - omega xi,
    # which changes sign inside the wetted part for these numbers
    a, b, u, w, om = 0.4, 2.0, 20.0, 3.0, 8.0
    eta_cdc, cd0 = 0.816, 0.15
    fx, fy, m = strip_viscous_loads(TABLES, a, b, X_CG, u, w, om, RHO, eta_cdc, cd0)
    assert a < X_CG + w / om < b            # the zero of s lies inside: both pieces used

    def dfy(x):
        s = w - om * (x - X_CG)
        return -RHO * eta_cdc * paper_radius(x) * abs(s) * s

    # pieces split at the zero of s (1.455 m) and at the ogive joint
    fy_ref = sum(
        quad(dfy, lo, hi, epsrel=1e-12, limit=200)[0]
        for lo, hi in zip([a, 1.455, X_OGIVE_M], [1.455, X_OGIVE_M, b]))
    m_ref = -sum(quad(lambda x: (x - X_CG) * dfy(x), lo, hi, epsrel=1e-12, limit=200)[0]
                 for lo, hi in zip([a, 1.455, X_OGIVE_M], [1.455, X_OGIVE_M, b]))
    assert fy == pytest.approx(fy_ref, rel=1e-6)
    assert m == pytest.approx(m_ref, rel=1e-6)
    frac = _quad(paper_radius, a, b) / _quad(paper_radius, 0, 2)
    assert fx == pytest.approx(-0.5 * RHO * cd0 * np.pi * 0.01 * u * u * frac, rel=1e-6)
    # one-case back-end gives the same numbers
    py = strip_viscous_loads(TABLES, a, b, X_CG, u, w, om, RHO, eta_cdc, cd0, PY)
    assert np.allclose(py, (fx, fy, m), rtol=1e-13)


def test_crossflow_opposes_the_normal_velocity():
    # sign oracle: a body sliding along +y (w > 0) feels a force along -y
    _, fy, _ = strip_viscous_loads(TABLES, 0.0, 2.0, X_CG, 0.0, 2.0, 0.0, RHO)
    assert fy < 0
    # pitching alone (omega > 0: the nose moves along -y) is damped: moment < 0
    _, _, m = strip_viscous_loads(TABLES, 0.0, 2.0, X_CG, 0.0, 0.0, 3.0, RHO)
    assert m < 0


def test_default_table_has_fig4_shape():
    # qualitative oracle: the paper's description of Fig. 4 -- Cd grows with the
    # angle of attack, Cl rises then falls with its peak near 50 deg
    t = default_coefficient_table(SHAPE, X_CG)
    a = t.alphas_deg
    assert list(t.speeds_ms) == [1, 5, 10, 20] and list(a) == list(range(0, 91, 10))
    assert np.all(np.diff(t.cd_m2, axis=1) > 0)
    ipk = int(np.argmax(t.cl_m2[0]))
    assert 40 <= a[ipk] <= 60
    assert t.cl_m2[0, 0] == pytest.approx(0, abs=1e-15) and t.cl_m2[0, -1] < t.cl_m2[0, ipk] / 2
    # the viscous moment alone (viscous parts only, erratum 13) grows like sin^2(alpha);
    # with the potential Munk part, as in a steady CFD moment, it peaks inside (0, 90)
    assert np.all(np.diff(np.abs(t.mz_m3[0])) > 0)
    total = t.mz_m3[0] + munk_moment_coefficient(SHAPE, a)
    assert 0 < int(np.argmax(total)) < len(a) - 1
    # Reynolds-independent model: every speed column is the same
    assert np.allclose(t.cd_m2, t.cd_m2[:1])
    assert t.viscous_only


def test_table_lookup_grid_and_extensions():
    t = default_coefficient_table(SHAPE, X_CG)
    cd, cl, mz = t.lookup(10.0, np.radians(30.0))
    assert (cd, cl, mz) == pytest.approx((t.cd_m2[2, 3], t.cl_m2[2, 3], t.mz_m3[2, 3]))
    al = np.radians(37.0)
    cdp, clp, mzp = t.lookup(7.0, al)
    cdm, clm, mzm = t.lookup(7.0, -al)
    assert (cdm, clm, mzm) == pytest.approx((cdp, -clp, -mzp))          # odd / even in alpha
    cdb, clb, mzb = t.lookup(7.0, np.pi - al)
    assert (cdb, clb, mzb) == pytest.approx((cdp, -clp, mzp))            # beyond 90 deg
    # bilinear between grid angles; speeds beyond the grid take the end column
    cd35 = t.lookup(20.0, np.radians(35.0))[0]
    assert cd35 == pytest.approx(0.5 * (t.cd_m2[3, 3] + t.cd_m2[3, 4]))
    assert t.lookup(50.0, al)[0] == pytest.approx(t.lookup(20.0, al)[0])
    # one-case path equals the vectorised one
    for v, aa in [(3.0, 0.3), (12.0, -1.2), (25.0, 2.5), (0.5, -2.9)]:
        assert t.lookup_scalar(v, aa) == pytest.approx(tuple(map(float, t.lookup(v, aa))))


def test_table_rows_roundtrip_and_validation():
    t = default_coefficient_table(SHAPE, X_CG)
    rows = t.to_rows()
    t2 = CoefficientTable.from_rows(*(rows[k] for k in ("speed_ms", "alpha_deg", "cd_m2",
                                                        "cl_m2", "mz_m3")))
    assert np.array_equal(t2.cd_m2, t.cd_m2) and np.array_equal(t2.mz_m3, t.mz_m3)
    cols = [rows[k] for k in ("speed_ms", "alpha_deg", "cd_m2", "cl_m2", "mz_m3")]
    with pytest.raises(ValueError, match="full grid"):
        CoefficientTable.from_rows(*(c[:-1] for c in cols))
    dup = [c.copy() for c in cols]
    dup[1][1] = dup[1][0]
    with pytest.raises(ValueError, match="full grid|duplicate"):
        CoefficientTable.from_rows(*dup)
    bad = [c.copy() for c in cols]
    bad[2][3] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        CoefficientTable.from_rows(*bad)
    with pytest.raises(ValueError, match="0 to 90"):
        CoefficientTable([1.0], [0.0, 45.0], [[0, 1]], [[0, 1]], [[0, 1]])


def test_backends_agree_on_integrals():
    for x in (0.0, 0.5, 1.99, 2.0):
        assert np.allclose(PY.integrals(TABLES, x), NP.integrals(TABLES, np.array([x]))[:, 0],
                           atol=1e-15)
