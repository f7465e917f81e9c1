"""RK4 integration, batch runs and events."""

import math

import numpy as np
import pytest

import pipeline.model.integrate as integ
from pipeline.errors import ModelError
from pipeline.model import (COLUMNS, Body, CoefficientTable, EntryState, HydroModel, simulate,
                            simulate_batch)

PAPER = dict(length_m=2.0, mass_kg=65.1, cg_from_tail_m=1.08, pitch_inertia_kgm2=33.56)
BODY = Body(**PAPER)
ENTRY = EntryState(21.7, 19.48, math.radians(59.93), math.radians(25.43))


def test_rk4_error_falls_sixteenfold_when_dt_halves():
    # oracle: classic RK4 is 4th order; on a smooth problem (fully immersed, all
    # loads on) successive differences fall by 2^4 = 16 when dt halves
    e = EntryState.from_degrees(20.0, 60.0, 10.0, 30.0, nose_height_m=-3.0)
    finals = []
    for dt in (8e-3, 4e-3, 2e-3):
        r = simulate(BODY, e, t_end_s=0.4, dt_s=dt)
        finals.append(np.array([r["theta_deg"][-1], r["x_m"][-1], r["y_m"][-1]]))
    e1 = np.abs(finals[0] - finals[1])
    e2 = np.abs(finals[1] - finals[2])
    ratio = e1 / e2
    assert np.all((ratio > 13) & (ratio < 19)), ratio


def test_step_size_convergence_on_the_entry():
    # measured (docs/model.md): against dt = 1e-5 s the default dt = 1e-4 s is within
    # 2.4e-4 deg in slope and 1.0e-3 g in radial load over the published entry; the
    # bound is the next decade. (The blunt stern face makes d lambda/dt jump at full
    # immersion, which caps RK4's order there; model-notes' 1e-4 deg at dt = 1e-3 s
    # is not reached: 6.7e-3 deg is measured.)
    ref = simulate(BODY, ENTRY, t_end_s=0.1, dt_s=1e-5, record_every=10)
    a = simulate(BODY, ENTRY, t_end_s=0.1, dt_s=1e-4)
    assert np.max(np.abs(a["theta_deg"] - ref["theta_deg"])) < 1e-3
    assert np.max(np.abs(a["radial_g"] - ref["radial_g"])) < 1e-2


def test_batch_equals_single_runs():
    rng = np.random.default_rng(3)
    entries = [EntryState.from_degrees(rng.uniform(15, 25), rng.uniform(45, 75),
                                       rng.uniform(-15, 15), rng.uniform(-45, 45))
               for _ in range(6)] + [ENTRY]
    bodies = [BODY.with_(mass_kg=60.0 + i, pitch_inertia_kgm2=30.0 + i) for i in range(7)]
    for hydro in (HydroModel(), HydroModel(wetted="axial")):
        b = simulate_batch(bodies, entries, t_end_s=0.08, dt_s=2e-4, hydro=hydro,
                           sensor_from_tail_m=1.9, record_every=5)
        assert b["x_m"].shape == (7, len(b.t_s))
        for i in (0, 3, 6):
            s = simulate(bodies[i], entries[i], t_end_s=0.08, dt_s=2e-4, hydro=hydro,
                         sensor_from_tail_m=1.9, record_every=5)
            assert np.array_equal(s.t_s, b.t_s)
            for c in COLUMNS[1:]:                     # one code: identical numbers
                assert np.array_equal(s[c], b[c][i]), c
            for k, v in s.events.items():
                assert np.array_equal(v, b.events[k][i], equal_nan=True), k
            c = b.case(i)
            assert np.array_equal(c["theta_deg"], s["theta_deg"])


@pytest.mark.parametrize("hydro", [HydroModel(), HydroModel(wetted="axial"),
                                   HydroModel(viscous="table"), HydroModel(viscous="none")])
def test_batch_of_one_is_the_single_run(hydro):
    # one RK4 loop, one right-hand side: a batch of one case and the single run are
    # the same arithmetic on numpy arrays and on floats, so every column and every
    # event time is identical, bit for bit
    e = EntryState.from_degrees(20.0, 60.0, 12.0, -30.0, nose_height_m=0.3)
    s = simulate(BODY, e, t_end_s=0.12, dt_s=1e-4, hydro=hydro, sensor_from_tail_m=1.63)
    b = simulate_batch(BODY, [e], t_end_s=0.12, dt_s=1e-4, hydro=hydro,
                       sensor_from_tail_m=1.63)
    assert np.array_equal(s.t_s, b.t_s)
    for c in s.columns:
        assert np.array_equal(s[c], b[c][0]), c
    for k, v in s.events.items():
        assert np.array_equal(v, b.events[k][0], equal_nan=True), k
    assert 0.0 < s.events["t_contact_s"] < 0.12                # the contact did happen


def test_contact_time_of_a_drop():
    # oracle: a non-rotating body falling from height h touches at the root of
    # h = vy t + g t^2 / 2 (the event is interpolated inside the step)
    h, vy, g = 0.8, 2.0, 9.81
    e = EntryState(5.0, vy, math.radians(45.0), 0.0, nose_height_m=h)
    r = simulate(BODY, e, t_end_s=0.4, dt_s=1e-3)
    t_exact = (-vy + math.sqrt(vy * vy + 2 * g * h)) / g
    assert r.events["t_contact_s"] == pytest.approx(t_exact, abs=1e-6)
    i = np.searchsorted(r.t_s, t_exact)
    assert r["immersed_m"][i - 1] == 0.0 and r["immersed_m"][i + 1] > 0.0


def test_full_immersion_and_overturn_events_follow_the_columns():
    r = simulate(BODY, ENTRY, t_end_s=0.15)
    tf = r.events["t_full_s"]
    assert 0.08 < tf < 0.1
    im = r["immersed_m"]
    assert np.all(im[r.t_s < tf - 1e-4] < 2.0) and np.all(im[r.t_s > tf + 1e-4] == 2.0)
    # default overturn: slope leaves (0, 90) deg; here it passes the vertical
    to = r.events["t_overturn_s"]
    th = r["theta_deg"]
    k = int(np.argmax(th >= 90.0))
    assert r.t_s[k - 1] <= to <= r.t_s[k]
    assert r.events["overturn_dir"] == 1.0 and r.overturned
    # the |alpha| criterion: alpha stays far below 90 deg for this entry
    r2 = simulate(BODY, ENTRY, t_end_s=0.15, hydro=HydroModel(overturn="alpha"))
    assert math.isnan(r2.events["t_overturn_s"]) and not r2.overturned


def test_upward_overturn_is_flagged_per_case():
    # a strongly nose-up entry pitches up through the horizontal; a neutral one does not
    entries = [EntryState.from_degrees(20.0, 20.0, -20.0, -120.0),
               EntryState.from_degrees(20.0, 60.0, 0.0, 0.0)]
    b = simulate_batch(BODY, entries, t_end_s=0.3, dt_s=5e-4)
    assert b.overturned.tolist() == [True, False]
    assert b.events["overturn_dir"][0] == -1.0
    k = int(np.argmax(b["theta_deg"][0] <= 0.0))
    assert b.t_s[k - 1] <= b.events["t_overturn_s"][0] <= b.t_s[k]


def test_to_frame_columns_in_order():
    r = simulate(BODY, ENTRY, t_end_s=0.01, dt_s=1e-3)
    df = r.to_frame()
    assert list(df.columns[:len(COLUMNS)]) == list(COLUMNS)
    assert len(df) == 11 and df["t_s"].iloc[-1] == pytest.approx(0.01)
    assert df["x_m"].iloc[0] == 0.0 and df["y_m"].iloc[0] == 0.0        # origin at the entry CG


def test_record_every_keeps_the_last_step():
    r = simulate(BODY, ENTRY, t_end_s=0.01, dt_s=1e-3, record_every=3)
    assert r.t_s.tolist() == pytest.approx([0, 0.003, 0.006, 0.009, 0.01])
    b = simulate_batch(BODY, [ENTRY], t_end_s=0.01, dt_s=1e-3, record_every=3)
    assert b.t_s.tolist() == pytest.approx(r.t_s.tolist())


@pytest.mark.parametrize("kw, msg", [(dict(dt_s=0.0), "dt"), (dict(dt_s=-1e-4), "dt"),
                                     (dict(t_end_s=float("nan")), "t_end"),
                                     (dict(record_every=0), "record_every")])
def test_bad_integration_parameters(kw, msg):
    with pytest.raises(ValueError, match=msg):
        simulate(BODY, ENTRY, **kw)


def test_non_finite_state_fails_loudly():
    # a table with absurd coefficients overflows the state: ModelError names time and state
    huge = CoefficientTable([1.0], [0.0, 90.0], [[1e305, 1e305]], [[0.0, 0.0]], [[0.0, 0.0]])
    e = EntryState.from_degrees(20.0, 60.0, 5.0, 0.0, nose_height_m=-3.0)
    with pytest.raises(ModelError, match=r"t = [0-9.e-]+ s.*(non-finite|overflow).*theta_rad="):
        simulate(BODY, e, t_end_s=0.01, dt_s=1e-3, hydro=HydroModel(viscous="table", table=huge))
    with pytest.raises(ModelError, match="case 0"):
        simulate_batch(BODY, [e], t_end_s=0.01, dt_s=1e-3,
                       hydro=HydroModel(viscous="table", table=huge))


def test_singular_mass_matrix_fails_loudly(monkeypatch):
    real = integ.make_params

    def broken(*a, **k):
        p, st = real(*a, **k)
        p.j = -1e3 if np.ndim(p.j) == 0 else np.full_like(p.j, -1e3)   # J + l66 < 0
        return p, st

    monkeypatch.setattr(integ, "make_params", broken)
    e = EntryState.from_degrees(20.0, 60.0, 5.0, 0.0, nose_height_m=-3.0)
    with pytest.raises(ModelError, match="singular mass matrix"):
        simulate(BODY, e, t_end_s=0.01, dt_s=1e-3)
    with pytest.raises(ModelError, match="singular mass matrix"):
        simulate_batch(BODY, [e, e], t_end_s=0.01, dt_s=1e-3)


def test_full_immersion_time_of_a_ballistic_entry_is_exact_inside_the_step():
    # oracle: with a vanishing water density the body flies a parabola at constant
    # slope; the tail (2 sin 60 deg above the surface at first contact) goes under at
    # the root of L sin(theta) = vy t + g t^2 / 2. The event function is quadratic in
    # t, which the cubic Hermite crossing reproduces to round-off (tolerance 1e-11 s;
    # a linear interpolation is off by ~1e-5 s at this step, the end of the step by
    # up to 1e-2 s).
    body = Body(**PAPER, water_density_kgm3=1e-9)
    e = EntryState.from_degrees(20.0, 60.0, 0.0, 0.0)
    g = body.g_ms2
    t_exact = (-e.vy_ms + math.sqrt(e.vy_ms ** 2 + 2 * g * 2.0 * math.sin(e.theta_rad))) / g
    r = simulate(body, e, t_end_s=0.2, dt_s=1e-2)
    b = simulate_batch(body, [e, e], t_end_s=0.2, dt_s=1e-2)
    assert r.events["t_full_s"] == pytest.approx(t_exact, abs=1e-11)
    assert b.events["t_full_s"] == pytest.approx([t_exact, t_exact], abs=1e-11)


def test_full_immersion_time_converges_with_the_step():
    # oracle: the same event at dt = 1e-5 s. Measured errors: 4.0e-8 s at dt = 2e-3 s,
    # 6.3e-9 s at 1e-3 s, 1.5e-10 s at 1e-4 s; bound 1e-7 s, 1e-8 s and 1e-9 s. An
    # event snapped to the end of its step would be off by up to dt.
    ref = simulate(BODY, ENTRY, t_end_s=0.1, dt_s=1e-5, record_every=100).events["t_full_s"]
    assert 0.08 < ref < 0.1
    for dt, tol in ((2e-3, 1e-7), (1e-3, 1e-8), (1e-4, 1e-9)):
        assert simulate(BODY, ENTRY, t_end_s=0.1, dt_s=dt).events["t_full_s"] == \
            pytest.approx(ref, abs=tol), dt


@pytest.mark.parametrize("wetted", ["geometric", "axial"])
def test_events_do_not_depend_on_the_recording_interval(wetted):
    # events are tracked at every step: keeping every 7th step changes no event time
    hydro = HydroModel(wetted=wetted)
    entries = [ENTRY, EntryState.from_degrees(20.0, 60.0, 20.0, 0.0)]
    a = simulate_batch(BODY, entries, t_end_s=0.2, dt_s=1e-3, hydro=hydro)
    b = simulate_batch(BODY, entries, t_end_s=0.2, dt_s=1e-3, hydro=hydro, record_every=7)
    s = simulate(BODY, entries[1], t_end_s=0.2, dt_s=1e-3, hydro=hydro, record_every=7)
    assert np.isfinite(a.events["t_full_s"]).all() and a.overturned[1]
    for k in ("t_contact_s", "t_full_s", "t_overturn_s"):
        np.testing.assert_array_equal(a.events[k], b.events[k])
        assert s.events[k] == pytest.approx(a.events[k][1], abs=1e-12), k
    # and the full-immersion event lies strictly inside a step, not on a record
    t_full = a.events["t_full_s"]
    assert np.all(np.abs(t_full / 1e-3 - np.round(t_full / 1e-3)) > 1e-6)
