"""Regress an on-shore track to the water-entry state (Eqs. 21-25).

Least squares of Eqs. 23-25 (gravity from the run, no drag) on the ok samples
of the track, every `sample_every` frames as in the paper unless --all-frames;
t_in is when the fitted nose tip reaches the camera's water line. Writes
entry_state.json (each value with its standard deviation, the state and
parameter covariances), the same file the validate stage writes, and its
provenance beside it (<out stem>_provenance.json); see docs/entry-state.md.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from pipeline import __version__
from pipeline.config import load_run
from pipeline.ioutil import sha256_file, write_json
from pipeline.kinematics import STATE_KEYS
from pipeline.stages.entry_state import measure


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("track", type=Path, help="track CSV from `waterentry track` (on-shore camera)")
    p.add_argument("--run", type=Path, required=True, help="run.toml (or its folder)")
    p.add_argument("--camera", default="onshore",
                   help="camera section of run.toml (default: onshore)")
    p.add_argument("--all-frames", action="store_true",
                   help="use every ok frame instead of every `sample_every`-th (the paper's)")
    p.add_argument("--out", type=Path, required=True, help="output entry_state.json")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")


def provenance_path(out: Path) -> Path:
    return out.with_name(f"{out.stem}_provenance.json")


def provenance(track_path: Path, run, camera: str) -> dict:
    """Where an entry state came from: tool, track file and hash, run and camera geometry."""
    cam = run.camera(camera)
    return {
        "tool": f"waterentry {__version__} entry-state",
        "track": Path(track_path).name,
        "track_sha256": sha256_file(track_path),
        "run": run.name,
        "camera": camera,
        "water_line_y_mm": cam.water_line_y_mm,
        "travel": cam.travel,
        "cg_fraction": run.vehicle.cg_from_tail_m / run.vehicle.length_m,
    }


def run(args) -> int:
    cfg = load_run(args.run)
    out = measure(cfg, args.track, args.camera, args.all_frames)
    prov = provenance(args.track, cfg, args.camera)
    write_json(args.out, out)
    write_json(provenance_path(args.out), prov)
    if not args.quiet:
        summary = {k: out[k] for k in STATE_KEYS}
        summary.update({f"{k}_std": out[f"{k}_std"] for k in STATE_KEYS})
        summary.update(n_samples=out["n_samples"], residual_rms_mm=out["residual_rms_mm"],
                       sampling=out["sampling"], sample_every=out["sample_every"])
        print(json.dumps(summary, indent=2))
    return 0
