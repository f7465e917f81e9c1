"""Run every speed benchmark (``benchmarks/bench_*.py``) and print its report.

Each benchmark module defines ``main() -> dict`` printing its own lines and
returning its figures; the runner prints a summary. Speed targets live here,
never in the test suite.
"""

from __future__ import annotations

import importlib.util
import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv: list[str]) -> int:
    only = set(argv)
    results = {}
    for path in sorted(HERE.glob("bench_*.py")):
        name = path.stem[len("bench_"):]
        if only and name not in only:
            continue
        spec = importlib.util.spec_from_file_location(path.stem, path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        print(f"== {name}", flush=True)
        t0 = time.perf_counter()
        results[name] = mod.main()
        print(f"   ({time.perf_counter() - t0:.1f} s)", flush=True)
    print(json.dumps(results, indent=2, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
