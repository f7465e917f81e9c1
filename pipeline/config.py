"""run.toml -> typed, validated configuration objects.

A run folder holds one experiment run: ``run.toml`` plus the files it names
(videos, the accelerometer log, reference tables). Paths in ``run.toml`` are
relative to the folder that holds it. The keys are documented in
``docs/formats.md``; they are a contract other tools rely on.

Every check raises :class:`pipeline.errors.ConfigError` with a one-line
message of the form ``"<file>: [section] key: problem"``.
"""

from __future__ import annotations

import math
import tomllib
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pipeline.errors import ConfigError
from pipeline.model.bodies import ENTRY_MODELS

from pipeline.constants import G0  # standard gravity [m/s^2]: loads in g (re-exported)


@dataclass(frozen=True)
class Vehicle:
    length_m: float
    mass_kg: float
    cg_from_tail_m: float
    pitch_inertia_kgm2: float
    shape_csv: Path | None = None


@dataclass(frozen=True)
class Water:
    density_kgm3: float = 1000.0
    g_ms2: float = 9.81


@dataclass(frozen=True)
class Camera:
    name: str
    video: Path
    fps: float
    sample_every: int
    mm_per_px: float | None          # None with a calibration (the rectified view's)
    origin_px: tuple[float, float] | None
    travel: int
    water_line_y_mm: float
    t0_s: float
    calibration: Path | None = None  # a `waterentry calibrate` file, instead of the two above


@dataclass(frozen=True)
class Accelerometer:
    mcap: Path
    topic: str
    sensor_from_tail_m: float
    cfc: int | None = None
    entry_log_time_ns: int | None = None   # log_time of the water entry, if known
    time_base: str = "run"                 # "run" (metadata/entry_log_time_ns) or "onset"


@dataclass(frozen=True)
class Reference:
    table: Path | None = None
    peak_radial_g: float | None = None
    peak_time_s: float | None = None
    entry_state: dict[str, float] | None = None
    source: str = ""


@dataclass(frozen=True)
class Simulation:
    dt_s: float = 1e-4
    t_end_s: float = 0.15
    wetted: str = "geometric"
    entry_model: str = "geometric"
    base_term: bool = False


@dataclass(frozen=True)
class Model:
    """[model]: where the run's named model coefficients come from.

    coefficients : a fit result (``waterentry fit``'s fit.json) whose
        identifiable coefficients replace the defaults; None: every default.
    """

    coefficients: Path | None = None


@dataclass(frozen=True)
class RunConfig:
    path: Path
    name: str
    description: str
    synthetic: bool
    vehicle: Vehicle
    water: Water
    cameras: dict[str, Camera]
    accelerometer: Accelerometer | None
    reference: Reference
    simulation: Simulation
    tolerances: dict[str, float] = field(default_factory=dict)
    raw: dict[str, Any] = field(default_factory=dict, repr=False)
    model: Model = field(default_factory=Model)

    @property
    def root(self) -> Path:
        """The run folder (the folder holding run.toml)."""
        return self.path.parent

    def camera(self, name: str) -> Camera:
        try:
            return self.cameras[name]
        except KeyError:
            raise ConfigError(f"{self.path}: no [camera.{name}] section") from None

    def require_accelerometer(self) -> Accelerometer:
        if self.accelerometer is None:
            raise ConfigError(f"{self.path}: no [accelerometer] section")
        return self.accelerometer


_KNOWN = {
    "run": {"name", "description", "synthetic"},
    "vehicle": {"length_m", "mass_kg", "cg_from_tail_m", "pitch_inertia_kgm2", "shape_csv"},
    "water": {"density_kgm3", "g_ms2"},
    "camera": {"video", "fps", "sample_every", "mm_per_px", "origin_px", "calibration", "travel",
               "water_line_y_mm", "t0_s"},
    "accelerometer": {"mcap", "topic", "sensor_from_tail_m", "cfc", "entry_log_time_ns",
                      "time_base"},
    "reference": {"table", "peak_radial_g", "peak_time_s", "entry_state", "source"},
    "simulation": {"dt_s", "t_end_s", "wetted", "entry_model", "base_term"},
    "model": {"coefficients"},
    "tolerances": None,  # free-form: name -> number
    "truth": None,  # synthetic runs: where the ground truth lives
}
ENTRY_STATE_KEYS = ("vx_ms", "vy_ms", "omega_degs", "theta_deg")


class _Reader:
    def __init__(self, path: Path):
        self.path = path

    def fail(self, where: str, msg: str):
        raise ConfigError(f"{self.path}: [{where}] {msg}")

    def section(self, doc: dict, name: str, required: bool = True) -> dict | None:
        sec = doc.get(name)
        if sec is None:
            if required:
                raise ConfigError(f"{self.path}: missing section [{name}]")
            return None
        if not isinstance(sec, dict):
            raise ConfigError(f"{self.path}: [{name}] must be a table")
        return sec

    def number(self, sec: dict, where: str, key: str, default: float | None = None,
               positive: bool = False, required: bool = True) -> float | None:
        if key not in sec:
            if default is not None or not required:
                return default
            self.fail(where, f"missing key '{key}'")
        v = sec[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.fail(where, f"{key} must be a number, got {v!r}")
        v = float(v)
        if not math.isfinite(v):
            self.fail(where, f"{key} must be finite, got {v}")
        if positive and v <= 0:
            self.fail(where, f"{key} must be > 0, got {v:g}")
        return v

    def string(self, sec: dict, where: str, key: str, default: str | None = None) -> str:
        if key not in sec:
            if default is not None:
                return default
            self.fail(where, f"missing key '{key}'")
        v = sec[key]
        if not isinstance(v, str):
            self.fail(where, f"{key} must be a string, got {v!r}")
        return v

    def file(self, sec: dict, where: str, key: str, required: bool = True) -> Path | None:
        if key not in sec:
            if required:
                self.fail(where, f"missing key '{key}'")
            return None
        return (self.path.parent / self.string(sec, where, key)).resolve()


def _warn_unknown(r: _Reader, doc: dict) -> None:
    for name, sec in doc.items():
        if name not in _KNOWN:
            warnings.warn(f"{r.path}: unknown section [{name}] ignored", stacklevel=3)
            continue
        known = _KNOWN[name]
        if known is None or not isinstance(sec, dict):
            continue
        subs = sec.values() if name == "camera" else [sec]
        for s in subs:
            if isinstance(s, dict):
                for k in s:
                    if k not in known:
                        warnings.warn(f"{r.path}: unknown key '{k}' in [{name}] ignored",
                                      stacklevel=3)


def _camera(r: _Reader, name: str, sec: dict) -> Camera:
    where = f"camera.{name}"
    fps = r.number(sec, where, "fps", positive=True)
    every = sec.get("sample_every", 1)
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        r.fail(where, f"sample_every must be an integer >= 1, got {every!r}")
    calibration = r.file(sec, where, "calibration", required=False)
    if calibration is not None and ("mm_per_px" in sec or "origin_px" in sec):
        r.fail(where, "a camera has either calibration or mm_per_px with origin_px, never both")
    origin = sec.get("origin_px")
    if calibration is None and (
            not isinstance(origin, list) or len(origin) != 2
            or not all(isinstance(o, (int, float)) and not isinstance(o, bool) for o in origin)):
        r.fail(where, f"origin_px must be [u0, v0] in pixels, got {origin!r} (or give a "
                      f"calibration file)")
    travel = sec.get("travel", 1)
    if travel not in (1, -1) or isinstance(travel, bool):
        r.fail(where, f"travel must be +1 or -1, got {travel!r}")
    return Camera(
        name=name,
        video=r.file(sec, where, "video"),
        fps=fps,
        sample_every=int(every),
        mm_per_px=(None if calibration is not None
                   else r.number(sec, where, "mm_per_px", positive=True)),
        origin_px=None if calibration is not None else (float(origin[0]), float(origin[1])),
        travel=int(travel),
        water_line_y_mm=r.number(sec, where, "water_line_y_mm"),
        t0_s=r.number(sec, where, "t0_s"),
        calibration=calibration,
    )


def parse_entry_state(obj: Any, where: str, path: Path) -> dict[str, float]:
    """Validate an entry-state mapping (keys of ``entry_state.json``)."""
    if not isinstance(obj, dict):
        raise ConfigError(f"{path}: [{where}] entry state must be a table")
    missing = [k for k in ENTRY_STATE_KEYS if k not in obj]
    if missing:
        raise ConfigError(f"{path}: [{where}] entry state lacks {', '.join(missing)}")
    out: dict[str, float] = {}
    for k, v in obj.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            continue  # descriptive fields (e.g. "sampling") are kept out of the numbers
        if not math.isfinite(float(v)):
            raise ConfigError(f"{path}: [{where}] {k} must be finite, got {v}")
        out[k] = float(v)
    return out


def _vehicle(r: _Reader, doc: dict) -> Vehicle:
    v = r.section(doc, "vehicle")
    vehicle = Vehicle(
        length_m=r.number(v, "vehicle", "length_m", positive=True),
        mass_kg=r.number(v, "vehicle", "mass_kg", positive=True),
        cg_from_tail_m=r.number(v, "vehicle", "cg_from_tail_m", positive=True),
        pitch_inertia_kgm2=r.number(v, "vehicle", "pitch_inertia_kgm2", positive=True),
        shape_csv=r.file(v, "vehicle", "shape_csv", required=False),
    )
    if not vehicle.cg_from_tail_m < vehicle.length_m:
        r.fail("vehicle", f"cg_from_tail_m ({vehicle.cg_from_tail_m:g}) must be less than "
                          f"length_m ({vehicle.length_m:g})")
    return vehicle


def _accelerometer(r: _Reader, doc: dict, vehicle: Vehicle) -> Accelerometer | None:
    a = r.section(doc, "accelerometer", required=False)
    if a is None:
        return None
    cfc = a.get("cfc")
    if cfc is not None and cfc not in (60, 180, 600, 1000):
        r.fail("accelerometer", f"cfc must be one of 60, 180, 600, 1000, got {cfc!r}")
    entry_ns = a.get("entry_log_time_ns")
    if entry_ns is not None and (isinstance(entry_ns, bool) or not isinstance(entry_ns, int)
                                 or entry_ns < 0):
        r.fail("accelerometer", f"entry_log_time_ns must be an integer >= 0 (ns), "
                                f"got {entry_ns!r}")
    time_base = r.string(a, "accelerometer", "time_base", "run")
    if time_base not in ("run", "onset"):
        r.fail("accelerometer", f"time_base must be 'run' or 'onset', got {time_base!r}")
    accel = Accelerometer(
        mcap=r.file(a, "accelerometer", "mcap"),
        topic=r.string(a, "accelerometer", "topic", "/accel"),
        sensor_from_tail_m=r.number(a, "accelerometer", "sensor_from_tail_m"),
        cfc=cfc,
        entry_log_time_ns=entry_ns,
        time_base=time_base,
    )
    if not 0 <= accel.sensor_from_tail_m <= vehicle.length_m:
        r.fail("accelerometer", f"sensor_from_tail_m ({accel.sensor_from_tail_m:g}) must "
                                f"lie on the body, 0..{vehicle.length_m:g} m")
    return accel


def _reference(r: _Reader, doc: dict, path: Path) -> Reference:
    ref = r.section(doc, "reference", required=False) or {}
    es = ref.get("entry_state")
    return Reference(
        table=r.file(ref, "reference", "table", required=False),
        peak_radial_g=r.number(ref, "reference", "peak_radial_g", required=False),
        peak_time_s=r.number(ref, "reference", "peak_time_s", required=False),
        entry_state=parse_entry_state(es, "reference.entry_state", path) if es is not None else None,
        source=r.string(ref, "reference", "source", ""),
    )


def _simulation(r: _Reader, doc: dict) -> Simulation:
    s = r.section(doc, "simulation", required=False) or {}
    wetted = r.string(s, "simulation", "wetted", "geometric")
    if wetted not in ("geometric", "axial"):
        r.fail("simulation", f"wetted must be 'geometric' or 'axial', got {wetted!r}")
    entry_model = r.string(s, "simulation", "entry_model", "geometric")
    if entry_model not in ENTRY_MODELS:
        r.fail("simulation", f"entry_model must be 'geometric' or 'wagner', got {entry_model!r}")
    base_term = s.get("base_term", False)
    if not isinstance(base_term, bool):
        r.fail("simulation", f"base_term must be true or false, got {base_term!r}")
    return Simulation(
        dt_s=r.number(s, "simulation", "dt_s", 1e-4, positive=True),
        t_end_s=r.number(s, "simulation", "t_end_s", 0.15, positive=True),
        wetted=wetted,
        entry_model=entry_model,
        base_term=base_term,
    )


def load_run(path: str | Path) -> RunConfig:
    """Read and validate a run.toml (or a run folder holding one)."""
    path = Path(path)
    if path.is_dir():
        path = path / "run.toml"
    if not path.is_file():
        raise ConfigError(f"{path}: run configuration not found")
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from None
    path = path.resolve()
    r = _Reader(path)
    _warn_unknown(r, doc)

    run = r.section(doc, "run")
    synthetic = run.get("synthetic", False)
    if not isinstance(synthetic, bool):
        r.fail("run", f"synthetic must be true or false, got {synthetic!r}")
    vehicle = _vehicle(r, doc)
    w = r.section(doc, "water", required=False) or {}
    water = Water(
        density_kgm3=r.number(w, "water", "density_kgm3", 1000.0, positive=True),
        g_ms2=r.number(w, "water", "g_ms2", 9.81, positive=True),
    )
    cams = r.section(doc, "camera", required=False) or {}
    cameras = {}
    for name, sec in cams.items():
        if not isinstance(sec, dict):
            r.fail(f"camera.{name}", "must be a table")
        cameras[name] = _camera(r, name, sec)
    accel = _accelerometer(r, doc, vehicle)
    reference = _reference(r, doc, path)
    simulation = _simulation(r, doc)
    m = r.section(doc, "model", required=False) or {}
    model = Model(coefficients=r.file(m, "model", "coefficients", required=False))
    tol = r.section(doc, "tolerances", required=False) or {}
    tolerances = {k: r.number(tol, "tolerances", k) for k in tol}
    return RunConfig(
        path=path,
        name=r.string(run, "run", "name"),
        description=r.string(run, "run", "description", ""),
        synthetic=synthetic,
        vehicle=vehicle,
        water=water,
        cameras=cameras,
        accelerometer=accel,
        reference=reference,
        simulation=simulation,
        tolerances=tolerances,
        raw=doc,
        model=model,
    )
