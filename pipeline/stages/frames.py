"""Stages frame_onshore, frame_underwater: one sampled frame with the detection drawn.

The frame is the middle one of the rows measured with the whole body in view
(``ok = 1``), or the middle row when none is. A calibrated camera's frame is
drawn in its rectified view, beside the raw frame.
"""

from __future__ import annotations

from pathlib import Path

from pipeline import adapter
from pipeline.config import RunConfig
from pipeline.errors import InputError
from pipeline.ioutil import write_bytes
from pipeline.stages import catalog as C
from pipeline.stages.runner import Stage
from pipeline.vision.images import png_bytes, side_by_side
from pipeline.vision.overlay import draw_track_row
from pipeline.vision.video import FrameReader


def overlay_png(cfg: RunConfig, name: str, track_csv: Path) -> bytes:
    """PNG bytes of the camera's chosen frame with its track row drawn."""
    cam = cfg.camera(name)
    df = C.read_track_csv(track_csv, f"{name} track")
    rows = df[df["ok"] == 1]
    if rows.empty:
        rows = df
    row = rows.iloc[len(rows) // 2]
    k = int(row["frame"])
    img = None
    for _, im in FrameReader(C.require_file(cam.video, f"[camera.{name}] video"),
                             lambda i: i == k, gray=False):
        img = im
        break
    if img is None:
        raise InputError(f"{cam.video}: frame {k} does not decode")
    raw = img
    if cam.calibration is not None:  # the rows are in the rectified view's pixels
        img = adapter.rectified(cam.calibration).rectify(img)
    drawn = draw_track_row(img, row, cfg.vehicle.cg_from_tail_m / cfg.vehicle.length_m)
    if cam.calibration is not None:  # the raw frame beside the rectified one
        drawn = side_by_side(raw, drawn)
    try:
        return png_bytes(drawn)
    except ValueError:
        raise InputError(f"{track_csv}: cannot encode the overlay frame") from None


def stages(cfg: RunConfig, paths: C.Paths, opts) -> list[Stage]:
    out = []
    for name in C.CAMERAS:
        if name not in cfg.cameras:
            continue
        dest, track_csv = paths.p(C.frame(name)), paths.p(C.track(name))

        def run(n=name, o=dest, t=track_csv):
            write_bytes(o, overlay_png(cfg, n, t))
        out.append(Stage(f"frame_{name}", {**C.camera_files(cfg, name), "track": track_csv},
                         C.camera_slice(cfg, name), ["pipeline.vision", *C.STAGE_CODE],
                         {"frame": dest}, run))
    return out
