"""Every file of a run's processed folder, named once, with its reader.

A stage module asks the catalog for a path (:meth:`Paths.p` with a name from
here) and reads another stage's output with the reader below, so a file name
and its columns are written in one place.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.adapter import model_inputs
from pipeline.config import RunConfig
from pipeline.errors import InputError
from pipeline.ioutil import read_json
from pipeline.tables import read_csv

# ---------------------------------------------------------------- file names
ENTRY_STATE = "entry_state.json"
ACCEL = "accel.csv"
ACCEL_SUMMARY = "accel_summary.json"
SIM = "sim.csv"
SIM_2DT = "sim_2dt.csv"
SIM_PUBLISHED = "sim_published.csv"
MC_BAND = "mc_band.csv"
MC_PATHS = "mc_paths.csv"
MC_SUMMARY = "mc_summary.json"
COMPARISON = "comparison.json"
PROVENANCE = "provenance.json"
CAMERAS = ("onshore", "underwater")
# The code of the stages themselves, hashed into every stage's code version but
# the tracking's (a change to the wiring does not re-track the videos).
STAGE_CODE = ["pipeline.stages", "pipeline.adapter", "pipeline.tables"]
# in the reports folder
REPORT_HTML = "report.html"
REPORT_PDF = "report.pdf"


def track(camera: str) -> str:
    """track_<camera>.csv: the tracker's rows of one camera."""
    return f"track_{camera}.csv"


def frame(camera: str) -> str:
    """frame_<camera>.png: one sampled frame with the detection drawn."""
    return f"frame_{camera}.png"


def report_inputs() -> list[str]:
    """The processed files the report reads (those present are hashed into its key)."""
    return [COMPARISON, PROVENANCE, ENTRY_STATE, SIM, MC_BAND, MC_PATHS, MC_SUMMARY,
            track("onshore"), track("underwater"), ACCEL, ACCEL_SUMMARY, frame("onshore"),
            frame("underwater"), SIM_PUBLISHED]


# ---------------------------------------------------------------- columns
REFERENCE_COLUMNS = ("t_s", "slope_deg", "x_mm", "y_mm")
TRACK_COLUMNS = ("t_s", "frame", "head_x_mm", "head_y_mm", "tail_x_mm", "tail_y_mm",
                 "cg_x_mm", "cg_y_mm", "slope_deg", "ok")
SIM_COLUMNS = ("t_s", "x_m", "y_m", "theta_deg", "alpha_deg", "omega_degs", "u_ms", "w_ms",
               "immersed_m", "axial_g", "radial_g")
ACCEL_COLUMNS = ("t_s", "axial_g", "radial_g")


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

    @property
    def html(self) -> Path:
        return self.reports / REPORT_HTML

    @property
    def pdf(self) -> Path:
        return self.reports / REPORT_PDF


# ---------------------------------------------------------------- readers

def require_file(path: Path, what: str) -> Path:
    if not path.is_file():
        raise InputError(f"{path}: {what} not found")
    return path


def read_entry_state(paths: Paths) -> dict:
    return read_json(paths.p(ENTRY_STATE), "entry state")


def read_sim(path: Path, what: str = "simulation"):
    return read_csv(path, what, SIM_COLUMNS)


def read_accel(path: Path):
    return read_csv(path, "accelerometer table", ACCEL_COLUMNS)


def read_optional_json(path: Path, what: str) -> dict | None:
    return read_json(path, what) if path.is_file() else None


def read_reference_table(path: Path):
    df = read_csv(path, "reference table", REFERENCE_COLUMNS)
    vals = df[list(REFERENCE_COLUMNS)].to_numpy(float)
    if not np.all(np.isfinite(vals)):
        raise InputError(f"{path}: reference table holds empty or non-numeric values")
    return df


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


def read_track_csv(path: Path, what: str):
    return read_csv(path, what, TRACK_COLUMNS)


def read_track_ok(path: Path, what: str, partial: bool = False):
    return usable_rows(read_track_csv(path, what), partial)


def track_shift_s(es: dict) -> float:
    """Data time minus simulation time for the camera tracks [s].

    The cameras' clocks are nominal times from water entry (``t0_s``); the
    measured entry moment ``t_in_s`` on that clock is the simulation's t = 0.
    A published entry state has no such time: 0.
    """
    return float(es.get("t_in_s", 0.0)) if es.get("source") == "measured" else 0.0


# ---------------------------------------------------------------- run-folder files

def rel_to_run(cfg: RunConfig, path: Path) -> str:
    """A run-folder file as written in outputs: relative to the folder, else its name."""
    try:
        return Path(path).resolve().relative_to(cfg.root).as_posix()
    except ValueError:
        return Path(path).name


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
    if cfg.model.coefficients is not None:
        files["model.coefficients"] = cfg.model.coefficients
    files.update(truth_files(cfg))
    return files


def camera_files(cfg: RunConfig, name: str) -> dict[str, Path]:
    """The files a camera's stages read: its video, and its calibration when it has one
    (hashed into the stages' keys: a recalibration into the same file reruns them)."""
    cam = cfg.camera(name)
    return {"video": cam.video, **({"calibration": cam.calibration} if cam.calibration else {})}


def camera_slice(cfg: RunConfig, name: str) -> dict:
    """The configuration a camera's stages depend on."""
    cam = dataclasses.asdict(cfg.camera(name))
    cam["video"] = rel_to_run(cfg, cfg.camera(name).video)
    return {"camera": cam, "vehicle": model_inputs(cfg)["vehicle"]}
