"""Parametric studies and entry control: sweeps, overturn, the Eq. 26 optimum.

Drivers of the ``sweep`` and ``optimize`` commands. Every study integrates all
of its cases in one call (:func:`simulate_cases`: the model's batch
integrator from :data:`BATCH_MIN_CASES` cases on, its faster single-case path
below); the optimisation
advances all entry cases (golden section and the Brent cross-check) in
lockstep, one such call per iteration (:func:`pipeline.model.control.lockstep`).

Conventions (the project's slope convention, docs/studies.md): slope angle
theta below the horizontal direction of travel (nose-down +), path angle
gamma of the CG velocity below the horizontal, angle of attack
alpha = theta - gamma (nose below the velocity +), pitch rate omega = dtheta/dt.
An entry case at speed V, slope theta0, angle of attack alpha0 therefore
enters along gamma0 = theta0 - alpha0.

The paper's Table 2 is in the aerodynamic convention (both signs flipped);
:data:`PAPER_TABLE2` holds it as printed and :func:`paper_table2_project`
maps it.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline import adapter
from pipeline.config import Vehicle, Water
from pipeline.errors import InputError, ModelError
from pipeline.model import control
from pipeline.model.conventions import (TABLE2_ALPHA_AERO_DEG, TABLE2_OMEGA_AERO_RADS,
                                        table2_in_slope_convention)

#: The experiment vehicle (paper, "Model verification"; model notes erratum 2).
EXPERIMENT_VEHICLE = Vehicle(length_m=2.0, mass_kg=65.1, cg_from_tail_m=1.08,
                             pitch_inertia_kgm2=33.56)

#: Table 2 of the paper as printed: initial angle of attack [deg] -> optimal
#: initial pitch rate [rad/s], at 20 m/s and a 60 deg slope, in the paper's
#: aerodynamic convention (alpha > 0 nose above the velocity, rate > 0 nose-up).
#: The numbers live with the model's convention map (pipeline.model.conventions).
PAPER_TABLE2 = tuple(zip(TABLE2_ALPHA_AERO_DEG, TABLE2_OMEGA_AERO_RADS))
#: Default step of ``optimize`` [s] when no run folder sets one: the Eq. 26
#: searches need ~60 simulations per entry case; at 1e-3 s the optima of
#: Table 2 differ from their 1e-4 s values by at most 1.4e-4 rad/s, about the
#: search accuracy (measured, docs/studies.md).
OPTIMIZE_DT_S = 1e-3

#: The paper's d(omega*)/d(alpha0) [(rad/s)/deg], least squares through Table 2.
PAPER_SLOPE_RADS_PER_DEG = -0.273


def paper_table2_project() -> list[tuple[float, float]]:
    """Table 2 mapped into the project's slope convention: ``[(alpha0_deg, omega_rads)]``.

    The aerodynamic convention of Table 2 has alpha > 0 with the nose above
    the velocity and the rate > 0 nose-up; the project's has alpha > 0 with
    the nose below the velocity and omega > 0 nose-down. Both signs flip:
    (alpha, omega)_project = (-alpha, -omega)_paper
    (:func:`pipeline.model.table2_in_slope_convention`). The slope
    d(omega)/d(alpha) keeps its sign. Sorted by the project's alpha.
    """
    a, w = table2_in_slope_convention()
    return sorted(zip(a.tolist(), w.tolist()))


def paper_omega_project(alpha0_deg: float) -> float:
    """The paper's optimum [rad/s] for a project-convention alpha0 [deg]; NaN if not in Table 2."""
    for a, w in paper_table2_project():
        if abs(a - alpha0_deg) < 1e-9:
            return w
    return math.nan


def least_squares_slope(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Straight line ``y = s x + c`` by least squares; returns (s, c)."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    if x.size < 2:
        return math.nan, math.nan
    s, c = np.polyfit(x, y, 1)
    return float(s), float(c)


# ---------------------------------------------------------------------------
# setup


@dataclass(frozen=True)
class StudySetup:
    """What every case of a study shares.

    speed_ms [m/s], slope_deg [deg], dt_s [s]; vehicle and water as in run.toml.
    """

    speed_ms: float
    slope_deg: float
    vehicle: Vehicle = EXPERIMENT_VEHICLE
    water: Water = field(default_factory=Water)
    dt_s: float = 1e-4
    wetted: str = "geometric"
    source: str = "experiment vehicle (65.1 kg, CG 1.08 m from the tail, J 33.56 kg m^2, L 2 m)"
    body: object = None     # a pipeline.model.Body overriding vehicle/water (run shape tables)
    nose_height_m: float = 0.0   # nose tip above the free surface at t = 0 [m]; < 0: under water

    def describe(self) -> dict:
        v = self.vehicle
        return {"speed_ms": self.speed_ms, "slope_deg": self.slope_deg, "dt_s": self.dt_s,
                "wetted": self.wetted, "vehicle": {"length_m": v.length_m, "mass_kg": v.mass_kg,
                "cg_from_tail_m": v.cg_from_tail_m,
                "pitch_inertia_kgm2": v.pitch_inertia_kgm2},
                "water": {"density_kgm3": self.water.density_kgm3, "g_ms2": self.water.g_ms2},
                "source": self.source}


def setup_from_args(args, default_dt_s: float = 1e-4) -> StudySetup:
    """Build the :class:`StudySetup` of a ``sweep``/``optimize`` command line."""
    if not (math.isfinite(args.speed) and args.speed > 0):
        raise InputError(f"--speed: the entry speed must be > 0 m/s, got {args.speed}")
    if not (math.isfinite(args.slope) and 0 < args.slope < 180):
        raise InputError(f"--slope: the slope angle must be in (0, 180) deg, got {args.slope}")
    vehicle, water, dt, wetted = EXPERIMENT_VEHICLE, Water(), default_dt_s, "geometric"
    body = None
    source = StudySetup.source
    if getattr(args, "run", None):
        from pipeline.config import load_run

        p = Path(args.run)
        cfg = load_run(p / "run.toml" if p.is_dir() else p)
        body = adapter.run_body(cfg)
        vehicle, water = cfg.vehicle, cfg.water
        dt, wetted = cfg.simulation.dt_s, cfg.simulation.wetted
        source = f"run {cfg.name}"
    if getattr(args, "dt", None) is not None:
        if not (math.isfinite(args.dt) and 0 < args.dt <= 0.01):
            raise InputError(f"--dt: the step must be in (0, 0.01] s, got {args.dt}")
        dt = args.dt
    if getattr(args, "wetted", None):
        wetted = args.wetted
    return StudySetup(speed_ms=float(args.speed), slope_deg=float(args.slope), vehicle=vehicle,
                      water=water, dt_s=float(dt), wetted=wetted, source=source, body=body)


# ---------------------------------------------------------------------------
# batch simulation (the one place that calls the dynamics model)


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
                   names: list[str] | None = None) -> CaseSet:
    """Integrate N entry cases in one call (batch integrator from BATCH_MIN_CASES cases).

    alpha0_deg, omega0_degs : arrays (N,), initial angle of attack [deg] and
    pitch rate [deg/s] in the slope convention; t_end_s [s].
    """
    from pipeline import model

    a0 = np.atleast_1d(np.asarray(alpha0_deg, float))
    w0 = np.atleast_1d(np.asarray(omega0_degs, float))
    a0, w0 = np.broadcast_arrays(a0, w0)
    a0, w0 = a0.copy(), w0.copy()
    if names is None:
        names = [case_name(a, w) for a, w in zip(a0, w0)]
    if not hasattr(model, "simulate_batch"):
        raise ModelError("the dynamics model has no simulate_batch in this build")
    res = _call_model(model, setup, a0, w0, t_end_s)
    return _caseset_from_model(res, a0, w0, names)


def model_body(setup: StudySetup):
    """The model's Body of a study (the run's shape table when it has one)."""
    from pipeline.model import Body

    if setup.body is not None:
        return setup.body
    v, w = setup.vehicle, setup.water
    key = (v, w)
    body = _BODIES.get(key)
    if body is None:
        try:
            body = Body(v.length_m, v.mass_kg, v.cg_from_tail_m, v.pitch_inertia_kgm2, None,
                        w.density_kgm3, w.g_ms2)
        except ValueError as exc:
            raise InputError(f"vehicle: {exc}") from None
        _BODIES[key] = body
    return body


# One Body per vehicle and water: the model tabulates the immersion integrals of
# a shape once per Shape object, which costs more than a whole short run.
_BODIES: dict = {}


def _call_model(model, setup: StudySetup, a0: np.ndarray, w0: np.ndarray, t_end_s: float):
    body = model_body(setup)
    entries = [model.EntryState.from_degrees(setup.speed_ms, setup.slope_deg, float(a), float(w),
                                             nose_height_m=setup.nose_height_m)
               for a, w in zip(a0, w0)]
    hydro = model.HydroModel(wetted=setup.wetted)
    try:
        if len(entries) >= BATCH_MIN_CASES:
            return model.simulate_batch(body, entries, t_end_s=t_end_s, dt_s=setup.dt_s,
                                        hydro=hydro)
        return _stack([model.simulate(body, e, t_end_s=t_end_s, dt_s=setup.dt_s, hydro=hydro)
                       for e in entries], model)
    except ValueError as exc:
        raise InputError(f"entry case: {exc}") from None


#: Below this many cases a loop of the model's single-case path (plain floats)
#: is faster than its numpy batch path, whose cost per step hardly depends on N
#: up to a few hundred cases (measured crossover at dt 1e-3 s, 0.125 s runs:
#: about 20 cases; batch 0.17 s for 10 cases, 0.21 s for 160).
BATCH_MIN_CASES = 24


def _stack(results, model):
    """Single-case results on the same time grid as one BatchResult."""
    t = results[0].t_s
    cols = {k: np.stack([r.columns[k] for r in results]) for k in results[0].columns
            if k != "t_s"}
    events = {k: np.array([r.events[k] for r in results], float) for k in results[0].events}
    meta = dict(results[0].meta)
    meta["y_surface_m"] = np.array([r.meta["y_surface_m"] for r in results], float)
    return model.BatchResult(t, cols, events, meta)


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


# ---------------------------------------------------------------------------
# sweep


@dataclass
class SweepResult:
    setup: StudySetup
    kind: str               # "alpha" or "omega"
    values: list[float]
    t_end_s: float
    cases: CaseSet
    summary: "object"       # pandas DataFrame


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


def run_sweep(setup: StudySetup, kind: str, values: list[float], alpha0_deg: float = 0.0,
              omega0_degs: float = 0.0, t_end_s: float = 0.2) -> SweepResult:
    """The paper's study of alpha0 (``kind="alpha"``) or omega0 (``kind="omega"``).

    values : alpha0 [deg] or omega0 [deg/s]; the other initial condition is fixed.
    All cases are integrated in one call (no progress bar: a few seconds at most).
    """
    if kind not in ("alpha", "omega"):
        raise ValueError(f"unknown sweep kind {kind!r}")
    if not values:
        raise InputError(f"--{kind}: no values to sweep")
    if not (math.isfinite(t_end_s) and 0 < t_end_s <= 5.0):
        raise InputError(f"--t-end: must be in (0, 5] s, got {t_end_s}")
    v = np.asarray(values, float)
    if kind == "alpha":
        a0, w0 = v, np.full_like(v, omega0_degs)
    else:
        a0, w0 = np.full_like(v, alpha0_deg), v
    if np.any(np.abs(a0) >= 90):
        raise InputError(f"--alpha: angles of attack must be within (-90, 90) deg, got {values}")
    cs = simulate_cases(setup, a0, w0, t_end_s)
    return SweepResult(setup=setup, kind=kind, values=list(map(float, values)), t_end_s=t_end_s,
                       cases=cs, summary=summarise(cs))


def _label(kind: str, a0: float, w0: float) -> str:
    return f"α0 = {a0:+g}°" if kind == "alpha" else f"ω0 = {w0:+g}°/s"


def _write_cases_and_summary(out: Path, cs: CaseSet, summary) -> list[Path]:
    """One CSV per case under ``out/cases/`` and ``out/summary.csv``; returns the paths."""
    from pipeline.ioutil import write_csv

    paths = []
    for i in range(cs.n):
        p = out / "cases" / f"{cs.names[i]}.csv"
        write_csv(p, case_frame(cs, i))
        paths.append(p)
    write_csv(out / "summary.csv", summary)
    paths.append(out / "summary.csv")
    return paths


def _plot_cases(cs: CaseSet, labels: list[str]) -> list[dict]:
    idx = cs.overturn_index
    out = []
    for i in range(cs.n):
        full = None
        if math.isfinite(cs.t_full_s[i]):
            full = int(np.argmin(np.abs(cs.t_s - cs.t_full_s[i])))
        out.append({"label": labels[i], "t_s": cs.t_s, "x_m": cs.x_m[i],
                    "depth_m": cs.depth_m[i], "slope_deg": cs.slope_deg[i],
                    "alpha_deg": cs.alpha_deg[i], "omega_degs": cs.omega_degs[i],
                    "overturn_index": int(idx[i]) if idx[i] >= 0 else None,
                    "full_index": full})
    return out


def _provenance(kind: str, params: dict) -> dict:
    from pipeline import __version__

    import matplotlib
    import scipy

    return {"tool": "waterentry", "version": __version__, "command": kind,
            "parameters": params, "numpy": np.__version__, "scipy": scipy.__version__,
            "matplotlib": matplotlib.__version__}


def _provenance_block() -> tuple:
    prov = _provenance("", {})
    return ("p", f"Made by waterentry {prov['version']} (numpy {prov['numpy']}, scipy "
                 f"{prov['scipy']}, matplotlib {prov['matplotlib']}); every parameter is in "
                 "provenance.json beside this page.")


def _clean_out(out: Path, keep: set[str]) -> None:
    """Remove case CSVs of an earlier study in ``out/cases`` that this one does not write."""
    cases = out / "cases"
    if cases.is_dir():
        for p in sorted(cases.glob("*.csv")):
            if p.name not in keep:
                p.unlink()


def write_sweep(out_dir, res: SweepResult) -> list[Path]:
    """Write the CSVs, figures, HTML and PDF of a sweep; returns the paths written."""
    from pipeline import studies_report as rep
    from pipeline.ioutil import write_json

    out = Path(out_dir)
    cs = res.cases
    written = []
    names = {f"{n}.csv" for n in cs.names}
    _clean_out(out, names)
    written += _write_cases_and_summary(out, cs, res.summary)
    labels = [_label(res.kind, a, w) for a, w in zip(cs.alpha0_deg, cs.omega0_degs)]
    prefix = "Initial angle of attack" if res.kind == "alpha" else "Initial pitch rate"
    plot_cases = _plot_cases(cs, labels)
    title = f"Water-entry study: {prefix.lower()} ({res.setup.speed_ms:g} m/s, " \
            f"slope {res.setup.slope_deg:g}°)"
    text = _sweep_blocks(res) + [_provenance_block()]
    pngs = rep.write_pngs_and_pdf(out, title, text,
                                  lambda: rep.case_figures(plot_cases, prefix))
    written += [out / f"{stem}.png" for stem, _ in pngs]
    first = 16 if res.kind == "alpha" else 20
    blocks = text + [("png", f"{prefix}: {rep.caption(stem, first)}", data) for stem, data in pngs]
    rep.write_html(out / "index.html", title, blocks)
    params = {"kind": res.kind, "values": res.values, "t_end_s": res.t_end_s,
              **res.setup.describe()}
    write_json(out / "provenance.json", _provenance("sweep", params))
    written += [out / "index.html", out / "report.pdf", out / "provenance.json"]
    return written


def _sweep_blocks(res: SweepResult) -> list[tuple]:
    s = res.setup
    cols = ["α0 [°]", "ω0 [°/s]", "overturned", "when [s]", "way",
            "full immersion [s]", "final slope [°]", "final α [°]", "final depth [m]",
            "horizontal travel [m]"]
    rows = [[r.alpha0_deg, r.omega0_degs, r.overturned, r.overturn_time_s,
             r.overturn_direction, r.full_immersion_time_s, r.final_slope_deg,
             r.final_alpha_deg, r.final_depth_m, r.horizontal_travel_m]
            for r in res.summary.itertuples(index=False)]
    n_over = int(res.summary["overturned"].sum())
    return [
        ("p", f"Entry at {s.speed_ms:g} m/s with a slope angle of {s.slope_deg:g}°, "
              f"{s.source}, step {s.dt_s:g} s, wetted length {s.wetted}, simulated for "
              f"{res.t_end_s:g} s after the nose touches the water."),
        ("p", "Slope convention: θ below the horizontal direction of travel (nose-down +), "
              "α = θ − γ with γ the path angle of the CG (nose below the velocity +), "
              "ω = dθ/dt. Overturn: θ leaves (0°, 90°) — the nose rises above the horizontal "
              "(up) or pitches past the vertical (down). Marked x on the curves; circles mark "
              "full immersion."),
        ("h2", f"Summary: {n_over} of {len(rows)} cases overturn"),
        ("table", cols, rows),
    ]


def sweep_text(res: SweepResult) -> str:
    lines = [f"{'case':<40} {'overturn':>9} {'t [s]':>7} {'slope_end':>9} {'depth':>7} {'travel':>7}"]
    for r in res.summary.itertuples(index=False):
        t = "" if not r.overturned else f"{r.overturn_time_s:.4f}"
        lines.append(f"{r.case:<40} {r.overturn_direction:>9} {t:>7} {r.final_slope_deg:9.2f} "
                     f"{r.final_depth_m:7.3f} {r.horizontal_travel_m:7.3f}")
    return "\n".join(lines)


# ---------------------------------------------------------------------------
# optimisation (Eq. 26)


@dataclass
class OptimizeResult:
    setup: StudySetup
    alphas_deg: list[float]
    T_s: float
    objective: str
    tol_rads: float
    golden: list[control.SearchResult]
    brent: list[control.SearchResult] | None
    rounds: int
    grids: list[control.UnimodalityCheck] | None
    optimal: CaseSet
    table2: "object"        # pandas DataFrame
    slope_rads_per_deg: float
    warnings: list[str]
    summary: "object"


def objective_batch(setup: StudySetup, alpha0_deg: np.ndarray, omega0_rads: np.ndarray,
                    T_s: float, objective: str = "immersion") -> np.ndarray:
    """Eq. 26 objective U [rad] for N (alpha0, omega0) pairs (one simulation call).

    For the ``"immersion"`` objective the cases are first run to a shorter
    horizon, 1.25 L / V (about 1.25 times the time to full immersion), and only
    those not yet fully immersed are run on to T. With a fixed step the
    trajectory up to any time does not depend on the end time, so this gives
    exactly the values of runs to T.
    """
    a0 = np.atleast_1d(np.asarray(alpha0_deg, float))
    w0 = np.atleast_1d(np.asarray(omega0_rads, float))
    a0, w0 = np.broadcast_arrays(a0, w0)
    names = [str(i) for i in range(a0.size)]
    if objective == "immersion":
        t1 = min(T_s, 1.25 * setup.vehicle.length_m / setup.speed_ms)
        cs = simulate_cases(setup, a0, np.degrees(w0), t1, names=names)
        alpha_full = cs.alpha_full_deg.copy()
        alpha_end = cs.alpha_deg[:, -1].copy()
        late = ~np.isfinite(alpha_full)
        if late.any() and t1 < T_s:
            cs2 = simulate_cases(setup, a0[late], np.degrees(w0[late]), T_s,
                                 names=[names[i] for i in np.flatnonzero(late)])
            alpha_full[late] = cs2.alpha_full_deg
            alpha_end[late] = cs2.alpha_deg[:, -1]
        full = np.isfinite(alpha_full)
        return control.objective_values(np.radians(np.nan_to_num(alpha_full)), full,
                                        np.radians(alpha_end), objective=objective)
    cs = simulate_cases(setup, a0, np.degrees(w0), T_s, names=names)
    return control.objective_values(np.radians(np.nan_to_num(cs.alpha_full_deg)),
                                    np.isfinite(cs.alpha_full_deg),
                                    np.radians(cs.alpha_deg[:, -1]), objective=objective)


_WORKER_SETUP: StudySetup | None = None


def _worker_init(setup: StudySetup) -> None:
    global _WORKER_SETUP
    _WORKER_SETUP = setup


def _worker_objective(job):
    a0, w0, T_s, objective = job
    return objective_batch(_WORKER_SETUP, a0, w0, T_s, objective)


class ObjectivePool:
    """Evaluates :func:`objective_batch` split over ``workers`` processes.

    The cases of one call are cut into contiguous chunks, one per worker; the
    values do not depend on the split (each case is integrated on its own).
    With ``workers <= 1`` everything runs in this process. Use as a context
    manager; create it before starting threads (the workers are forked).
    """

    def __init__(self, setup: StudySetup, workers: int = 1):
        self.setup = setup
        self.workers = max(1, int(workers))
        self._pool = None

    def __enter__(self):
        if self.workers > 1:
            import multiprocessing as mp

            try:
                ctx = mp.get_context("fork")
            except ValueError:  # no fork on this platform: run in-process
                self.workers = 1
            else:
                self._pool = ctx.Pool(self.workers, initializer=_worker_init,
                                      initargs=(self.setup,))
        return self

    def __exit__(self, *exc):
        if self._pool is not None:
            self._pool.terminate()
            self._pool.join()
            self._pool = None
        return False

    def __call__(self, alpha0_deg, omega0_rads, T_s: float, objective: str) -> np.ndarray:
        a0 = np.atleast_1d(np.asarray(alpha0_deg, float))
        w0 = np.atleast_1d(np.asarray(omega0_rads, float))
        if self._pool is None or a0.size < 2:
            return objective_batch(self.setup, a0, w0, T_s, objective)
        k = min(self.workers, a0.size)
        jobs = [(a, w, T_s, objective)
                for a, w in zip(np.array_split(a0, k), np.array_split(w0, k))]
        return np.concatenate(self._pool.map(_worker_objective, jobs))


def default_workers() -> int:
    """Worker processes for the optimisation: the usable cores, at most 2."""
    import os

    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:
        n = os.cpu_count() or 1
    return max(1, min(2, n))


def run_optimize(setup: StudySetup, alphas_deg: list[float], T_s: float = 0.2,
                 objective: str = "immersion", tol_rads: float = control.PAPER_TOL_RADS,
                 grid: int = 41, brent: bool = True, progress: bool = True,
                 workers: int | None = None) -> OptimizeResult:
    """Eq. 26 for each alpha0: golden section and Brent in lockstep, grid check, re-simulation.

    workers : processes sharing each round of evaluations (default
    :func:`default_workers`); the results do not depend on it.
    """
    workers = default_workers() if workers is None else workers
    from pipeline.progress import Progress

    a, b = control.bounds_for_horizon(T_s)
    # golden section: 2 evaluations in Step 1, one per iteration, one at the end
    rounds = None
    if 0 < tol_rads < b - a:
        rounds = 3 + math.ceil(math.log(tol_rads / (b - a)) / math.log(control.GOLDEN_HIGH))
    with ObjectivePool(setup, workers) as pool, \
            Progress(rounds, "Eq. 26 search rounds", enabled=progress) as bar:
        return _run_optimize(setup, alphas_deg, T_s, objective, tol_rads, grid, brent, pool, bar)


def _run_optimize(setup, alphas_deg, T_s, objective, tol_rads, grid, brent, pool, bar):
    import pandas as pd

    if not alphas_deg:
        raise InputError("--alpha: no angles of attack given")
    if any(abs(a) >= 90 for a in alphas_deg):
        raise InputError(f"--alpha: angles of attack must be within (-90, 90) deg, got {alphas_deg}")
    a, b = control.bounds_for_horizon(T_s)
    n = len(alphas_deg)
    alphas = np.asarray(alphas_deg, float)

    def U_batch(lanes: np.ndarray, xs: np.ndarray) -> np.ndarray:
        bar.update()
        return pool(alphas[lanes % n], xs, T_s, objective)

    searches = [lambda U: control.golden_section(U, a, b, tol=tol_rads)] * n
    if brent:
        searches += [lambda U: control.brent_bounded(U, a, b, xatol=min(1e-5, tol_rads / 10))] * n
    results, rounds = control.lockstep(searches, U_batch)
    golden = results[:n]
    brents = results[n:] if brent else None

    notes: list[str] = []
    grids = None
    if grid:
        xs = np.linspace(a, b, grid)
        A = np.repeat(alphas, grid)
        X = np.tile(xs, n)
        U = pool(A, X, T_s, objective).reshape(n, grid)
        grids = []
        for i in range(n):
            mins = control.local_minima(U[i])
            chk = control.UnimodalityCheck(x=xs, U=U[i], local_minima=mins,
                                           unimodal=bool(mins.size == 1),
                                           x_best=float(xs[int(np.argmin(U[i]))]))
            grids.append(chk)
            if not chk.unimodal:
                msg = (f"alpha0 = {alphas[i]:+g} deg: the objective has {mins.size} local minima "
                       f"on a {grid}-point grid of [{a:.4f}, {b:.4f}] rad/s "
                       f"(at {', '.join(f'{xs[j]:.3f}' for j in mins)}); the golden section "
                       "may have found a local one")
                notes.append(msg)
                warnings.warn(msg, stacklevel=2)
            lo, hi = chk.bracket()
            if not (lo - 1e-12 <= golden[i].x <= hi + 1e-12) and chk.unimodal:
                msg = (f"alpha0 = {alphas[i]:+g} deg: golden-section optimum {golden[i].x:.4f} rad/s "
                       f"lies outside the grid's best bracket [{lo:.4f}, {hi:.4f}]")
                notes.append(msg)
                warnings.warn(msg, stacklevel=2)

    w_opt = np.array([g.x for g in golden])
    optimal = simulate_cases(setup, alphas, np.degrees(w_opt), T_s,
                             names=[f"optimal_alpha0_{x:+g}deg" for x in alphas])
    rows = []
    for i in range(n):
        pw = paper_omega_project(alphas[i])
        rows.append({
            "alpha0_deg": alphas[i],
            "omega_opt_rads": golden[i].x,
            "omega_opt_degs": math.degrees(golden[i].x),
            "omega_brent_rads": brents[i].x if brents else math.nan,
            "golden_minus_brent_rads": golden[i].x - brents[i].x if brents else math.nan,
            "objective_deg": math.degrees(golden[i].fun),
            "alpha_full_deg": optimal.alpha_full_deg[i],
            "full_immersion_time_s": optimal.t_full_s[i],
            "alpha_T_deg": optimal.alpha_deg[i, -1],
            "paper_alpha0_deg": -alphas[i] if math.isfinite(pw) else math.nan,
            "paper_omega_rads": -pw if math.isfinite(pw) else math.nan,
            "paper_omega_project_rads": pw,
            "minus_paper_rads": golden[i].x - pw,
            "golden_nfev": golden[i].nfev,
            "brent_nfev": brents[i].nfev if brents else 0,
            "grid_unimodal": grids[i].unimodal if grids else None,
        })
    table2 = pd.DataFrame(rows)
    slope, _ = least_squares_slope(alphas, w_opt)
    summary = summarise(optimal)
    return OptimizeResult(setup=setup, alphas_deg=list(map(float, alphas_deg)), T_s=T_s,
                          objective=objective, tol_rads=tol_rads, golden=golden, brent=brents,
                          rounds=rounds, grids=grids, optimal=optimal, table2=table2,
                          slope_rads_per_deg=slope, warnings=notes, summary=summary)


def paper_slope_project() -> float:
    """Least-squares d(omega*)/d(alpha0) of Table 2 mapped [(rad/s)/deg] (= the paper's)."""
    t = paper_table2_project()
    return least_squares_slope([x for x, _ in t], [y for _, y in t])[0]


def write_optimize(out_dir, res: OptimizeResult) -> list[Path]:
    """Write table2.csv, the grid, case CSVs, figures, HTML and PDF of an optimisation."""
    import pandas as pd

    from pipeline import studies_report as rep
    from pipeline.ioutil import write_csv, write_json

    out = Path(out_dir)
    cs = res.optimal
    written = []
    _clean_out(out, {f"{n}.csv" for n in cs.names})
    write_csv(out / "table2.csv", res.table2)
    written.append(out / "table2.csv")
    if res.grids:
        g = pd.DataFrame({
            "alpha0_deg": np.repeat(res.alphas_deg, res.grids[0].x.size),
            "omega0_rads": np.concatenate([c.x for c in res.grids]),
            "objective_deg": np.degrees(np.concatenate([c.U for c in res.grids])),
        })
        write_csv(out / "objective_grid.csv", g)
        written.append(out / "objective_grid.csv")
    written += _write_cases_and_summary(out, cs, res.summary)
    labels = [f"α0 = {a:+g}°, ω0* = {g.x:+.4f} rad/s" for a, g in zip(res.alphas_deg, res.golden)]
    plot_cases = _plot_cases(cs, labels)
    grids = None
    if res.grids:
        grids = [{"label": f"α0 = {a:+g}°", "omega_rads": c.x, "U_deg": np.degrees(c.U),
                  "omega_opt_rads": g.x}
                 for a, c, g in zip(res.alphas_deg, res.grids, res.golden)]

    def make_figures():
        figs = rep.case_figures(plot_cases, "Optimal initial pitch rate")
        if grids:
            figs.append(("objective", rep.objective_figure(
                grids, "Eq. 26 objective on the unimodality grid")))
        return figs

    title = (f"Optimal initial pitch rate (Eq. 26), {res.setup.speed_ms:g} m/s, "
             f"slope {res.setup.slope_deg:g}°")
    text = _optimize_blocks(res) + [_provenance_block()]
    pngs = rep.write_pngs_and_pdf(out, title, text, make_figures)
    written += [out / f"{stem}.png" for stem, _ in pngs]
    blocks = text + [("png", f"Optimal initial pitch rate: {rep.caption(stem, 24)}", data)
                     for stem, data in pngs]
    rep.write_html(out / "index.html", title, blocks)
    params = {"alphas_deg": res.alphas_deg, "T_s": res.T_s, "objective": res.objective,
              "tol_rads": res.tol_rads, "grid": int(res.grids[0].x.size) if res.grids else 0,
              "brent": res.brent is not None, **res.setup.describe()}
    write_json(out / "provenance.json", _provenance("optimize", params))
    written += [out / "index.html", out / "report.pdf", out / "provenance.json"]
    return written


def _optimize_blocks(res: OptimizeResult) -> list[tuple]:
    s = res.setup
    a, b = control.bounds_for_horizon(res.T_s)
    obj = ("|α| at full immersion" if res.objective == "immersion" else f"|α| at T = {res.T_s:g} s")
    cols = ["α0 [°]", "ω0* golden [rad/s]", "ω0* Brent [rad/s]", "golden − Brent [rad/s]",
            "U(ω0*) [°]", "full immersion [s]", "paper (mapped) [rad/s]", "− paper [rad/s]",
            "unimodal grid"]
    rows = [[r.alpha0_deg, r.omega_opt_rads, r.omega_brent_rads, r.golden_minus_brent_rads,
             r.objective_deg, r.full_immersion_time_s, r.paper_omega_project_rads,
             r.minus_paper_rads, r.grid_unimodal]
            for r in res.table2.itertuples(index=False)]
    blocks = [
        ("p", f"Entry at {s.speed_ms:g} m/s with a slope angle of {s.slope_deg:g}°, {s.source}, "
              f"step {s.dt_s:g} s, wetted length {s.wetted}. Objective U(ω0) = {obj}; search "
              f"interval [−π/T, π/T] = [{a:.4f}, {b:.4f}] rad/s with T = {res.T_s:g} s; "
              f"golden section to {res.tol_rads:g} rad/s, {res.rounds} batched rounds."),
        ("p", "Slope convention (α > 0 nose below the velocity, ω > 0 nose-down). The paper's "
              "Table 2 uses the opposite signs for both; its values appear here mapped, "
              "(α, ω) → (−α, −ω)."),
        ("h2", "Table 2"),
        ("table", cols, rows),
        ("p", f"d(ω0*)/d(α0) by least squares: {res.slope_rads_per_deg:.4f} (rad/s)/° "
              f"(paper: {paper_slope_project():.4f}, same sign in both conventions)."),
    ]
    for w in res.warnings:
        blocks.append(("warn", "Warning: " + w))
    return blocks


def optimize_text(res: OptimizeResult) -> str:
    lines = [f"{'alpha0':>7} {'golden':>10} {'brent':>10} {'|diff|':>9} {'U [deg]':>9} "
             f"{'paper':>9} {'-paper':>8}"]
    for r in res.table2.itertuples(index=False):
        lines.append(f"{r.alpha0_deg:7.2f} {r.omega_opt_rads:10.5f} {r.omega_brent_rads:10.5f} "
                     f"{abs(r.golden_minus_brent_rads):9.2e} {r.objective_deg:9.5f} "
                     f"{r.paper_omega_project_rads:9.4f} {r.minus_paper_rads:8.4f}")
    lines.append(f"slope d(omega*)/d(alpha0) = {res.slope_rads_per_deg:.4f} (rad/s)/deg "
                 f"(paper {paper_slope_project():.4f}); {res.rounds} batched rounds")
    return "\n".join(lines)
