"""Stage entry_state: the on-shore track (or the published state) -> entry_state.json.

Measured: least squares of Eqs. 23-25 (:func:`pipeline.kinematics.entry_state_from_track`)
on the ok rows of the on-shore track. A run without an on-shore camera starts
from its published ``[reference.entry_state]``, said so (``source``).
``waterentry entry-state`` calls :func:`measure` as the stage does.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.config import RunConfig
from pipeline.errors import InputError
from pipeline.ioutil import write_json
from pipeline.kinematics import entry_state_from_track
from pipeline.stages import catalog as C
from pipeline.stages.runner import Stage, clean_json
from pipeline.tables import read_csv

REQUIRED = ("t_s", "frame", "head_x_mm", "head_y_mm", "tail_x_mm", "tail_y_mm", "ok")
MC_KEYS = ("vx_ms", "vy_ms", "omega_degs", "theta_deg")
_OK_VALUES = {"1": True, "0": False, "true": True, "false": False, "1.0": True, "0.0": False}


def read_track(path: Path):
    """Read and check a track CSV; returns a DataFrame with the REQUIRED columns typed.

    Raises InputError (missing/empty/unparsable file, missing columns,
    non-numeric values, an ``ok`` column that is not 0/1).
    """
    import pandas as pd

    path = Path(path)
    df = read_csv(path, "track")
    df.columns = [str(c).strip() for c in df.columns]
    cols = list(df.columns)
    missing = [c for c in REQUIRED if c not in cols]
    if missing:
        px = [c for c in cols if c.endswith("_px")]
        unit = (f"; columns in pixels ({', '.join(px[:4])}) are not accepted, the track "
                f"must be in mm") if px else ""
        raise InputError(f"{path}: unknown track columns: missing {', '.join(missing)} "
                         f"(found {', '.join(cols[:12]) or 'none'}){unit}")
    for c in REQUIRED:
        if c == "ok":
            continue
        v = pd.to_numeric(df[c], errors="coerce")
        bad = v.isna() & df[c].notna()
        if bad.any():
            i = int(np.argmax(bad.to_numpy()))
            raise InputError(f"{path}: column {c} is not numeric (row {i + 1}: {df[c].iloc[i]!r})")
        df[c] = v.astype(float)
    okraw = df["ok"].astype(str).str.strip().str.lower()
    if not okraw.isin(list(_OK_VALUES)).all():
        i = int(np.argmax(~okraw.isin(list(_OK_VALUES)).to_numpy()))
        raise InputError(f"{path}: column ok must be 0/1 or true/false (row {i + 1}: "
                         f"{df['ok'].iloc[i]!r})")
    df["ok"] = okraw.map(_OK_VALUES).astype(bool)
    if df["frame"].isna().any():
        raise InputError(f"{path}: NaN in column frame")
    return df


def measure(cfg: RunConfig, track_csv: Path, camera: str = "onshore",
            all_frames: bool = False) -> dict:
    """Entry state of the run from a track file (the mapping entry_state.json holds)."""
    cam = cfg.camera(camera)
    df = read_track(track_csv)
    res = entry_state_from_track(
        df["t_s"].to_numpy(float), df["frame"].to_numpy(),
        df[["head_x_mm", "head_y_mm"]].to_numpy(float),
        df[["tail_x_mm", "tail_y_mm"]].to_numpy(float), df["ok"].to_numpy(),
        water_line_y_mm=cam.water_line_y_mm, travel=cam.travel, sample_every=cam.sample_every,
        length_m=cfg.vehicle.length_m, cg_from_tail_m=cfg.vehicle.cg_from_tail_m,
        g_ms2=cfg.water.g_ms2, all_frames=all_frames, source=str(track_csv))
    return clean_json({"source": "measured", **res})


def published(cfg: RunConfig) -> dict:
    """The run's published ``[reference.entry_state]``; InputError when it has none."""
    es = cfg.reference.entry_state
    if es is None:
        raise InputError(f"{cfg.path}: no [camera.onshore] to measure the entry state and no "
                         f"[reference.entry_state] to start from")
    return es


def published_mapping(cfg: RunConfig) -> dict:
    """entry_state.json of a run without an on-shore camera: the published state, said so."""
    return clean_json({"source": "published", **published(cfg)})


def covariance(es: dict) -> tuple[np.ndarray, np.ndarray] | None:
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


def stages(cfg: RunConfig, paths: C.Paths, opts) -> list[Stage]:
    out = paths.p(C.ENTRY_STATE)
    if "onshore" in cfg.cameras:
        track_csv = paths.p(C.track("onshore"))
        return [Stage("entry_state", {"track": track_csv},
                      {**C.camera_slice(cfg, "onshore"), "g_ms2": cfg.water.g_ms2},
                      ["pipeline.kinematics", *C.STAGE_CODE], {"entry_state": out},
                      lambda: write_json(out, measure(cfg, track_csv)))]
    published(cfg)
    return [Stage("entry_state", {}, {"published": cfg.reference.entry_state}, C.STAGE_CODE,
                  {"entry_state": out}, lambda: write_json(out, published_mapping(cfg)))]
