"""Classic fourth-order Runge-Kutta with a fixed step, for one case or N at once.

:func:`simulate` runs one case on Python floats (fast path); :func:`simulate_batch`
runs N cases as numpy arrays with a leading case axis. Both use the same
right-hand side (:func:`pipeline.model.dynamics.derivative`) and the same
events, tracked per case:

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
from pipeline.model.dynamics import (G0, BatchRHS, Body, EntryState, HydroModel, derivative,
                                     make_params, specific_force_g)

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


def _records(state, deriv, aux, p, sensor_xi, xp):
    x, y, th, u, w, om, xa = state
    ax, ay = specific_force_g(state, deriv, p, sensor_xi, xp)
    c, s = xp.cos(th), xp.sin(th)
    return (x, y, th, xp.atan2(w, u), om, u, w, aux[0], ax, ay,
            u * c + w * s, -(-u * s + w * c), aux[1])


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
        for _ in range(30):
            pz = f0 + z * (m0 + z * (c2 + z * c3))
            neg = pz < 0.0
            lo = np.where(neg, z, lo)
            hi = np.where(neg, hi, z)
            dp = m0 + z * (2.0 * c2 + 3.0 * z * c3)
            zn = z - pz / dp
            bad = ~((zn > lo) & (zn < hi))
            zn = np.where(bad, 0.5 * (lo + hi), zn)
            done = np.abs(zn - z) <= 1e-14
            z = zn
            if done.all():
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
    SimResult with the sim.csv columns (``to_frame()``) and the events.
    """
    hydro = hydro or HydroModel()
    n = _check_dt(t_end_s, dt_s, record_every)
    p, st = make_params(body, entry, hydro, xp=PY)
    sensor_xi = (body.cg_from_tail_m if sensor_from_tail_m is None
                 else float(sensor_from_tail_m)) - body.cg_from_tail_m
    lim = _overturn_limits(hydro)
    way = math.nan
    recs = []
    times = []
    ev = [math.nan, math.nan, math.nan]
    h = float(dt_s)
    t = 0.0
    f = derivative
    try:
        k1, aux = f(t, st, p, PY)
    except (ZeroDivisionError, FloatingPointError, ValueError, OverflowError) as exc:
        _fail(t, None, st, _why(exc))
    prev, w0 = _event_values(st, aux, p, PY, lim)
    for i, v in enumerate(prev):
        if v >= 0:
            ev[i] = 0.0
    if prev[2] >= 0:
        way = w0
    for step in range(n + 1):
        if step % record_every == 0 or step == n:
            times.append(t)
            recs.append(_records(st, k1, aux, p, sensor_xi, PY))
        if step == n:
            break
        try:
            s2 = [a + 0.5 * h * b for a, b in zip(st, k1)]
            k2 = f(t + 0.5 * h, s2, p, PY)[0]
            s3 = [a + 0.5 * h * b for a, b in zip(st, k2)]
            k3 = f(t + 0.5 * h, s3, p, PY)[0]
            s4 = [a + h * b for a, b in zip(st, k3)]
            k4 = f(t + h, s4, p, PY)[0]
            st_prev = st
            st = [a + h / 6.0 * (b + 2.0 * c + 2.0 * d + e)
                  for a, b, c, d, e in zip(st, k1, k2, k3, k4)]
            t = (step + 1) * h
            if not math.isfinite(sum(st)):                # NaN or inf in any component
                _fail(t, None, st, "non-finite state")
            k1_prev = k1
            k1, aux = f(t, st, p, PY)
        except (ZeroDivisionError, FloatingPointError, ValueError, OverflowError) as exc:
            _fail(t, None, st, _why(exc))
        cur, wc = _event_values(st, aux, p, PY, lim)
        for i in range(3):
            if math.isnan(ev[i]) and cur[i] >= 0 > prev[i]:
                r0 = _event_rates(st_prev, k1_prev, p.length_m, p.x_cg, lim, hydro.wetted)
                r1 = _event_rates(st, k1, p.length_m, p.x_cg, lim, hydro.wetted)
                ev[i] = (t - h) + float(_crossing_in_step(prev[i], cur[i], r0[i], r1[i], h)[0])
                if i == 2:
                    way = wc
        prev = cur
    arr = np.array(recs, float).T
    cols = {"t_s": np.array(times)}
    names = ("x_m", "y_m", "theta", "alpha", "omega", "u_ms", "w_ms", "immersed_m",
             "axial_g", "radial_g", "vx_ms", "vy_ms", "wetted_from_m")
    for name, row in zip(names, arr):
        if name in ("theta", "alpha"):
            cols[name + "_deg"] = np.degrees(row)
        elif name == "omega":
            cols["omega_degs"] = np.degrees(row)
        else:
            cols[name] = row
    events = {k: float(v) for k, v in zip(EVENTS, ev + [t])}
    events["overturn_dir"] = float(way)
    meta = {"dt_s": h, "t_end_s": t, "wetted": hydro.wetted, "viscous": hydro.viscous,
            "y_surface_m": p.y_surface, "events_in_step": True}
    return SimResult(cols, events, meta)


def simulate_batch(bodies, entries, t_end_s: float = 0.15, dt_s: float = 1e-4,
                   hydro: HydroModel | None = None, sensor_from_tail_m=None,
                   record_every: int = 1) -> BatchResult:
    """Simulate N water entries at once (numpy-vectorised RK4, fixed step).

    Parameters
    ----------
    bodies : a Body shared by all cases, or a sequence of N Bodies (mass, CG,
        inertia, water and gravity may differ; the shape must be shared)
    entries : sequence of N EntryState
    sensor_from_tail_m : None (CG), a float, or (N,) stations [m from the tail]
    other parameters : as :func:`simulate`

    Returns
    -------
    BatchResult: ``columns[name]`` of shape (N, n_records), ``t_s`` (n_records,),
    ``events[name]`` of shape (N,). Case i equals ``simulate`` of case i to
    round-off (tests check 1e-9).
    """
    hydro = hydro or HydroModel()
    entries = list(entries)
    if not entries:
        raise ValueError("simulate_batch needs at least one entry state")
    n = _check_dt(t_end_s, dt_s, record_every)
    p, st0 = make_params(bodies, entries, hydro, xp=NP)
    ncase = len(entries)
    if sensor_from_tail_m is None:
        sensor_xi = np.zeros(ncase)
    else:
        sensor_xi = np.broadcast_to(np.asarray(sensor_from_tail_m, float), (ncase,)) - p.x_cg
    lim = _overturn_limits(hydro)
    h = float(dt_s)
    h2, h6 = 0.5 * h, h / 6.0
    n_rec = len(range(0, n + 1, record_every)) + (0 if n % record_every == 0 else 1)
    # per record: x, y, theta, u, w, omega, du, dw, domega, wetted-from, wetted length;
    # the output columns are derived from these once at the end
    rec = np.empty((n_rec, 11, ncase))
    times = np.empty(n_rec)
    ev = np.full((3, ncase), np.nan)
    way = np.full(ncase, np.nan)
    rhs = BatchRHS(p, ncase)
    st = np.array(st0, float)                                  # (7, N)
    st_new = np.empty_like(st)
    stage = np.empty_like(st)
    acc = np.empty_like(st)
    k1, k2, k3, k4 = (np.empty_like(st) for _ in range(4))
    k1_new = np.empty_like(st)
    t = 0.0

    def f(tt, s_, out):
        try:
            return rhs(s_, out)                                # (errstate set around the loop)
        except (ZeroDivisionError, FloatingPointError) as exc:
            bad = int(exc.args[1]) if len(exc.args) > 1 else 0
            _fail(tt, bad, s_[:, bad], _why(exc))

    # event functions (see _event_values), evaluated in place every step
    xcg = rhs.xcg
    lever = p.length_m - xcg
    ys = rhs.ys
    axial = hydro.wetted == "axial"

    def events_into(state, aux, out, tmp):
        y, th = state[1], state[2]
        sn = aux[3]
        np.multiply(lever, sn, out=tmp)
        np.subtract(y, tmp, out=tmp)                           # y_nose
        np.subtract(ys, tmp, out=out[0])
        if axial:
            np.subtract(state[6], p.length_m, out=out[1])
        else:
            yt = xcg * sn
            yt += y                                            # y_tail
            np.maximum(yt, tmp, out=yt)
            np.subtract(ys, yt, out=out[1])
        if lim[0] == "alpha":
            np.abs(np.arctan2(state[4], state[3]), out=out[2])
            out[2] -= lim[1]
        else:
            np.subtract(th, lim[2], out=out[2])
            np.subtract(lim[1], th, out=tmp)
            np.maximum(out[2], tmp, out=out[2])

    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        prev = np.empty((3, ncase))
        cur = np.empty((3, ncase))
        tmp = np.empty(ncase)
        aux = f(t, st, k1)
        events_into(st, aux, prev, tmp)
        ev[prev >= 0] = 0.0
        if (prev[2] >= 0).any():
            _, w0 = _event_values(st, aux, p, NP, lim)
            way = np.where(prev[2] >= 0, w0, np.nan)
        pending = np.isnan(ev)
        hits = []                              # (event, cases, t0, f0, f1, d0, d1) per hit step
        j = 0
        for step in range(n + 1):
            if step % record_every == 0 or step == n:
                times[j] = t
                r = rec[j]
                r[0:6] = st[0:6]
                r[6:9] = k1[3:6]
                r[9] = aux[1]
                r[10] = aux[0]
                j += 1
            if step == n:
                break
            np.multiply(k1, h2, out=stage)
            stage += st
            f(t + h2, stage, k2)
            np.multiply(k2, h2, out=stage)
            stage += st
            f(t + h2, stage, k3)
            np.multiply(k3, h, out=stage)
            stage += st
            f(t + h, stage, k4)
            # st + h/6 (k1 + 2 k2 + 2 k3 + k4), summed in that order
            np.multiply(k2, 2.0, out=acc)
            acc += k1
            np.multiply(k3, 2.0, out=stage)
            acc += stage
            acc += k4
            acc *= h6
            np.add(st, acc, out=st_new)
            t = (step + 1) * h
            if not math.isfinite(float(st_new.sum())):
                finite = np.isfinite(st_new).all(axis=0)
                bad = int(np.argmin(finite))
                _fail(t, bad, st_new[:, bad], "non-finite state")
            aux = f(t, st_new, k1_new)
            events_into(st_new, aux, cur, tmp)
            hit = cur >= 0
            hit &= pending
            if hit.any():
                hit &= prev < 0
                for i in np.flatnonzero(hit.any(axis=1)):
                    idx = np.flatnonzero(hit[i])
                    if idx.size == 0:
                        continue
                    d0 = _event_rates(st[:, idx], k1[:, idx], p.length_m, xcg[idx], lim,
                                      hydro.wetted)[i]
                    d1 = _event_rates(st_new[:, idx], k1_new[:, idx], p.length_m, xcg[idx], lim,
                                      hydro.wetted)[i]
                    hits.append((i, idx, t - h, prev[i, idx], cur[i, idx], d0, d1))
                    pending[i, idx] = False
                    ev[i, idx] = t                                 # refined below
                    if i == 2:
                        _, wc = _event_values(st_new[:, idx], [a[idx] for a in aux[:2]],
                                              _subset_params(p, idx), NP, lim)
                        way[idx] = wc
            st, st_new = st_new, st
            k1, k1_new = k1_new, k1
            prev, cur = cur, prev
    if hits:
        i_all = np.concatenate([np.full(x[1].size, x[0]) for x in hits])
        c_all = np.concatenate([x[1] for x in hits])
        t0 = np.concatenate([np.full(x[1].size, x[2]) for x in hits])
        parts = [np.concatenate([x[q] for x in hits]) for q in (3, 4, 5, 6)]
        ev[i_all, c_all] = t0 + _crossing_in_step(*parts, h)
    cols = _batch_columns(rec, p, sensor_xi)
    events = {k_: ev[i].copy() for i, k_ in enumerate(EVENTS[:3])}
    events["t_end_s"] = np.full(ncase, t)
    events["overturn_dir"] = way
    meta = {"dt_s": h, "t_end_s": t, "wetted": hydro.wetted, "viscous": hydro.viscous,
            "y_surface_m": np.asarray(p.y_surface), "events_in_step": True}
    return BatchResult(times, cols, events, meta)


def _subset_params(p, idx):
    """The per-case numbers :func:`_event_values` needs, for the cases idx."""
    from dataclasses import replace as _replace

    return _replace(p, x_cg=np.asarray(p.x_cg)[idx], y_surface=np.asarray(p.y_surface)[idx],
                    m=np.asarray(p.m)[idx], j=np.asarray(p.j)[idx],
                    rho=np.asarray(p.rho)[idx], g=np.asarray(p.g)[idx])


def _batch_columns(rec, p, sensor_xi):
    """The output columns, (N, n_records) each, from the records (n_records, 11, N)."""
    x, y, th, u, w, om, du, dw, dom, a, wet = (rec[:, q] for q in range(11))
    s, c = np.sin(th), np.cos(th)
    # specific_force_g, on all records at once
    ax = (du + om * w - om * om * sensor_xi - p.g * s) / G0
    ay = (dw - om * u - dom * sensor_xi + p.g * c) / G0
    rows = {"x_m": x, "y_m": y, "theta_deg": np.degrees(th),
            "alpha_deg": np.degrees(np.arctan2(w, u)), "omega_degs": np.degrees(om),
            "u_ms": u, "w_ms": w, "immersed_m": wet, "axial_g": ax, "radial_g": ay,
            "vx_ms": u * c + w * s, "vy_ms": -(-u * s + w * c), "wetted_from_m": a}
    return {name: np.ascontiguousarray(v.T) for name, v in rows.items()}
