"""Batch integration and the Eq. 26 optimisation: speed targets.

1. N = 1000 entry cases of 0.15 s (20 m/s, slope 60 deg, alpha0 and omega0
   drawn in +-20 deg and +-45 deg/s, fixed seed; the experiment vehicle, the
   default step 1e-4 s) integrated by ``simulate_batch`` in one call, against
   a loop of ``simulate`` (the single-case path) in the same process. The loop
   runs every ``LOOP_STRIDE``-th case and is scaled to N. Target: ratio >= 20
   on wall time; the ratio of process CPU times is printed beside it (less
   sensitive to the other work on a shared machine). Both paths are the same
   code (``integrate._run``), on numpy arrays and on floats.
2. ``waterentry optimize --speed 20 --slope 60 --alpha -10,-5,0,5,10`` (what
   ``make optimize`` runs) as a subprocess, wall time including start-up and
   the report. Target: < 5 s on two cores.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

N_CASES = 1000
T_END_S = 0.15
DT_S = 1e-4
LOOP_STRIDE = 10
RATIO_TARGET = 20.0
OPTIMIZE_TARGET_S = 5.0
ROOT = Path(__file__).resolve().parents[1]


def _cases(n: int, seed: int = 7):
    from pipeline import model

    rng = np.random.default_rng(seed)
    alpha = rng.uniform(-20.0, 20.0, n)
    omega = rng.uniform(-45.0, 45.0, n)
    return [model.EntryState.from_degrees(20.0, 60.0, a, w) for a, w in zip(alpha, omega)]


def bench_batch() -> dict:
    from pipeline import model, studies

    body = studies.model_body(studies.StudySetup(20.0, 60.0))
    entries = _cases(N_CASES)
    model.simulate_batch(body, entries[:2], t_end_s=0.01, dt_s=DT_S)   # build tables once
    t0, c0 = time.perf_counter(), time.process_time()
    batch = model.simulate_batch(body, entries, t_end_s=T_END_S, dt_s=DT_S)
    t_batch, c_batch = time.perf_counter() - t0, time.process_time() - c0
    sample = list(range(0, N_CASES, LOOP_STRIDE))
    t0, c0 = time.perf_counter(), time.process_time()
    singles = [model.simulate(body, entries[i], t_end_s=T_END_S, dt_s=DT_S) for i in sample]
    t_loop_sample, c_loop_sample = time.perf_counter() - t0, time.process_time() - c0
    t_loop = t_loop_sample * N_CASES / len(sample)
    c_loop = c_loop_sample * N_CASES / len(sample)
    # the two paths must agree, or the comparison is meaningless
    dev = max(float(np.max(np.abs(batch.columns["theta_deg"][i] - s.columns["theta_deg"])))
              for i, s in zip(sample, singles))
    ratio = t_loop / t_batch
    ratio_cpu = c_loop / c_batch
    print(f"   load average {os.getloadavg()[0]:.1f} (the machine's other work slows both paths)")
    print(f"   batch: {N_CASES} cases x {T_END_S} s at dt {DT_S:g} s in {t_batch:.2f} s "
          f"({c_batch:.2f} s CPU)")
    print(f"   loop : {len(sample)} single runs in {t_loop_sample:.2f} s -> "
          f"{t_loop:.1f} s for {N_CASES} ({c_loop:.1f} s CPU)")
    print(f"   ratio loop/batch = {ratio:.1f} wall, {ratio_cpu:.1f} CPU (target >= "
          f"{RATIO_TARGET:g}, on wall time); max |theta batch - single| = {dev:.2e} deg")
    return {"n_cases": N_CASES, "t_end_s": T_END_S, "dt_s": DT_S, "batch_s": t_batch,
            "batch_cpu_s": c_batch, "loop_cpu_s_scaled": c_loop, "ratio_cpu": ratio_cpu,
            "loop_s_scaled": t_loop, "loop_sample": len(sample), "ratio": ratio,
            "ratio_target": RATIO_TARGET, "ratio_met": ratio >= RATIO_TARGET,
            "max_dev_deg": dev}


def bench_optimize() -> dict:
    exe = [sys.executable, "-m", "pipeline", "optimize", "--speed", "20", "--slope", "60",
           "--alpha", "-10,-5,0,5,10", "--quiet"]
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    import resource

    with tempfile.TemporaryDirectory() as tmp:
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run(exe + ["--out", tmp], check=True, cwd=ROOT, env=env)
        wall = time.perf_counter() - t0
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        table = (Path(tmp) / "table2.csv").read_text()
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    load = os.getloadavg()[0]
    print(f"   make optimize equivalent: {wall:.2f} s wall, {cpu:.2f} s CPU over all its "
          f"processes, load average {load:.1f} (target < {OPTIMIZE_TARGET_S:g} s wall)")
    return {"optimize_wall_s": wall, "optimize_cpu_s": cpu, "load_average": load,
            "optimize_target_s": OPTIMIZE_TARGET_S, "optimize_met": wall < OPTIMIZE_TARGET_S,
            "table2_rows": table.count("\n") - 1}


def main() -> dict:
    out = bench_batch()
    out.update(bench_optimize())
    return out


if __name__ == "__main__":
    main()
