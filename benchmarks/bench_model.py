"""Speed of the dynamics core (issue 2 and issue 7 targets).

- one 0.15 s simulation at dt = 1e-4 s of the published entry: target < 0.1 s;
- a batch of 1000 cases of 0.15 s against a loop of single runs: target >= 20x.
  The loop is timed on LOOP_SAMPLE cases and scaled to 1000 (stated in the
  output); both use process CPU time so that other load on the machine counts
  less.
"""

from __future__ import annotations

import math
import time

import numpy as np

from pipeline.model import Body, EntryState, simulate, simulate_batch

N_BATCH = 1000
LOOP_SAMPLE = 40


def _cases(n: int, seed: int = 20260101):
    rng = np.random.default_rng(seed)
    return [EntryState.from_degrees(20.0 + rng.normal(0, 1), 60.0 + rng.normal(0, 5),
                                    rng.normal(0, 10), rng.normal(0, 30)) for _ in range(n)]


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
          f"(best {min(single) * 1e3:.1f} ms; target < 100 ms)")

    cases = _cases(N_BATCH)
    t0 = time.process_time()
    for e in cases[:LOOP_SAMPLE]:
        simulate(body, e, t_end_s=0.15, dt_s=1e-4)
    t_loop = (time.process_time() - t0) / LOOP_SAMPLE * N_BATCH
    t0 = time.process_time()
    res = simulate_batch(body, cases, t_end_s=0.15, dt_s=1e-4, record_every=10)
    t_batch = time.process_time() - t0
    speedup = t_loop / t_batch
    print(f"   batch of {N_BATCH} x 0.15 s: {t_batch:.2f} s; loop of single runs "
          f"{t_loop:.1f} s (timed on {LOOP_SAMPLE}, scaled): speed-up {speedup:.1f}x "
          f"(target >= 20x)")
    # the batch answers the same numbers as the single runs
    ref = simulate(body, cases[0], t_end_s=0.15, dt_s=1e-4, record_every=10)
    diff = float(np.max(np.abs(ref["theta_deg"] - res["theta_deg"][0])))
    print(f"   batch vs single, case 0: max |d theta| = {diff:.2e} deg")
    return {"single_run_s": t_single, "single_run_best_s": float(min(single)),
            "single_target_met": t_single < 0.1, "batch_1000_s": t_batch,
            "loop_1000_s_scaled": t_loop, "batch_speedup": speedup,
            "batch_target_met": speedup >= 20.0, "batch_vs_single_max_dtheta_deg": diff}


if __name__ == "__main__":
    main()
