"""The paper's parametric studies: initial angle of attack or initial pitch rate."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline import studies_report as rep
from pipeline.errors import InputError
from pipeline.ioutil import write_json
from pipeline.studies.cases import CaseSet, simulate_cases, summarise
from pipeline.studies.output import (_clean_out, _plot_cases, _provenance, _provenance_block,
                                     _write_cases_and_summary)
from pipeline.studies.setup import StudySetup


@dataclass
class SweepResult:
    setup: StudySetup
    kind: str               # "alpha" or "omega"
    values: list[float]
    t_end_s: float
    cases: CaseSet
    summary: "object"       # pandas DataFrame


def run_sweep(setup: StudySetup, kind: str, values: list[float], alpha0_deg: float = 0.0,
              omega0_degs: float = 0.0, t_end_s: float = 0.2, client=None) -> SweepResult:
    """The paper's study of alpha0 (``kind="alpha"``) or omega0 (``kind="omega"``).

    values : alpha0 [deg] or omega0 [deg/s]; the other initial condition is fixed.
    All cases are integrated in one call (no progress bar: a few seconds at most),
    or, with a Dask ``client``, cut into tasks (the same values).
    """
    if kind not in ("alpha", "omega"):
        raise ValueError(f"unknown sweep kind {kind!r}")
    if not values:
        raise InputError(f"no {kind}0 values to sweep")
    if not (math.isfinite(t_end_s) and 0 < t_end_s <= 5.0):
        raise InputError(f"the simulated time must be in (0, 5] s, got {t_end_s}")
    v = np.asarray(values, float)
    if kind == "alpha":
        a0, w0 = v, np.full_like(v, omega0_degs)
    else:
        a0, w0 = np.full_like(v, alpha0_deg), v
    if np.any(np.abs(a0) >= 90):
        raise InputError(f"initial angles of attack must be within (-90, 90) deg, got {values}")
    cs = simulate_cases(setup, a0, w0, t_end_s, client=client)
    return SweepResult(setup=setup, kind=kind, values=list(map(float, values)), t_end_s=t_end_s,
                       cases=cs, summary=summarise(cs))


def _label(kind: str, a0: float, w0: float) -> str:
    return f"α0 = {a0:+g}°" if kind == "alpha" else f"ω0 = {w0:+g}°/s"


def write_sweep(out_dir, res: SweepResult) -> list[Path]:
    """Write the CSVs, figures, HTML and PDF of a sweep; returns the paths written."""
    out = Path(out_dir)
    cs = res.cases
    written = []
    names = {f"{n}.csv" for n in cs.names}
    _clean_out(out, names)
    written += _write_cases_and_summary(out, cs, res.summary)
    labels = [_label(res.kind, a, w) for a, w in zip(cs.alpha0_deg, cs.omega0_degs)]
    prefix = "Initial angle of attack" if res.kind == "alpha" else "Initial pitch rate"
    plot_cases = _plot_cases(cs, labels)
    title = f"Water-entry study: {prefix.lower()} ({res.setup.speed_ms:g} m/s, " \
            f"slope {res.setup.slope_deg:g}°)"
    text = _sweep_blocks(res) + [_provenance_block()]
    first = 16 if res.kind == "alpha" else 20
    pngs = rep.write_study(out, title, text, lambda: rep.case_figures(plot_cases, prefix),
                           lambda stem: f"{prefix}: {rep.caption(stem, first)}")
    written += [out / f"{stem}.png" for stem, _ in pngs]
    params = {"kind": res.kind, "values": res.values, "t_end_s": res.t_end_s,
              **res.setup.describe()}
    write_json(out / "provenance.json", _provenance("sweep", params))
    written += [out / "index.html", out / "report.pdf", out / "provenance.json"]
    return written


def _sweep_blocks(res: SweepResult) -> list[tuple]:
    s = res.setup
    cols = ["α0 [°]", "ω0 [°/s]", "overturned", "when [s]", "way",
            "full immersion [s]", "final slope [°]", "final α [°]", "final depth [m]",
            "horizontal travel [m]"]
    rows = [[r.alpha0_deg, r.omega0_degs, r.overturned, r.overturn_time_s,
             r.overturn_direction, r.full_immersion_time_s, r.final_slope_deg,
             r.final_alpha_deg, r.final_depth_m, r.horizontal_travel_m]
            for r in res.summary.itertuples(index=False)]
    n_over = int(res.summary["overturned"].sum())
    return [
        ("p", f"Entry at {s.speed_ms:g} m/s with a slope angle of {s.slope_deg:g}°, "
              f"{s.source}, step {s.dt_s:g} s, wetted length {s.wetted}, simulated for "
              f"{res.t_end_s:g} s after the nose touches the water."),
        ("p", "Slope convention: θ below the horizontal direction of travel (nose-down +), "
              "α = θ − γ with γ the path angle of the CG (nose below the velocity +), "
              "ω = dθ/dt. Overturn: θ leaves (0°, 90°) — the nose rises above the horizontal "
              "(up) or pitches past the vertical (down). Marked x on the curves; circles mark "
              "full immersion."),
        ("h2", f"Summary: {n_over} of {len(rows)} cases overturn"),
        ("table", cols, rows),
    ]


def sweep_text(res: SweepResult) -> str:
    lines = [f"{'case':<40} {'overturn':>9} {'t [s]':>7} {'slope_end':>9} {'depth':>7} {'travel':>7}"]
    for r in res.summary.itertuples(index=False):
        t = "" if not r.overturned else f"{r.overturn_time_s:.4f}"
        lines.append(f"{r.case:<40} {r.overturn_direction:>9} {t:>7} {r.final_slope_deg:9.2f} "
                     f"{r.final_depth_m:7.3f} {r.horizontal_travel_m:7.3f}")
    return "\n".join(lines)
