"""The cost of a calibrated camera: rectifying every frame before it is tracked.

A synthetic run filmed through a distorted, tilted lens (`synth --camera-model
onshore`, half size), calibrated from its board images; the whole `waterentry
track --every 1` command on it, beside bare decoding of the same file and the
remap of its frames alone (the maps are built once per video).
"""

from __future__ import annotations

import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main() -> dict:
    import json

    import cv2

    from pipeline.adapter import rectified
    from pipeline.config import load_run

    with tempfile.TemporaryDirectory() as tmp:
        run = Path(tmp) / "rig"
        subprocess.run([sys.executable, "-m", "pipeline", "synth", str(run), "--scenario", "steep",
                        "--seed", "0", "--small", "--camera-model", "onshore", "--quiet"], check=True)
        cmd = json.loads((run / "truth" / "rig_onshore.json").read_text())["calibrate"]
        views = sorted(str(p) for p in (run / "calibration/onshore/views").glob("*.png"))
        args = [a for a in shlex.split(cmd)[2:] if not a.endswith("*.png")]
        subprocess.run([sys.executable, "-m", "pipeline", "calibrate", *views, *args, "--quiet"],
                       cwd=run, check=True, capture_output=True)
        video = run / "onshore.mp4"
        t0 = time.perf_counter()
        cap = cv2.VideoCapture(str(video))
        frames = []
        while True:
            ok, f = cap.read()
            if not ok:
                break
            frames.append(cv2.cvtColor(f, cv2.COLOR_BGR2GRAY))
        bare = time.perf_counter() - t0
        t0 = time.perf_counter()
        view = rectified(load_run(run).camera("onshore").calibration)
        maps_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        for f in frames:
            view.rectify(f)
        remap = time.perf_counter() - t0
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "pipeline", "track", str(video), "--run", str(run),
                        "--camera", "onshore", "--every", "1", "--out", str(run / "t.csv"),
                        "--quiet"], check=True, capture_output=True)
        whole = time.perf_counter() - t0
    n = len(frames)
    print(f"rig video {frames[0].shape[1]}x{frames[0].shape[0]}, {n} frames: bare decode "
          f"{n / bare:.0f} frames/s; remap {1e3 * remap / n:.2f} ms per frame "
          f"({view.width}x{view.height} rectified; maps built in {maps_s:.2f} s); whole track "
          f"command {n / whole:.0f} frames/s (ratio {bare / whole:.2f})")
    return {"frames": n, "bare_fps": n / bare, "remap_ms": 1e3 * remap / n, "maps_s": maps_s,
            "track_fps": n / whole}


if __name__ == "__main__":
    main()
