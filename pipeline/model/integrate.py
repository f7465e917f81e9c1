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

Event times are interpolated linearly inside the step; NaN when the event
does not happen. Integration fails loudly (:class:`pipeline.errors.ModelError`)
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
    and the overturn direction (+1 nose down / past the limit, -1 nose up)."""
    x, y, th, u, w, om, xa = state
    y_nose = y - (p.length_m - p.x_cg) * xp.sin(th)
    contact = p.y_surface - y_nose                          # >= 0: nose at/below surface
    full = aux[0] - p.length_m * (1.0 - 1e-12)              # >= 0: fully wetted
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
            st = [a + h / 6.0 * (b + 2.0 * c + 2.0 * d + e)
                  for a, b, c, d, e in zip(st, k1, k2, k3, k4)]
            t = (step + 1) * h
            if not math.isfinite(sum(st)):                # NaN or inf in any component
                _fail(t, None, st, "non-finite state")
            k1, aux = f(t, st, p, PY)
        except (ZeroDivisionError, FloatingPointError, ValueError, OverflowError) as exc:
            _fail(t, None, st, _why(exc))
        cur, wc = _event_values(st, aux, p, PY, lim)
        for i in range(3):
            if math.isnan(ev[i]) and cur[i] >= 0 > prev[i]:
                ev[i] = t - h * cur[i] / (cur[i] - prev[i])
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
            "y_surface_m": p.y_surface}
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
    p, st = make_params(bodies, entries, hydro, xp=NP)
    ncase = len(entries)
    if sensor_from_tail_m is None:
        sensor_xi = np.zeros(ncase)
    else:
        sensor_xi = np.broadcast_to(np.asarray(sensor_from_tail_m, float), (ncase,)) - p.x_cg
    lim = _overturn_limits(hydro)
    h = float(dt_s)
    n_rec = len(range(0, n + 1, record_every)) + (0 if n % record_every == 0 else 1)
    out = np.empty((13, ncase, n_rec))
    times = np.empty(n_rec)
    ev = np.full((3, ncase), np.nan)
    t = 0.0
    st = np.array(st)                                          # (7, N)

    def f(tt, s):
        try:
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                d, a = derivative(tt, s, p, NP)
        except (ZeroDivisionError, FloatingPointError) as exc:
            bad = int(exc.args[1]) if len(exc.args) > 1 else 0
            _fail(tt, bad, s[:, bad], _why(exc))
        return np.array(d), a

    k1, aux = f(t, st)
    prev, w0 = _event_values(st, aux, p, NP, lim)
    prev = np.array(prev)
    ev[prev >= 0] = 0.0
    way = np.where(prev[2] >= 0, w0, np.nan)
    j = 0
    for step in range(n + 1):
        if step % record_every == 0 or step == n:
            times[j] = t
            out[:, :, j] = np.array(_records(st, k1, aux, p, sensor_xi, NP))
            j += 1
        if step == n:
            break
        k2 = f(t + 0.5 * h, st + 0.5 * h * k1)[0]
        k3 = f(t + 0.5 * h, st + 0.5 * h * k2)[0]
        k4 = f(t + h, st + h * k3)[0]
        st = st + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        t = (step + 1) * h
        finite = np.isfinite(st).all(axis=0)
        if not finite.all():
            bad = int(np.argmin(finite))
            _fail(t, bad, st[:, bad], "non-finite state")
        k1, aux = f(t, st)
        cur, wc = _event_values(st, aux, p, NP, lim)
        cur = np.array(cur)
        hit = np.isnan(ev) & (cur >= 0) & (prev < 0)
        if hit.any():
            with np.errstate(invalid="ignore", divide="ignore"):
                te = t - h * cur / (cur - prev)
            ev[hit] = te[hit]
            way = np.where(hit[2], wc, way)
        prev = cur
    cols = {}
    names = ("x_m", "y_m", "theta", "alpha", "omega", "u_ms", "w_ms", "immersed_m",
             "axial_g", "radial_g", "vx_ms", "vy_ms", "wetted_from_m")
    for name, row in zip(names, out):
        if name in ("theta", "alpha"):
            cols[name + "_deg"] = np.degrees(row)
        elif name == "omega":
            cols["omega_degs"] = np.degrees(row)
        else:
            cols[name] = row
    events = {k: ev[i].copy() for i, k in enumerate(EVENTS[:3])}
    events["t_end_s"] = np.full(ncase, t)
    events["overturn_dir"] = way
    meta = {"dt_s": h, "t_end_s": t, "wetted": hydro.wetted, "viscous": hydro.viscous,
            "y_surface_m": np.asarray(p.y_surface)}
    return BatchResult(times, cols, events, meta)
