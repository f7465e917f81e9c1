"""A corpus clip's run folder: run.toml, the video in its codec, the truth.

:func:`write_corpus_run` writes what ``waterentry synth --look random``
writes for the clips of :mod:`pipeline.synth.corpus`.
"""

from __future__ import annotations

import math

import numpy as np

from pipeline.synth.corpus import EVALUATION_SEED, TRUTH_COLUMNS, Clip, max_step_px, truth_rows
from pipeline.synth.names import FAMILIES


def clip_summary(clip: Clip) -> dict:
    """What was drawn for a clip (truth/clip.json)."""
    d = dict(seed=clip.seed, family=clip.family, camera=clip.camera,
             range="tuning" if clip.seed < EVALUATION_SEED else "evaluation",
             width=clip.width, height=clip.height, fps=clip.fps, n_frames=clip.n_frames,
             codec=clip.codec, video=clip.video_name, file_fps=file_fps(clip),
             mm_per_px=clip.mm_per_px,
             length_m=clip.length_m, length_px=clip.length_px, shape=clip.shape_kind,
             travel=clip.travel, water_line_v_px=clip.v_water, border=clip.border,
             direction=clip.direction, theta0_deg=math.degrees(clip.theta0),
             theta1_deg=math.degrees(float(clip.theta(1.0))), blur_px=clip.blur_px,
             max_step_px=max_step_px(clip), small=clip.small)
    d["look"] = {k: v for k, v in clip.look.items() if not isinstance(v, np.ndarray)}
    return d


# ---------------------------------------------------------------- the run folder

def run_toml(clips: list[Clip], command: str) -> str:
    """run.toml of a corpus run folder (one [camera.*] section per clip)."""
    from pipeline.synth.runfolder import toml_section

    c0 = clips[0]
    head = [f"# Corpus clip written by `{command}`.",
            "# The footage is rendered from an exact synthetic truth (truth/); it is not a "
            "recording.",
            f"# Seed {c0.seed}: {'tuning' if c0.seed < EVALUATION_SEED else 'evaluation'} "
            "range (seeds >= 1000 are never looked at while tuning)."]
    out = "\n".join(head) + "\n\n"
    out += toml_section("run", dict(name=f"corpus-{c0.family}-seed{c0.seed}",
                                description=f"Corpus clip, family {c0.family}: "
                                            f"{FAMILIES[c0.family]}. Not a recording.",
                                synthetic=True))
    veh = dict(length_m=c0.length_m, mass_kg=round(40.0 * c0.length_m, 3),
               cg_from_tail_m=c0.cg_from_tail_m,
               pitch_inertia_kgm2=round(40.0 * c0.length_m ** 3 / 12.0, 4))
    if c0.shape_kind != "paper":
        veh["shape_csv"] = "shape.csv"
    out += toml_section("vehicle", veh)
    out += toml_section("water", dict(density_kgm3=1000.0, g_ms2=9.81))
    for c in clips:
        out += toml_section(f"camera.{c.camera}", dict(
            video=c.video_name, fps=c.fps, sample_every=1, mm_per_px=float(c.mm_per_px),
            origin_px=[float(c.origin_px[0]), float(c.origin_px[1])], travel=int(c.travel),
            water_line_y_mm=round(float(c.water_line_y_mm), 6), t0_s=0.0))
    truth = dict(corpus=True, seed=c0.seed, family=c0.family)
    for c in clips:
        truth[c.camera] = f"truth/{c.camera}.csv"
    truth["clip"] = "truth/clip.json"
    out += toml_section("truth", truth)
    return out.rstrip("\n") + "\n"


def write_video(clip: Clip, path, progress=None) -> None:
    """Render every frame of the clip into its codec (atomic)."""
    from pipeline.synth.looks import ClipRenderer
    from pipeline.synth.runfolder import encode_video

    fourcc = {"mp4v": "mp4v", "mjpg": "MJPG", "ffv1": "FFV1"}[clip.codec]
    encode_video(path, ClipRenderer(clip).render, clip.n_frames, file_fps(clip),
                 (clip.width, clip.height), fourcc, progress)


def file_fps(clip: Clip) -> float:
    """The frame rate stored in the file. FFmpeg's AVI muxer keeps only 26 of 80
    frames written at 2000 fps, so an .avi above 1000 fps stores 1000 fps as its
    playback rate (as high-speed cameras do); run.toml has the camera's rate."""
    return min(clip.fps, 1000.0) if clip.video_name.endswith(".avi") else clip.fps


def write_corpus_run(out_dir, clips: list[Clip], command: str, quiet: bool = True) -> dict:
    """Write a corpus run folder: run.toml, one video per clip, shape.csv (a table
    body), truth/<camera>.csv and truth/clip.json. Returns {relative path: bytes}.
    Written into a hidden temporary folder and moved into place when complete."""
    import cv2
    import pandas as pd

    from pipeline import __version__
    from pipeline.ioutil import sha256_file, write_csv, write_json, write_text
    from pipeline.progress import Progress
    from pipeline.synth.runfolder import staged_folder

    def fill(tmp_root):
        total = sum(c.n_frames for c in clips)
        with Progress(total, f"synth corpus seed {clips[0].seed}", enabled=not quiet) as prog:
            for c in clips:
                write_video(c, tmp_root / c.video_name, prog)
        c0 = clips[0]
        if c0.shape_kind != "paper":
            st = c0.shape.breakpoints_m
            write_csv(tmp_root / "shape.csv",
                      pd.DataFrame({"x_m": st, "r_m": c0.shape.radius(st)}))
        for c in clips:
            write_csv(tmp_root / "truth" / f"{c.camera}.csv",
                      pd.DataFrame(truth_rows(c), columns=TRUTH_COLUMNS))
        write_text(tmp_root / "run.toml", run_toml(clips, command))
        info = dict(generator="waterentry synth --look random", command=command,
                    waterentry=__version__, opencv=cv2.__version__,
                    clips={c.camera: clip_summary(c) for c in clips})
        info["sha256"] = {str(p.relative_to(tmp_root)): sha256_file(p)
                          for p in sorted(tmp_root.rglob("*")) if p.is_file()}
        write_json(tmp_root / "truth" / "clip.json", info)

    return staged_folder(out_dir, fill)
