"""Calibrate a camera: lens, distortion and the trajectory plane from a chessboard.

Views of the board moved around in front of the camera (images, or a video
whose frames are picked for coverage and sharpness) give the camera matrix
and distortion; one image of the board lying in the trajectory plane (its
rows along world +x) gives the plane. The world origin is the board's inner
corner nearest the image's bottom-left (--plane-origin-mm), x towards the
image's right, y up. Writes a JSON file (default calibration/NAME.json beside
run.toml) and prints the line to add to run.toml.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

from pipeline.config import load_run
from pipeline.errors import InputError
from pipeline.ioutil import atomic_path
from pipeline.vision.calibrate import Board, QualityError, calibrate_camera


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("inputs", nargs="+", type=Path, metavar="IMAGE_OR_VIDEO",
                   help="views of the board: images (PNG, JPEG...) or videos")
    p.add_argument("--run", required=True, type=Path, help="run.toml (or the run folder)")
    p.add_argument("--camera", required=True, help="camera section of run.toml")
    p.add_argument("--board", required=True, metavar="COLSxROWS",
                   help="inner corners of the chessboard, e.g. 9x6")
    p.add_argument("--square-mm", required=True, type=float, help="square size [mm]")
    p.add_argument("--plane", required=True, type=Path, metavar="PLANE_IMAGE",
                   help="image of the board lying in the trajectory plane, rows along +x")
    p.add_argument("--plane-origin-mm", default="0,0", metavar="X,Y",
                   help="world position of the plane board's origin corner [mm] (default 0,0)")
    p.add_argument("--plane-square-mm", type=float, default=None,
                   help="square size of the plane board if it is another board of the same "
                        "corner count [mm] (default --square-mm)")
    p.add_argument("--out", type=Path, default=None,
                   help="output JSON (default calibration/NAME.json beside run.toml)")
    p.add_argument("--force", action="store_true",
                   help="write the calibration even if a quality gate fails (it says so)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _board(text: str, square_mm: float) -> Board:
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not m:
        raise InputError(f"--board: expected COLSxROWS inner corners such as 9x6, got {text!r}")
    return Board(int(m.group(1)), int(m.group(2)), square_mm)


def _origin(text: str) -> tuple[float, float]:
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise InputError(f"--plane-origin-mm: expected X,Y in mm, got {text!r}") from None
    return x, y


def run(args) -> int:
    cfg = load_run(args.run)
    cfg.camera(args.camera)  # the section must exist
    board = _board(args.board, args.square_mm)
    try:
        doc = calibrate_camera(list(args.inputs), args.plane, board, args.camera,
                               plane_origin_mm=_origin(args.plane_origin_mm),
                               plane_square_mm=args.plane_square_mm, force=args.force,
                               quiet=args.quiet)
    except QualityError as exc:
        raise InputError(f"{exc}; or accept it with --force") from None
    out = args.out or cfg.root / "calibration" / f"{args.camera}.json"
    with atomic_path(out) as tmp:
        tmp.write_text(json.dumps(doc, indent=1) + "\n")
    try:
        rel = Path(out).resolve().relative_to(cfg.root.resolve()).as_posix()
    except ValueError:
        rel = str(Path(out).resolve())
    for w in doc["warnings"]:
        print(f"waterentry calibrate: warning: {w}", file=sys.stderr)
    print(f"reprojection RMS {doc['reprojection_rms_px']:.3f} px over {doc['n_views']} views, "
          f"corners over {doc['coverage']:.0%} of the frame; plane RMS "
          f"{doc['plane']['reprojection_rms_px']:.3f} px, "
          f"{doc['plane']['mm_per_px_at_board']:.3f} mm/px at the board")
    print(f"add to {Path(cfg.path).name}:  [camera.{args.camera}] calibration = \"{rel}\"")
    return 0
