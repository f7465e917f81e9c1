"""Speed of the synthetic run generator (pipeline.synth).

Targets: a whole full-size run (two 1024 x 1024 videos, 440 frames) well under
a minute on one core; a small run (``--small``) in a few seconds.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

TARGET_FULL_RUN_S = 60.0
TARGET_SMALL_RUN_S = 10.0


def main() -> dict:
    from pipeline.synth import make_scenario, render_frame, write_run

    out = {}
    sc = make_scenario("paper", 0)
    for cam in ("onshore", "underwater"):
        render_frame(sc, cam, 0)  # static layers
        n = sc.camera(cam).n_frames
        frames = range(0, n, max(1, n // 20))
        t0, c0 = time.perf_counter(), time.process_time()
        for i in frames:
            render_frame(sc, cam, i)
        dt = (time.perf_counter() - t0) / len(frames)
        dc = (time.process_time() - c0) / len(frames)
        out[f"render_{cam}_ms_per_frame"] = round(1000 * dt, 1)
        out[f"render_{cam}_cpu_ms_per_frame"] = round(1000 * dc, 1)
        print(f"   render {cam}: {1000 * dt:.1f} ms/frame wall, {1000 * dc:.1f} ms CPU "
              f"({sc.camera(cam).width} x {sc.camera(cam).height})")
    with tempfile.TemporaryDirectory() as tmp:
        for label, kw, target in (("small", dict(scale=0.5, onshore_s=0.1, underwater_s=0.12),
                                   TARGET_SMALL_RUN_S),
                                  ("full", {}, TARGET_FULL_RUN_S)):
            t0, c0 = time.perf_counter(), time.process_time()
            files = write_run(Path(tmp) / label, make_scenario("paper", 0, **kw))
            dt = time.perf_counter() - t0
            out[f"{label}_run_cpu_s"] = round(time.process_time() - c0, 2)
            size = sum(files.values())
            out[f"{label}_run_s"] = round(dt, 2)
            out[f"{label}_run_mb"] = round(size / 1e6, 2)
            ok = "ok" if dt <= target else "SLOW"
            print(f"   {label} run: {dt:.1f} s wall (target {target:g} s, {ok}), "
                  f"{out[f'{label}_run_cpu_s']:.1f} s CPU, {size / 1e6:.2f} MB")
    return out


if __name__ == "__main__":
    print(main())
