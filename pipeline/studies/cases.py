"""N entry cases integrated in one call, on a common time grid (:class:`CaseSet`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pipeline import adapter
from pipeline.errors import InputError
from pipeline.parallel import map_chunks
from pipeline.model import BatchResult, EntryState, simulate, simulate_batch
from pipeline.studies.setup import StudySetup


@dataclass
class CaseSet:
    """N simulated cases on a common time grid.

    Arrays of shape (N, n_t) unless noted; angles in degrees at this level
    (the model works in radians).
    t_s (n_t,)        time since the nose touched the water [s]
    x_m               horizontal travel of the CG from its entry position [m]
    depth_m           depth of the CG below the free surface [m]
    slope_deg, alpha_deg, omega_degs
    alpha0_deg, omega0_degs (N,)  the initial conditions
    t_full_s (N,)     time of full immersion [s], NaN if none
    alpha_full_deg (N,)  angle of attack at full immersion [deg], NaN if none
    overturn_index (N,) int, -1 if none; overturn_dir (N,) +1 down, -1 up, 0
    names (N,)        case names (file stems)
    """

    t_s: np.ndarray
    x_m: np.ndarray
    depth_m: np.ndarray
    slope_deg: np.ndarray
    alpha_deg: np.ndarray
    omega_degs: np.ndarray
    alpha0_deg: np.ndarray
    omega0_degs: np.ndarray
    t_full_s: np.ndarray
    alpha_full_deg: np.ndarray
    names: list[str]
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    t_overturn_s: np.ndarray | None = None
    overturn_dir_model: np.ndarray | None = None

    @property
    def n(self) -> int:
        return int(self.alpha0_deg.size)

    @property
    def overturn_index(self) -> np.ndarray:
        """First output sample at which each case has overturned (-1 if never)."""
        return overturn_index(self.slope_deg)

    @property
    def overturn_time(self) -> np.ndarray:
        """Overturn time [s]: the model's event (interpolated inside the step), else the
        first overturned sample; NaN without overturn."""
        if self.t_overturn_s is not None:
            return self.t_overturn_s
        idx = self.overturn_index
        return np.where(idx >= 0, self.t_s[np.maximum(idx, 0)], math.nan)

    @property
    def overturn_dir(self) -> np.ndarray:
        """+1 down (past the vertical), -1 up (nose above the horizontal), 0 none."""
        if self.overturn_dir_model is not None:
            return np.nan_to_num(self.overturn_dir_model, nan=0.0).astype(int)
        idx = self.overturn_index
        out = np.zeros(self.n, dtype=int)
        for i, k in enumerate(idx):
            if k >= 0:
                out[i] = 1 if self.slope_deg[i, k] >= OVERTURN_DOWN_DEG else -1
        return out


#: Overturn thresholds on the slope angle [deg] (docs/studies.md): the body has
#: overturned upwards once its nose rises above the horizontal (theta <= 0) and
#: downwards once it pitches past the vertical (theta >= 90 deg).
OVERTURN_UP_DEG = 0.0
OVERTURN_DOWN_DEG = 90.0


def overturn_index(slope_deg: np.ndarray) -> np.ndarray:
    """First sample at which each case has overturned (-1 if never), shape (N,).

    Overturn (docs/studies.md): the slope angle leaves the open interval
    (0, 90) deg -- nose above the horizontal (upwards) or past the vertical
    (downwards).
    """
    s = np.atleast_2d(np.asarray(slope_deg, float))
    hit = (s <= OVERTURN_UP_DEG) | (s >= OVERTURN_DOWN_DEG)
    first = np.argmax(hit, axis=1)
    return np.where(hit.any(axis=1), first, -1)


def entry_velocity(speed_ms: float, slope_deg: float, alpha0_deg: np.ndarray) -> tuple:
    """CG velocity at entry: (horizontal [m/s], downward [m/s]) for each alpha0.

    gamma0 = theta0 - alpha0 (slope convention).
    """
    gamma = np.radians(slope_deg - np.asarray(alpha0_deg, float))
    return speed_ms * np.cos(gamma), speed_ms * np.sin(gamma)


def case_name(alpha0_deg: float, omega0_degs: float) -> str:
    return f"alpha0_{alpha0_deg:+g}deg_omega0_{omega0_degs:+g}degs"


def simulate_cases(setup: StudySetup, alpha0_deg, omega0_degs, t_end_s: float,
                   names: list[str] | None = None, client=None) -> CaseSet:
    """Integrate N entry cases in one call (batch integrator from BATCH_MIN_CASES cases).

    alpha0_deg, omega0_degs : arrays (N,), initial angle of attack [deg] and
    pitch rate [deg/s] in the slope convention; t_end_s [s]. With a Dask
    ``client`` the cases are cut into tasks on it (the same values).
    """
    a0 = np.atleast_1d(np.asarray(alpha0_deg, float))
    w0 = np.atleast_1d(np.asarray(omega0_degs, float))
    a0, w0 = (v.copy() for v in np.broadcast_arrays(a0, w0))
    if names is None:
        names = [case_name(a, w) for a, w in zip(a0, w0)]
    if client is not None:
        return concat_cases(map_chunks(client, simulate_cases, a0.size,
                                       lambda i, j: (setup, a0[i:j], w0[i:j], t_end_s,
                                                     names[i:j])))
    res = _call_model(setup, a0, w0, t_end_s)
    return _caseset_from_model(res, a0, w0, names)


def concat_cases(parts: list[CaseSet]) -> CaseSet:
    """Case sets of the same time grid, one after the other (chunks of one batch)."""
    first = parts[0]
    cat = lambda name: np.concatenate([getattr(p, name) for p in parts])  # noqa: E731
    opt = lambda name: (None if getattr(first, name) is None else cat(name))  # noqa: E731
    return CaseSet(t_s=first.t_s, x_m=cat("x_m"), depth_m=cat("depth_m"),
                   slope_deg=cat("slope_deg"), alpha_deg=cat("alpha_deg"),
                   omega_degs=cat("omega_degs"), alpha0_deg=cat("alpha0_deg"),
                   omega0_degs=cat("omega0_degs"), t_full_s=cat("t_full_s"),
                   alpha_full_deg=cat("alpha_full_deg"),
                   names=[n for p in parts for n in p.names],
                   extra={k: np.concatenate([p.extra[k] for p in parts]) for k in first.extra},
                   t_overturn_s=opt("t_overturn_s"), overturn_dir_model=opt("overturn_dir_model"))


def model_body(setup: StudySetup):
    """The model's Body of a study (the run's shape table when it has one)."""
    if setup.body is not None:
        return setup.body
    return adapter.make_body(setup.vehicle, setup.water)


def _call_model(setup: StudySetup, a0: np.ndarray, w0: np.ndarray, t_end_s: float):
    body = model_body(setup)
    entries = [EntryState.from_degrees(setup.speed_ms, setup.slope_deg, float(a), float(w),
                                       nose_height_m=setup.nose_height_m)
               for a, w in zip(a0, w0)]
    hydro = adapter.hydro_model(setup.wetted, entry_model=setup.entry_model,
                                base_term=setup.base_term)
    try:
        if len(entries) >= BATCH_MIN_CASES:
            return simulate_batch(body, entries, t_end_s=t_end_s, dt_s=setup.dt_s, hydro=hydro)
        return _stack([simulate(body, e, t_end_s=t_end_s, dt_s=setup.dt_s, hydro=hydro)
                       for e in entries])
    except ValueError as exc:
        raise InputError(f"entry case: {exc}") from None


#: Below this many cases a loop of the model's single-case path (plain floats)
#: is faster than its numpy batch path, whose cost per step hardly depends on N
#: up to a few hundred cases (measured crossover at dt 1e-3 s, 0.125 s runs:
#: about 20 cases; batch 0.17 s for 10 cases, 0.21 s for 160).
BATCH_MIN_CASES = 24


def _stack(results):
    """Single-case results on the same time grid as one BatchResult."""
    t = results[0].t_s
    cols = {k: np.stack([r.columns[k] for r in results]) for k in results[0].columns
            if k != "t_s"}
    events = {k: np.array([r.events[k] for r in results], float) for k in results[0].events}
    meta = dict(results[0].meta)
    meta["y_surface_m"] = np.array([r.meta["y_surface_m"] for r in results], float)
    return BatchResult(t, cols, events, meta)


def _caseset_from_model(res, a0, w0, names) -> CaseSet:
    t = np.asarray(res.t_s, float)
    y_surface = np.broadcast_to(np.asarray(res.meta["y_surface_m"], float), a0.shape)
    x = np.asarray(res.columns["x_m"], float)
    alpha = np.asarray(res.columns["alpha_deg"], float)
    t_full = np.asarray(res.events["t_full_s"], float).copy()
    if not res.meta.get("events_in_step") and "wetted_from_m" in res.columns:
        t_full = full_immersion_time(t, np.asarray(res.columns["wetted_from_m"], float), t_full)
    # alpha at the (interpolated) full-immersion time, linear between records:
    # continuous in the initial conditions, which the Eq. 26 searches need
    alpha_full = np.full(a0.shape, math.nan)
    for i in np.flatnonzero(np.isfinite(t_full)):
        alpha_full[i] = np.interp(t_full[i], t, alpha[i])
    extra = {k: np.asarray(res.columns[k], float) for k in EXTRA_CASE_COLUMNS
             if k in res.columns}
    return CaseSet(t_s=t, x_m=x - x[:, :1], depth_m=y_surface[:, None] - res.columns["y_m"],
                   slope_deg=np.asarray(res.columns["theta_deg"], float), alpha_deg=alpha,
                   omega_degs=np.asarray(res.columns["omega_degs"], float),
                   alpha0_deg=a0, omega0_degs=w0, t_full_s=t_full, alpha_full_deg=alpha_full,
                   names=list(names), extra=extra,
                   t_overturn_s=np.asarray(res.events["t_overturn_s"], float),
                   overturn_dir_model=np.asarray(res.events["overturn_dir"], float))


def full_immersion_time(t_s: np.ndarray, wetted_from_m: np.ndarray,
                        t_full_s: np.ndarray) -> np.ndarray:
    """Full-immersion time [s] located inside the step, from the wetted interval.

    The dynamics model locates its ``t_full_s`` inside the step itself (its
    results carry ``meta["events_in_step"]``), and :func:`simulate_cases` uses
    that time as it is. This fallback is for results whose full-immersion time
    is a record time (a model that only interpolates the clipped wetted
    length): used as is, the objective of Eq. 26 would jump by the change of
    alpha over one step whenever the event moves to the next step.

    ``wetted_from_m`` (N, n_t) is the tail-side end of the wetted part [m from
    the tail]; it falls almost linearly to 0 and is held at 0 once the body is
    under water. The crossing is extrapolated linearly from the last two
    records before it, clamped to that step. Cases reported as never fully
    immersed (NaN) stay NaN; records must be every step.
    """
    t = np.asarray(t_s, float)
    wf = np.atleast_2d(np.asarray(wetted_from_m, float))
    out = np.asarray(t_full_s, float).copy()
    for i in np.flatnonzero(np.isfinite(out)):
        under = wf[i] <= 0.0
        if not under.any():
            continue
        k = int(np.argmax(under))
        if k < 2 or wf[i, k - 1] <= 0.0:
            continue
        rate = (wf[i, k - 2] - wf[i, k - 1]) / (t[k - 1] - t[k - 2])   # [m/s], > 0 when closing
        if not rate > 0.0:
            continue
        out[i] = min(max(t[k - 1] + wf[i, k - 1] / rate, t[k - 1]), t[k])
    return out


#: Model columns copied into the per-case CSVs after :data:`CASE_COLUMNS`.
EXTRA_CASE_COLUMNS = ("u_ms", "w_ms", "vx_ms", "vy_ms", "immersed_m", "wetted_from_m",
                      "axial_g", "radial_g")


SUMMARY_COLUMNS = ("case", "alpha0_deg", "omega0_degs", "overturned", "overturn_time_s",
                   "overturn_direction", "overturn_slope_deg", "full_immersion_time_s",
                   "alpha_full_deg", "final_time_s", "final_slope_deg", "final_alpha_deg",
                   "final_omega_degs", "final_depth_m", "horizontal_travel_m", "max_abs_alpha_deg")
CASE_COLUMNS = ("t_s", "x_m", "depth_m", "slope_deg", "alpha_deg", "omega_degs")


def summarise(cs: CaseSet):
    """One row per case (columns :data:`SUMMARY_COLUMNS`)."""
    import pandas as pd

    idx = cs.overturn_index
    dirs = cs.overturn_dir
    t_over = cs.overturn_time
    rows = []
    for i in range(cs.n):
        k = int(idx[i])
        rows.append({
            "case": cs.names[i],
            "alpha0_deg": cs.alpha0_deg[i],
            "omega0_degs": cs.omega0_degs[i],
            "overturned": bool(math.isfinite(t_over[i])),
            "overturn_time_s": t_over[i],
            "overturn_direction": {1: "down", -1: "up", 0: "none"}[int(dirs[i])],
            "overturn_slope_deg": cs.slope_deg[i, k] if k >= 0 else math.nan,
            "full_immersion_time_s": cs.t_full_s[i],
            "alpha_full_deg": cs.alpha_full_deg[i],
            "final_time_s": cs.t_s[-1],
            "final_slope_deg": cs.slope_deg[i, -1],
            "final_alpha_deg": cs.alpha_deg[i, -1],
            "final_omega_degs": cs.omega_degs[i, -1],
            "final_depth_m": cs.depth_m[i, -1],
            "horizontal_travel_m": cs.x_m[i, -1] - cs.x_m[i, 0],
            "max_abs_alpha_deg": float(np.max(np.abs(cs.alpha_deg[i]))),
        })
    return pd.DataFrame(rows, columns=list(SUMMARY_COLUMNS))


def case_frame(cs: CaseSet, i: int):
    """The time series of case ``i`` (columns :data:`CASE_COLUMNS` and extras)."""
    import pandas as pd

    data = {"t_s": cs.t_s, "x_m": cs.x_m[i], "depth_m": cs.depth_m[i],
            "slope_deg": cs.slope_deg[i], "alpha_deg": cs.alpha_deg[i],
            "omega_degs": cs.omega_degs[i]}
    for k, v in cs.extra.items():
        data[k] = v[i]
    return pd.DataFrame(data)
