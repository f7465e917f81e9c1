"""The validation pipeline: stages wired together, caching and all their file I/O.

``waterentry validate RUN_DIR`` (see :mod:`pipeline.commands.validate`) runs,
in order, the stages a run folder supports:

==================  ==========================================  =====================================
stage               inputs                                      outputs (``data/processed/<run>/``)
==================  ==========================================  =====================================
track_onshore       ``[camera.onshore] video``                  track_onshore.csv
track_underwater    ``[camera.underwater] video``               track_underwater.csv
entry_state         track_onshore.csv (or the published state)  entry_state.json
accel               ``[accelerometer] mcap``, entry_state.json  accel.csv, accel_summary.json
simulate            entry_state.json                            sim.csv, sim_2dt.csv
simulate_published  [reference.entry_state] (measured runs)     sim_published.csv
monte_carlo         entry_state.json (+ data times)             mc_band.csv, mc_paths.csv, mc_summary.json
compare             all of the above, the reference table       comparison.json
frames              videos, tracks                              frame_onshore.png, frame_underwater.png
report              all of the above                            ``reports/<run>/report.html``, ``.pdf``
==================  ==========================================  =====================================

A stage whose section is missing from run.toml is skipped (no on-shore
camera: the entry state is the run's published ``[reference.entry_state]``,
said so in the report; no accelerometer: no measured loads). A stage whose
section is present but whose file is missing fails with a one-line error
naming the stage and the file: nothing is faked.

Caching: each stage has a key, the SHA-256 of its name, the code version
(package version + the source of the modules it runs), its slice of the
configuration and the SHA-256 of each input file. ``manifest.json`` in the
processed folder records the key and the hashes of the outputs; a stage
reruns only when its key changed or one of its outputs is missing or
altered. Every output is written atomically, and the manifest is updated
after each stage, so a failing stage leaves the previous outputs (and the
previous report) in place.

Folders: ``root`` (default: the current working directory) holds
``data/processed/<run>/`` and ``reports/<run>/``, where ``<run>`` is the run
folder's name. Both can be overridden.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.util
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from pipeline import __version__
from pipeline.config import RunConfig, load_run
from pipeline.errors import InputError, WaterEntryError
from pipeline.ioutil import read_json, sha256_file, write_csv, write_json

MANIFEST = "manifest.json"
MANIFEST_VERSION = 1
DEFAULT_MC = 200
DEFAULT_SEED = 20240607


# ====================================================================== runner

@dataclass
class Stage:
    """One pipeline step.

    ``inputs``: label -> file (hashed into the key); ``config``: the JSON-able
    slice of the configuration it depends on; ``modules``: modules whose source
    is hashed into the code version; ``outputs``: label -> file it writes;
    ``run``: the function that writes the outputs (atomically).
    """

    name: str
    inputs: dict[str, Path]
    config: dict
    modules: list[str]
    outputs: dict[str, Path]
    run: Callable[[], None]


_SOURCE_HASHES: dict[str, str] = {}


def module_source_hash(name: str) -> str:
    """SHA-256 of a module's source (a package: all its .py files), without importing it."""
    if name in _SOURCE_HASHES:
        return _SOURCE_HASHES[name]
    spec = importlib.util.find_spec(name)
    h = hashlib.sha256()
    if spec is None or spec.origin is None:
        h.update(b"missing")
    else:
        origin = Path(spec.origin)
        files = (sorted(origin.parent.rglob("*.py")) if origin.name == "__init__.py"
                 else [origin])
        for f in files:
            h.update(f.relative_to(origin.parent).as_posix().encode())
            h.update(f.read_bytes())
        if origin.name == "__init__.py":
            for f in sorted(origin.parent.rglob("*.html")) + sorted(origin.parent.rglob("*.csv")):
                h.update(f.read_bytes())
    _SOURCE_HASHES[name] = h.hexdigest()
    return _SOURCE_HASHES[name]


def code_version(modules: list[str]) -> str:
    h = hashlib.sha256(__version__.encode())
    for m in sorted(modules):
        h.update(m.encode())
        h.update(module_source_hash(m).encode())
    return h.hexdigest()[:16]


def _json_default(o):
    if isinstance(o, Path):
        return o.name
    if dataclasses.is_dataclass(o):
        return dataclasses.asdict(o)
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def canonical_json(obj) -> str:
    return json.dumps(obj, sort_keys=True, default=_json_default, separators=(",", ":"))


class Runner:
    """Runs stages in order with caching; keeps ``manifest.json`` up to date."""

    def __init__(self, processed: Path, root: Path, force: bool = False, quiet: bool = False,
                 log=None):
        self.processed = processed
        self.root = root
        self.force = force
        self.quiet = quiet
        self.log = log or (lambda msg: print(msg, file=sys.stderr))
        self.ran: list[str] = []
        self.cached: list[str] = []
        self.timings: dict[str, float] = {}
        self._hashes: dict[Path, str] = {}
        self.manifest = self._load_manifest()

    def _load_manifest(self) -> dict:
        p = self.processed / MANIFEST
        try:
            m = json.loads(p.read_text(encoding="utf-8"))
            if m.get("version") == MANIFEST_VERSION and isinstance(m.get("stages"), dict):
                return m
        except (OSError, ValueError):
            pass
        return {"version": MANIFEST_VERSION, "stages": {}}

    def file_hash(self, path: Path) -> str:
        if path not in self._hashes:
            self._hashes[path] = sha256_file(path)
        return self._hashes[path]

    def _rel(self, path: Path) -> str:
        try:
            return path.resolve().relative_to(self.root.resolve()).as_posix()
        except ValueError:
            return path.name

    def key(self, st: Stage) -> str:
        h = hashlib.sha256()
        h.update(st.name.encode())
        h.update(code_version(st.modules).encode())
        h.update(canonical_json(st.config).encode())
        for label in sorted(st.inputs):
            p = st.inputs[label]
            if not p.is_file():
                raise InputError(f"stage {st.name}: input file not found: {p}")
            h.update(label.encode())
            h.update(self.file_hash(p).encode())
        return h.hexdigest()

    def up_to_date(self, st: Stage, key: str) -> bool:
        if self.force:
            return False
        entry = self.manifest["stages"].get(st.name)
        if not entry or entry.get("key") != key:
            return False
        outs = entry.get("outputs", {})
        for label, p in st.outputs.items():
            if label not in outs or not p.is_file():
                return False
            if self.file_hash(p) != outs[label]:
                return False
        return True

    def run(self, st: Stage) -> bool:
        """Run one stage unless up to date; returns True when it ran."""
        key = self.key(st)
        if self.up_to_date(st, key):
            self.cached.append(st.name)
            return False
        t0 = time.perf_counter()
        try:
            st.run()
        except WaterEntryError as exc:
            msg = str(exc)
            if not msg.startswith(f"stage {st.name}"):
                msg = f"stage {st.name}: {msg}"
            raise type(exc)(msg) from None
        except (OSError, ValueError) as exc:
            raise InputError(f"stage {st.name}: {exc}") from None
        self.timings[st.name] = time.perf_counter() - t0
        for p in st.outputs.values():
            self._hashes.pop(p, None)
            if not p.is_file():
                raise WaterEntryError(f"stage {st.name}: did not write {p.name}")
        self.manifest["stages"][st.name] = {
            "key": key,
            "code_version": code_version(st.modules),
            "inputs": {k: self.file_hash(p) for k, p in sorted(st.inputs.items())},
            "outputs": {k: self.file_hash(p) for k, p in sorted(st.outputs.items())},
        }
        write_json(self.processed / MANIFEST, self.manifest)
        self.ran.append(st.name)
        if not self.quiet:
            self.log(f"  {st.name}: {self.timings[st.name]:.2f} s")
        return True


# ====================================================================== helpers

def clean_json(obj):
    """Replace NaN/inf by None and numpy scalars by Python numbers, recursively."""
    if isinstance(obj, dict):
        return {str(k): clean_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [clean_json(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return clean_json(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    return obj


def read_csv(path: Path, what: str, columns: tuple[str, ...] = ()):
    import pandas as pd

    if not path.is_file():
        raise InputError(f"{path}: {what} not found")
    try:
        df = pd.read_csv(path)
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: {what} cannot be read as CSV ({exc})") from None
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise InputError(f"{path}: {what} lacks column(s) {', '.join(missing)}")
    if df.empty:
        raise InputError(f"{path}: {what} has no rows")
    return df


def require_file(path: Path, what: str) -> Path:
    if not path.is_file():
        raise InputError(f"{path}: {what} not found")
    return path


REFERENCE_COLUMNS = ("t_s", "slope_deg", "x_mm", "y_mm")
TRACK_COLUMNS = ("t_s", "frame", "head_x_mm", "head_y_mm", "tail_x_mm", "tail_y_mm",
                 "cg_x_mm", "cg_y_mm", "slope_deg", "ok")
SIM_COLUMNS = ("t_s", "x_m", "y_m", "theta_deg", "alpha_deg", "omega_degs", "u_ms", "w_ms",
               "immersed_m", "axial_g", "radial_g")
MC_KEYS = ("vx_ms", "vy_ms", "omega_degs", "theta_deg")
MC_COLUMNS = ("x_m", "y_m", "theta_deg", "axial_g", "radial_g")


def read_reference_table(path: Path):
    df = read_csv(path, "reference table", REFERENCE_COLUMNS)
    vals = df[list(REFERENCE_COLUMNS)].to_numpy(float)
    if not np.all(np.isfinite(vals)):
        raise InputError(f"{path}: reference table holds empty or non-numeric values")
    return df


# ====================================================================== model adapter

def model_inputs(cfg: RunConfig) -> dict:
    """The configuration slice the simulation depends on (JSON-able)."""
    v = cfg.vehicle
    acc = cfg.accelerometer
    return {
        "vehicle": {"length_m": v.length_m, "mass_kg": v.mass_kg,
                    "cg_from_tail_m": v.cg_from_tail_m,
                    "pitch_inertia_kgm2": v.pitch_inertia_kgm2,
                    "shape_csv": None if v.shape_csv is None else v.shape_csv.name},
        "water": {"density_kgm3": cfg.water.density_kgm3, "g_ms2": cfg.water.g_ms2},
        "simulation": dataclasses.asdict(cfg.simulation),
        "sensor_from_tail_m": None if acc is None else acc.sensor_from_tail_m,
    }


# ====================================================================== the pipeline

@dataclass
class Paths:
    """Where a run's files go: ``processed`` stage outputs, ``reports`` the report."""

    run_dir: Path
    root: Path
    processed: Path
    reports: Path

    @classmethod
    def for_run(cls, run_dir: Path, root: Path | None = None, processed: Path | None = None,
                reports: Path | None = None) -> "Paths":
        run_dir = Path(run_dir).resolve()
        if run_dir.is_file():
            run_dir = run_dir.parent
        root = Path.cwd() if root is None else Path(root)
        name = run_dir.name
        return cls(run_dir=run_dir, root=root.resolve(),
                   processed=(Path(processed) if processed else root / "data" / "processed" / name),
                   reports=(Path(reports) if reports else root / "reports" / name))

    def p(self, name: str) -> Path:
        return self.processed / name


@dataclass
class Options:
    mc: int = DEFAULT_MC
    seed: int = DEFAULT_SEED
    force: bool = False
    quiet: bool = False
    cfc: int | None = None


@dataclass
class Result:
    """What :func:`validate` did: the comparison, the verdict, files and timings."""

    comparison: dict
    passed: bool
    html: Path
    pdf: Path
    ran: list[str] = field(default_factory=list)
    cached: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)


def _rel_to_run(cfg: RunConfig, path: Path) -> str:
    try:
        return path.resolve().relative_to(cfg.root).as_posix()
    except ValueError:
        return path.name


def run_inputs(cfg: RunConfig) -> dict[str, Path]:
    """The run folder's files the pipeline reads (label -> path), for provenance."""
    files = {"run.toml": cfg.path}
    for name, cam in sorted(cfg.cameras.items()):
        files[f"video.{name}"] = cam.video
    if cfg.accelerometer is not None:
        files["accelerometer"] = cfg.accelerometer.mcap
    if cfg.reference.table is not None:
        files["reference.table"] = cfg.reference.table
    if cfg.vehicle.shape_csv is not None:
        files["vehicle.shape_csv"] = cfg.vehicle.shape_csv
    files.update(truth_files(cfg))
    return files


def camera_slice(cfg: RunConfig, name: str) -> dict:
    cam = dataclasses.asdict(cfg.camera(name))
    cam["video"] = _rel_to_run(cfg, cfg.camera(name).video)
    return {"camera": cam, "vehicle": model_inputs(cfg)["vehicle"]}


# ---------------------------------------------------------------------- stage bodies

def vision_camera(cam, vehicle):
    """The tracker's camera model (:class:`pipeline.vision.CameraModel`) of a
    ``[camera.*]`` section and the ``[vehicle]`` (its shape table read here)."""
    from pipeline.model.geometry import Shape
    from pipeline.vision.camera import CameraModel

    if vehicle.shape_csv is None:
        shape = Shape.paper(vehicle.length_m)
    else:
        import pandas as pd

        try:
            tab = pd.read_csv(vehicle.shape_csv)
            x, r = tab.iloc[:, 0].to_numpy(float), tab.iloc[:, 1].to_numpy(float)
            shape = Shape.from_table(x, r, name=Path(vehicle.shape_csv).stem)
        except (OSError, ValueError, IndexError) as exc:
            raise InputError(f"{vehicle.shape_csv}: cannot read the shape table ({exc})") from None
    return CameraModel(name=cam.name, mm_per_px=cam.mm_per_px, origin_px=cam.origin_px,
                       water_line_y_mm=cam.water_line_y_mm, fps=cam.fps, t0_s=cam.t0_s,
                       sample_every=cam.sample_every, travel=cam.travel, shape=shape,
                       cg_from_tail_m=vehicle.cg_from_tail_m, length_m=vehicle.length_m)


def do_track(cfg: RunConfig, name: str, out: Path, quiet: bool) -> None:
    """Track one camera's video (pipeline.vision) -> track_<name>.csv."""
    from pipeline.vision.track import track_video

    cam = cfg.camera(name)
    require_file(cam.video, f"[camera.{name}] video")
    df = track_video(cam.video, vision_camera(cam, cfg.vehicle), quiet=quiet)
    write_csv(out, df)


def do_entry_state_measured(cfg: RunConfig, track_csv: Path, out: Path) -> None:
    """Ballistic regression of the on-shore track (Eqs. 23-25) -> entry_state.json."""
    from pipeline.kinematics import entry_state_from_track

    cam = cfg.camera("onshore")
    df = read_csv(track_csv, "on-shore track", TRACK_COLUMNS)
    res = entry_state_from_track(
        df["t_s"].to_numpy(float), df["frame"].to_numpy(),
        df[["head_x_mm", "head_y_mm"]].to_numpy(float),
        df[["tail_x_mm", "tail_y_mm"]].to_numpy(float),
        df["ok"].to_numpy() == 1,
        water_line_y_mm=cam.water_line_y_mm, travel=cam.travel, sample_every=cam.sample_every,
        length_m=cfg.vehicle.length_m, cg_from_tail_m=cfg.vehicle.cg_from_tail_m,
        g_ms2=cfg.water.g_ms2, source=str(track_csv.name))
    res = {"source": "measured", **res}
    write_json(out, clean_json(res))


def published_entry_state(cfg: RunConfig) -> dict:
    es = cfg.reference.entry_state
    if es is None:
        raise InputError(f"{cfg.path}: no [camera.onshore] to measure the entry state and no "
                         f"[reference.entry_state] to start from")
    return es


def do_entry_state_published(cfg: RunConfig, out: Path) -> None:
    """No on-shore camera: the run's published entry state, said so."""
    es = dict(published_entry_state(cfg))
    write_json(out, clean_json({"source": "published", **es}))


def entry_covariance(es: dict) -> tuple[np.ndarray, np.ndarray] | None:
    """Mean and covariance of (vx_ms, vy_ms, omega_degs, theta_deg) from entry_state.json.

    A measured state carries the full covariance (``cov`` block); a published
    state may carry ``*_std`` keys (taken as independent). None when neither.
    """
    mean = np.array([float(es[k]) for k in MC_KEYS])
    cov = es.get("cov")
    if isinstance(cov, dict) and "keys" in cov and "matrix" in cov:
        keys = list(cov["keys"])
        m = np.asarray(cov["matrix"], float)
        idx = [keys.index(k) for k in MC_KEYS]
        return mean, m[np.ix_(idx, idx)]
    stds = [es.get(f"{k}_std") for k in MC_KEYS]
    if all(s is not None for s in stds):
        return mean, np.diag(np.asarray(stds, float) ** 2)
    return None


def do_accel(cfg: RunConfig, es_json: Path, out_csv: Path, out_summary: Path,
             cfc: int | None) -> None:
    """Accelerometer log -> CFC-filtered table on the water-entry time base (pipeline.sensors).

    Time base: the log's nominal entry time (its metadata) shifted by the
    measured ``t_in_s`` of the on-shore regression (0 for a published state).
    """
    import pandas as pd

    from pipeline.sensors import DEFAULT_CFC, process_accel, read_accel_mcap

    acc = cfg.accelerometer
    es = read_json(es_json, "entry state")
    cls = cfc if cfc is not None else (acc.cfc if acc.cfc else DEFAULT_CFC)
    log = read_accel_mcap(require_file(acc.mcap, "[accelerometer] mcap"), acc.topic)
    res = process_accel(log, cls, t_in_s=track_shift_s(es))
    summary = dict(res.summary)
    summary["mcap"] = _rel_to_run(cfg, acc.mcap)
    summary["run"] = cfg.name
    summary["sensor_from_tail_m"] = acc.sensor_from_tail_m
    write_csv(out_csv, pd.DataFrame(res.columns()))
    write_json(out_summary, clean_json(summary))


def do_frames(cfg: RunConfig, name: str, track_csv: Path, out: Path) -> None:
    """One sampled frame of a camera with the detection drawn -> frame_<name>.png.

    The frame is the middle one of the rows measured with the whole body in
    view (``ok = 1``), or the middle row when none is.
    """
    import cv2

    from pipeline.vision.overlay import draw_track_row
    from pipeline.vision.video import FrameReader

    cam = cfg.camera(name)
    df = read_csv(track_csv, f"{name} track", TRACK_COLUMNS)
    rows = df[df["ok"] == 1]
    if rows.empty:
        rows = df
    row = rows.iloc[len(rows) // 2]
    k = int(row["frame"])
    img = None
    for _, im in FrameReader(require_file(cam.video, f"[camera.{name}] video"),
                             lambda i: i == k, gray=False):
        img = im
        break
    if img is None:
        raise InputError(f"{cam.video}: frame {k} does not decode")
    drawn = draw_track_row(img, row, cfg.vehicle.cg_from_tail_m / cfg.vehicle.length_m)
    ok, buf = cv2.imencode(".png", drawn)
    if not ok:
        raise InputError(f"{out}: cannot encode the overlay frame")
    from pipeline.ioutil import write_bytes
    write_bytes(out, buf.tobytes())


# ---------------------------------------------------------------------- model adapter

def make_body(cfg: RunConfig):
    """pipeline.model.Body from the run's [vehicle] and [water]."""
    from pipeline.model.dynamics import Body

    v = cfg.vehicle
    shape = None
    if v.shape_csv is not None:
        from pipeline.model.geometry import Shape
        tab = read_csv(v.shape_csv, "[vehicle] shape_csv")
        try:
            shape = Shape.from_table(tab.iloc[:, 0].to_numpy(float), tab.iloc[:, 1].to_numpy(float),
                                     name=v.shape_csv.stem)
        except ValueError as exc:
            raise InputError(f"{v.shape_csv}: {exc}") from None
    try:
        return Body(v.length_m, v.mass_kg, v.cg_from_tail_m, v.pitch_inertia_kgm2, shape,
                    cfg.water.density_kgm3, cfg.water.g_ms2)
    except ValueError as exc:
        raise InputError(f"{cfg.path}: [vehicle] {exc}") from None


def make_entry(es: dict):
    from pipeline.model.dynamics import EntryState

    return EntryState(float(es["vx_ms"]), float(es["vy_ms"]), math.radians(float(es["theta_deg"])),
                      math.radians(float(es["omega_degs"])))


def sensor_station(cfg: RunConfig) -> float | None:
    return None if cfg.accelerometer is None else cfg.accelerometer.sensor_from_tail_m


def hydro_model(cfg: RunConfig):
    from pipeline.model.dynamics import HydroModel

    return HydroModel(wetted=cfg.simulation.wetted)


def simulate_state(cfg: RunConfig, es: dict, dt_s: float | None = None):
    """One simulation from an entry-state mapping -> sim.csv DataFrame."""
    from pipeline.model.integrate import simulate

    dt = cfg.simulation.dt_s if dt_s is None else dt_s
    res = simulate(make_body(cfg), make_entry(es), t_end_s=cfg.simulation.t_end_s, dt_s=dt,
                   hydro=hydro_model(cfg), sensor_from_tail_m=sensor_station(cfg))
    return res


def simulate_states(cfg: RunConfig, states: np.ndarray, record_every: int = 1):
    """N simulations at once; ``states`` rows are (vx_ms, vy_ms, omega_degs, theta_deg)."""
    from pipeline.model.integrate import simulate_batch

    entries = [make_entry(dict(zip(MC_KEYS, row))) for row in states]
    return simulate_batch(make_body(cfg), entries, t_end_s=cfg.simulation.t_end_s,
                          dt_s=cfg.simulation.dt_s, hydro=hydro_model(cfg),
                          sensor_from_tail_m=sensor_station(cfg), record_every=record_every)


def do_simulate(cfg: RunConfig, es_json: Path, out: Path, out_2dt: Path) -> None:
    """sim.csv at the run's dt, and sim_2dt.csv at twice the step (numerical uncertainty)."""
    from pipeline.errors import ModelError

    es = read_json(es_json, "entry state")
    res = simulate_state(cfg, es)
    df = res.to_frame()
    res2 = simulate_state(cfg, es, 2.0 * cfg.simulation.dt_s)
    df2 = res2.to_frame()
    if df.empty or df2.empty:
        raise ModelError("the simulation returned no record")
    write_csv(out, df)
    write_csv(out_2dt, df2)


def do_simulate_published(cfg: RunConfig, out: Path) -> None:
    """sim_published.csv: the same model from the run's published entry state (information)."""
    write_csv(out, simulate_state(cfg, {"source": "published",
                                        **published_entry_state(cfg)}).to_frame())


# ---------------------------------------------------------------------- data series

def track_shift_s(es: dict) -> float:
    """Data time minus simulation time for the camera tracks [s].

    The cameras' clocks are nominal times from water entry (``t0_s``); the
    measured entry moment ``t_in_s`` on that clock is the simulation's t = 0.
    A published entry state has no such time: 0.
    """
    return float(es.get("t_in_s", 0.0)) if es.get("source") == "measured" else 0.0


# Rows of a partly visible body whose CG the tracker placed from one measured
# end, the measured axis and the known length (``cg_from`` column of track.csv):
# the paper's own method under water, where the view rarely holds the whole body.
PARTIAL_CG_FROM = ("nose_and_length", "tail_and_length")


def usable_rows(df, partial: bool = False):
    """The rows of a track to compare with: ``ok = 1``; with ``partial``, also the
    partly visible rows whose CG was placed from one end and the known length."""
    keep = df["ok"] == 1
    if partial and "cg_from" in df.columns:
        finite = np.isfinite(df[["cg_x_mm", "cg_y_mm", "slope_deg"]].to_numpy(float)).all(axis=1)
        keep = keep | (df["cg_from"].isin(PARTIAL_CG_FROM) & finite)
    return df[keep]


def read_track_ok(path: Path, what: str, partial: bool = False):
    return usable_rows(read_csv(path, what, TRACK_COLUMNS), partial)


def data_sources(cfg: RunConfig, es: dict, paths: Paths) -> dict[str, dict]:
    """Measured trajectories to compare with: name -> dict(t_s, x_mm, y_mm, slope_deg, shift, travel).

    ``reference``: the run's reference table (its X direction inferred later
    against the simulation: see :func:`pipeline.compare.infer_travel`);
    ``track``: the usable rows of the underwater track (``ok`` rows and rows whose
    CG was placed from one end and the known length: :func:`usable_rows`).
    """
    out = {}
    if cfg.reference.table is not None:
        ref = read_reference_table(require_file(cfg.reference.table, "[reference] table"))
        out["reference"] = {"t_s": ref["t_s"].to_numpy(float), "x_mm": ref["x_mm"].to_numpy(float),
                            "y_mm": ref["y_mm"].to_numpy(float),
                            "slope_deg": ref["slope_deg"].to_numpy(float), "shift": 0.0,
                            "travel": None, "file": cfg.reference.table}
    if "underwater" in cfg.cameras:
        tr = read_track_ok(paths.p("track_underwater.csv"), "underwater track", partial=True)
        if len(tr) >= 2:
            out["track"] = {"t_s": tr["t_s"].to_numpy(float), "x_mm": tr["cg_x_mm"].to_numpy(float),
                            "y_mm": tr["cg_y_mm"].to_numpy(float),
                            "slope_deg": tr["slope_deg"].to_numpy(float),
                            "shift": track_shift_s(es), "travel": cfg.camera("underwater").travel,
                            "file": paths.p("track_underwater.csv")}
    return out


def _interp_rows(t_grid: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Linear interpolation of every row of ``values`` (N, T) at times ``t`` -> (N, len(t))."""
    i = np.clip(np.searchsorted(t_grid, t) - 1, 0, t_grid.size - 2)
    w = (t - t_grid[i]) / (t_grid[i + 1] - t_grid[i])
    return values[:, i] * (1 - w) + values[:, i + 1] * w


def _data_times(src: dict, t_lo: float, t_hi: float) -> np.ndarray:
    t = np.asarray(src["t_s"], float) - src["shift"]
    ok = np.isfinite(t) & np.isfinite(src["x_mm"]) & np.isfinite(src["y_mm"]) \
        & np.isfinite(src["slope_deg"]) & (t >= t_lo) & (t <= t_hi)
    return np.sort(t[ok], kind="stable")


def peak_sign(cfg: RunConfig) -> int:
    """Direction of the radial overload: the reference's sign, else negative."""
    p = cfg.reference.peak_radial_g
    return 1 if (p is not None and p > 0) else -1


# ---------------------------------------------------------------------- Monte Carlo

MC_RECORD_EVERY = 5  # Monte Carlo records every 5th step (0.5 ms at dt = 1e-4 s)
MC_PATHS = 40        # sampled paths kept for the trajectory figure


def do_monte_carlo(cfg: RunConfig, es_json: Path, paths: Paths, n: int, seed: int) -> None:
    """Entry-state covariance -> N simulations -> band, paths, u_input per quantity."""
    import pandas as pd

    from pipeline.uncertainty import band, sample_entry_states

    es = read_json(es_json, "entry state")
    mc = entry_covariance(es)
    if mc is None:
        raise InputError(f"{es_json}: the entry state has no covariance and no *_std keys")
    mean, cov = mc
    data = data_sources(cfg, es, paths)  # read the data first: a bad file fails before any write
    samples = sample_entry_states(mean, cov, n, seed=seed)
    res = simulate_states(cfg, samples, record_every=MC_RECORD_EVERY)
    t = np.asarray(res.t_s, float)
    cols = {c: np.asarray(res[c], float) for c in MC_COLUMNS}
    table = {"t_s": t}
    for c, v in cols.items():
        b = band(v)
        table[f"{c}_lo"], table[f"{c}_hi"], table[f"{c}_std"] = b["lo"], b["hi"], b["std"]
    k = min(MC_PATHS, n)
    step = 4
    pth = pd.DataFrame({
        "sample": np.repeat(np.arange(k), t[::step].size),
        "t_s": np.tile(t[::step], k),
        "x_m": cols["x_m"][:k, ::step].ravel(), "y_m": cols["y_m"][:k, ::step].ravel()})

    sources = {}
    for name, src in data.items():
        td = _data_times(src, t[0], t[-1])
        if td.size < 2:
            continue
        th = _interp_rows(t, cols["theta_deg"], td)
        dx = (_interp_rows(t, cols["x_m"], td) - _interp_rows(t, cols["x_m"], td[:1])) * 1e3
        dy = (_interp_rows(t, cols["y_m"], td) - _interp_rows(t, cols["y_m"], td[:1])) * 1e3
        sources[name] = {"t_s": td, "slope_deg_std": np.std(th, axis=0, ddof=1),
                         "slope_change_deg_std": np.std(th - th[:, :1], axis=0, ddof=1),
                         "dx_mm_std": np.std(dx, axis=0, ddof=1),
                         "dy_mm_std": np.std(dy, axis=0, ddof=1)}
    sgn = peak_sign(cfg)
    peaks = {}
    for chan, s in (("radial", sgn), ("axial", -1)):
        v = cols[f"{chan}_g"]
        i = np.argmin(v, axis=1) if s < 0 else np.argmax(v, axis=1)
        pv = v[np.arange(n), i]
        pt = t[i]
        peaks[chan] = {"sign": s, "value_mean_g": np.mean(pv), "value_std_g": np.std(pv, ddof=1),
                       "time_mean_s": np.mean(pt), "time_std_s": np.std(pt, ddof=1),
                       "value_p2_5_g": np.percentile(pv, 2.5), "value_p97_5_g": np.percentile(pv, 97.5)}
    summary = {
        "n": int(n), "seed": int(seed), "keys": list(MC_KEYS), "mean": mean, "cov": cov,
        "record_every": MC_RECORD_EVERY,
        "n_overturned": int(np.count_nonzero(res.overturned)),
        "final_theta_deg": {"p2_5": np.percentile(cols["theta_deg"][:, -1], 2.5),
                            "p97_5": np.percentile(cols["theta_deg"][:, -1], 97.5)},
        "sources": sources, "peaks": peaks,
    }
    write_csv(paths.p("mc_band.csv"), pd.DataFrame(table))
    write_csv(paths.p("mc_paths.csv"), pth)
    write_json(paths.p("mc_summary.json"), clean_json(summary))


# ---------------------------------------------------------------------- synthetic truth

def truth_files(cfg: RunConfig) -> dict[str, Path]:
    """A synthetic run's ``[truth]`` files (label -> path), empty for a real run."""
    t = cfg.raw.get("truth")
    if not cfg.synthetic or not isinstance(t, dict):
        return {}
    out = {}
    for k in ("onshore", "underwater", "entry_state", "accel"):
        if isinstance(t.get(k), str):
            out[f"truth.{k}"] = (cfg.root / t[k]).resolve()
    return out


def _track_vs_truth(track_csv: Path, truth_csv: Path, cam) -> dict | None:
    tr = read_csv(track_csv, "track", TRACK_COLUMNS)
    tu = read_csv(truth_csv, "truth track", ("frame", "head_x_mm", "head_y_mm", "tail_x_mm",
                                              "tail_y_mm", "slope_deg", "visible"))
    m = tr.merge(tu, on="frame", suffixes=("", "_true"))
    full = m[m["visible_true"] >= 0.999]
    meas = full[full["ok"] == 1]
    if full.empty:
        return None
    out = {"frames_full_view": int(len(full)), "ok_fraction_full_view": len(meas) / len(full)}
    if not meas.empty:
        px = cam.mm_per_px
        eh = np.hypot(meas["head_x_mm"] - meas["head_x_mm_true"],
                      meas["head_y_mm"] - meas["head_y_mm_true"]) / px
        et = np.hypot(meas["tail_x_mm"] - meas["tail_x_mm_true"],
                      meas["tail_y_mm"] - meas["tail_y_mm_true"]) / px
        out.update({"head_rms_px": float(np.sqrt(np.mean(eh ** 2))),
                    "tail_rms_px": float(np.sqrt(np.mean(et ** 2))),
                    "slope_rms_deg": float(np.sqrt(np.mean(
                        (meas["slope_deg"] - meas["slope_deg_true"]) ** 2)))})
    part = usable_rows(m, partial=True)
    part = part[part["ok"] != 1]
    if not part.empty and "cg_x_mm_true" in part.columns:
        ecg = np.hypot(part["cg_x_mm"] - part["cg_x_mm_true"], part["cg_y_mm"] - part["cg_y_mm_true"])
        out.update({"partial_rows": int(len(part)),
                    "partial_cg_rms_mm": float(np.sqrt(np.mean(ecg ** 2))),
                    "partial_slope_rms_deg": float(np.sqrt(np.mean(
                        (part["slope_deg"] - part["slope_deg_true"]) ** 2)))})
    return out


def truth_check(cfg: RunConfig, paths: Paths, es: dict) -> dict | None:
    """A synthetic run: the pipeline's measurements against the exact truth."""
    from pipeline import compare as C

    files = truth_files(cfg)
    if not files:
        return None
    out: dict = {}
    if "truth.entry_state" in files and es.get("source") == "measured":
        te = read_json(require_file(files["truth.entry_state"], "[truth] entry_state"),
                       "truth entry state")
        out["entry_state"] = C.compare_entry_state(es, te)
    for cam in ("onshore", "underwater"):
        key = f"truth.{cam}"
        if key in files and cam in cfg.cameras and paths.p(f"track_{cam}.csv").is_file():
            r = _track_vs_truth(paths.p(f"track_{cam}.csv"),
                                require_file(files[key], f"[truth] {cam}"), cfg.camera(cam))
            if r is not None:
                out[f"track_{cam}"] = r
    if "truth.accel" in files and cfg.accelerometer is not None:
        ta = read_json(require_file(files["truth.accel"], "[truth] accel"), "truth accel")
        acc = read_csv(paths.p("accel.csv"), "accelerometer table", ("t_s", "axial_g", "radial_g"))
        t = acc["t_s"].to_numpy(float)
        lo, hi = ta.get("window_s", [t[0], t[-1]])
        win = (t >= lo) & (t <= hi)
        out["accel"] = {}
        for chan in ("radial", "axial"):
            if f"peak_{chan}_g" not in ta:
                continue
            tv = float(ta[f"peak_{chan}_g"])
            v, tp = C.find_peak(t[win], acc[f"{chan}_g"].to_numpy(float)[win], -1 if tv < 0 else 1)
            out["accel"][chan] = C.compare_peak(v, tp, tv, ta.get(f"peak_{chan}_time_s"))
    return out


# ---------------------------------------------------------------------- comparison

PRE_ENTRY_WINDOW_S = (-0.08, -0.02)


def accel_noise_g(t_s: np.ndarray, filtered_g: np.ndarray) -> float:
    """Data uncertainty of a filtered channel: its standard deviation in free flight.

    Before the entry the specific force is nearly constant (ballistic flight),
    so the scatter of the filtered signal in ``PRE_ENTRY_WINDOW_S`` (clear of
    the record's start and of the impact, which the zero-phase filter spreads
    a few ms back in time) is its noise floor. 0 when the log holds fewer than
    100 samples there.
    """
    w = (t_s >= PRE_ENTRY_WINDOW_S[0]) & (t_s <= PRE_ENTRY_WINDOW_S[1])
    if np.count_nonzero(w) < 100:
        return 0.0
    return float(np.std(filtered_g[w], ddof=1))


def do_compare(cfg: RunConfig, paths: Paths, out: Path) -> None:
    """sim vs tracks, reference table, loads and the published entry state -> comparison.json."""
    from pipeline import compare as C
    from pipeline import uncertainty as U

    es = read_json(paths.p("entry_state.json"), "entry state")
    sim = read_csv(paths.p("sim.csv"), "simulation", SIM_COLUMNS)
    sim2 = read_csv(paths.p("sim_2dt.csv"), "simulation at 2 dt", SIM_COLUMNS)
    mcp = paths.p("mc_summary.json")
    mc = read_json(mcp, "Monte Carlo summary") if mcp.is_file() else None
    st = sim["t_s"].to_numpy(float)

    def sim_at(df, col, t):
        return np.interp(t, df["t_s"].to_numpy(float), df[col].to_numpy(float))

    traj, vv = {}, {}
    for name, src in data_sources(cfg, es, paths).items():
        travel = src["travel"]
        how = "camera [travel]"
        if travel is None:
            travel = C.infer_travel(st, sim["x_m"], src["t_s"], src["x_mm"], src["shift"])
            how = "inferred from the direction of motion"
        try:
            r = C.compare_trajectory(st, sim["x_m"], sim["y_m"], sim["theta_deg"], src["t_s"],
                                     src["x_mm"], src["y_mm"], src["slope_deg"], travel=travel,
                                     t_shift_s=src["shift"])
        except ValueError as exc:
            raise InputError(f"{src['file']}: {exc}") from None
        r["travel_from"] = how
        traj[name] = r
        s = r["series"]
        t = np.asarray(s["t_s"])
        # u_num: Richardson on the run at 2 dt; u_input: Monte Carlo std; u_D: scatter about a fit
        th2 = sim_at(sim2, "theta_deg", t)
        x2 = (sim_at(sim2, "x_m", t) - sim_at(sim2, "x_m", t[:1])) * 1e3
        y2 = (sim_at(sim2, "y_m", t) - sim_at(sim2, "y_m", t[:1])) * 1e3
        msrc = (mc or {}).get("sources", {}).get(name)

        def u_in(key):
            if msrc is None:
                return np.zeros(t.size)
            return np.interp(t, np.asarray(msrc["t_s"], float), np.asarray(msrc[key], float))
        series = (("slope_deg", s["slope_sim_deg"], s["slope_data_deg"], th2, "slope_deg_std"),
                  ("cg_dx_mm", s["dx_sim_mm"], s["dx_data_mm"], x2, "dx_mm_std"),
                  ("cg_dy_mm", s["dy_sim_mm"], s["dy_data_mm"], y2, "dy_mm_std"))
        for qname, sv, dv, s2, ukey in series:
            u_d = U.scatter_about_fit(t, dv)
            vv[f"{name}.{qname}"] = U.vv20_series(
                sv, dv, U.richardson_uncertainty(sv, s2), u_in(ukey),
                0.0 if not math.isfinite(u_d) else u_d)

    # peaks: simulation, accelerometer, published reference
    sgn = peak_sign(cfg)
    sim_peaks, peaks = {}, {}
    for chan, s in (("radial", sgn), ("axial", -1)):
        v, tp = C.find_peak(st, sim[f"{chan}_g"], s)
        v2, _ = C.find_peak(sim2["t_s"], sim2[f"{chan}_g"], s)
        sim_peaks[chan] = {"value_g": v, "time_s": tp, "u_num_g": float(U.richardson_uncertainty(v, v2))}
    mpk = (mc or {}).get("peaks", {})
    acc_csv = paths.p("accel.csv")
    if cfg.accelerometer is not None:
        acc = read_csv(acc_csv, "accelerometer table", ("t_s", "axial_g", "radial_g"))
        ta = acc["t_s"].to_numpy(float)
        win = (ta >= st[0]) & (ta <= st[-1])
        peaks["accel"] = {}
        for chan, s in (("radial", sgn), ("axial", -1)):
            dv, dt_ = C.find_peak(ta[win], acc[f"{chan}_g"].to_numpy(float)[win], s)
            p = C.compare_peak(sim_peaks[chan]["value_g"], sim_peaks[chan]["time_s"], dv, dt_)
            peaks["accel"][chan] = p
            vv[f"accel.{chan}_peak_g"] = U.vv20(
                p["sim_g"], p["data_g"], sim_peaks[chan]["u_num_g"],
                (mpk.get(chan) or {}).get("value_std_g") or 0.0,
                accel_noise_g(ta, acc[f"{chan}_g"].to_numpy(float)))
    if cfg.reference.peak_radial_g is not None:
        p = C.compare_peak(sim_peaks["radial"]["value_g"], sim_peaks["radial"]["time_s"],
                           cfg.reference.peak_radial_g, cfg.reference.peak_time_s)
        peaks["reference"] = {"radial": p}
        vv["reference.radial_peak_g"] = U.vv20(
            p["sim_g"], p["data_g"], sim_peaks["radial"]["u_num_g"],
            (mpk.get("radial") or {}).get("value_std_g") or 0.0, 0.0)
        if p["time_error_s"] is not None:
            vv["reference.radial_peak_time_s"] = U.vv20(
                p["sim_time_s"], p["data_time_s"], 0.0,
                (mpk.get("radial") or {}).get("time_std_s") or 0.0, 0.0)

    entry = None
    if es.get("source") == "measured" and cfg.reference.entry_state is not None:
        entry = C.compare_entry_state(es, cfg.reference.entry_state)
    # information, not part of the verdict: the same model from the published entry state
    from_published = None
    spp = paths.p("sim_published.csv")
    if es.get("source") == "measured" and spp.is_file():
        sp_df = read_csv(spp, "simulation from the published entry state", SIM_COLUMNS)
        from_published = {}
        for name, r in traj.items():
            q = C.compare_trajectory(sp_df["t_s"], sp_df["x_m"], sp_df["y_m"], sp_df["theta_deg"],
                                     r["series"]["t_s"], r["series"]["dx_data_mm"],
                                     r["series"]["dy_data_mm"], r["series"]["slope_data_deg"],
                                     travel=1)
            q.pop("series")
            q["travel"] = r["travel"]  # the series are already mapped onto the travel
            from_published[name] = q
        v, tp = C.find_peak(sp_df["t_s"], sp_df["radial_g"], sgn)
        from_published["radial_peak"] = {"value_g": v, "time_s": tp}
    comp = {
        "run": cfg.name,
        "synthetic": cfg.synthetic,
        "entry_state_source": es.get("source"),
        "trajectory": traj,
        "simulated_peaks": sim_peaks,
        "peaks": peaks,
        "entry_state": entry,
        "from_published_entry_state": from_published,
        "vv20": vv,
        "mc": None if mc is None else {
            "n": mc["n"], "seed": mc["seed"], "n_overturned": mc["n_overturned"],
            "peaks": mc["peaks"], "final_theta_deg": mc["final_theta_deg"]},
        "sensor_from_tail_m": sensor_station(cfg),
        "truth": truth_check(cfg, paths, es),
    }
    comp["verdict"] = C.evaluate_tolerances(comp, cfg.tolerances)
    write_json(out, clean_json(comp))


# ---------------------------------------------------------------------- report context

ASSUMPTIONS = [
    "Planar motion of a rigid, axisymmetric slender body in the vertical plane of the "
    "trajectory; body axes at the CG, x toward the nose. Slope angle below the horizontal "
    "direction of travel, nose down positive; angle of attack = slope - path angle; pitch "
    "rate positive when it increases the slope (docs/model.md).",
    "Measured mass, CG station and pitch inertia of the run are used as given; the uniform-body "
    "values of the paper's Eqs. 2, 3 and 20 are not (Eq. 20 needs the body density, not the "
    "water's).",
    "Added masses lambda22, lambda26, lambda66 by strips over the wetted part (sectional value "
    "pi rho R^2), taken about the CG (Eq. 13 corrected); their rates from the sectional value at "
    "the waterline station times the immersion rate (Eq. 14 corrected); the added-mass "
    "accelerations sit in the mass matrix, solved at every step.",
    "Buoyancy is rho g times the wetted volume, acting at its centroid; its moment is r x F "
    "(the paper's Eq. 6/19 sign pitches the nose the wrong way), and gravity and buoyancy are "
    "projected on body axes for the slope convention.",
    "Viscous loads: slender-body crossflow (Allen-Perkins) integrated by strips with the local "
    "normal velocity, plus an axial drag, scaled by the wetted part; they hold viscous parts "
    "only, so the potential (Munk) lift and moment of the added-mass terms are not counted "
    "twice.",
    "Wetted length: where the body axis crosses the undisturbed flat free surface (geometric), "
    "or the paper's dx_a = u dt when [simulation] wetted = \"axial\".",
    "Not modelled: free-surface deformation, splash, the cavity and its closure, slamming, "
    "structural flexibility (the paper lists the same limits). Most of the remaining slope "
    "error is expected in the first milliseconds after entry.",
    "Integration: classic RK4 at the run's fixed step; the numerical uncertainty is estimated "
    "from a second run at twice the step.",
    "Loads are the specific force at the accelerometer station in body axes, in g "
    "(9.80665 m/s^2); with no [accelerometer] section the station is the CG.",
    "Other corrections to the paper (Eq. 1 ogive radius, dimensional coefficients of Eq. 15, "
    "the wetted area of Eq. 17, the sign conventions of the two result sections) are listed in "
    "docs/model.md.",
]


def _read_png_rgb(path: Path, max_px: int = 640):
    import cv2

    img = cv2.imdecode(np.frombuffer(path.read_bytes(), np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise InputError(f"{path}: not a readable PNG image")
    h, w = img.shape[:2]
    if max(h, w) > max_px:  # the report shows it a few inches wide
        f = max_px / max(h, w)
        img = cv2.resize(img, (max(1, round(w * f)), max(1, round(h * f))),
                         interpolation=cv2.INTER_AREA)
    return img[:, :, ::-1].copy()


def report_context(cfg: RunConfig, paths: Paths) -> dict:
    """Everything the report writers need, read from the processed folder."""
    import pandas as pd

    comp = read_json(paths.p("comparison.json"), "comparison")
    prov = read_json(paths.p("provenance.json"), "provenance")
    es = read_json(paths.p("entry_state.json"), "entry state")
    sim = read_csv(paths.p("sim.csv"), "simulation", SIM_COLUMNS)
    sim_pub = None
    if es.get("source") == "measured" and paths.p("sim_published.csv").is_file():
        sim_pub = read_csv(paths.p("sim_published.csv"), "simulation", SIM_COLUMNS)
    mc = None
    if paths.p("mc_band.csv").is_file() and paths.p("mc_summary.json").is_file():
        b = read_csv(paths.p("mc_band.csv"), "Monte Carlo band")
        mc = {c: b[c].to_numpy(float) for c in b.columns}
        pth = read_csv(paths.p("mc_paths.csv"), "Monte Carlo paths", ("sample", "x_m", "y_m"))
        k = int(pth["sample"].max()) + 1
        mc["paths_x_m"] = pth["x_m"].to_numpy(float).reshape(k, -1)
        mc["paths_y_m"] = pth["y_m"].to_numpy(float).reshape(k, -1)
    track_uw = None
    if paths.p("track_underwater.csv").is_file() and "underwater" in cfg.cameras:
        tr = read_track_ok(paths.p("track_underwater.csv"), "underwater track", partial=True)
        track_uw = pd.DataFrame({"t_s": tr["t_s"] - track_shift_s(es), "slope_deg": tr["slope_deg"]})
    onshore = None
    if es.get("source") == "measured" and paths.p("track_onshore.csv").is_file():
        tr = read_track_ok(paths.p("track_onshore.csv"), "on-shore track")
        cam = cfg.camera("onshore")
        onshore = {"x_m": cam.travel * (tr["cg_x_mm"].to_numpy(float) - es["x_mm"]) / 1e3,
                   "y_m": (tr["cg_y_mm"].to_numpy(float) - es["y_mm"]) / 1e3}
    accel = None
    accel_note = ("No accelerometer in this run: the simulated specific force is at the CG."
                  if cfg.accelerometer is None else "")
    if cfg.accelerometer is not None and paths.p("accel_summary.json").is_file():
        sm = read_json(paths.p("accel_summary.json"), "accelerometer summary")
        accel_note = (f"Accelerometer {sm.get('mcap', '')} ({sm.get('encoding', '')}, "
                      f"{sm.get('message_count', '-')} messages at {sm.get('sample_rate_hz', 0):.0f} Hz), "
                      f"station {cfg.accelerometer.sensor_from_tail_m:g} m from the tail, filtered "
                      f"to CFC {sm.get('cfc', '-')} (SAE J211, -3 dB at {sm.get('f_3db_hz', 0):g} Hz, "
                      f"zero phase); time base: {(sm.get('time_base') or {}).get('detail', '-')}.")
    if cfg.accelerometer is not None and paths.p("accel.csv").is_file():
        accel = read_csv(paths.p("accel.csv"), "accelerometer table", ("t_s", "axial_g", "radial_g"))
        te = float(sim["t_s"].iloc[-1])
        accel = accel[(accel["t_s"] >= -0.01) & (accel["t_s"] <= te)]
    frames = {}
    for name in ("onshore", "underwater"):
        p = paths.p(f"frame_{name}.png")
        if name in cfg.cameras and p.is_file():
            frames[name] = _read_png_rgb(p)
    if es.get("source") == "measured":
        note = (f"Measured: ballistic regression (Eqs. 23-25) of the on-shore track, "
                f"{es.get('n_samples')} samples ({es.get('sampling')} sampling), residual RMS "
                f"{es.get('residual_rms_mm', float('nan')):.2f} mm; the simulation starts from it.")
    else:
        note = ("Published: the run has no on-shore camera, so the simulation starts from the "
                "run's published entry state [reference.entry_state]; it is not measured here.")
    ref_peak = None
    if cfg.reference.peak_radial_g is not None:
        ref_peak = {"value_g": cfg.reference.peak_radial_g, "time_s": cfg.reference.peak_time_s}
    return {
        "run": {"name": cfg.name, "description": cfg.description, "synthetic": cfg.synthetic},
        "provenance": prov,
        "entry_state": {"note": note,
                        "measured": es if es.get("source") == "measured" else None,
                        "published": cfg.reference.entry_state},
        "comparison": comp, "sim": sim, "sim_published": sim_pub, "mc": mc,
        "track_underwater": track_uw,
        "onshore_cg": onshore, "accel": accel, "accel_note": accel_note, "ref_peak": ref_peak,
        "frames": frames,
        "assumptions": ASSUMPTIONS,
    }


ALL_MODULES = ["pipeline.model", "pipeline.vision", "pipeline.kinematics", "pipeline.sensors",
               "pipeline.compare", "pipeline.uncertainty", "pipeline.report", "pipeline.stages",
               "pipeline.config"]


LIBRARIES = ("numpy", "scipy", "pandas", "matplotlib", "opencv-python-headless", "mcap",
             "mcap-ros2-support")


def library_versions() -> dict[str, str]:
    from importlib import metadata

    out = {}
    for lib in LIBRARIES:
        try:
            out[lib] = metadata.version(lib)
        except metadata.PackageNotFoundError:
            out[lib] = "not installed"
    return out


def write_provenance(cfg: RunConfig, paths: Paths, runner: Runner, opts: "Options") -> None:
    """provenance.json: input SHA-256, package and code versions, configuration."""
    inputs = []
    for label, p in run_inputs(cfg).items():
        require_file(p, label)
        inputs.append({"label": label, "file": _rel_to_run(cfg, p), "sha256": runner.file_hash(p),
                       "bytes": p.stat().st_size})
    prov = {
        "run": cfg.name,
        "package_version": __version__,
        "code_version": code_version(ALL_MODULES),
        "modules": {m: module_source_hash(m)[:16] for m in ALL_MODULES},
        "inputs": inputs,
        "config_text": cfg.path.read_text(encoding="utf-8"),
        "python": f"{sys.version_info.major}.{sys.version_info.minor}",
        "libraries": library_versions(),
        "options": {"mc": opts.mc, "seed": opts.seed, "cfc": opts.cfc},
    }
    write_json(paths.p("provenance.json"), clean_json(prov))


# ---------------------------------------------------------------------- wiring

def build_stages(cfg: RunConfig, paths: Paths, opts: Options) -> list[Stage]:
    """The stages this run supports, in order (see the module docstring)."""
    P = paths.p
    model_cfg = model_inputs(cfg)
    stages: list[Stage] = []
    for name in ("onshore", "underwater"):
        if name in cfg.cameras:
            out = P(f"track_{name}.csv")
            stages.append(Stage(
                f"track_{name}", {"video": cfg.camera(name).video}, camera_slice(cfg, name),
                ["pipeline.vision", "pipeline.kinematics", "pipeline.model.geometry"],
                {"track": out}, lambda n=name, o=out: do_track(cfg, n, o, opts.quiet)))
    if "onshore" in cfg.cameras:
        stages.append(Stage(
            "entry_state", {"track": P("track_onshore.csv")},
            {**camera_slice(cfg, "onshore"), "g_ms2": cfg.water.g_ms2},
            ["pipeline.kinematics", "pipeline.stages"], {"entry_state": P("entry_state.json")},
            lambda: do_entry_state_measured(cfg, P("track_onshore.csv"), P("entry_state.json"))))
    else:
        published_entry_state(cfg)
        stages.append(Stage(
            "entry_state", {}, {"published": cfg.reference.entry_state}, ["pipeline.stages"],
            {"entry_state": P("entry_state.json")},
            lambda: do_entry_state_published(cfg, P("entry_state.json"))))
    if cfg.accelerometer is not None:
        acc = cfg.accelerometer
        stages.append(Stage(
            "accel", {"mcap": acc.mcap, "entry_state": P("entry_state.json")},
            {"accelerometer": {"mcap": _rel_to_run(cfg, acc.mcap), "topic": acc.topic,
                               "sensor_from_tail_m": acc.sensor_from_tail_m,
                               "cfc": opts.cfc if opts.cfc is not None else acc.cfc}},
            ["pipeline.sensors", "pipeline.stages"],
            {"accel": P("accel.csv"), "summary": P("accel_summary.json")},
            lambda: do_accel(cfg, P("entry_state.json"), P("accel.csv"),
                             P("accel_summary.json"), opts.cfc)))
    sim_inputs = {"entry_state": P("entry_state.json")}
    if cfg.vehicle.shape_csv is not None:
        sim_inputs["shape"] = cfg.vehicle.shape_csv
    stages.append(Stage(
        "simulate", sim_inputs, model_cfg, ["pipeline.model", "pipeline.stages"],
        {"sim": P("sim.csv"), "sim_2dt": P("sim_2dt.csv")},
        lambda: do_simulate(cfg, P("entry_state.json"), P("sim.csv"), P("sim_2dt.csv"))))
    if "onshore" in cfg.cameras and cfg.reference.entry_state is not None:
        stages.append(Stage(
            "simulate_published", {k: v for k, v in sim_inputs.items() if k != "entry_state"},
            {**model_cfg, "published": cfg.reference.entry_state},
            ["pipeline.model", "pipeline.stages"], {"sim": P("sim_published.csv")},
            lambda: do_simulate_published(cfg, P("sim_published.csv"))))
    data_inputs = {}
    if cfg.reference.table is not None:
        data_inputs["reference"] = cfg.reference.table
    if "underwater" in cfg.cameras:
        data_inputs["track_underwater"] = P("track_underwater.csv")
    mc_out = {"band": P("mc_band.csv"), "paths": P("mc_paths.csv"), "summary": P("mc_summary.json")}
    stages.append(Stage(
        "monte_carlo", {**sim_inputs, **data_inputs},
        {**model_cfg, "n": opts.mc, "seed": opts.seed, "peak_sign": peak_sign(cfg)},
        ["pipeline.model", "pipeline.uncertainty", "pipeline.stages"], mc_out,
        lambda: do_monte_carlo(cfg, P("entry_state.json"), paths, opts.mc, opts.seed)))
    cmp_inputs = {**sim_inputs, **data_inputs, "sim": P("sim.csv"), "sim_2dt": P("sim_2dt.csv")}
    if cfg.accelerometer is not None:
        cmp_inputs["accel"] = P("accel.csv")
    cmp_inputs["mc_summary"] = P("mc_summary.json")
    if "onshore" in cfg.cameras and cfg.reference.entry_state is not None:
        cmp_inputs["sim_published"] = P("sim_published.csv")
    cmp_inputs.update(truth_files(cfg))
    for name in ("onshore", "underwater"):
        if name in cfg.cameras:
            cmp_inputs[f"track_{name}"] = P(f"track_{name}.csv")
    stages.append(Stage(
        "compare", cmp_inputs,
        {"tolerances": cfg.tolerances,
         "reference": {"peak_radial_g": cfg.reference.peak_radial_g,
                       "peak_time_s": cfg.reference.peak_time_s,
                       "entry_state": cfg.reference.entry_state},
         "cameras": {n: dataclasses.asdict(c) for n, c in sorted(cfg.cameras.items())},
         "sensor_from_tail_m": sensor_station(cfg), "name": cfg.name, "synthetic": cfg.synthetic},
        ["pipeline.compare", "pipeline.uncertainty", "pipeline.stages"],
        {"comparison": P("comparison.json")}, lambda: do_compare(cfg, paths, P("comparison.json"))))
    for name in ("onshore", "underwater"):
        if name in cfg.cameras:
            out = P(f"frame_{name}.png")
            stages.append(Stage(
                f"frame_{name}", {"video": cfg.camera(name).video, "track": P(f"track_{name}.csv")},
                camera_slice(cfg, name), ["pipeline.vision", "pipeline.stages"], {"frame": out},
                lambda n=name, o=out: do_frames(cfg, n, P(f"track_{n}.csv"), o)))
    return stages


def report_stage(cfg: RunConfig, paths: Paths) -> Stage:
    P = paths.p
    names = ["comparison.json", "provenance.json", "entry_state.json", "sim.csv", "mc_band.csv",
             "mc_paths.csv", "mc_summary.json", "track_onshore.csv", "track_underwater.csv",
             "accel.csv", "accel_summary.json", "frame_onshore.png", "frame_underwater.png",
             "sim_published.csv"]
    inputs = {n: P(n) for n in names if P(n).is_file()}
    html, pdf = paths.reports / "report.html", paths.reports / "report.pdf"

    def run():
        from pipeline.report.writer import write_report
        write_report(report_context(cfg, paths), html, pdf)

    return Stage("report", inputs, {"name": cfg.name, "description": cfg.description,
                                    "synthetic": cfg.synthetic,
                                    "reference": dataclasses.asdict(cfg.reference)},
                 ["pipeline.report", "pipeline.stages"], {"html": html, "pdf": pdf}, run)


def _remove_stale(paths: Paths, names: list[str]) -> None:
    for n in names:
        paths.p(n).unlink(missing_ok=True)


def validate(run_dir, root=None, processed=None, reports=None, opts: Options | None = None,
             log=None) -> Result:
    """Run the whole pipeline on a run folder and write the report (see module docstring)."""
    opts = opts or Options()
    cfg = load_run(run_dir)
    paths = Paths.for_run(cfg.root, root, processed, reports)
    paths.processed.mkdir(parents=True, exist_ok=True)
    runner = Runner(paths.processed, paths.root, force=opts.force, quiet=opts.quiet, log=log)
    needed_by = {"video.onshore": "track_onshore", "video.underwater": "track_underwater",
                 "accelerometer": "accel", "reference.table": "compare",
                 "vehicle.shape_csv": "simulate"}
    for label, p in run_inputs(cfg).items():
        if not p.is_file():
            sec, _, key = label.rpartition(".")
            what = {"video.onshore": "[camera.onshore] video",
                    "video.underwater": "[camera.underwater] video",
                    "accelerometer": "[accelerometer] mcap"}.get(label, f"[{sec}] {key}")
            hint = ""
            t = cfg.raw.get("truth") if cfg.synthetic else None
            if isinstance(t, dict) and "scenario" in t and "seed" in t:
                try:
                    where = cfg.root.relative_to(Path.cwd().resolve()).as_posix()
                except ValueError:
                    where = str(cfg.root)
                hint = (f"; a synthetic run: regenerate it with `waterentry synth {where} "
                        f"--scenario {t['scenario']} --seed {t['seed']}`")
            raise InputError(f"stage {needed_by.get(label, 'validate')}: {p}: input file not "
                             f"found ({what} of {cfg.path.name}){hint}")
    for st in build_stages(cfg, paths, opts):
        if st.name == "monte_carlo":
            es = read_json(paths.p("entry_state.json"), "entry state")
            if opts.mc < 2 or entry_covariance(es) is None:
                _remove_stale(paths, ["mc_band.csv", "mc_paths.csv", "mc_summary.json"])
                runner.manifest["stages"].pop("monte_carlo", None)
                continue
        if st.name == "compare" and not paths.p("mc_summary.json").is_file():
            st.inputs.pop("mc_summary", None)
        runner.run(st)
    write_provenance(cfg, paths, runner, opts)
    runner.run(report_stage(cfg, paths))
    comp = read_json(paths.p("comparison.json"), "comparison")
    return Result(comparison=comp, passed=bool(comp["verdict"]["passed"]),
                  html=paths.reports / "report.html", pdf=paths.reports / "report.pdf",
                  ran=runner.ran, cached=runner.cached, timings=runner.timings)
