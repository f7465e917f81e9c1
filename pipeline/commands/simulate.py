"""Simulate a water entry from an entry state and write sim.csv.

waterentry simulate --run RUN.toml (--state entry_state.json |
    --speed V --slope DEG --alpha DEG --omega DEG_S) [--t-end 0.15] [--dt 1e-4]
    [--wetted geometric|axial] [--viscous strip|table|none] [--coefficients CSV]
    --out sim.csv

The body, the water and the accelerometer station come from the run's
run.toml; the entry state from entry_state.json (keys vx_ms, vy_ms downward
positive, omega_degs, theta_deg, optional alpha_deg checked against theta and
the velocity direction) or from the four options. sim.csv columns, in this
order, then any others: t_s, x_m, y_m, theta_deg, alpha_deg, omega_degs, u_ms,
w_ms, immersed_m, axial_g, radial_g (docs/model.md).

This module is also the adapter between the configuration objects and the
pure model: :func:`body_from_config`, :func:`entry_from_mapping`,
:func:`read_shape_csv` and :func:`read_coefficient_csv` (the CSV formats are in
docs/model.md).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

ALPHA_MATCH_DEG = 0.1      # issue 2: alpha_deg given beside theta and the velocity must agree
COEFFICIENT_COLUMNS = ("speed_ms", "alpha_deg", "cd_m2", "cl_m2", "mz_m3")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--run", required=True, metavar="RUN.toml",
                   help="run configuration (or the run folder holding run.toml)")
    p.add_argument("--state", metavar="JSON", help="entry_state.json")
    p.add_argument("--speed", type=float, metavar="V", help="entry speed [m/s]")
    p.add_argument("--slope", type=float, metavar="DEG",
                   help="slope below the horizontal direction of travel [deg], nose down > 0")
    p.add_argument("--alpha", type=float, metavar="DEG",
                   help="angle of attack, theta - path angle [deg] (nose below the velocity > 0)")
    p.add_argument("--omega", type=float, metavar="DEG_S",
                   help="pitch rate d theta/dt [deg/s] (nose down > 0)")
    p.add_argument("--t-end", type=float, default=None, metavar="S",
                   help="end time [s] (default: the run's [simulation] t_end_s, 0.15)")
    p.add_argument("--dt", type=float, default=None, metavar="S",
                   help="RK4 time step [s] (default: the run's [simulation] dt_s, 1e-4)")
    p.add_argument("--wetted", choices=("geometric", "axial"), default=None,
                   help="wetted length: geometric (axis crossing the surface) or axial "
                        "(the paper's dx_a = u dt); default: the run's [simulation] wetted")
    p.add_argument("--viscous", choices=("strip", "table", "none"), default=None,
                   help="viscous loads: strip (default), table (Eqs. 15-18) or none")
    p.add_argument("--coefficients", metavar="CSV",
                   help="viscous-only coefficient table (docs/model.md); implies --viscous table")
    p.add_argument("--out", required=True, metavar="sim.csv", help="output CSV")


# ---------------------------------------------------------------------------
# configuration -> model objects
# ---------------------------------------------------------------------------

def _read_csv(path: Path, what: str):
    import pandas as pd

    from pipeline.errors import InputError
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: {what} not found")
    try:
        df = pd.read_csv(path)
    except Exception as exc:  # pandas raises several types for unreadable text
        raise InputError(f"{path}: {what} is not a readable CSV ({type(exc).__name__})") from None
    if df.empty:
        raise InputError(f"{path}: {what} is empty")
    return df


def read_shape_csv(path: Path):
    """A body contour CSV (columns ``x_m, r_m``: station from the tail and radius,
    in metres) -> :class:`pipeline.model.Shape`. The first two columns are used."""
    import numpy as np

    from pipeline.errors import InputError
    from pipeline.model import Shape
    df = _read_csv(path, "shape table")
    if df.shape[1] < 2:
        raise InputError(f"{path}: shape table needs two columns x_m, r_m")
    try:
        x = df.iloc[:, 0].to_numpy(float)
        r = df.iloc[:, 1].to_numpy(float)
    except ValueError:
        raise InputError(f"{path}: shape table holds non-numeric values") from None
    try:
        return Shape.from_table(np.asarray(x), np.asarray(r), name=Path(path).stem)
    except ValueError as exc:
        raise InputError(f"{path}: {exc}") from None


def read_coefficient_csv(path: Path):
    """A viscous coefficient table CSV -> :class:`pipeline.model.CoefficientTable`.

    Columns ``speed_ms, alpha_deg, cd_m2, cl_m2, mz_m3`` (long format, one row
    per grid point of a full speed x alpha grid, alpha from 0 to 90 deg),
    VISCOUS PARTS ONLY (docs/model.md).
    """
    from pipeline.errors import InputError
    from pipeline.model import CoefficientTable
    df = _read_csv(path, "coefficient table")
    missing = [c for c in COEFFICIENT_COLUMNS if c not in df.columns]
    if missing:
        raise InputError(f"{path}: coefficient table lacks column(s) {', '.join(missing)}")
    try:
        cols = [df[c].to_numpy(float) for c in COEFFICIENT_COLUMNS]
    except ValueError:
        raise InputError(f"{path}: coefficient table holds non-numeric values") from None
    try:
        return CoefficientTable.from_rows(*cols, source=Path(path).name)
    except ValueError as exc:
        raise InputError(f"{path}: {exc}") from None


def body_from_config(cfg):
    """:class:`pipeline.model.Body` from a RunConfig's [vehicle] and [water]."""
    from pipeline.errors import ConfigError
    from pipeline.model import Body
    v = cfg.vehicle
    shape = read_shape_csv(v.shape_csv) if v.shape_csv is not None else None
    if shape is not None and abs(shape.length_m - v.length_m) > 1e-6 * v.length_m:
        raise ConfigError(f"{cfg.path}: [vehicle] shape_csv ends at x = {shape.length_m:g} m "
                          f"but length_m is {v.length_m:g} m")
    try:
        return Body(v.length_m, v.mass_kg, v.cg_from_tail_m, v.pitch_inertia_kgm2, shape,
                    cfg.water.density_kgm3, cfg.water.g_ms2)
    except ValueError as exc:
        raise ConfigError(f"{cfg.path}: [vehicle] {exc}") from None


def entry_from_mapping(es: dict, where: str):
    """:class:`pipeline.model.EntryState` from entry-state keys (entry_state.json).

    Required: vx_ms, vy_ms (downward positive), omega_degs, theta_deg; all finite.
    Optional alpha_deg must equal theta - atan2(vy, vx) within 0.1 deg.
    ``where`` names the source in error messages.
    """
    from pipeline.errors import InputError
    from pipeline.model import EntryState
    if not isinstance(es, dict):
        raise InputError(f"{where}: the entry state must be a JSON object")
    missing = [k for k in ("vx_ms", "vy_ms", "omega_degs", "theta_deg") if k not in es]
    if missing:
        raise InputError(f"{where}: entry state lacks {', '.join(missing)}")
    vals = {}
    for k in ("vx_ms", "vy_ms", "omega_degs", "theta_deg", "alpha_deg", "x_mm", "y_mm"):
        if k not in es:
            continue
        v = es[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(f"{where}: {k} must be a finite number, got {v!r}")
        vals[k] = float(v)
    if math.hypot(vals["vx_ms"], vals["vy_ms"]) <= 0:
        raise InputError(f"{where}: the entry velocity is zero")
    entry = EntryState(vals["vx_ms"], vals["vy_ms"], math.radians(vals["theta_deg"]),
                       math.radians(vals["omega_degs"]))
    if "alpha_deg" in vals:
        implied = math.degrees(entry.alpha_rad)
        d = (vals["alpha_deg"] - implied + 180.0) % 360.0 - 180.0
        if abs(d) > ALPHA_MATCH_DEG:
            raise InputError(f"{where}: alpha_deg {vals['alpha_deg']:g} disagrees with theta_deg "
                             f"and the velocity direction (theta - gamma = {implied:.3f} deg)")
    return entry


def hydro_from_options(wetted: str, viscous: str | None, coefficients: str | None):
    from pipeline.errors import InputError
    from pipeline.model import HydroModel
    table = None
    if coefficients is not None:
        if viscous not in (None, "table"):
            raise InputError(f"--coefficients needs --viscous table, got --viscous {viscous}")
        table = read_coefficient_csv(Path(coefficients))
        viscous = "table"
    return HydroModel(wetted=wetted, viscous=viscous or "strip", table=table)


def run(args) -> int:
    from pipeline.config import load_run
    from pipeline.errors import InputError, ModelError
    from pipeline.ioutil import read_json, write_csv
    from pipeline.model import EntryState, simulate

    cfg = load_run(args.run)
    four = (args.speed, args.slope, args.alpha, args.omega)
    if args.state is not None and any(v is not None for v in four):
        raise InputError("give either --state or --speed/--slope/--alpha/--omega, not both")
    if args.state is not None:
        path = Path(args.state)
        entry = entry_from_mapping(read_json(path, "entry state"), str(path))
    else:
        names = ("--speed", "--slope", "--alpha", "--omega")
        missing = [n for n, v in zip(names, four) if v is None]
        if missing:
            raise InputError(f"give --state or all of --speed --slope --alpha --omega "
                             f"(missing {' '.join(missing)})")
        for n, v in zip(names, four):
            if not math.isfinite(v):
                raise InputError(f"{n} must be finite, got {v}")
        if args.speed <= 0:
            raise InputError(f"--speed must be > 0, got {args.speed:g}")
        entry = EntryState.from_degrees(args.speed, args.slope, args.alpha, args.omega)
    t_end = cfg.simulation.t_end_s if args.t_end is None else args.t_end
    dt = cfg.simulation.dt_s if args.dt is None else args.dt
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"--dt must be > 0, got {dt:g}")
    if not (math.isfinite(t_end) and t_end > 0):
        raise InputError(f"--t-end must be > 0, got {t_end:g}")
    if dt > t_end:
        raise InputError(f"--dt ({dt:g} s) must not exceed --t-end ({t_end:g} s)")
    wetted = args.wetted or cfg.simulation.wetted
    hydro = hydro_from_options(wetted, args.viscous, args.coefficients)
    body = body_from_config(cfg)
    sensor = None if cfg.accelerometer is None else cfg.accelerometer.sensor_from_tail_m
    try:
        res = simulate(body, entry, t_end_s=t_end, dt_s=dt, hydro=hydro, sensor_from_tail_m=sensor)
    except ValueError as exc:
        raise InputError(f"{cfg.path}: {exc}") from None
    df = res.to_frame()
    if df.empty or not df.notna().all(axis=None):
        raise ModelError("the simulation produced no or non-finite records")
    write_csv(args.out, df)
    ev = res.events

    def fmt(v):
        return "none" if math.isnan(v) else f"{v:.4f} s"
    print(f"simulated {t_end:g} s at dt {dt:g} s ({wetted} wetted length, "
          f"{hydro.viscous} viscous loads): contact {fmt(ev['t_contact_s'])}, "
          f"full immersion {fmt(ev['t_full_s'])}, overturn {fmt(ev['t_overturn_s'])}; "
          f"wrote {args.out}")
    return 0
