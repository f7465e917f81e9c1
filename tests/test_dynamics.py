"""Right-hand side of the water-entry dynamics: analytic and symmetry oracles."""

import math

import numpy as np
import pytest

from pipeline.model import (Body, EntryState, HydroModel, Shape, aero_to_slope, simulate,
                            slope_to_aero, table2_in_slope_convention)
from pipeline.model._backend import NP, PY
from pipeline.model.dynamics import derivative, make_params

PAPER = dict(length_m=2.0, mass_kg=65.1, cg_from_tail_m=1.08, pitch_inertia_kgm2=33.56)


def _rhs(body, entry, hydro=None, state=None):
    hydro = hydro or HydroModel()
    p, st = make_params(body, entry, hydro, PY)
    if state is not None:
        st = list(state)
    return derivative(0.0, st, p, PY)[0]


def test_published_entry_state_convention():
    # model-notes, conventions: gamma = atan(19.48 / 21.7) = 41.91 deg, alpha = 18.02 deg
    e = EntryState(21.7, 19.48, math.radians(59.93), math.radians(25.43))
    assert math.degrees(e.path_angle_rad) == pytest.approx(41.91, abs=0.005)
    assert math.degrees(e.alpha_rad) == pytest.approx(18.02, abs=0.005)
    e2 = EntryState.from_degrees(e.speed_ms, 59.93, math.degrees(e.alpha_rad), 25.43)
    assert (e2.vx_ms, e2.vy_ms) == pytest.approx((21.7, 19.48), abs=1e-12)


def test_body_axis_velocity_is_speed_times_alpha():
    body = Body(**PAPER)
    e = EntryState.from_degrees(20.0, 60.0, 12.0, 0.0)
    p, st = make_params(body, e, HydroModel(), PY)
    u, w = st[3], st[4]
    assert (u, w) == pytest.approx((20 * math.cos(math.radians(12)), 20 * math.sin(math.radians(12))))


def test_munk_moment_is_destabilising():
    # Kirchhoff/Munk: a fully immersed body at alpha > 0 (nose below the velocity)
    # with gravity and viscous loads off is pitched further nose down (domega > 0)
    body = Body(**PAPER, g_ms2=0.0)
    hydro = HydroModel(viscous="none")
    for sgn in (1.0, -1.0):
        e = EntryState.from_degrees(20.0, 60.0, sgn * 5.0, 0.0, nose_height_m=-10.0)
        d = _rhs(body, e, hydro)
        assert sgn * d[5] > 0
        # magnitude: (J + l66) domega = l22 u w + l26 (...) ; check the leading term sign only
    # and it vanishes at zero angle of attack
    e = EntryState.from_degrees(20.0, 60.0, 0.0, 0.0, nose_height_m=-10.0)
    assert _rhs(body, e, hydro)[5] == pytest.approx(0.0, abs=1e-9)


def test_munk_moment_of_a_cylinder_equals_the_slender_body_value():
    # oracle: a fully immersed cylinder of radius R, length L, CG at mid-length,
    # translating at (u, w) without rotation, gravity or viscous loads, feels only
    # the Munk moment M = (lambda_22 - lambda_11) u w (Munk 1924, NACA Report 184;
    # Newman, Marine Hydrodynamics, 1977, ch. 4), with strip theory's
    # lambda_22 = rho pi R^2 L, lambda_11 = 0 and lambda_66 = rho pi R^2 L^3 / 12
    # about the centre (sectional added mass of a circle, rho pi R^2). Eq. 13 on
    # the interpolated tables is exact for a cylinder (R^2 x^k is a polynomial of
    # degree <= 2, the Hermite cubics reproduce it), so the tolerance is round-off:
    # 1e-9 relative. du/dt = 0 and dw/dt = 0 follow from Eq. 12 at omega = 0.
    L, R, rho = 2.0, 0.1, 1000.0
    cyl = Shape.from_table([0.0, L], [R, R], name="cylinder")
    body = Body(L, 50.0, L / 2, 20.0, cyl, water_density_kgm3=rho, g_ms2=0.0)
    e = EntryState.from_degrees(15.0, 60.0, 8.0, 0.0, nose_height_m=-10.0)
    d = _rhs(body, e, HydroModel(viscous="none"))
    p, st = make_params(body, e, HydroModel(viscous="none"), PY)
    u, w = st[3], st[4]
    l22 = rho * math.pi * R ** 2 * L
    l66 = rho * math.pi * R ** 2 * L ** 3 / 12.0
    assert d[5] == pytest.approx(l22 * u * w / (20.0 + l66), rel=1e-9)
    assert d[3] == pytest.approx(0.0, abs=1e-12) and d[4] == pytest.approx(0.0, abs=1e-9)


def test_buoyancy_on_the_nose_lifts_it():
    # erratum 4: a body at rest with only its nose under water pitches nose up
    body = Body(**PAPER)
    e = EntryState(0.0, 0.0, math.radians(30.0), 0.0, nose_height_m=-0.25)
    d = _rhs(body, e, HydroModel(viscous="none"))
    assert d[5] < 0                     # omega decreases: nose up
    # and the net vertical force is lift-free: weight minus a positive buoyancy
    e_dry = EntryState(0.0, 0.0, math.radians(30.0), 0.0, nose_height_m=1.0)
    d_dry = _rhs(body, e_dry, HydroModel(viscous="none"))
    assert d_dry[5] == 0.0
    assert d_dry[3] == pytest.approx(9.81 * math.sin(math.radians(30)))      # du = g sin theta


def test_neutral_body_keeps_its_velocity():
    # oracle (issue 2): fully immersed, neutrally buoyant (uniform body of the water's
    # density: B = W at the CG), alpha = 0, viscous loads off -> straight line at V
    shape = Shape.paper()
    body = Body.uniform(shape, 1000.0, water_density_kgm3=1000.0, g_ms2=9.81)
    e = EntryState.from_degrees(15.0, 35.0, 0.0, 0.0, nose_height_m=-10.0)
    r = simulate(body, e, t_end_s=0.2, dt_s=1e-3, hydro=HydroModel(viscous="none"))
    assert np.allclose(r["u_ms"], 15.0, atol=1e-9)
    assert np.allclose(r["w_ms"], 0.0, atol=1e-9)
    assert np.allclose(r["theta_deg"], 35.0, atol=1e-9)
    t = r.t_s
    assert np.allclose(r["x_m"], 15 * math.cos(math.radians(35)) * t, atol=1e-9)
    assert np.allclose(r["y_m"], -15 * math.sin(math.radians(35)) * t, atol=1e-9)


def test_ballistic_flight_is_a_parabola():
    # oracle: above the water only gravity acts; x = vx t, y = -vy t - g t^2 / 2,
    # theta = theta0 + omega t; an accelerometer in free fall reads 0 g, except the
    # centripetal term -omega^2 xi along the axis
    body = Body(**PAPER)
    e = EntryState(12.0, 3.0, math.radians(40.0), math.radians(20.0), nose_height_m=5.0)
    r = simulate(body, e, t_end_s=0.2, dt_s=1e-3, sensor_from_tail_m=1.9)
    t = r.t_s
    assert np.allclose(r["x_m"], 12.0 * t, atol=1e-9)
    assert np.allclose(r["y_m"], -3.0 * t - 0.5 * 9.81 * t ** 2, atol=1e-9)
    assert np.allclose(r["theta_deg"], 40.0 + 20.0 * t, atol=1e-9)
    assert np.allclose(r["omega_degs"], 20.0, atol=1e-9)
    assert np.allclose(r["immersed_m"], 0.0)
    om = math.radians(20.0)
    assert np.allclose(r["axial_g"], -om ** 2 * (1.9 - 1.08) / 9.80665, atol=1e-12)
    assert np.allclose(r["radial_g"], 0.0, atol=1e-12)
    assert math.isnan(r.events["t_contact_s"])


def _mirror_pair(theta_deg, alpha_deg, omega_degs, **kw):
    body = kw.pop("body")
    hydro = kw.pop("hydro", HydroModel())
    a = simulate(body, EntryState.from_degrees(18.0, theta_deg, alpha_deg, omega_degs, **kw),
                 t_end_s=0.12, dt_s=2e-4, hydro=hydro)
    b = simulate(body, EntryState.from_degrees(18.0, theta_deg, -alpha_deg, -omega_degs, **kw),
                 t_end_s=0.12, dt_s=2e-4, hydro=hydro)
    return a, b


def test_mirror_symmetry_fully_immersed_without_gravity():
    # oracle: with gravity/buoyancy off and no free surface crossing, reflecting the
    # plane about the initial body axis maps (alpha, omega) -> (-alpha, -omega)
    body = Body(**PAPER, g_ms2=0.0)
    th0 = 50.0
    a, b = _mirror_pair(th0, 8.0, 30.0, body=body, nose_height_m=-20.0)
    assert np.allclose(b["theta_deg"] - th0, -(a["theta_deg"] - th0), atol=1e-9)
    assert np.allclose(b["alpha_deg"], -a["alpha_deg"], atol=1e-9)
    assert np.allclose(b["w_ms"], -a["w_ms"], atol=1e-9)
    assert np.allclose(b["u_ms"], a["u_ms"], atol=1e-9)
    e = np.array([math.cos(math.radians(th0)), -math.sin(math.radians(th0))])   # axis direction
    pa = np.stack([a["x_m"], a["y_m"]], axis=1)
    refl = 2 * (pa @ e)[:, None] * e[None, :] - pa
    assert np.allclose(np.stack([b["x_m"], b["y_m"]], axis=1), refl, atol=1e-9)
    assert np.ptp(a["theta_deg"]) > 1.0        # the case is not trivial


@pytest.mark.parametrize("wetted", ["geometric", "axial"])
def test_vertical_entry_mirror_with_gravity_and_surface(wetted):
    # model-notes: a vertical entry with alpha and omega negated gives the path
    # mirrored about the vertical line, with gravity and the free surface
    body = Body(**PAPER)
    a, b = _mirror_pair(90.0, 10.0, 20.0, body=body, hydro=HydroModel(wetted=wetted))
    assert np.allclose(b["x_m"], -a["x_m"], atol=1e-9)
    assert np.allclose(b["y_m"], a["y_m"], atol=1e-9)
    assert np.allclose(b["theta_deg"], 180.0 - a["theta_deg"], atol=1e-9)
    assert np.allclose(b["radial_g"], -a["radial_g"], atol=1e-7)
    assert np.allclose(b["immersed_m"], a["immersed_m"], atol=1e-9)
    assert a["immersed_m"][-1] > 1.0 and np.ptp(a["theta_deg"]) > 1.0


@pytest.mark.parametrize("hydro", [HydroModel(), HydroModel(wetted="axial"),
                                   HydroModel(viscous="table"), HydroModel(viscous="none")])
def test_scalar_and_batch_right_hand_sides_agree(hydro):
    rng = np.random.default_rng(7)
    body = Body(**PAPER)
    entries = [EntryState.from_degrees(rng.uniform(5, 30), rng.uniform(20, 100),
                                       rng.uniform(-30, 30), rng.uniform(-60, 60),
                                       nose_height_m=rng.uniform(-2.5, 0.5)) for _ in range(12)]
    pn, stn = make_params(body, entries, hydro, NP)
    stn = np.array(stn)
    stn[5] += rng.normal(0, 2, stn.shape[1])              # sizeable pitch rates
    stn[6] = rng.uniform(0, 2.2, stn.shape[1])            # axial wetted lengths
    dn, _ = derivative(0.0, stn, pn, NP)
    for i, e in enumerate(entries):
        p1, _ = make_params(body, e, hydro, PY)
        d1, _ = derivative(0.0, list(map(float, stn[:, i])), p1, PY)
        # one code on two back-ends: the same numbers exactly
        assert [float(np.asarray(v)[i]) if np.ndim(v) else float(v) for v in dn] == \
            list(map(float, d1))


def test_table2_convention_mapping():
    # model-notes: Table 2 reproduces in the aerodynamic convention (both signs flipped)
    a, w = table2_in_slope_convention()
    assert list(a) == [10.0, 5.0, -0.0, -5.0, -10.0]
    assert w[0] == pytest.approx(-2.3144) and w[-1] == pytest.approx(3.1377)
    back = slope_to_aero(*aero_to_slope(3.0, -1.5))
    assert (float(back[0]), float(back[1])) == (3.0, -1.5)


@pytest.mark.parametrize("kw, msg", [
    (dict(mass_kg=-1.0), "mass_kg"),
    (dict(pitch_inertia_kgm2=0.0), "pitch_inertia"),
    (dict(cg_from_tail_m=2.5), "cg_from_tail_m"),
    (dict(mass_kg=float("nan")), "mass_kg"),
])
def test_body_rejects_bad_values(kw, msg):
    with pytest.raises(ValueError, match=msg):
        Body(**{**PAPER, **kw})


def test_entry_state_and_hydro_reject_bad_values():
    with pytest.raises(ValueError, match="vx_ms"):
        EntryState(float("nan"), 1.0, 0.5, 0.0)
    with pytest.raises(ValueError, match="wetted"):
        HydroModel(wetted="paper")
    with pytest.raises(ValueError, match="viscous"):
        HydroModel(viscous="cfd")


def test_table_mode_equals_strip_mode_at_full_immersion_without_rotation():
    # consistency oracle: the default table IS the strip model at full immersion and
    # zero pitch rate, so the two viscous options must give the same loads there
    # (between grid angles the table interpolates: compare on a grid angle)
    from pipeline.model.coefficients import table_viscous_loads
    from pipeline.model.hydro import strip_viscous_loads
    body = Body(**PAPER)
    for alpha in (10.0, 30.0, -50.0):
        e = EntryState.from_degrees(10.0, 60.0, alpha, 0.0, nose_height_m=-10.0)
        p, st = make_params(body, e, HydroModel(viscous="table"), PY)
        fa, fb = p.tables.eval_scalar(0.0), p.tables.eval_scalar(2.0)
        tab = table_viscous_loads(p, fa, fb, st[3], st[4], PY)
        strip = strip_viscous_loads(p.tables, 0.0, 2.0, 1.08, st[3], st[4], 0.0, 1000.0, xp=PY)
        assert tab == pytest.approx(strip, rel=1e-9, abs=1e-9)


def test_table_loads_continuous_at_full_immersion():
    # erratum 11: Eqs. 17-18 jump when the tail goes under; the centroid-shift form
    # reaches the full-immersion moment continuously
    from pipeline.model.coefficients import table_viscous_loads
    body = Body(**PAPER)
    e = EntryState.from_degrees(10.0, 60.0, 20.0, 0.0, nose_height_m=-10.0)
    p, st = make_params(body, e, HydroModel(viscous="table"), PY)
    fb = p.tables.eval_scalar(2.0)
    full = table_viscous_loads(p, p.tables.eval_scalar(0.0), fb, st[3], st[4], PY)
    near = table_viscous_loads(p, p.tables.eval_scalar(1e-6), fb, st[3], st[4], PY)
    assert near == pytest.approx(full, rel=1e-5)
    # and half immersed the moment is not the full one scaled (the lever moves)
    half = table_viscous_loads(p, p.tables.eval_scalar(1.0), fb, st[3], st[4], PY)
    frac = (fb[3] - p.tables.eval_scalar(1.0)[3]) / fb[3]
    assert half[1] == pytest.approx(frac * full[1], rel=1e-9)
    assert abs(half[2] - frac * full[2]) > 0.05 * abs(full[2])


def test_backends_agree_bit_for_bit_on_every_branch():
    # the right-hand side is written once; on numpy arrays (N cases) and on floats
    # (one case) it must evaluate the same expressions in the same order, hence the
    # same numbers exactly. The cases take every branch: nose down and nose up, a
    # horizontal axis, zero pitch rates, a strip normal velocity changing sign.
    body = Body(**PAPER)
    rng = np.random.default_rng(11)
    entries = [EntryState.from_degrees(rng.uniform(5, 30), th, rng.uniform(-30, 30), om,
                                       nose_height_m=rng.uniform(-2.5, 0.2))
               for th, om in ((60.0, 20.0), (-30.0, 0.0), (0.0, 10.0), (120.0, -40.0),
                              (200.0, 0.0), (45.0, 0.0))]
    for hydro in (HydroModel(), HydroModel(wetted="axial"), HydroModel(viscous="none")):
        pn, stn = make_params(body, entries, hydro, NP)
        stn = np.array(stn)
        for sub in (slice(None), slice(0, 1), slice(3, 4)):
            st = np.ascontiguousarray(stn[:, sub])
            p_sub, _ = make_params(body, entries[sub], hydro, NP)
            dn, _ = derivative(0.0, st, p_sub, NP)
            for i, e in enumerate(entries[sub]):
                p1, _ = make_params(body, e, hydro, PY)
                d1, _ = derivative(0.0, list(map(float, st[:, i])), p1, PY)
                assert [float(np.asarray(v)[i]) if np.ndim(v) else float(v) for v in dn] == \
                    list(map(float, d1)), (hydro, sub, i)
