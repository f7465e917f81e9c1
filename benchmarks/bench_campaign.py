"""`waterentry campaign` on the shipped synthetic campaign: 2 worker processes against 1;
a Monte Carlo of 10^5 entry states as Dask tasks against the in-process batch.

Target (campaign issue): on two cores, the campaign with 2 workers at least
1.6 x faster than with 1. Each campaign is the whole command as a user runs
it (a separate process), into a fresh root, so every stage of every run does
its work. Both sides are measured REPEATS times in one run (1, 2, 2, 1
workers: a drifting load weighs on both alike), the ratio from the best time
of each; the load average is printed beside each time (other work on the
machine slows the side with 2 workers more). The runs are those of `make campaign` (rendered here when missing).
The Monte Carlo figure is the time per case of 10^5 shipped-run entry states
on a LocalCluster of 2 workers beside that of a 2000-case in-process batch.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAKEFILE = ROOT / "Makefile"
TARGET_RATIO = 1.6
REPEATS = 2


def campaign_dirs() -> list[Path]:
    runs = re.search(r"^CAMPAIGN_RUNS\s*:=\s*(.+)$", MAKEFILE.read_text(), re.M).group(1).split()
    dirs = []
    for name in runs:
        d = ROOT / "data" / "campaign" / name
        if not (d / "run.toml").is_file():
            scenario, seed = name.rsplit("-s", 1)
            subprocess.run([sys.executable, "-m", "pipeline", "synth", str(d), "--scenario",
                            scenario, "--seed", seed, "--small", "--quiet"], check=True)
        dirs.append(d)
    return dirs


def _campaign(dirs, workers: int, root: Path) -> float:
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "pipeline", "campaign", *map(str, dirs),
                          "--out", str(root / "campaign"), "--root", str(root), "--workers",
                          str(workers), "--quiet"], capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if out.returncode != 0:
        raise RuntimeError(f"campaign failed ({out.returncode}): {out.stderr.strip()}")
    return dt


def monte_carlo(n_dask: int = 100_000, n_local: int = 2000) -> dict:
    import numpy as np

    from pipeline.config import load_run
    from pipeline.parallel import open_client
    from pipeline.stages.entry_state import MC_KEYS
    from pipeline.stages.monte_carlo import sample_runs
    from pipeline.uncertainty import sample_entry_states

    cfg = load_run(ROOT / "data" / "raw" / "paper-30deg-0.7MPa")
    es = cfg.reference.entry_state
    mean = [float(es[k]) for k in MC_KEYS]
    cov = np.diag([0.05, 0.05, 1.0, 0.1]) ** 2
    t0 = time.perf_counter()
    sample_runs(cfg, sample_entry_states(mean, cov, n_local, seed=1))
    local = (time.perf_counter() - t0) / n_local
    states = sample_entry_states(mean, cov, n_dask, seed=2)
    with open_client(2) as client:
        t0 = time.perf_counter()
        _, cols, _ = sample_runs(cfg, states, client)
        dask_s = time.perf_counter() - t0
    assert cols["theta_deg"].shape[0] == n_dask
    per = dask_s / n_dask
    print(f"Monte Carlo: {n_dask} cases on 2 Dask workers in {dask_s:.1f} s = {per * 1e3:.3f} ms "
          f"per case; in-process batch of {n_local}: {local * 1e3:.3f} ms per case "
          f"(ratio {local / per:.2f})")
    return {"mc_cases": n_dask, "mc_dask_s": dask_s, "mc_dask_ms_per_case": per * 1e3,
            "mc_local_ms_per_case": local * 1e3}


def main() -> dict:
    mc = monte_carlo()
    dirs = campaign_dirs()
    times: dict[int, list] = {1: [], 2: []}
    for workers in [1, 2, 2, 1] * (REPEATS // 2) + [1, 2] * (REPEATS % 2):
        load = os.getloadavg()[0]
        with tempfile.TemporaryDirectory() as tmp:
            t = _campaign(dirs, workers, Path(tmp))
        times[workers].append((t, load))
        print(f"   {workers} worker{'s' if workers > 1 else ''}: {t:.1f} s (load average {load:.1f})",
              flush=True)
    one, two = min(t for t, _ in times[1]), min(t for t, _ in times[2])
    ratio = one / two
    print(f"campaign of {len(dirs)} runs: 1 worker {one:.1f} s, 2 workers {two:.1f} s (best of "
          f"{REPEATS}), ratio {ratio:.2f} (target >= {TARGET_RATIO:g}) "
          f"{'ok' if ratio >= TARGET_RATIO else 'FAIL'}")
    return {"runs": len(dirs), "one_worker_s": one, "two_workers_s": two, "ratio": ratio,
            "times_and_load": {str(k): v for k, v in times.items()}, **mc}


if __name__ == "__main__":
    main()
