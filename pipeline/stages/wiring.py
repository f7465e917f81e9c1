"""The stages of a run in order, and :func:`validate`, which runs them."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from pipeline.config import RunConfig, load_run
from pipeline.errors import InputError
from pipeline.ioutil import read_json
from pipeline.stages import accel, compare, entry_state, frames, monte_carlo, report, simulate, track
from pipeline.stages import catalog as C
from pipeline.stages.defaults import DEFAULT_MC, DEFAULT_SEED
from pipeline.stages.provenance import write_provenance
from pipeline.stages.runner import Runner, Stage

# In order; each module's ``stages(cfg, paths, opts)`` returns the stages it
# contributes for this run (none when its section of run.toml is missing).
STAGE_MODULES = (track, entry_state, accel, simulate, monte_carlo, compare, frames)

# The run-folder file (label of :func:`catalog.run_inputs`) -> the stage that needs it
NEEDED_BY = {"video.onshore": "track_onshore", "video.underwater": "track_underwater",
             "accelerometer": "accel", "reference.table": "compare",
             "vehicle.shape_csv": "simulate", "model.coefficients": "simulate"}
WHAT = {"video.onshore": "[camera.onshore] video", "video.underwater": "[camera.underwater] video",
        "accelerometer": "[accelerometer] mcap", "model.coefficients": "[model] coefficients"}


@dataclass
class Options:
    mc: int = DEFAULT_MC
    seed: int = DEFAULT_SEED
    force: bool = False
    quiet: bool = False
    cfc: int | None = None
    workers: int | None = None      # the Monte Carlo on this many local Dask workers
    scheduler: str | None = None    # ... or on an existing Dask scheduler


@dataclass
class Result:
    """What :func:`validate` did: the comparison, the verdict, files and timings."""

    comparison: dict
    passed: bool
    html: Path
    pdf: Path
    ran: list[str] = field(default_factory=list)
    cached: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)


def build_stages(cfg: RunConfig, paths: C.Paths, opts: Options) -> list[Stage]:
    """The stages this run supports, in order (see :mod:`pipeline.stages`)."""
    return [st for mod in STAGE_MODULES for st in mod.stages(cfg, paths, opts)]


class MissingRunFile(InputError):
    """A file the run folder names is missing; ``run`` is the run's configuration
    (the command says how to regenerate a synthetic run)."""

    def __init__(self, msg: str, run: RunConfig | None = None):
        super().__init__(msg)
        self.run = run


def check_run_files(cfg: RunConfig) -> None:
    """Every file of the run folder the pipeline reads exists, before any stage runs."""
    for label, p in C.run_inputs(cfg).items():
        if p.is_file():
            continue
        sec, _, key = label.rpartition(".")
        what = WHAT.get(label, f"[{sec}] {key}")
        raise MissingRunFile(f"stage {NEEDED_BY.get(label, 'validate')}: {p}: input file not "
                             f"found ({what} of {cfg.path.name})", cfg)


def open_run(run_dir, root=None, processed=None, reports=None, opts: Options | None = None,
             log=None, save: bool = True):
    """A run's configuration, its Paths (the processed folder created) and the Runner of
    its stages; InputError when an input file of the run is missing."""
    opts = opts or Options()
    cfg = load_run(run_dir)
    paths = C.Paths.for_run(cfg.root, root, processed, reports)
    paths.processed.mkdir(parents=True, exist_ok=True)
    runner = Runner(paths.processed, paths.root, force=opts.force, quiet=opts.quiet, log=log,
                    save=save)
    check_run_files(cfg)
    return cfg, paths, runner


def run_stages(run_dir, names, root=None, processed=None, reports=None,
               opts: Options | None = None, log=None) -> dict:
    """Only the stages ``names`` of a run, with its manifest left alone: their
    :meth:`Runner.handover`, for :func:`validate` (``done``) to record. Stages
    that need no output of another (the tracking of each camera) can so run
    in other processes at the same time as each other."""
    opts = opts or Options()
    cfg, paths, runner = open_run(run_dir, root, processed, reports, opts, log, save=False)
    for st in build_stages(cfg, paths, opts):
        if st.name in names:
            runner.run(st)
    return runner.handover()


def validate(run_dir, root=None, processed=None, reports=None, opts: Options | None = None,
             log=None, done=()) -> Result:
    """Run the whole pipeline on a run folder and write the report (see :mod:`pipeline.stages`).

    ``done``: handovers of :func:`run_stages` for this run; their stages are
    recorded in the manifest, not run again."""
    opts = opts or Options()
    cfg, paths, runner = open_run(run_dir, root, processed, reports, opts, log)
    handled = set()
    for d in done:
        runner.adopt(d)
        handled.update(d["ran"], d["cached"], d["skipped"])
    for st in build_stages(cfg, paths, opts):
        if st.name not in handled:
            runner.run(st)
    write_provenance(cfg, paths, runner, opts)
    runner.run(report.stage(cfg, paths))
    comp = read_json(paths.p(C.COMPARISON), "comparison")
    return Result(comparison=comp, passed=bool(comp["verdict"]["passed"]),
                  html=paths.html, pdf=paths.pdf,
                  ran=runner.ran, cached=runner.cached, timings=runner.timings)
