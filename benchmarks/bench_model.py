"""Speed of the dynamics core: one case (issue 2 target).

One 0.15 s simulation at dt = 1e-4 s of the published entry: target < 0.1 s
(process CPU time, median of 7, so that other load on the machine counts
less). The batch integrator against a loop of single runs is timed in
``bench_batch.py``.
"""

from __future__ import annotations

import math
import time

import numpy as np

from pipeline.model import Body, EntryState, simulate

SINGLE_TARGET_S = 0.1


def main() -> dict:
    body = Body(2.0, 65.1, 1.08, 33.56)
    entry = EntryState(21.7, 19.48, math.radians(59.93), math.radians(25.43))
    simulate(body, entry, t_end_s=0.01)                      # warm-up (tables, imports)
    single = []
    for _ in range(7):
        t0 = time.process_time()
        simulate(body, entry, t_end_s=0.15, dt_s=1e-4)
        single.append(time.process_time() - t0)
    t_single = float(np.median(single))
    print(f"   single 0.15 s run at dt 1e-4 s: median {t_single * 1e3:.1f} ms "
          f"(best {min(single) * 1e3:.1f} ms; target < {SINGLE_TARGET_S * 1e3:.0f} ms)")
    return {"single_run_s": t_single, "single_run_best_s": float(min(single)),
            "single_target_met": t_single < SINGLE_TARGET_S}


if __name__ == "__main__":
    main()
