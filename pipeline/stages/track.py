"""Stages track_onshore, track_underwater: a camera's video -> track_<camera>.csv.

The tracking is :func:`pipeline.vision.track_video`; ``waterentry track``
calls :func:`track_camera` as the stage does.
"""

from __future__ import annotations

from pathlib import Path

from pipeline import adapter
from pipeline.config import RunConfig
from pipeline.errors import InputError
from pipeline.ioutil import write_csv
from pipeline.stages import catalog as C
from pipeline.stages.runner import Stage
from pipeline.vision import track_video
from pipeline.vision.video import probe

MODULES = ["pipeline.vision", "pipeline.kinematics", "pipeline.model.geometry", "pipeline.adapter"]


def track_camera(cfg: RunConfig, name: str, video: Path | None = None, every: int | None = None,
                 overlay=None, quiet: bool = False):
    """Track one camera of the run in ``video`` (default: the camera's own) -> DataFrame."""
    cam = cfg.camera(name)
    video = cam.video if video is None else Path(video)
    if video == cam.video:
        C.require_file(video, f"[camera.{name}] video")
    return track_video(video, adapter.vision_camera(cfg, name), every=every, overlay=overlay,
                       quiet=quiet)


def stage_name(camera: str) -> str:
    return f"track_{camera}"


def sampled_pixels(cfg: RunConfig, name: str) -> int:
    """The pixels a camera's tracking measures (sampled frames x frame size, from the
    video's header): what its time goes with; 0 when the video does not open."""
    cam = cfg.camera(name)
    try:
        info = probe(cam.video)
    except InputError:
        return 0
    return -(-info.n_frames // max(1, cam.sample_every)) * info.width * info.height


def stages(cfg: RunConfig, paths: C.Paths, opts) -> list[Stage]:
    """One tracking stage per camera of the run."""
    out = []
    for name in C.CAMERAS:
        if name not in cfg.cameras:
            continue
        dest = paths.p(C.track(name))

        def run(n=name, o=dest):
            write_csv(o, track_camera(cfg, n, quiet=opts.quiet))
        out.append(Stage(stage_name(name), C.camera_files(cfg, name),
                         C.camera_slice(cfg, name), MODULES, {"track": dest}, run))
    return out
