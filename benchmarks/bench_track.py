"""Tracking speed, as a user runs it: ``waterentry track VIDEO --every 1`` against bare decoding.

Whole command: the console script in a subprocess (start-up, imports,
decoding, background, measurement, writing track.csv), on real video files:

- the synthetic run of ``waterentry synth --scenario paper --seed 0`` (the
  shipped run's videos: on shore 280 frames, under water 160 frames, 1024 x
  1024 mp4v), rendered once to a temporary folder;
- an under-water clip of the test corpus, ``waterentry synth --look random
  --seed CORPUS_SEED`` (tuning range, family normal), rendered
  once to the same folder;
- a 1000-frame 1024 x 1024 mp4v video of the paper's body moving and pitching
  across a textured background with sensor noise (on shore; its poses are
  known, so it also gives the accuracy).

Bare decoding is a loop of ``cv2.VideoCapture.read()`` over the same file in
this process (OpenCV already imported). Both are measured REPEATS times,
interleaved; the ratio of the rates uses the best time of each (the machine
may be shared; the best time is the least disturbed one). Targets: whole
command >= 0.7 x the bare decode rate on shore, >= 0.5 under water.
The 1000-frame video is also tracked in this process (``track_video``) for
the time split and the accuracy.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

N_FRAMES = 1000
SIZE = 1024
MPP = 4.0
REPEATS = 3
TARGET = {"onshore": 0.7, "underwater": 0.5}
CORPUS_SEED = 15  # a corpus clip of the tuning range, family normal (the body crosses the picture)


def _pose(k: int):
    """Centre (u, v) [px] and axis angle [rad] of the body in frame ``k``."""
    t = k / N_FRAMES
    # a looping path (a speed benchmark, not a flight): every pixel of the
    # path is free of the body in most frames, as in a real run
    cu = 512 + 250 * np.sin(2 * np.pi * 1.5 * t)
    cv_ = 512 + 200 * np.sin(2 * np.pi * t + 0.5)
    return cu, cv_, np.radians(30 + 40 * np.sin(2 * np.pi * t))


def _accuracy(df) -> tuple[float, float]:
    """Head and tail RMS error [px] of the ok rows against the drawn poses."""
    from pipeline.model.geometry import Shape

    r = Shape.paper(2.0).radius(np.array([1e-3, 2.0 - 1e-3]))
    sign = 1.0 if r[1] < r[0] else -1.0   # the pointed end (the nose) at s = 2, else s = 0
    ok = df["ok"].to_numpy() == 1
    cu, cv_, ang = _pose(df["frame"].to_numpy()[ok])
    half = sign * 0.5 * 2000.0 / MPP * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    c = np.stack([cu, cv_], axis=1)
    head = df[["head_u_px", "head_v_px"]].to_numpy()[ok]
    tail = df[["tail_u_px", "tail_v_px"]].to_numpy()[ok]
    return (float(np.sqrt(np.mean(np.sum((head - (c + half)) ** 2, axis=1)))),
            float(np.sqrt(np.mean(np.sum((tail - (c - half)) ** 2, axis=1)))))


def _write_video(path: Path) -> None:
    import cv2

    from pipeline.model.geometry import Shape

    rng = np.random.default_rng(0)
    v, u = np.mgrid[0:SIZE, 0:SIZE].astype(np.float32)
    bg = 150 + 30 * np.sin(u / 97.0) * np.cos(v / 131.0) + 20 * v / SIZE
    noise = [rng.normal(0, 2.5, (SIZE, SIZE)).astype(np.float32) for _ in range(7)]
    shape = Shape.paper(2.0)
    lut_s = np.linspace(-0.01, 2.01, 4097)
    lut_r = shape.radius(lut_s).astype(np.float32)
    L = 2000.0 / MPP
    # body coverage from the signed distance to its outline (a 1 px ramp),
    # pixel centres at integer (u, v)
    half = int(L / 2 + 20)
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 1000.0, (SIZE, SIZE))
    for k in range(N_FRAMES):
        cu, cv_, ang = _pose(k)
        e = np.array([np.cos(ang), np.sin(ang)])
        # the sprite box clipped to the picture (a negative start would
        # make an empty slice and a frame without the body)
        u0, u1 = max(0, int(cu - half)), min(SIZE, int(cu + half))
        v0, v1 = max(0, int(cv_ - half)), min(SIZE, int(cv_ + half))
        uu, vv = u[v0:v1, u0:u1] - cu, v[v0:v1, u0:u1] - cv_
        s = (uu * e[0] + vv * e[1]) * MPP / 1000 + 1.0
        n = (-uu * e[1] + vv * e[0]) * MPP / 1000
        r = np.interp(s, lut_s, lut_r).astype(np.float32)
        d = np.maximum(np.maximum(np.abs(n) - r, -s), s - 2.0) * 1000 / MPP
        cov = np.clip(0.5 - d, 0, 1)
        img = bg.copy()
        img[v0:v1, u0:u1] = img[v0:v1, u0:u1] * (1 - cov) + 50 * cov
        img += noise[k % 7]
        g = np.clip(img, 0, 255).astype(np.uint8)
        w.write(cv2.cvtColor(g, cv2.COLOR_GRAY2BGR))
    w.release()


def main() -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        run = tmp / "synth"
        subprocess.run(_console() + ["synth", str(run), "--scenario", "paper", "--seed", "0",
                                     "--quiet"], check=True)
        print(f"   rendered the paper run (synth) in {time.perf_counter() - t0:.1f} s")
        path = tmp / "bench.mp4"
        t0 = time.perf_counter()
        _write_video(path)
        print(f"   wrote {N_FRAMES} frames {SIZE}x{SIZE} in {time.perf_counter() - t0:.1f} s")
        _write_run(tmp / "bench.toml", path, run / "run.toml")
        out = {"whole_command": {
            "paper_onshore": _whole_command(run / "onshore.mp4", run / "run.toml", "onshore", tmp),
            "paper_underwater": _whole_command(run / "underwater.mp4", run / "run.toml",
                                               "underwater", tmp),
            "bench_onshore": _whole_command(path, tmp / "bench.toml", "onshore", tmp)}}
        clip = tmp / "corpus"
        subprocess.run(_console() + ["synth", str(clip), "--look", "random", "--seed",
                                     str(CORPUS_SEED), "--quiet"], check=True)
        video = json.loads((clip / "truth" / "clip.json").read_text())["clips"]["underwater"]
        out["whole_command"]["corpus_underwater"] = _whole_command(
            clip / video["video"], clip / "run.toml", "underwater", tmp)
        out.update(_measure(path))
        return out


def _console() -> list[str]:
    """The console script of this environment (or the module, where it is not installed)."""
    exe = Path(sys.executable).with_name("waterentry")
    return [str(exe)] if exe.is_file() else [sys.executable, "-m", "pipeline.cli"]


def _write_run(path: Path, video: Path, like: Path) -> None:
    """run.toml of the 1000-frame video: the run, vehicle and water of the
    rendered run ``like`` (the paper's body) and a camera at MPP mm/px, 1000 fps."""
    text = like.read_text()
    path.write_text(text[:text.index("[camera.")] + f"""[camera.onshore]
video = "{video.name}"
fps = 1000.0
sample_every = 1
mm_per_px = {MPP}
origin_px = [0.0, {float(SIZE)}]
travel = 1
water_line_y_mm = -1e5
t0_s = 0.0
""")


def _bare_decode(path: Path) -> tuple[int, float]:
    """Frames and seconds of a plain ``VideoCapture.read()`` loop over ``path``."""
    import cv2

    cap = cv2.VideoCapture(str(path))
    t0 = time.perf_counter()
    n = 0
    while cap.read()[0]:
        n += 1
    dt = time.perf_counter() - t0
    cap.release()
    return n, dt


def _whole_command(video: Path, run: Path, camera: str, tmp: Path) -> dict:
    """``waterentry track VIDEO --every 1`` (a subprocess) against bare decoding."""
    out = tmp / f"track_{camera}.csv"
    cmd = _console() + ["track", str(video), "--run", str(run), "--camera", camera,
                        "--every", "1", "--out", str(out), "--quiet"]
    t_decs, t_cmds, cpu = [], [], []
    load = os.getloadavg()[0]
    for _ in range(REPEATS):
        n, dt = _bare_decode(video)
        t_decs.append(dt)
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, stderr=subprocess.DEVNULL)
        t_cmds.append(time.perf_counter() - t0)
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu.append(r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime)
    rows = sum(1 for _ in out.open()) - 1
    dec_rate, cmd_rate = n / min(t_decs), rows / min(t_cmds)
    ratio = cmd_rate / dec_rate
    target = TARGET["underwater" if "under" in camera else "onshore"]
    print(f"   {video.name} ({camera}, {n} frames): whole command {cmd_rate:.0f} frames/s "
          f"(best of {', '.join(f'{x:.2f}' for x in t_cmds)} s), bare decode {dec_rate:.0f} "
          f"frames/s (best of {', '.join(f'{x:.2f}' for x in t_decs)} s), ratio {ratio:.2f} "
          f"(target >= {target}) {'PASS' if ratio >= target else 'FAIL'}; the command's CPU "
          f"time {', '.join(f'{x:.2f}' for x in cpu)} s; load average {load:.1f} before, "
          f"{os.getloadavg()[0]:.1f} after")
    return {"frames": n, "command_fps": cmd_rate, "decode_fps": dec_rate, "ratio": ratio,
            "target_ratio": target, "command_cpu_s": min(cpu), "load_average": load}


def _measure(path: Path) -> dict:
    """``track_video`` in this process on the 1000-frame video: time split and accuracy."""
    from pipeline.model.geometry import Shape
    from pipeline.vision import CameraModel, track_video

    cam = CameraModel("onshore", MPP, (0.0, float(SIZE)), -1e5, 1000.0, 0.0, 50, 1,
                      Shape.paper(2.0), 1.08)
    t_decs, t_trks, splits = [], [], []
    for _ in range(REPEATS):
        n, dt = _bare_decode(path)
        t_decs.append(dt)
        t0 = time.perf_counter()
        df = track_video(path, cam, every=1, quiet=True)
        t_trks.append(time.perf_counter() - t0)
        splits.append(df.attrs.get("timing_s", {}))
    t_dec, t_trk = min(t_decs), min(t_trks)
    print(f"   decode times [s]: {', '.join(f'{x:.2f}' for x in t_decs)}; "
          f"tracking times [s]: {', '.join(f'{x:.2f}' for x in t_trks)}")
    dec_rate = n / t_dec
    trk_rate = len(df) / t_trk
    ratio = trk_rate / dec_rate
    print(f"   bare decode: {dec_rate:.0f} frames/s ({n} frames)")
    print(f"   in process : {trk_rate:.0f} frames/s ({len(df)} frames, ok {df['ok'].mean():.3f})")
    head_rms, tail_rms = _accuracy(df)
    print(f"   accuracy   : head {head_rms:.2f} px, tail {tail_rms:.2f} px RMS on the ok frames")
    print(f"   ratio      : {ratio:.2f} (in process: track_video against bare decoding)")
    # time split of the fastest tracking run (decode = decoding, grey
    # conversion and keeping the frames; background; measure)
    tm = splits[int(np.argmin(t_trks))]
    route = df.attrs.get("grey_route", "?")
    print("   tracking time split [s]: " + ", ".join(f"{k} {v:.2f}" for k, v in tm.items())
          + f" (grey frames from: {route})")
    return {"decode_fps": dec_rate, "track_fps": trk_rate, "ratio": ratio,
            "ok_fraction": float(df["ok"].mean()),
            "head_rms_px": head_rms, "tail_rms_px": tail_rms,
            "timing_s": tm, "grey_route": route}


if __name__ == "__main__":
    if len(sys.argv) > 1:  # an existing video: measure only
        _measure(Path(sys.argv[1]))
    else:
        main()
