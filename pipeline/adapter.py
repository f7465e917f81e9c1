"""From a run's configuration to the objects of the model: the one adapter.

Stages, commands and studies build their model objects here, so the same
run is always the same Body, shape, HydroModel, entry state and sensor
station, with the same checks:

- :func:`read_shape_csv`: a contour table (``x_m, r_m``) -> :class:`~pipeline.model.Shape`;
- :func:`make_body`: [vehicle] + [water] -> :class:`~pipeline.model.Body`; a shape
  table must end at ``length_m``;
- :func:`entry_state`: an entry-state mapping (entry_state.json,
  ``[reference.entry_state]``) -> :class:`~pipeline.model.EntryState`; every
  value finite, ``alpha_deg`` (when given) consistent with theta and the
  velocity direction;
- :func:`hydro_model`, :func:`read_coefficient_csv`: the hydrodynamic choices;
- :func:`read_fit_coefficients`, :func:`run_coefficients`: the named coefficients of
  a ``waterentry fit`` result named by ``[model] coefficients``;
- :func:`sensor_station`: where the loads are evaluated;
- :func:`model_inputs`: the JSON-able configuration slice a simulation depends on.

The CSV formats are in docs/model.md. Errors name the file and the problem.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from pipeline.config import RunConfig, Vehicle, Water
from pipeline.errors import ConfigError, InputError
from pipeline.model import Body, CoefficientTable, EntryState, HydroModel, Shape
from pipeline.model.named import coefficient, with_coefficients
from pipeline.tables import read_csv, read_numeric_csv

ALPHA_MATCH_DEG = 0.1      # issue 2: alpha_deg given beside theta and the velocity must agree
ENTRY_KEYS = ("vx_ms", "vy_ms", "omega_degs", "theta_deg")
COEFFICIENT_COLUMNS = ("speed_ms", "alpha_deg", "cd_m2", "cl_m2", "mz_m3")

# One Body per shape-less vehicle and water: the model tabulates the immersion
# integrals of a shape once per Shape object, which costs more than a whole
# short run (the studies build many cases of one vehicle).
_BODIES: dict = {}


def read_shape_csv(path: Path) -> Shape:
    """A body contour CSV (columns ``x_m, r_m``: station from the tail and radius,
    in metres) -> :class:`pipeline.model.Shape`. The first two columns are used."""
    header, rows = read_numeric_csv(path, "shape table")
    if len(header) < 2 or any(len(row) < 2 for row in rows):
        raise InputError(f"{path}: shape table needs two columns x_m, r_m")
    x = [row[0] for row in rows]
    r = [row[1] for row in rows]
    try:
        return Shape.from_table(np.asarray(x), np.asarray(r), name=Path(path).stem)
    except ValueError as exc:
        raise InputError(f"{path}: {exc}") from None


def read_coefficient_csv(path: Path) -> CoefficientTable:
    """A viscous coefficient table CSV -> :class:`pipeline.model.CoefficientTable`.

    Columns ``speed_ms, alpha_deg, cd_m2, cl_m2, mz_m3`` (long format, one row
    per grid point of a full speed x alpha grid, alpha from 0 to 90 deg),
    VISCOUS PARTS ONLY (docs/model.md).
    """
    df = read_csv(path, "coefficient table", COEFFICIENT_COLUMNS)
    try:
        cols = [df[c].to_numpy(float) for c in COEFFICIENT_COLUMNS]
    except ValueError:
        raise InputError(f"{path}: coefficient table holds non-numeric values") from None
    try:
        return CoefficientTable.from_rows(*cols, source=Path(path).name)
    except ValueError as exc:
        raise InputError(f"{path}: {exc}") from None


def make_body(vehicle: Vehicle, water: Water, where: str = "vehicle") -> Body:
    """:class:`pipeline.model.Body` of a vehicle in water (its shape table when it has one).

    ``where`` names the configuration in error messages (a run.toml).
    """
    key = (vehicle, water)
    if vehicle.shape_csv is None and key in _BODIES:
        return _BODIES[key]
    shape = None
    if vehicle.shape_csv is not None:
        shape = read_shape_csv(vehicle.shape_csv)
        if abs(shape.length_m - vehicle.length_m) > 1e-6 * vehicle.length_m:
            raise ConfigError(f"{where}: [vehicle] shape_csv ends at x = {shape.length_m:g} m "
                              f"but length_m is {vehicle.length_m:g} m")
    try:
        body = Body(vehicle.length_m, vehicle.mass_kg, vehicle.cg_from_tail_m,
                    vehicle.pitch_inertia_kgm2, shape, water.density_kgm3, water.g_ms2)
    except ValueError as exc:
        raise ConfigError(f"{where}: [vehicle] {exc}") from None
    if shape is None:
        _BODIES[key] = body
    return body


def run_body(cfg: RunConfig) -> Body:
    """The run's Body, from its [vehicle] and [water]."""
    return make_body(cfg.vehicle, cfg.water, str(cfg.path))


def vision_camera(cfg: RunConfig, name: str):
    """The tracker's :class:`pipeline.vision.camera.CameraModel` of ``[camera.<name>]``:
    its view and the run's body (the shape table checked as for the model)."""
    # imported here: loading pipeline.vision loads OpenCV, which a simulation never needs
    from pipeline.vision.camera import CameraModel

    cam = cfg.camera(name)
    body = run_body(cfg)
    scale, origin, fix = cam.mm_per_px, cam.origin_px, None
    if cam.calibration is not None:
        view = rectified(cam.calibration)
        scale, origin, fix = view.mm_per_px, view.origin_px, view
    return CameraModel(name=cam.name, mm_per_px=scale, origin_px=origin,
                       water_line_y_mm=cam.water_line_y_mm, fps=cam.fps, t0_s=cam.t0_s,
                       sample_every=cam.sample_every, travel=cam.travel, shape=body.shape,
                       cg_from_tail_m=cfg.vehicle.cg_from_tail_m, length_m=cfg.vehicle.length_m,
                       rectify=fix)


_VIEWS: dict = {}


def rectified(calibration: Path):
    """The rectified view of a calibration file (built once per file and content)."""
    from pipeline.vision.calibrate import load_calibration, rectified_view

    path = Path(calibration)
    try:
        key = (str(path.resolve()), path.stat().st_mtime_ns, path.stat().st_size)
    except OSError:
        key = None
    if key not in _VIEWS:
        cal, _ = load_calibration(path)
        _VIEWS.clear()
        _VIEWS[key] = rectified_view(cal)
    return _VIEWS[key]


def camera_scale_mm_per_px(cfg: RunConfig, name: str) -> float:
    """The scale of a camera's measured view [mm/px] (the rectified one when calibrated)."""
    cam = cfg.camera(name)
    return cam.mm_per_px if cam.calibration is None else rectified(cam.calibration).mm_per_px


def entry_state(es: dict, where: str) -> EntryState:
    """:class:`pipeline.model.EntryState` from entry-state keys (entry_state.json).

    Required: vx_ms, vy_ms (downward positive), omega_degs, theta_deg; all finite.
    Optional alpha_deg must equal theta - atan2(vy, vx) within 0.1 deg.
    ``where`` names the source in error messages.
    """
    if not isinstance(es, dict):
        raise InputError(f"{where}: the entry state must be a JSON object")
    missing = [k for k in ENTRY_KEYS if k not in es]
    if missing:
        raise InputError(f"{where}: entry state lacks {', '.join(missing)}")
    vals = {}
    for k in (*ENTRY_KEYS, "alpha_deg", "x_mm", "y_mm"):
        if k not in es:
            continue
        v = es[k]
        if isinstance(v, np.floating):
            v = float(v)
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


def hydro_model(wetted: str, viscous: str = "strip",
                table: CoefficientTable | None = None, entry_model: str = "geometric",
                base_term: bool = False) -> HydroModel:
    """The hydrodynamic choices: wetted-length model, viscous loads and their
    table, the entry model of the nose and the base term after full immersion."""
    return HydroModel(wetted=wetted, viscous=viscous, table=table, entry_model=entry_model,
                      base_term=base_term)


def run_hydro(cfg: RunConfig) -> HydroModel:
    """The run's HydroModel ([simulation] wetted, entry_model, base_term; strip viscous
    loads; the named coefficients of [model] coefficients, the defaults otherwise)."""
    s = cfg.simulation
    hydro = hydro_model(s.wetted, entry_model=s.entry_model, base_term=s.base_term)
    values = run_coefficients(cfg)
    return with_coefficients(hydro, values) if values else hydro


_FITS: dict = {}


def read_fit_coefficients(path: Path) -> dict[str, float]:
    """The identifiable coefficients of a ``waterentry fit`` result (fit.json):
    {name: value}. InputError naming the file when it is not one."""
    from pipeline.ioutil import read_json

    path = Path(path)
    try:
        key = (str(path.resolve()), path.stat().st_mtime_ns, path.stat().st_size)
    except OSError:
        raise InputError(f"{path}: fit result not found ([model] coefficients)") from None
    if key in _FITS:
        return dict(_FITS[key])
    doc = read_json(path, "fit result")
    coefs = doc.get("coefficients") if isinstance(doc, dict) else None
    if not isinstance(coefs, dict):
        raise InputError(f"{path}: not a fit result (no 'coefficients' object)")
    out = {}
    for name, c in coefs.items():
        try:
            named = coefficient(name)
            if not isinstance(c, dict) or "identifiable" not in c:
                raise ValueError(f"coefficient {name} lacks 'identifiable'")
            if c["identifiable"]:
                out[name] = named.check(c.get("value"))
        except ValueError as exc:
            raise InputError(f"{path}: {exc}") from None
    _FITS[key] = dict(out)
    return out


def run_coefficients(cfg: RunConfig) -> dict[str, float]:
    """The named coefficients the run's [model] sets: {name: value} (empty: the defaults)."""
    if cfg.model.coefficients is None:
        return {}
    return read_fit_coefficients(cfg.model.coefficients)


def sensor_station(cfg: RunConfig) -> float | None:
    """Accelerometer station [m from the tail]; None (the CG) without [accelerometer]."""
    return None if cfg.accelerometer is None else cfg.accelerometer.sensor_from_tail_m


def model_inputs(cfg: RunConfig) -> dict:
    """The configuration slice a simulation of the run depends on (JSON-able)."""
    v = cfg.vehicle
    return {
        "vehicle": {"length_m": v.length_m, "mass_kg": v.mass_kg,
                    "cg_from_tail_m": v.cg_from_tail_m,
                    "pitch_inertia_kgm2": v.pitch_inertia_kgm2,
                    "shape_csv": None if v.shape_csv is None else v.shape_csv.name},
        "water": {"density_kgm3": cfg.water.density_kgm3, "g_ms2": cfg.water.g_ms2},
        "simulation": dataclasses.asdict(cfg.simulation),
        "sensor_from_tail_m": sensor_station(cfg),
        **({"coefficients": run_coefficients(cfg)} if cfg.model.coefficients is not None else {}),
    }
