"""`waterentry campaign` on the shipped synthetic campaign: 2 worker processes against 1.

Target (campaign issue): on two cores, the campaign with 2 workers at least
1.6 x faster than with 1. Each campaign is the whole command as a user runs
it (a separate process), into a fresh root, so every stage of every run does
its work. The runs are those of `make campaign` (rendered here when missing).
"""

from __future__ import annotations

import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAKEFILE = ROOT / "Makefile"
TARGET_RATIO = 1.6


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


def main() -> dict:
    dirs = campaign_dirs()
    with tempfile.TemporaryDirectory() as a, tempfile.TemporaryDirectory() as b:
        one = _campaign(dirs, 1, Path(a))
        two = _campaign(dirs, 2, Path(b))
    ratio = one / two
    print(f"campaign of {len(dirs)} runs: 1 worker {one:.1f} s, 2 workers {two:.1f} s, "
          f"ratio {ratio:.2f} (target >= {TARGET_RATIO:g}) {'ok' if ratio >= TARGET_RATIO else 'FAIL'}")
    return {"runs": len(dirs), "one_worker_s": one, "two_workers_s": two, "ratio": ratio}


if __name__ == "__main__":
    main()
