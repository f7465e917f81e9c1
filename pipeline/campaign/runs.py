"""One run's validation as a Dask task, and the campaign over many runs."""

from __future__ import annotations

import math
import time
import traceback
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from pipeline.errors import WaterEntryError
from pipeline.progress import Progress

HISTORY_POINTS = 300   # simulated slope samples kept per run for the overlay figure


@dataclass
class RunOutcome:
    """What a campaign keeps of one run (plain values: it travels between processes)."""

    run: str
    run_dir: str
    error: str | None = None
    passed: bool | None = None
    n_checks: int = 0
    n_failed: int = 0
    checks: list = field(default_factory=list)
    entry: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)
    history: dict = field(default_factory=dict)
    report_html: str | None = None
    ran: list = field(default_factory=list)
    cached: list = field(default_factory=list)
    seconds: float = 0.0

    def to_dict(self) -> dict:
        return asdict(self)


def _entry(comp: dict, es: dict) -> dict:
    keys = ("vx_ms", "vy_ms", "theta_deg", "alpha_deg", "omega_degs")
    out = {k: float(es[k]) for k in keys if k in es}
    if "vx_ms" in out and "vy_ms" in out:
        out["speed_ms"] = math.hypot(out["vx_ms"], out["vy_ms"])
    out["source"] = comp.get("entry_state_source", es.get("source", ""))
    return out


def _metrics(comp: dict) -> dict:
    out = {}
    for src, r in (comp.get("trajectory") or {}).items():
        for k in ("slope_rms_deg", "slope_change_rms_deg", "cg_rms_mm"):
            if r.get(k) is not None:
                out[f"{src}.{k}"] = float(r[k])
    for src, res in (comp.get("peaks") or {}).items():
        for chan, p in res.items():
            out[f"{src}.{chan}.rel_error"] = float(p["rel_error"])
    return out


def _history(sim, comp: dict) -> dict:
    t = np.asarray(sim["t_s"], float)
    idx = np.unique(np.linspace(0, t.size - 1, min(HISTORY_POINTS, t.size)).round().astype(int))
    out = {"t_s": t[idx].tolist(), "theta_deg": np.asarray(sim["theta_deg"], float)[idx].tolist(),
           "data": {}}
    for src, r in (comp.get("trajectory") or {}).items():
        s = r.get("series") or {}
        if "t_s" in s:
            out["data"][src] = {"t_s": list(map(float, s["t_s"])),
                                "slope_deg": list(map(float, s["slope_data_deg"]))}
    return out


def validate_task(run_dir: str, root: str, mc: int, seed: int, force: bool = False) -> dict:
    """Validate one run (its own cache under ``root``) and summarise it; never raises:
    a failure comes back as ``error``, one line."""
    from pipeline.stages import Options, validate
    from pipeline.stages import catalog as C

    t0 = time.perf_counter()
    name = Path(run_dir).resolve().name
    out = RunOutcome(run=name, run_dir=str(run_dir))
    try:
        res = validate(run_dir, root=root, opts=Options(mc=mc, seed=seed, force=force,
                                                       quiet=True))
        paths = C.Paths.for_run(Path(run_dir), Path(root))
        comp = res.comparison
        checks = (comp.get("verdict") or {}).get("checks", [])
        out.passed = bool(res.passed)
        out.n_checks = len(checks)
        out.n_failed = sum(1 for c in checks if not c["passed"])
        out.checks = [{k: c[k] for k in ("name", "value", "tolerance", "passed")} for c in checks]
        out.entry = _entry(comp, C.read_entry_state(paths))
        out.metrics = _metrics(comp)
        out.history = _history(C.read_sim(paths.p(C.SIM)), comp)
        out.report_html = str(res.html)
        out.ran, out.cached = list(res.ran), list(res.cached)
    except WaterEntryError as exc:
        out.error = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    except Exception as exc:  # noqa: BLE001 - one run's bug must not stop the others
        last = traceback.extract_tb(exc.__traceback__)[-1]
        out.error = (f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''} "
                     f"({Path(last.filename).name}:{last.lineno})")
    out.seconds = time.perf_counter() - t0
    return out.to_dict()


def run_campaign(client, run_dirs, root, mc: int, seed: int, force: bool = False,
                 quiet: bool = True) -> list[dict]:
    """Every run's validation as one task on ``client``; outcomes in the order given."""
    from dask.distributed import as_completed

    futures = [client.submit(validate_task, str(d), str(root), mc, seed, force, pure=False,
                             key=f"validate-{Path(d).resolve().name}-{i}")
               for i, d in enumerate(run_dirs)]
    order = {f.key: i for i, f in enumerate(futures)}
    results: list = [None] * len(futures)
    with Progress(len(futures), "campaign runs", enabled=not quiet) as bar:
        for fut in as_completed(futures, loop=client.loop):
            try:
                results[order[fut.key]] = fut.result()
            except Exception as exc:  # noqa: BLE001 - a lost worker
                d = run_dirs[order[fut.key]]
                results[order[fut.key]] = RunOutcome(
                    run=Path(d).resolve().name, run_dir=str(d),
                    error=f"the task failed on its worker ({type(exc).__name__}: {exc})"
                ).to_dict()
            bar.update()
    return results


def campaign_summary(outcomes: list[dict], how: str) -> dict:
    """``campaign.json``: the runs, how many failed, where they ran."""
    return {"runs": outcomes, "n_runs": len(outcomes),
            "n_failed": sum(1 for o in outcomes if o["error"]),
            "n_verdict_fail": sum(1 for o in outcomes if o["error"] is None and not o["passed"]),
            "cluster": how}
