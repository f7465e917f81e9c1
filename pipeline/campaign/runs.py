"""One run's validation as a Dask task, and the campaign over many runs."""

from __future__ import annotations

import math
import time
import traceback
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from pipeline.errors import WaterEntryError
from pipeline.ioutil import write_bytes, write_text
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


def _one_line(exc: BaseException) -> str:
    """A task's failure as one line: an expected error's message, else the
    exception and where it was raised."""
    if isinstance(exc, WaterEntryError):
        return str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    last = traceback.extract_tb(exc.__traceback__)[-1]
    return (f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''} "
            f"({Path(last.filename).name}:{last.lineno})")


def track_task(run_dir: str, root: str, camera: str, force: bool = False) -> dict:
    """One camera's tracking stage of a run (its cache under ``root``), the run's
    manifest left to :func:`validate_task`: the stage's handover
    (:meth:`pipeline.stages.Runner.handover`) and ``seconds``; never raises: a
    failure comes back as ``error``, one line."""
    from pipeline.stages import Options, run_stages
    from pipeline.stages.track import stage_name

    t0 = time.perf_counter()
    try:
        out = run_stages(run_dir, {stage_name(camera)}, root=root,
                         opts=Options(force=force, quiet=True))
        out["error"] = None
    except Exception as exc:  # noqa: BLE001 - one run's bug must not stop the others
        out = {"error": _one_line(exc)}
    out["seconds"] = time.perf_counter() - t0
    return out


def validate_task(run_dir: str, root: str, mc: int, seed: int, force: bool = False,
                  tracked=()) -> dict:
    """Validate one run (its own cache under ``root``) and summarise it; never raises:
    a failure comes back as ``error``, one line. ``tracked``: the outcomes of its
    :func:`track_task` s (run before, elsewhere); their stages are recorded, not
    rerun, and the first of their errors is the run's."""
    from pipeline.stages import Options, validate
    from pipeline.stages import catalog as C

    t0 = time.perf_counter()
    name = Path(run_dir).resolve().name
    out = RunOutcome(run=name, run_dir=str(run_dir))
    try:
        failed = [t["error"] for t in tracked if t["error"]]
        if failed:
            out.error = failed[0]
        else:
            res = validate(run_dir, root=root, opts=Options(mc=mc, seed=seed, force=force,
                                                           quiet=True), done=tracked)
            paths = C.Paths.for_run(Path(run_dir), Path(root))
            comp = res.comparison
            checks = (comp.get("verdict") or {}).get("checks", [])
            out.passed = bool(res.passed)
            out.n_checks = len(checks)
            out.n_failed = sum(1 for c in checks if not c["passed"])
            out.checks = [{k: c[k] for k in ("name", "value", "tolerance", "passed")}
                          for c in checks]
            out.entry = _entry(comp, C.read_entry_state(paths))
            out.metrics = _metrics(comp)
            out.history = _history(C.read_sim(paths.p(C.SIM)), comp)
            out.report_html = str(res.html)
            out.ran, out.cached = list(res.ran), list(res.cached)
    except Exception as exc:  # noqa: BLE001 - one run's bug must not stop the others
        out.error = _one_line(exc)
    out.seconds = time.perf_counter() - t0 + sum(t["seconds"] for t in tracked)
    return out.to_dict()


def plan(run_dirs) -> list[tuple[int, list[str]]]:
    """The order to submit the runs in, longest first (by the pixels their tracking
    measures; the other stages take about as long in every run), each with the
    cameras whose tracking is a task of its own. A run whose run.toml does not
    load here (or not at all) gets no tracking task: its validation task does
    all of it, or reports the error."""
    from pipeline.config import load_run
    from pipeline.stages.catalog import CAMERAS
    from pipeline.stages.track import sampled_pixels

    out = []
    for i, d in enumerate(run_dirs):
        try:
            cfg = load_run(d)
            cams = [c for c in CAMERAS if c in cfg.cameras]
            cost = sum(sampled_pixels(cfg, c) for c in cams)
        except Exception:  # noqa: BLE001 - the run's own task reports it, in one line
            cost, cams = 0, []
        out.append((cost, i, cams))
    out.sort(key=lambda x: -x[0])
    return [(i, cams) for _, i, cams in out]


def run_campaign(client, run_dirs, root, mc: int, seed: int, force: bool = False,
                 quiet: bool = True) -> list[dict]:
    """Every run's validation as tasks on ``client``: one per camera's tracking (they
    need nothing of each other), then the rest of the run on their outcomes.
    Longest runs first; outcomes in the order given."""
    from dask.distributed import as_completed

    futures = []
    order = {}
    for rank, (i, cams) in enumerate(plan(run_dirs)):
        d = str(run_dirs[i])
        tag = f"{Path(d).resolve().name}-{i}"
        # a run's tasks before the next run's (higher priority first): a worker
        # done with one tracking goes on with the rest of that run when it can
        prio = len(run_dirs) - rank
        tracked = [client.submit(track_task, d, str(root), c, force, pure=False,
                                 key=f"track_{c}-{tag}", priority=prio) for c in cams]
        fut = client.submit(validate_task, d, str(root), mc, seed, force, tracked,
                            pure=False, key=f"validate-{tag}", priority=prio)
        order[fut.key] = i
        futures.append(fut)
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


def _pages(summary: dict, out_dir: str) -> tuple[str, bytes]:
    from pipeline.campaign.report import campaign_pages  # matplotlib, WeasyPrint

    return campaign_pages(summary, Path(out_dir))


def write_campaign_report(summary: dict, out_dir: Path, client=None) -> tuple[Path, Path]:
    """``out_dir/campaign.html`` and ``campaign.pdf`` (typeset from the same page);
    made on a worker of ``client`` when given (it has the figure and typesetting
    libraries loaded from its runs' reports), else here."""
    out_dir = Path(out_dir).resolve()
    if client is None:
        html, pdf = _pages(summary, str(out_dir))
    else:
        html, pdf = client.submit(_pages, summary, str(out_dir), pure=False).result()
    html_path, pdf_path = out_dir / "campaign.html", out_dir / "campaign.pdf"
    write_bytes(pdf_path, pdf)
    write_text(html_path, html)
    return html_path, pdf_path
