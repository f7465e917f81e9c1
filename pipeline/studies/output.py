"""Writing a study's files: case CSVs, summary, provenance."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from pipeline import __version__
from pipeline.ioutil import write_csv
from pipeline.studies.cases import CaseSet, case_frame


def _write_cases_and_summary(out: Path, cs: CaseSet, summary) -> list[Path]:
    """One CSV per case under ``out/cases/`` and ``out/summary.csv``; returns the paths."""
    paths = []
    for i in range(cs.n):
        p = out / "cases" / f"{cs.names[i]}.csv"
        write_csv(p, case_frame(cs, i))
        paths.append(p)
    write_csv(out / "summary.csv", summary)
    paths.append(out / "summary.csv")
    return paths


def _plot_cases(cs: CaseSet, labels: list[str]) -> list[dict]:
    idx = cs.overturn_index
    out = []
    for i in range(cs.n):
        full = None
        if math.isfinite(cs.t_full_s[i]):
            full = int(np.argmin(np.abs(cs.t_s - cs.t_full_s[i])))
        out.append({"label": labels[i], "t_s": cs.t_s, "x_m": cs.x_m[i],
                    "depth_m": cs.depth_m[i], "slope_deg": cs.slope_deg[i],
                    "alpha_deg": cs.alpha_deg[i], "omega_degs": cs.omega_degs[i],
                    "overturn_index": int(idx[i]) if idx[i] >= 0 else None,
                    "full_index": full})
    return out


def _provenance(kind: str, params: dict) -> dict:
    import matplotlib
    import scipy

    return {"tool": "waterentry", "version": __version__, "command": kind,
            "parameters": params, "numpy": np.__version__, "scipy": scipy.__version__,
            "matplotlib": matplotlib.__version__}


def _provenance_block() -> tuple:
    prov = _provenance("", {})
    return ("p", f"Made by waterentry {prov['version']} (numpy {prov['numpy']}, scipy "
                 f"{prov['scipy']}, matplotlib {prov['matplotlib']}); every parameter is in "
                 "provenance.json beside this page.")


def _clean_out(out: Path, keep: set[str]) -> None:
    """Remove case CSVs of an earlier study in ``out/cases`` that this one does not write."""
    cases = out / "cases"
    if cases.is_dir():
        for p in sorted(cases.glob("*.csv")):
            if p.name not in keep:
                p.unlink()
