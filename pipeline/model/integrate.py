"""Classic fourth-order Runge-Kutta with a fixed step, for one case or N at once.

:func:`simulate` runs one case on Python floats; :func:`simulate_batch` runs N
cases as numpy arrays. Both are the same loop (``_run``: RK4, the event
search, the records) over the same right-hand side
(:func:`pipeline.model.dynamics.derivative`), on the two back-ends of
:mod:`pipeline.model._backend`. The events, tracked per case:

- ``t_contact_s``: first contact, the nose tip reaches the free surface;
- ``t_full_s``: full immersion, the wetted length reaches the body length;
- ``t_overturn_s``: overturn, by default the slope first leaves (0, 90) deg
  (nose above the horizontal, or pitched past the vertical); optionally
  |alpha| reaching a limit (``HydroModel.overturn``; docs/model.md justifies
  the choice); ``overturn_dir`` is +1 for a nose-down overturn, -1 nose-up,
  NaN without overturn;
- ``t_end_s``: the end time actually reached.

Event times are located inside the step: each event function is continuous
in the state (``_event_values``), and its crossing is the root of the cubic
Hermite interpolant of its values and rates at the two ends of the step
(``_crossing_in_step``); NaN when the event does not happen. ``meta
["events_in_step"]`` says so. Events are tracked at every step, whatever
``record_every``. Integration fails loudly (:class:`pipeline.errors.ModelError`)
on a non-finite state or a singular mass matrix, naming the time, the case
and the state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pipeline.errors import ModelError
from pipeline.model._backend import NP, PY
from pipeline.model.dynamics import (Body, EntryState, HydroModel, derivative, make_params,
                                     specific_force_g)

COLUMNS = ("t_s", "x_m", "y_m", "theta_deg", "alpha_deg", "omega_degs", "u_ms", "w_ms",
           "immersed_m", "axial_g", "radial_g")
EXTRA_COLUMNS = ("vx_ms", "vy_ms", "wetted_from_m")
EVENTS = ("t_contact_s", "t_full_s", "t_overturn_s", "t_end_s")
_STATE_NAMES = ("x_m", "y_m", "theta_rad", "u_ms", "w_ms", "omega_rads", "xa_m")


def _check_dt(t_end_s: float, dt_s: float, record_every: int) -> int:
    if not (isinstance(dt_s, (int, float)) and math.isfinite(dt_s) and dt_s > 0):
        raise ValueError(f"dt must be a finite number > 0, got {dt_s!r}")
    if not (isinstance(t_end_s, (int, float)) and math.isfinite(t_end_s) and t_end_s > 0):
        raise ValueError(f"t_end must be a finite number > 0, got {t_end_s!r}")
    if not (isinstance(record_every, int) and record_every >= 1):
        raise ValueError(f"record_every must be an integer >= 1, got {record_every!r}")
    n = int(round(t_end_s / dt_s))
    if abs(n * dt_s - t_end_s) > 1e-9 * max(1.0, t_end_s):
        n = int(math.ceil(t_end_s / dt_s - 1e-9))
    return max(n, 1)


@dataclass
class SimResult:
    """One simulated case: the sim.csv columns plus the event times."""

    columns: dict[str, np.ndarray]
    events: dict[str, float]
    meta: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    @property
    def t_s(self) -> np.ndarray:
        return self.columns["t_s"]

    def to_frame(self):
        """pandas DataFrame, the sim.csv columns first in their fixed order."""
        import pandas as pd
        order = list(COLUMNS) + [c for c in self.columns if c not in COLUMNS]
        return pd.DataFrame({c: self.columns[c] for c in order})

    def at(self, name: str, t_s) -> np.ndarray:
        """Linear interpolation of a column at times t_s."""
        return np.interp(t_s, self.columns["t_s"], self.columns[name])

    @property
    def overturned(self) -> bool:
        return not math.isnan(self.events["t_overturn_s"])


@dataclass
class BatchResult:
    """N simulated cases: every column an (N, n_records) array, events (N,) arrays."""

    t_s: np.ndarray
    columns: dict[str, np.ndarray]
    events: dict[str, np.ndarray]
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return self.columns["x_m"].shape[0]

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "t_s":
            return np.broadcast_to(self.t_s, self.columns["x_m"].shape)
        return self.columns[name]

    @property
    def overturned(self) -> np.ndarray:
        return ~np.isnan(self.events["t_overturn_s"])

    def case(self, i: int) -> SimResult:
        cols = {"t_s": self.t_s.copy()}
        for k, v in self.columns.items():
            cols[k] = v[i].copy()
        return SimResult(cols, {k: float(v[i]) for k, v in self.events.items()}, dict(self.meta))


def _overturn_limits(hydro):
    if hydro.overturn == "alpha":
        return ("alpha", math.radians(hydro.overturn_alpha_deg))
    lo, hi = hydro.overturn_slope_deg
    return ("slope", math.radians(lo), math.radians(hi))


def _event_values(state, aux, p, xp, lim):
    """Functions whose sign change marks an event (crossing upwards through 0),
    and the overturn direction (+1 nose down / past the limit, -1 nose up).

    All three are continuous functions of the state, so that the crossing can
    be located inside a step: contact is the depth of the nose tip below the
    surface; full immersion the depth of the higher end of the axis (tail or
    nose tip; with ``wetted="axial"``, x_a - L), which reaches 0 exactly when
    the wetted length reaches L (the wetted length itself is clipped at L and
    would put the event on the end of the step).
    """
    x, y, th, u, w, om, xa = state
    s = xp.sin(th)
    y_nose = y - (p.length_m - p.x_cg) * s
    contact = p.y_surface - y_nose                          # >= 0: nose at/below surface
    if p.hydro.wetted == "axial":
        full = xa - p.length_m                              # >= 0: x_a reached L
    else:
        full = p.y_surface - xp.maximum(y + p.x_cg * s, y_nose)   # >= 0: both ends wet
    if lim[0] == "alpha":
        al = xp.atan2(w, u)
        over = xp.abs(al) - lim[1]                          # >= 0: overturned
        way = xp.where(al > 0, 1.0, -1.0)                   # alpha > 0: nose below V
    else:
        down = th - lim[2]
        up = lim[1] - th
        over = xp.maximum(down, up)
        way = xp.where(down >= up, 1.0, -1.0)
    return (contact, full, over), way


def _event_rates(state, deriv, length_m, x_cg, lim, wetted):
    """Time derivatives of the three event functions of :func:`_event_values`
    (numpy, any shape; x_cg broadcast against the state rows)."""
    x, y, th, u, w, om, xa = (np.asarray(v, float) for v in state)
    dy, dxa = np.asarray(deriv[1], float), np.asarray(deriv[6], float)
    du, dw = np.asarray(deriv[3], float), np.asarray(deriv[4], float)
    s, c = np.sin(th), np.cos(th)
    lever = length_m - x_cg
    d_nose = dy - lever * c * om                            # d y_nose / dt
    d_contact = -d_nose
    if wetted == "axial":
        d_full = dxa
    else:
        tail_higher = y + x_cg * s >= y - lever * s
        d_full = -np.where(tail_higher, dy + x_cg * c * om, d_nose)
    if lim[0] == "alpha":
        al = np.arctan2(w, u)
        d_over = np.sign(al) * (u * dw - w * du) / (u * u + w * w)
    else:
        d_over = np.where(th - lim[2] >= lim[1] - th, om, -om)
    return d_contact, d_full, d_over


def _crossing_in_step(f0, f1, d0, d1, h):
    """Offset [s] from the start of a step of length h at which an event
    function crosses 0 upwards, given its values f0 < 0 <= f1 and its time
    derivatives d0, d1 at the two ends (numpy arrays).

    The root of the cubic Hermite interpolant (4th-order accurate in h, as
    RK4), found by safeguarded Newton inside the bracket [0, 1] of the step;
    the linear interpolation f0 / (f0 - f1) where that fails (non-finite
    rates or no convergence).
    """
    f0, f1, d0, d1 = (np.atleast_1d(np.asarray(v, float)) for v in (f0, f1, d0, d1))
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        lin = np.clip(f0 / (f0 - f1), 0.0, 1.0)
        m0, m1 = h * d0, h * d1
        c2 = 3.0 * (f1 - f0) - 2.0 * m0 - m1
        c3 = 2.0 * (f0 - f1) + m0 + m1
        lo, hi = np.zeros_like(lin), np.ones_like(lin)
        z = lin.copy()
        frozen = np.zeros(z.shape, bool)          # converged: kept, so that each root
        for _ in range(30):                       # does not depend on the others
            pz = f0 + z * (m0 + z * (c2 + z * c3))
            neg = pz < 0.0
            lo = np.where(neg, z, lo)
            hi = np.where(neg, hi, z)
            dp = m0 + z * (2.0 * c2 + 3.0 * z * c3)
            zn = z - pz / dp
            bad = ~((zn > lo) & (zn < hi))
            zn = np.where(bad, 0.5 * (lo + hi), zn)
            done = np.abs(zn - z) <= 1e-14
            z = np.where(frozen, z, zn)
            frozen |= done
            if frozen.all():
                break
        scale = np.abs(f0) + np.abs(f1)
        pz = f0 + z * (m0 + z * (c2 + z * c3))
        ok = np.isfinite(z) & np.isfinite(pz) & (np.abs(pz) <= 1e-9 * scale)
    return np.where(ok, z, lin) * h


def _why(exc: Exception) -> str:
    return str(exc.args[0]) if exc.args else type(exc).__name__


def _fail(t, case, state, why):
    names = ", ".join(f"{n}={float(v):.6g}" for n, v in zip(_STATE_NAMES, state))
    where = "" if case is None else f" case {case}"
    raise ModelError(f"integration failed at t = {t:.6g} s{where}: {why} ({names})")


def _rows_of(rows, idx, xp):
    return [xp.take(v, idx) for v in rows]


# what the right-hand side raises on a bad state (dynamics.derivative)
_FAILURES = (ZeroDivisionError, FloatingPointError, ValueError, OverflowError)


def _fail_on(exc, t, rows, xp):
    """ModelError for a failure of the right-hand side at time t near the state
    rows; the case is the one the exception names (``exc.args[1]``)."""
    bad = int(exc.args[1]) if len(exc.args) > 1 else 0
    _fail(t, bad if xp.batch else None, _rows_of(rows, bad, xp), _why(exc))


def _run(p, st, n: int, h: float, record_every: int, lim, xp):
    """Classic RK4 at the fixed step h, with the events tracked at every step.

    One loop for both back-ends: ``st`` is 7 floats (PY) or 7 (N,) arrays (NP).
    Returns (times (n_rec,), records (n_rec, 11, N): x, y, theta, u, w, omega,
    du, dw, domega, wetted-from, wetted length; events (3, N); overturn
    direction (N,); end time).
    """
    h2, h6 = 0.5 * h, h / 6.0
    t = 0.0
    try:
        k1, aux = derivative(t, st, p, xp)
    except _FAILURES as exc:
        _fail_on(exc, t, st, xp)
    prev, way0 = _event_values(st, aux, p, xp, lim)
    ncase = np.size(st[0])
    ev = np.full((3, ncase), np.nan)
    for i in range(3):
        ev[i][np.atleast_1d(prev[i]) >= 0] = 0.0
    way = np.where(np.atleast_1d(prev[2]) >= 0, way0, np.nan)
    pending = np.isnan(ev)
    times, recs, hits = [], [], []
    for step in range(n + 1):
        if step % record_every == 0 or step == n:
            times.append(t)
            recs.append((*st[:6], k1[3], k1[4], k1[5], aux[1], aux[0]))
        if step == n:
            break
        try:    # classic RK4, row by row: on 7 floats, or on 7 arrays of N cases
            k2 = derivative(t + h2, [a + h2 * b for a, b in zip(st, k1)], p, xp)[0]
            k3 = derivative(t + h2, [a + h2 * b for a, b in zip(st, k2)], p, xp)[0]
            k4 = derivative(t + h, [a + h * b for a, b in zip(st, k3)], p, xp)[0]
            new = [a + h6 * (b + 2.0 * c + 2.0 * d + e)
                   for a, b, c, d, e in zip(st, k1, k2, k3, k4)]
            t = (step + 1) * h
            bad = xp.first_non_finite(new)
            if bad is not None:
                _fail(t, bad if xp.batch else None, _rows_of(new, bad, xp), "non-finite state")
            k1_new, aux = derivative(t, new, p, xp)
        except _FAILURES as exc:
            _fail_on(exc, t, st, xp)
        cur, way_c = _event_values(new, aux, p, xp, lim)
        for i in range(3):
            idx = xp.crossed(prev[i], cur[i], pending[i])
            if idx is None:
                continue
            x_cg = xp.take(p.x_cg, idx)
            d0 = _event_rates(_rows_of(st, idx, xp), _rows_of(k1, idx, xp), p.length_m, x_cg,
                              lim, p.hydro.wetted)[i]
            d1 = _event_rates(_rows_of(new, idx, xp), _rows_of(k1_new, idx, xp), p.length_m,
                              x_cg, lim, p.hydro.wetted)[i]
            hits.append((i, idx, t - h, xp.take(prev[i], idx), xp.take(cur[i], idx), d0, d1))
            pending[i, idx] = False
            if i == 2:
                way[idx] = xp.take(way_c, idx)
        st, k1, prev = new, k1_new, cur
    if hits:
        i_all = np.concatenate([np.full(x[1].size, x[0]) for x in hits])
        c_all = np.concatenate([x[1] for x in hits])
        t0 = np.concatenate([np.full(x[1].size, x[2]) for x in hits])
        parts = [np.concatenate([np.atleast_1d(x[q]) for x in hits]) for q in (3, 4, 5, 6)]
        ev[i_all, c_all] = t0 + _crossing_in_step(*parts, h)
    rec = np.array(recs, float).reshape(len(recs), 11, ncase)
    return np.array(times), rec, ev, way, t


def _columns(rec, p, sensor_xi):
    """The output columns, (N, n_records) each, from the records (n_records, 11, N)."""
    x, y, th, u, w, om, du, dw, dom, a, wet = (rec[:, q] for q in range(11))
    s, c = np.sin(th), np.cos(th)
    ax, ay = specific_force_g((x, y, th, u, w, om, None), (None, None, None, du, dw, dom, None),
                              p, sensor_xi, NP)
    rows = {"x_m": x, "y_m": y, "theta_deg": np.degrees(th),
            "alpha_deg": np.degrees(np.arctan2(w, u)), "omega_degs": np.degrees(om),
            "u_ms": u, "w_ms": w, "immersed_m": wet, "axial_g": ax, "radial_g": ay,
            "vx_ms": u * c + w * s, "vy_ms": -(-u * s + w * c), "wetted_from_m": a}
    return {name: np.ascontiguousarray(v.T) for name, v in rows.items()}


def simulate(body: Body, entry: EntryState, t_end_s: float = 0.15, dt_s: float = 1e-4,
             hydro: HydroModel | None = None, sensor_from_tail_m: float | None = None,
             record_every: int = 1) -> SimResult:
    """Simulate one water entry with classic RK4 at a fixed step.

    Parameters
    ----------
    body : Body
    entry : EntryState   initial state at t = 0 (slope convention, SI, radians)
    t_end_s : end time [s]
    dt_s : time step [s] (1e-4 default)
    hydro : HydroModel   model options (default: geometric wetted length,
        strip viscous loads)
    sensor_from_tail_m : accelerometer station [m from the tail] for
        axial_g/radial_g (default: the CG)
    record_every : keep every k-th step (the last step is always kept)

    Returns
    -------
    SimResult with the sim.csv columns (``to_frame()``) and the events. The
    same code as :func:`simulate_batch`, on Python floats.
    """
    hydro = hydro or HydroModel()
    n = _check_dt(t_end_s, dt_s, record_every)
    p, st = make_params(body, entry, hydro, xp=PY)
    sensor_xi = (body.cg_from_tail_m if sensor_from_tail_m is None
                 else float(sensor_from_tail_m)) - body.cg_from_tail_m
    h = float(dt_s)
    times, rec, ev, way, t = _run(p, st, n, h, record_every, _overturn_limits(hydro), PY)
    cols = {"t_s": times}
    cols.update((k, v[0]) for k, v in _columns(rec, p, sensor_xi).items())
    events = {k: float(v) for k, v in zip(EVENTS, [*ev[:, 0], t])}
    events["overturn_dir"] = float(way[0])
    meta = {"dt_s": h, "t_end_s": t, "wetted": hydro.wetted, "viscous": hydro.viscous,
            "y_surface_m": p.y_surface, "events_in_step": True}
    return SimResult(cols, events, meta)


def simulate_batch(bodies, entries, t_end_s: float = 0.15, dt_s: float = 1e-4,
                   hydro: HydroModel | None = None, sensor_from_tail_m=None,
                   record_every: int = 1, coefficients=None) -> BatchResult:
    """Simulate N water entries at once (numpy-vectorised RK4, fixed step).

    Parameters
    ----------
    bodies : a Body shared by all cases, or a sequence of N Bodies (mass, CG,
        inertia, water and gravity may differ; the shape must be shared)
    entries : sequence of N EntryState
    sensor_from_tail_m : None (CG), a float, or (N,) stations [m from the tail]
    coefficients : optional {name: (N,) values} of named coefficients
        (:data:`pipeline.model.named.COEFFICIENTS`: crossflow_cd, axial_cd,
        added_mass_scale, pileup) that differ per case; case i then equals
        ``simulate`` with ``with_coefficients(hydro, {name: values[i]})``
    other parameters : as :func:`simulate`

    Returns
    -------
    BatchResult: ``columns[name]`` of shape (N, n_records), ``t_s`` (n_records,),
    ``events[name]`` of shape (N,). The same code as :func:`simulate` on numpy
    arrays: case i equals ``simulate`` of case i (tested bit for bit).
    """
    hydro = hydro or HydroModel()
    entries = list(entries)
    if not entries:
        raise ValueError("simulate_batch needs at least one entry state")
    n = _check_dt(t_end_s, dt_s, record_every)
    p, st = make_params(bodies, entries, hydro, xp=NP, coefficients=coefficients)
    ncase = len(entries)
    if sensor_from_tail_m is None:
        sensor_xi = np.zeros(ncase)
    else:
        sensor_xi = np.broadcast_to(np.asarray(sensor_from_tail_m, float), (ncase,)) - p.x_cg
    h = float(dt_s)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        times, rec, ev, way, t = _run(p, list(st), n, h, record_every,
                                      _overturn_limits(hydro), NP)
    events = {k_: ev[i].copy() for i, k_ in enumerate(EVENTS[:3])}
    events["t_end_s"] = np.full(ncase, t)
    events["overturn_dir"] = way
    meta = {"dt_s": h, "t_end_s": t, "wetted": hydro.wetted, "viscous": hydro.viscous,
            "y_surface_m": np.asarray(p.y_surface), "events_in_step": True}
    return BatchResult(times, _columns(rec, p, sensor_xi), events, meta)
