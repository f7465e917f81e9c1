"""Loads through full immersion (the base term) and the Wagner pile-up entry model.

Oracles: slender-body theory (the base term is the momentum flux u rho pi R_b^2 s_b
through the stern, the same flux the added-mass rate carries at the waterline
when the waterline moves at u: the paper's dx_a = u dt); Wagner's conditions
in closed form for a wedge and a cone; conservation of the total (body +
fluid) momentum of Kirchhoff's equations when no external force acts.
"""

import math

import numpy as np
import pytest

from pipeline.model import Body, EntryState, HydroModel, simulate
from pipeline.model.dynamics import added_masses_about_cg, immersion_tables
from pipeline.model.impact import (PILEUP_CONE, PILEUP_WEDGE, nose_length, pileup_wetted_length,
                                   wagner_half_width)
from pipeline.model._backend import NP
from pipeline.model.immersion import Q_R2_0, Q_R2_1, Q_R2_2

BODY = Body(2.0, 65.1, 1.08, 33.56)
SENSOR = 1.75
# the shipped run's entry state and three of the (speed, slope, alpha, omega)
STATES = [(29.16, 59.93, 18.02, 25.43), (20.0, 60.0, -10.0, 0.0), (25.0, 45.0, 5.0, 20.0),
          (20.0, 60.0, 10.0, -10.0)]
SHOULDER_M = 0.225                      # boat-tail shoulder of the paper's body [m from the tail]


def _run(state, **kw):
    return simulate(BODY, EntryState.from_degrees(*state), 0.15, 1e-4, HydroModel(**kw), SENSOR)


def _step_at(res, immersed_m):
    """Index i of the first record at or past a wetted length, and the radial-load steps."""
    i = int(np.argmax(res["immersed_m"] >= immersed_m - 1e-12))
    assert 10 < i < res["t_s"].size - 10
    return i, np.diff(res["radial_g"])


@pytest.mark.parametrize("state", STATES)
def test_base_term_makes_the_load_continuous_with_the_axial_wetted_length(state):
    # dx_a = u dt: the waterline flux and the base flux are the same expression
    # at full immersion, so the load must not step there (it does without)
    i, d = _step_at(_run(state, wetted="axial", base_term=True), BODY.length_m)
    smooth = max(abs(d[i - 3]), abs(d[i - 2]), abs(d[i]), abs(d[i + 1]))
    assert abs(d[i - 1]) <= 2.0 * smooth
    i0, d0 = _step_at(_run(state, wetted="axial"), BODY.length_m)
    assert abs(d0[i0 - 1]) > 20.0 * smooth


@pytest.mark.parametrize("state", STATES)
def test_base_term_leaves_the_geometric_residual_of_slender_body_theory(state):
    # geometric waterline: it moves along the body at u - s_b cot(theta), the base
    # sheds at u; the load steps by exactly the difference, rho pi R_b^2 s_b^2 cot(theta)
    # through the mass matrix, a fraction of the step without the base term
    res = _run(state, base_term=True)
    i, d = _step_at(res, BODY.length_m)
    th = math.radians(res["theta_deg"][i])
    om = math.radians(res["omega_degs"][i])
    s_b = res["w_ms"][i] + om * BODY.cg_from_tail_m
    tab = immersion_tables(BODY.shape)
    f = tab.total
    l22, l26, l66 = added_masses_about_cg((f[Q_R2_0], f[Q_R2_1], f[Q_R2_2]), BODY.cg_from_tail_m,
                                          math.pi * BODY.water_density_kgm3)
    dy = -BODY.water_density_kgm3 * math.pi * tab.section_r2_scalar(0.0) * s_b * s_b / math.tan(th)
    dm = BODY.cg_from_tail_m * dy
    m22, m33 = BODY.mass_kg + l22, BODY.pitch_inertia_kgm2 + l66
    det = m22 * m33 - l26 * l26
    ddw, ddom = (m33 * dy + l26 * dm) / det, (m22 * dm + l26 * dy) / det
    predicted_g = (ddw - ddom * (SENSOR - BODY.cg_from_tail_m)) / 9.80665
    smooth = max(abs(d[i - 3]), abs(d[i - 2]), abs(d[i]), abs(d[i + 1]))
    assert d[i - 1] == pytest.approx(predicted_g, abs=2.0 * smooth)
    i0, d0 = _step_at(_run(state), BODY.length_m)
    assert abs(d[i - 1]) < 0.25 * abs(d0[i0 - 1])


@pytest.mark.parametrize("state", STATES)
def test_load_has_a_kink_not_a_step_at_the_boat_tail_shoulder(state):
    # R(x) is continuous at the shoulder but its slope is not: the load is continuous
    # (no step larger than the smooth ones) and its rate changes (a second difference
    # far above the smooth ones)
    res = _run(state, base_term=True)
    i, d = _step_at(res, BODY.length_m - SHOULDER_M)
    before = np.abs(d[i - 30:i - 5])
    assert abs(d[i - 1]) < 10.0 * before.max()
    d2 = np.abs(np.diff(d))
    assert d2[i - 3:i + 1].max() > 20.0 * np.median(np.abs(np.diff(d[i - 30:i - 5])))


def test_base_term_is_the_slender_body_lift_of_a_truncated_body():
    # steady flight, omega = 0: Y = -u rho pi R_b^2 w, i.e. 2 alpha q S_b for small alpha
    from pipeline.model.impact import base_loads
    u, w, kpi, r2 = 20.0, 0.35, 1000.0 * math.pi, 0.05 ** 2
    y, m = base_loads(r2, u, w, 0.0, 1.08, kpi)
    q = 0.5 * 1000.0 * (u * u + w * w)
    assert y == pytest.approx(-2.0 * math.atan2(w, u) * q * math.pi * r2, rel=1e-3)
    assert m == pytest.approx(1.08 * y)


# ---------------------------------------------------------------------------
# Wagner pile-up

@pytest.mark.parametrize("beta_deg", [5.0, 15.0, 30.0])
def test_wagner_pileup_factor_of_a_wedge_and_a_cone(beta_deg):
    tb = math.tan(math.radians(beta_deg))
    h = 0.01
    c_geo = h / tb
    wedge = wagner_half_width(lambda r: r * tb, h, axisymmetric=False)
    cone = wagner_half_width(lambda r: r * tb, h, axisymmetric=True)
    assert wedge / c_geo == pytest.approx(PILEUP_WEDGE, rel=1e-9)      # pi / 2
    assert cone / c_geo == pytest.approx(PILEUP_CONE, rel=1e-9)        # 4 / pi


def test_wagner_half_width_of_a_paraboloid():
    # f = r^2 / (2 R): 2-D c^2 = 4 R h, axisymmetric c^2 = 3 R h (closed forms)
    rr, h = 0.3, 0.004
    f = lambda r: r * r / (2.0 * rr)
    assert wagner_half_width(f, h, False) == pytest.approx(math.sqrt(4 * rr * h), rel=1e-9)
    assert wagner_half_width(f, h, True) == pytest.approx(math.sqrt(3 * rr * h), rel=1e-9)


def test_pileup_wetted_length_is_continuous_and_k_times_faster_at_the_tip():
    ln, k = nose_length(BODY.shape), PILEUP_CONE
    assert ln == pytest.approx(2.0 - 1.6268, abs=2e-4)
    lg = np.linspace(0.0, 1.5, 30001)
    lw, rate = pileup_wetted_length(lg, np.ones_like(lg), k, ln, NP)
    assert rate[0] == pytest.approx(k)
    assert np.all(lw >= lg) and np.all(np.diff(lw) > 0)
    assert np.max(np.abs(np.diff(rate))) < 1e-3                   # continuous rate
    # central differences: O(h^2) where the rate is smooth, h (k - 1) / (4 l_nose)
    # = 9e-6 at the shoulder, where its slope changes
    np.testing.assert_allclose(np.gradient(lw, lg)[1:-1], rate[1:-1], atol=2e-5)
    assert lw[-1] - lg[-1] == pytest.approx((k - 1.0) * ln / 2.0)


def _earth_momentum(res, l_of):
    """Total (body + fluid) momentum in the earth frame [kg m/s] at every record."""
    th = np.radians(res["theta_deg"])
    om = np.radians(res["omega_degs"])
    u, w = res["u_ms"], res["w_ms"]
    l22, l26 = l_of(res)
    px = BODY.mass_kg * u
    py = BODY.mass_kg * w + l22 * w - l26 * om
    return px * np.cos(th) + py * np.sin(th), -px * np.sin(th) + py * np.cos(th)


@pytest.mark.parametrize("entry_model", ["geometric", "wagner"])
def test_impulse_is_conserved_across_the_impact(entry_model):
    # no gravity, no viscous loads: Kirchhoff's equations keep the total momentum,
    # the body's plus the fluid's l22 w - l26 omega along the normal, so whatever
    # the body loses in the impact the water carries (the added-mass rate of the
    # pile-up must be the rate of its added mass)
    body = BODY.with_(g_ms2=0.0)
    hydro = HydroModel(viscous="none", entry_model=entry_model)
    res = simulate(body, EntryState.from_degrees(29.16, 59.93, 18.02, 25.43), 0.06, 1e-5, hydro)
    tab = immersion_tables(body.shape)
    a = body.length_m - res["immersed_m"]
    f = tab.eval(np.full_like(a, body.length_m)) - tab.eval(a)
    kpi = math.pi * body.water_density_kgm3

    def l_of(_):
        l22, l26, _l66 = added_masses_about_cg((f[:, Q_R2_0], f[:, Q_R2_1], f[:, Q_R2_2]),
                                               body.cg_from_tail_m, kpi)
        return l22, l26
    px, py = _earth_momentum(res, l_of)
    p0 = math.hypot(px[0], py[0])
    drift = np.hypot(px - px[0], py - py[0]).max() / p0
    # the body itself loses momentum to the water in the impact
    body_p = BODY.mass_kg * np.hypot(res["u_ms"], res["w_ms"])
    assert (body_p[0] - body_p.min()) / p0 > 1e-2
    assert drift < 1e-6


@pytest.mark.parametrize("hydro", [HydroModel(base_term=True), HydroModel(entry_model="wagner"),
                                   HydroModel(entry_model="wagner", base_term=True)],
                         ids=["base", "wagner", "wagner+base"])
def test_sweep_results_of_the_paper_hold_with_the_new_terms(hydro):
    # Figs. 16-19: an initial angle of attack of either sign rotates the body the
    # same way (alpha0 > 0 nose down, < 0 nose up), more for a larger |alpha0|;
    # +20 deg overturns nose down within 0.2 s
    final, rate = {}, {}
    for a in (-20.0, -10.0, -5.0, 5.0, 10.0, 20.0):
        r = simulate(BODY, EntryState.from_degrees(20.0, 60.0, a, 0.0), 0.2, 2e-4, hydro)
        final[a], rate[a] = r["theta_deg"][-1], r["omega_degs"][-1]
        if a == 20.0:
            assert r.events["overturn_dir"] > 0
    assert all(final[a] > 60.0 and rate[a] > 0 for a in (5.0, 10.0, 20.0))
    assert all(final[a] < 60.0 and rate[a] < 0 for a in (-5.0, -10.0, -20.0))
    order = [final[a] for a in sorted(final)]
    assert order == sorted(order)


@pytest.mark.parametrize("state, printed_deg", [((20.0, 60.0, -10.0, 0.0), 1.8),
                                                ((25.0, 45.0, 5.0, 20.0), 2.4)])
def test_base_term_moves_the_slope_as_the_independent_implementation(state, printed_deg):
    # issue 17: an independent implementation of the same equations differs by up
    # to 1.8 deg and 2.4 deg of slope within 0.15 s when it keeps the base term
    # (printed to one decimal); measured 1.790 and 2.355 deg
    e = EntryState.from_degrees(*state)
    a = simulate(BODY, e, 0.15, 1e-4, HydroModel())
    b = simulate(BODY, e, 0.15, 1e-4, HydroModel(base_term=True))
    n = min(a["t_s"].size, b["t_s"].size)
    assert np.max(np.abs(a["theta_deg"][:n] - b["theta_deg"][:n])) == pytest.approx(
        printed_deg, abs=0.05)


def test_batch_gives_the_single_runs_bit_for_bit_with_the_new_terms():
    from pipeline.model import simulate_batch
    hydro = HydroModel(entry_model="wagner", base_term=True)
    entries = [EntryState.from_degrees(*s) for s in STATES]
    b = simulate_batch(BODY, entries, 0.12, 2e-4, hydro, SENSOR)
    for i, e in enumerate(entries):
        s = simulate(BODY, e, 0.12, 2e-4, hydro, SENSOR)
        for c in ("theta_deg", "immersed_m", "radial_g"):
            n = s[c].size
            assert np.array_equal(s[c], b[c][i][:n]), c
