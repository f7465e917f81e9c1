"""Run the whole pipeline on a run folder and write the validation report.

Stages (each cached, rerun only when its inputs, configuration or code
changed): tracking of both videos, entry state (ballistic regression of the
on-shore track, or the run's published state when it has no on-shore camera),
accelerometer, simulation, Monte Carlo over the entry-state covariance,
comparison, camera frames, report.

Outputs, under ROOT (default: the current directory):
data/processed/<run>/ (stage outputs, manifest.json, provenance.json) and
reports/<run>/report.html + report.pdf, where <run> is the run folder's name.

Exit status: 0 when the report is written (the verdict is printed, pass or
fail per tolerance); 3 with --strict when a tolerance fails; 2 on bad input;
1 when the numerics fail.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from pipeline.commands.tasks import add_task_options, check_workers
from pipeline.errors import InputError
from pipeline.stages import DEFAULT_MC, DEFAULT_SEED, MissingRunFile, Options, validate


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dir", metavar="RUN_DIR", help="run folder holding run.toml")
    p.add_argument("--strict", action="store_true",
                   help="exit with status 3 when a tolerance check fails")
    p.add_argument("--mc", type=int, default=None, metavar="N",
                   help="Monte Carlo simulations over the entry-state covariance (default 200; "
                        "0 switches the Monte Carlo off)")
    p.add_argument("--seed", type=int, default=None, help="Monte Carlo seed (fixed default)")
    p.add_argument("--cfc", type=int, choices=(60, 180, 600, 1000), default=None,
                   help="accelerometer filter class (default: the run's, else the reader's)")
    p.add_argument("--root", default=None,
                   help="folder holding data/processed/ and reports/ (default: current directory)")
    p.add_argument("--processed", default=None, metavar="DIR",
                   help="stage outputs folder (default ROOT/data/processed/<run>)")
    p.add_argument("--reports", default=None, metavar="DIR",
                   help="report folder (default ROOT/reports/<run>)")
    p.add_argument("--force", action="store_true", help="rerun every stage, ignoring the cache")
    add_task_options(p, "run the Monte Carlo as Dask tasks on this many local worker "
                        "processes (the same values as in one process)",
                     "run the Monte Carlo as Dask tasks on an existing scheduler")
    p.add_argument("--quiet", action="store_true", help="no progress or stage timings on stderr")


def _verdict_lines(comp: dict) -> list[str]:
    out = []
    for c in comp["verdict"]["checks"]:
        mark = "pass" if c["passed"] else "FAIL"
        out.append(f"  {mark}  {c['name']:<36s} {c['value']:10.4g}  (tolerance {c['tolerance']:g})")
    for k in comp["verdict"].get("not_evaluated", []):
        out.append(f"  ----  {k:<36s} not evaluated (no data)")
    return out


def regenerate_hint(cfg) -> str:
    """How to re-render a synthetic run folder whose files are missing ('' for a real run)."""
    t = cfg.raw.get("truth") if cfg.synthetic else None
    if not (isinstance(t, dict) and "scenario" in t and "seed" in t):
        return ""
    try:
        where = cfg.root.relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        where = str(cfg.root)
    return (f"; a synthetic run: regenerate it with `waterentry synth {where} "
            f"--scenario {t['scenario']} --seed {t['seed']}`")


def run(args) -> int:
    mc = DEFAULT_MC if args.mc is None else args.mc
    if mc < 0 or mc == 1:
        raise InputError(f"--mc must be 0 (off) or at least 2, got {mc}")
    check_workers(args)
    opts = Options(mc=mc, seed=DEFAULT_SEED if args.seed is None else args.seed,
                   force=args.force, quiet=args.quiet, cfc=args.cfc, workers=args.workers,
                   scheduler=args.scheduler)
    t0 = time.perf_counter()
    try:
        res = validate(args.run_dir, root=args.root, processed=args.processed,
                       reports=args.reports, opts=opts)
    except MissingRunFile as exc:
        raise InputError(f"{exc}{regenerate_hint(exc.run)}") from None
    comp = res.comparison
    n_fail = sum(1 for c in comp["verdict"]["checks"] if not c["passed"])
    print(f"run {comp['run']}: entry state {comp['entry_state_source']}; "
          f"stages run: {', '.join(res.ran) or 'none'}; cached: {len(res.cached)}; "
          f"{time.perf_counter() - t0:.1f} s")
    for src, r in comp["trajectory"].items():
        print(f"  vs {src}: slope RMS {r['slope_rms_deg']:.2f} deg, slope-change RMS "
              f"{r['slope_change_rms_deg']:.2f} deg, CG RMS {r['cg_rms_mm']:.1f} mm "
              f"(max {r['cg_max_mm']:.1f} mm, {r['n']} samples)")
    sp = comp["simulated_peaks"]["radial"]
    print(f"  simulated radial peak {sp['value_g']:.2f} g at {sp['time_s']:.4f} s")
    mc = comp.get("mc")
    if mc:
        rp = mc["peaks"]["radial"]
        ft = mc["final_theta_deg"]
        print(f"  Monte Carlo ({mc['n']} entry states): radial peak 95 % band "
              f"[{rp['value_p2_5_g']:.2f}, {rp['value_p97_5_g']:.2f}] g, final slope "
              f"[{ft['p2_5']:.2f}, {ft['p97_5']:.2f}] deg, {mc['n_overturned']} overturned")
    else:
        print("  Monte Carlo: off (no entry-state covariance or --mc 0)")
    for line in _verdict_lines(comp):
        print(line)
    if not comp["verdict"]["checks"]:
        verdict = "none (no tolerance of the run could be evaluated)"
    else:
        verdict = "PASS" if res.passed else f"FAIL ({n_fail} tolerance check(s) failed)"
    print(f"verdict: {verdict}")
    print(f"report: {res.html}  {res.pdf}")
    sys.stdout.flush()
    if args.strict and not res.passed:
        return 3
    return 0
