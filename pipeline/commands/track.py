"""Track head, tail, CG and slope angle of the body in a video.

Writes track.csv with the columns t_s, frame, head_x_mm, head_y_mm, tail_x_mm,
tail_y_mm, cg_x_mm, cg_y_mm, slope_deg, ok (then reason, visible, length_mm,
pixel coordinates and fit diagnostics). Frames are counted from the start of
the file (no seeking); every sample_every-th frame of the camera is measured
unless --every is given.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("video", help="video file (on-shore or underwater camera)")
    p.add_argument("--run", required=True, help="run.toml (or the run folder)")
    p.add_argument("--camera", required=True, help="camera section of run.toml: onshore|underwater")
    p.add_argument("--every", type=int, default=None,
                   help="measure every N-th frame (default: the camera's sample_every)")
    p.add_argument("--overlay", default=None,
                   help="write the detection overlay: OUT.mp4 (video) or a folder (PNG files)")
    p.add_argument("--out", required=True, help="output CSV (track.csv)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args) -> int:
    from pipeline.config import load_run
    from pipeline.errors import InputError
    from pipeline.ioutil import write_csv
    from pipeline.stages import vision_camera
    from pipeline.vision import track_video

    cfg = load_run(args.run)
    cam = cfg.camera(args.camera)
    if args.every is not None and args.every < 1:
        raise InputError(f"--every must be an integer >= 1, got {args.every}")
    df = track_video(Path(args.video), vision_camera(cam, cfg.vehicle), every=args.every,
                     overlay=args.overlay, quiet=args.quiet)
    write_csv(args.out, df)
    n_ok = int(df["ok"].sum())
    print(f"track: {len(df)} sampled frames of {df.attrs['frames_decoded']} decoded, "
          f"{n_ok} with the whole body measured -> {args.out}", file=sys.stderr)
    return 0
