"""`waterentry validate` on the shipped run: fresh, then again with nothing changed.

Targets (issue 6): under 60 s fresh and under 5 s with nothing changed, on two
cores. Each run is a separate process (``python -m pipeline validate``), so the
figures include the interpreter start and the imports, as `make validate` does.
The outputs go to a temporary root, not to the repository's data/processed.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RUN = ROOT / "data" / "raw" / "paper-30deg-0.7MPa"
TARGET_FRESH_S = 60.0
TARGET_CACHED_S = 5.0


def _run(root: Path) -> tuple[float, str]:
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "pipeline", "validate", str(RUN), "--root",
                          str(root), "--quiet"], capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if out.returncode != 0:
        raise RuntimeError(f"validate failed ({out.returncode}): {out.stderr.strip()}")
    return dt, out.stdout


def main() -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        fresh, text = _run(Path(tmp))
        cached, text2 = _run(Path(tmp))
    print(text.rstrip())
    print(f"validate, fresh: {fresh:.1f} s (target < {TARGET_FRESH_S:g} s)")
    print(f"validate, nothing changed: {cached:.2f} s (target < {TARGET_CACHED_S:g} s); "
          f"{text2.splitlines()[0] if text2 else ''}")
    return {"validate_fresh_s": fresh, "validate_cached_s": cached,
            "fresh_target_met": fresh < TARGET_FRESH_S, "cached_target_met": cached < TARGET_CACHED_S}


if __name__ == "__main__":
    main()
