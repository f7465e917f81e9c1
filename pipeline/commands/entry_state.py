"""Regress an on-shore track to the water-entry state (Eqs. 21-25).

Least squares of Eqs. 23-25 (gravity from the run, no drag) on the ok samples
of the track, every `sample_every` frames as in the paper unless --all-frames;
t_in is when the fitted nose tip reaches the camera's water line. Writes
entry_state.json (each value with its standard deviation, the state and
parameter covariances); see docs/entry-state.md.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

REQUIRED = ("t_s", "frame", "head_x_mm", "head_y_mm", "tail_x_mm", "tail_y_mm", "ok")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("track", type=Path, help="track CSV from `waterentry track` (on-shore camera)")
    p.add_argument("--run", type=Path, required=True, help="run.toml (or its folder)")
    p.add_argument("--camera", default="onshore",
                   help="camera section of run.toml (default: onshore)")
    p.add_argument("--all-frames", action="store_true",
                   help="use every ok frame instead of every `sample_every`-th (the paper's)")
    p.add_argument("--out", type=Path, required=True, help="output entry_state.json")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")


def read_track(path: Path):
    """Read and check a track CSV; returns a DataFrame with the REQUIRED columns typed.

    Raises InputError (missing/empty/unparsable file, missing columns,
    non-numeric values, an ``ok`` column that is not 0/1).
    """
    import numpy as np
    import pandas as pd

    from pipeline.errors import InputError

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: track not found")
    try:
        df = pd.read_csv(path)
    except pd.errors.EmptyDataError:
        raise InputError(f"{path}: track is empty") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(f"{path}: not a readable CSV track ({msg})") from None
    cols = [str(c).strip() for c in df.columns]
    df.columns = cols
    missing = [c for c in REQUIRED if c not in cols]
    if missing:
        px = [c for c in cols if c.endswith("_px")]
        unit = (f"; columns in pixels ({', '.join(px[:4])}) are not accepted, the track "
                f"must be in mm") if px else ""
        raise InputError(f"{path}: unknown track columns: missing {', '.join(missing)} "
                         f"(found {', '.join(cols[:12]) or 'none'}){unit}")
    if len(df) == 0:
        raise InputError(f"{path}: track has a header but no rows")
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
    okmap = {"1": True, "0": False, "true": True, "false": False, "1.0": True, "0.0": False}
    if not okraw.isin(list(okmap)).all():
        i = int(np.argmax(~okraw.isin(list(okmap)).to_numpy()))
        raise InputError(f"{path}: column ok must be 0/1 or true/false (row {i + 1}: "
                         f"{df['ok'].iloc[i]!r})")
    df["ok"] = okraw.map(okmap).astype(bool)
    if df["frame"].isna().any():
        raise InputError(f"{path}: NaN in column frame")
    return df


def compute(track_path: Path, run, camera: str = "onshore", all_frames: bool = False) -> dict:
    """Entry state of a run from a track file (the library call the validate stage uses)."""
    from pipeline import __version__
    from pipeline.ioutil import sha256_file
    from pipeline.kinematics import entry_state_from_track

    cam = run.camera(camera)
    df = read_track(track_path)
    out = entry_state_from_track(
        df["t_s"].to_numpy(), df["frame"].to_numpy(),
        df[["head_x_mm", "head_y_mm"]].to_numpy(), df[["tail_x_mm", "tail_y_mm"]].to_numpy(),
        df["ok"].to_numpy(), water_line_y_mm=cam.water_line_y_mm, travel=cam.travel,
        sample_every=cam.sample_every, length_m=run.vehicle.length_m,
        cg_from_tail_m=run.vehicle.cg_from_tail_m, g_ms2=run.water.g_ms2,
        all_frames=all_frames, source=str(track_path))
    out["provenance"] = {
        "tool": f"waterentry {__version__} entry-state",
        "track": Path(track_path).name,
        "track_sha256": sha256_file(track_path),
        "run": run.name,
        "camera": camera,
        "water_line_y_mm": cam.water_line_y_mm,
        "travel": cam.travel,
        "cg_fraction": run.vehicle.cg_from_tail_m / run.vehicle.length_m,
    }
    return out


def run(args) -> int:
    from pipeline.config import load_run
    from pipeline.ioutil import write_json
    from pipeline.kinematics import STATE_KEYS

    cfg = load_run(args.run)
    out = compute(args.track, cfg, args.camera, args.all_frames)
    write_json(args.out, out)
    if not args.quiet:
        summary = {k: out[k] for k in STATE_KEYS}
        summary.update({f"{k}_std": out[f"{k}_std"] for k in STATE_KEYS})
        summary.update(n_samples=out["n_samples"], residual_rms_mm=out["residual_rms_mm"],
                       sampling=out["sampling"], sample_every=out["sample_every"])
        print(json.dumps(summary, indent=2))
    return 0
