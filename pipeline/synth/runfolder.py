"""Write a complete synthetic run folder (``waterentry synth``).

:func:`write_run` renders both videos, writes the accelerometer log, the
ground truth (``truth/``) and a ``run.toml`` with every key the pipeline reads.
Everything is first written into a hidden temporary folder beside the target
and moved into place only when all files are complete, so a failure leaves no
partial run behind. Same scenario, seed and options give byte-identical files.
"""

from __future__ import annotations

import concurrent.futures
import copy
import contextlib
import dataclasses
import json
import math
import multiprocessing
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from pipeline.errors import InputError
from pipeline.ioutil import write_csv, write_json, write_text
from pipeline.synth.accel import ENTRY_LOG_TIME_NS, true_peaks, write_accel
from pipeline.synth.render import render_frame
from pipeline.synth.scenarios import TABLE1_CSV, PAPER_ALPHA_DEG, Scenario, truth_rows

TRUTH_COLUMNS = ["t_s", "frame", "head_x_mm", "head_y_mm", "tail_x_mm", "tail_y_mm",
                 "cg_x_mm", "cg_y_mm", "slope_deg", "visible"]

# the shipped run's published reference, tolerances and model settings
PAPER_REFERENCE = dict(
    source="Research on the water-entry attitude of a submersible aircraft: entry state "
           "(Model verification section), Table 1, Fig. 15",
    table="reference/table1.csv", peak_radial_g=-25.0, peak_time_s=0.07)
PAPER_ENTRY_REF = dict(vx_ms=21.7, vy_ms=19.48, omega_degs=25.43, theta_deg=59.93,
                       alpha_deg=PAPER_ALPHA_DEG)
TOLERANCES = dict(slope_rms_deg=4.0, slope_change_rms_deg=1.0, cg_rms_mm=120.0,
                  peak_radial_rel=0.25, peak_time_s=0.02)
SIMULATION = dict(dt_s=1e-4, t_end_s=0.15, wetted="geometric")


def toml_value(v) -> str:
    """A value of run.toml as TOML: bool, int, float (a numpy scalar too), str, or a
    list of them; ValueError for a non-finite number, TypeError for anything else."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(v)
        r = repr(float(v))
        return r if ("." in r or "e" in r) else r + ".0"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if hasattr(v, "item"):          # a numpy scalar
        return toml_value(v.item())
    raise TypeError(type(v))


def toml_section(name: str, items: dict) -> str:
    """``[name]`` and its ``key = value`` lines, a blank line after them."""
    return f"[{name}]\n" + "".join(f"{k} = {toml_value(v)}\n" for k, v in items.items()) + "\n"


def entry_state_json(sc: Scenario) -> dict:
    """The exact state when the nose tip reaches the water line (truth/entry_state.json).

    ``t_in_s``: the entry moment on the cameras' clock (frame i at
    ``t0_s + i / fps``, times from the water entry), hence exactly 0 for the
    truth; ``x_mm, y_mm``: CG in the on-shore camera world frame; velocities
    along the travel and downward."""
    cam = sc.camera("onshore")
    e = sc.entry
    xe, ye = sc.truth.cg_entry_m
    x_mm, y_mm = cam.to_mm(xe, ye)
    nx, ny = cam.to_mm(0.0, 0.0)
    return {
        "t_in_s": 0.0,
        "x_mm": float(x_mm), "y_mm": float(y_mm),
        "vx_ms": e.vx_ms, "vy_ms": e.vy_ms, "omega_degs": e.omega_degs, "theta_deg": e.theta_deg,
        "alpha_deg": e.alpha_deg, "gamma_deg": e.gamma_deg,
        "nose_x_mm": float(nx), "nose_y_mm": float(ny),
        "camera": "onshore",
    }


def run_toml(sc: Scenario, peaks: dict, accel_format: str) -> str:
    """The run.toml text of a synthetic run."""
    cams = sc.cameras
    head = ["# Synthetic run folder written by `waterentry synth "
            f"--scenario {sc.name} --seed {sc.seed}`."]
    if sc.published:
        head += ["# The footage and the accelerometer log of this folder are a RENDERING OF",
                 "# PUBLISHED DATA (the entry state and Table 1 of the source paper), made by",
                 "# `waterentry synth --scenario paper`; they are not a recording."]
    else:
        head += ["# The footage and the accelerometer log are rendered from an exact synthetic",
                 "# truth (truth/); they are not a recording."]
    out = "\n".join(head) + "\n\n"
    name = "paper-30deg-0.7MPa" if sc.published else f"synth-{sc.name}-seed{sc.seed}"
    out += toml_section("run", dict(name=name, description=sc.description, synthetic=True))
    out += toml_section("vehicle", dict(length_m=sc.length_m, mass_kg=sc.mass_kg,
                                    cg_from_tail_m=sc.cg_from_tail_m,
                                    pitch_inertia_kgm2=sc.pitch_inertia_kgm2))
    out += toml_section("water", dict(density_kgm3=sc.density_kgm3, g_ms2=sc.g_ms2))
    for cname in ("onshore", "underwater"):
        c = cams[cname]
        view = (dict(calibration=f"calibration/{cname}.json") if cname in sc.rigs else
                dict(mm_per_px=float(c.mm_per_px),
                     origin_px=[float(c.origin_px[0]), float(c.origin_px[1])]))
        out += toml_section(f"camera.{cname}", dict(
            video=f"{cname}.mp4", fps=c.fps, sample_every=c.sample_every, **view,
            travel=int(c.travel), water_line_y_mm=round(float(c.water_line_y_mm), 6),
            t0_s=float(c.t0_s)))
    out += toml_section("accelerometer", dict(mcap="accel.mcap", topic="/accel",
                                          sensor_from_tail_m=sc.sensor_from_tail_m,
                                          entry_log_time_ns=ENTRY_LOG_TIME_NS))
    physics = sc.options.get("physics_truth") or {}
    sim = SIMULATION
    if physics:          # the run is simulated with the entry model its truth was made with
        from pipeline.synth.physics import physics_hydro

        entry_model = physics_hydro(physics).entry_model
        if entry_model != "geometric":
            sim = dict(SIMULATION, entry_model=entry_model)
    out += toml_section("simulation", sim)
    if sc.published:
        ref = dict(PAPER_REFERENCE)
        es = PAPER_ENTRY_REF
    else:
        es_t = entry_state_json(sc)
        ref = dict(source=f"synthetic truth of scenario {sc.name}, seed {sc.seed} "
                          "(truth/entry_state.json, truth/accel.json, truth/underwater.csv)",
                   table="reference/table.csv", peak_radial_g=peaks["peak_radial_g"],
                   peak_time_s=peaks["peak_radial_time_s"])
        es = {k: es_t[k] for k in ("vx_ms", "vy_ms", "omega_degs", "theta_deg", "alpha_deg")}
    out += toml_section("reference", ref)
    out += toml_section("reference.entry_state", es)
    out += toml_section("tolerances", TOLERANCES)
    out += toml_section("truth", dict(
        scenario=sc.name, seed=sc.seed, onshore="truth/onshore.csv",
        underwater="truth/underwater.csv", entry_state="truth/entry_state.json",
        accel="truth/accel.json", accel_format=accel_format))
    return out.rstrip("\n") + "\n"


def provenance(sc: Scenario, accel_format: str, folder: Path) -> dict:
    """truth/provenance.json: generator, versions, options and the SHA-256 of every
    file written so far (no times, no absolute paths)."""
    import cv2
    import scipy

    from pipeline import __version__
    from pipeline.ioutil import sha256_file

    files = {str(p.relative_to(folder)): sha256_file(p)
             for p in sorted(folder.rglob("*")) if p.is_file()}
    out = {
        "generator": "waterentry synth",
        "waterentry": __version__,
        "command": f"waterentry synth OUT_DIR --scenario {sc.name} --seed {sc.seed}",
        "scenario": sc.name, "seed": sc.seed, "options": sc.options,
        "accel_format": accel_format,
        "libraries": {"numpy": np.__version__, "scipy": scipy.__version__,
                      "opencv": cv2.__version__},
        "published_data": sc.published,
        "fit": {k: float(v) for k, v in sc.fit_info.items()},
        "sha256": files,
    }
    return out


def write_video(sc: Scenario, cam_name: str, path: Path, progress=None) -> None:
    """Render every frame of one camera into an mp4v video at the camera's fps."""
    cam = sc.camera(cam_name)
    rig = sc.rigs.get(cam_name)
    frame = lambda i: render_frame(sc, cam_name, i)  # noqa: E731
    if rig is not None:  # drawn on a finer orthographic view, then seen through the lens
        from pipeline.synth.rig import cover_camera, through_rig, warp_maps

        cover, view = cover_camera(cam, rig)
        sc_cover = dataclasses.replace(sc, cameras={**sc.cameras, cam_name: cover})
        maps = warp_maps(rig, view)
        frame = lambda i: through_rig(render_frame(sc_cover, cam_name, i), maps)  # noqa: E731
    encode_video(path, frame, cam.n_frames, cam.fps, (cam.width, cam.height), "mp4v", progress)


def encode_video(path: Path, frame, n_frames: int, fps: float, size: tuple[int, int],
                 fourcc: str, progress=None) -> None:
    """Write the BGR images ``frame(i)``, i < ``n_frames``, into a video at ``path``
    (atomic) with FFmpeg's ``fourcc`` encoder at ``fps``; ``size`` is (width, height)
    [px]. InputError naming the file when no writer opens."""
    import cv2

    from pipeline.ioutil import atomic_path

    with atomic_path(path) as tmp:
        vw = cv2.VideoWriter(str(tmp), cv2.CAP_FFMPEG, cv2.VideoWriter_fourcc(*fourcc), fps,
                             size, True)
        if not vw.isOpened():
            raise InputError(f"{path}: cannot open a video writer ({fourcc})")
        try:
            for i in range(n_frames):
                vw.write(frame(i))
                if progress is not None:
                    progress.update()
        finally:
            vw.release()


def reference_table(sc: Scenario) -> "object":
    """Truth table in the layout of the paper's Table 1 (t_s, slope_deg, x_mm, y_mm):
    the CG and slope in the under-water camera frame every ``sample_every`` frames
    from 0.02 s to 0.105 s."""
    import pandas as pd

    cam = sc.camera("underwater")
    frames = [f for f in range(0, cam.n_frames, cam.sample_every)
              if 0.02 - 1e-9 <= cam.frame_time(f) <= 0.105 + 1e-9]
    rows = truth_rows(sc, "underwater", frames)
    return pd.DataFrame({"t_s": [r["t_s"] for r in rows], "slope_deg": [r["slope_deg"] for r in rows],
                         "x_mm": [r["cg_x_mm"] for r in rows], "y_mm": [r["cg_y_mm"] for r in rows]})


def _write_videos(sc: Scenario, folder: Path, quiet: bool) -> None:
    """Render both videos of ``sc`` into ``folder`` (onshore.mp4, underwater.mp4)."""
    from pipeline.progress import Progress

    total = sc.cameras["onshore"].n_frames + sc.cameras["underwater"].n_frames
    with Progress(total, f"synth {sc.name}", enabled=not quiet) as prog:
        # The two videos are independent (every frame renders on its own, in
        # any order): the under-water one renders in a second process while
        # this one renders the on-shore video. Same bytes as one after the other.
        # The job's arguments are pickled by the pool's feeder thread while
        # this thread renders: the worker gets its own copy of the scenario,
        # whose caches the on-shore rendering fills meanwhile (pickling the
        # shared one failed with "dictionary changed size during iteration").
        ctx = multiprocessing.get_context("fork") if hasattr(os, "fork") else None
        with concurrent.futures.ProcessPoolExecutor(max_workers=1, mp_context=ctx) as pool:
            job = pool.submit(write_video, copy.deepcopy(sc), "underwater",
                              folder / "underwater.mp4")
            write_video(sc, "onshore", folder / "onshore.mp4", prog)
            job.result()
            prog.update(sc.cameras["underwater"].n_frames)


def write_videos(run_dir, sc: Scenario, quiet: bool = True) -> list[str]:
    """Render only the two videos of ``sc`` into the existing run folder ``run_dir``.

    Nothing else in the folder is touched: its run.toml, log and truth stay
    as committed. Each video is checked against the SHA-256 that the folder's
    ``truth/provenance.json`` recorded when the run was written; returns one
    line per video that differs (empty when both are the recorded bytes)."""
    import json

    from pipeline.ioutil import sha256_file

    run_dir = Path(run_dir)
    if not (run_dir / "run.toml").is_file():
        raise InputError(f"{run_dir}: not a run folder (no run.toml); write one with "
                         "waterentry synth without --videos-only")
    prov_path = run_dir / "truth" / "provenance.json"
    try:
        recorded = json.loads(prov_path.read_text()).get("sha256", {}) if prov_path.is_file() else {}
    except (OSError, ValueError) as exc:
        raise InputError(f"{prov_path}: cannot read the recorded hashes ({exc})") from None
    notes = []

    def fill(tmp_root: Path) -> None:
        _write_videos(sc, tmp_root, quiet)
        for name in ("onshore.mp4", "underwater.mp4"):
            digest = sha256_file(tmp_root / name)
            if name in recorded and recorded[name] != digest:
                notes.append(f"{run_dir / name}: rendered bytes differ from the SHA-256 in "
                             f"{prov_path} (another encoder build?)")

    staged_folder(run_dir, fill)
    return notes


RIG_BOARD = (9, 6, 40.0)   # inner corners and square [mm] of the hand-held board


def _write_rig(folder: Path, cname: str, rig, seed: int) -> None:
    """The calibration images of a rig camera and its true parameters:
    calibration/<camera>/views/*.png, plane.png, truth/rig_<camera>.json."""
    from pipeline.synth.rig import board_square_mm, write_board_set

    cols, rows, square = RIG_BOARD
    plane_sq = board_square_mm(rig)
    centre = rig.plane_points([[(rig.width - 1) / 2, (rig.height - 1) / 2]])[0]
    origin = (round(float(centre[0]) - 4 * plane_sq, -1), round(float(centre[1]) - 2.5 * plane_sq, -1))
    write_board_set(folder / "calibration" / cname, rig, cols, rows, square, 15, seed,
                    plane_square_mm=plane_sq, plane_origin_mm=origin)
    write_json(folder / "truth" / f"rig_{cname}.json", {
        "camera_matrix": rig.k.tolist(), "dist_coeffs": [float(v) for v in rig.dist],
        "r_world_to_camera": rig.r_wc.tolist(), "t_world_to_camera_mm": rig.t_wc.tolist(),
        "image_size": [rig.width, rig.height],
        "calibrate": (f"waterentry calibrate calibration/{cname}/views/*.png --run run.toml "
                      f"--camera {cname} --board {cols}x{rows} --square-mm {square:g} --plane "
                      f"calibration/{cname}/plane.png --plane-square-mm {plane_sq:g} "
                      f"--plane-origin-mm {origin[0]:g},{origin[1]:g}"),
        "plane_square_mm": plane_sq, "plane_origin_mm": list(origin)})


def write_run(out_dir, sc: Scenario, accel_format: str = "json", quiet: bool = True) -> dict:
    """Write the complete run folder of scenario ``sc`` into ``out_dir``.

    Returns a summary: files written (relative path -> bytes)."""
    import pandas as pd

    out_dir = Path(out_dir)

    def fill(tmp_root: Path) -> None:
        _write_videos(sc, tmp_root, quiet)
        for cname, rig in sorted(sc.rigs.items()):
            _write_rig(tmp_root, cname, rig, sc.seed)
        sig = write_accel(sc, tmp_root / "accel.mcap", accel_format)
        peaks = true_peaks(sc, sig)
        for cname in ("onshore", "underwater"):
            df = pd.DataFrame(truth_rows(sc, cname), columns=TRUTH_COLUMNS)
            write_csv(tmp_root / "truth" / f"{cname}.csv", df)
        write_json(tmp_root / "truth" / "entry_state.json", entry_state_json(sc))
        write_json(tmp_root / "truth" / "accel.json", peaks)
        if sc.published:
            target = out_dir / "reference" / "table1.csv"
            if not (target.exists() and target.resolve() == TABLE1_CSV.resolve()):
                (tmp_root / "reference").mkdir(exist_ok=True)
                shutil.copyfile(TABLE1_CSV, tmp_root / "reference" / "table1.csv")
        else:
            write_csv(tmp_root / "reference" / "table.csv", reference_table(sc))
        write_text(tmp_root / "run.toml", run_toml(sc, peaks, accel_format))
        write_json(tmp_root / "truth" / "provenance.json", provenance(sc, accel_format, tmp_root))

    return staged_folder(out_dir, fill)


def staged_folder(out_dir, fill) -> dict:
    """Run ``fill(tmp_root)`` on a hidden temporary folder inside ``out_dir`` and
    move its files into ``out_dir`` once it has returned, so a failure leaves no
    partial run behind. Returns {relative path: bytes} of the files moved."""
    out_dir = Path(out_dir)
    created = not out_dir.exists()
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        tmp_root = Path(tempfile.mkdtemp(prefix=".synth-", dir=out_dir))
    except OSError as exc:
        raise InputError(f"{out_dir}: cannot write the run folder ({exc.strerror or exc})") from None
    written: dict[str, int] = {}
    try:
        fill(tmp_root)
        for p in sorted(tmp_root.rglob("*")):
            if p.is_file():
                rel = p.relative_to(tmp_root)
                dst = out_dir / rel
                dst.parent.mkdir(parents=True, exist_ok=True)
                os.replace(p, dst)
                with contextlib.suppress(OSError):
                    os.chmod(dst, 0o644)
                written[str(rel)] = dst.stat().st_size
    except OSError as exc:
        raise InputError(f"{out_dir}: cannot write the run folder ({exc.strerror or exc})") from None
    finally:
        shutil.rmtree(tmp_root, ignore_errors=True)
        if created and not written:  # nothing moved in: leave no empty folder behind
            with contextlib.suppress(OSError):
                out_dir.rmdir()
    return written
