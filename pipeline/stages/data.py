"""The measured series a simulation is compared with, read from the run and its tracks."""

from __future__ import annotations

from pipeline.config import RunConfig
from pipeline.stages import catalog as C


def data_inputs(cfg: RunConfig, paths: C.Paths) -> dict:
    """The files :func:`data_sources` reads (label -> path)."""
    out = {}
    if cfg.reference.table is not None:
        out["reference"] = cfg.reference.table
    if "underwater" in cfg.cameras:
        out["track_underwater"] = paths.p(C.track("underwater"))
    return out


def data_sources(cfg: RunConfig, es: dict, paths: C.Paths) -> dict[str, dict]:
    """Measured trajectories to compare with: name -> dict(t_s, x_mm, y_mm, slope_deg, shift, travel).

    ``reference``: the run's reference table (its X direction inferred later
    against the simulation: see :func:`pipeline.compare.infer_travel`);
    ``track``: the usable rows of the underwater track (``ok`` rows and rows whose
    CG was placed from one end and the known length: :func:`catalog.usable_rows`).
    """
    out = {}
    if cfg.reference.table is not None:
        ref = C.read_reference_table(C.require_file(cfg.reference.table, "[reference] table"))
        out["reference"] = {"t_s": ref["t_s"].to_numpy(float), "x_mm": ref["x_mm"].to_numpy(float),
                            "y_mm": ref["y_mm"].to_numpy(float),
                            "slope_deg": ref["slope_deg"].to_numpy(float), "shift": 0.0,
                            "travel": None, "file": cfg.reference.table}
    if "underwater" in cfg.cameras:
        path = paths.p(C.track("underwater"))
        tr = C.read_track_ok(path, "underwater track", partial=True)
        if len(tr) >= 2:
            out["track"] = {"t_s": tr["t_s"].to_numpy(float), "x_mm": tr["cg_x_mm"].to_numpy(float),
                            "y_mm": tr["cg_y_mm"].to_numpy(float),
                            "slope_deg": tr["slope_deg"].to_numpy(float),
                            "shift": C.track_shift_s(es), "travel": cfg.camera("underwater").travel,
                            "file": path}
    return out


def peak_sign(cfg: RunConfig) -> int:
    """Direction of the radial overload: the reference's sign, else negative."""
    p = cfg.reference.peak_radial_g
    return 1 if (p is not None and p > 0) else -1
