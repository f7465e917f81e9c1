"""Read, filter and summarise an accelerometer MCAP log.

Reads the run's accelerometer topic (JSON+jsonschema or ROS 2
sensor_msgs/msg/Imu), applies the SAE J211 / ISO 6487 CFC filter (default
class from [accelerometer] cfc, else 60), puts the time on the water-entry base
(from the log's entry time and the measured t_in, or from the detected impact
onset with --detect-onset) and writes accel.csv (t_s, axial_g, radial_g,
lateral_g and the raw channels) with a summary JSON beside it, also printed.
See docs/accelerometer.md.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from pipeline.config import load_run
from pipeline.errors import InputError
from pipeline.ioutil import read_json
from pipeline.stages import accel as stage


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("mcap", type=Path, help="accelerometer log (MCAP)")
    p.add_argument("--run", type=Path, required=True, help="run.toml (or its folder)")
    p.add_argument("--cfc", type=int, choices=(60, 180, 600, 1000), default=None,
                   help="channel frequency class (default: [accelerometer] cfc, else 60)")
    p.add_argument("--topic", default=None, help="topic (default: [accelerometer] topic)")
    p.add_argument("--entry-state", type=Path, default=None,
                   help="entry_state.json: shift the entry by its measured t_in_s")
    p.add_argument("--entry-log-time-ns", type=int, default=None,
                   help="water entry on the log's clock [ns] (default: the log's metadata)")
    p.add_argument("--detect-onset", action="store_true",
                   help="take the water entry as the impact onset found in the signal")
    p.add_argument("--force-onset", action="store_true",
                   help="with --detect-onset: keep an onset found ambiguous (the summary "
                        "says why) instead of stopping")
    p.add_argument("--out", type=Path, required=True, help="output accel.csv")
    p.add_argument("--summary", type=Path, default=None,
                   help="summary JSON (default: <out stem>_summary.json beside --out)")


def summary_path(out: Path) -> Path:
    return out.with_name(f"{out.stem}_summary.json")


def t_in_from_entry_state(path: Path) -> float:
    """``t_in_s`` of an entry_state.json (InputError if missing or not finite)."""
    doc = read_json(path, "entry state")
    v = doc.get("t_in_s") if isinstance(doc, dict) else None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise InputError(f"{path}: entry state has no finite t_in_s")
    return float(v)


def run(args) -> int:
    cfg = load_run(args.run)
    if args.detect_onset and (args.entry_state or args.entry_log_time_ns is not None):
        raise InputError("--detect-onset cannot be combined with --entry-state or "
                         "--entry-log-time-ns")
    if args.force_onset and not args.detect_onset:
        raise InputError("--force-onset goes with --detect-onset")
    t_in = t_in_from_entry_state(args.entry_state) if args.entry_state else 0.0
    table, summary = stage.process(cfg, args.mcap, t_in, args.cfc, args.topic,
                                   entry_log_time_ns=args.entry_log_time_ns,
                                   detect_onset=args.detect_onset, force_onset=args.force_onset)
    stage.write(args.out, args.summary or summary_path(args.out), table, summary)
    print(json.dumps(summary, indent=2))
    return 0
