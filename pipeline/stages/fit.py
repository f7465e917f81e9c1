"""The run side of ``waterentry fit``: each run's measured track, and the fit over the runs.

For each run, the stages up to the measured track and entry state
(track_onshore, track_underwater, entry_state) run on a Dask worker, in the
run's own cache under ``ROOT/data/processed/<run>/`` (a rerun with nothing
changed does no work), and the run comes back as a
:class:`pipeline.calibration.problem.RunData`. The runs are then scattered to
the workers once; every evaluation of the fit is one task per run that
integrates all its cases in one batch (the residuals, their Jacobian, the
bootstrap and leave-one-out refits). The numerics are
:mod:`pipeline.calibration`; this module owns the paths and the cluster.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from pipeline import adapter
from pipeline.calibration import estimate as E
from pipeline.calibration import problem as P
from pipeline.errors import InputError, ModelError
from pipeline.model.named import coefficient, coefficient_values, inactive

DEFAULT_BOOTSTRAP = 100
DEFAULT_BOOTSTRAP_SEED = 20240607


def check_run(run_dir) -> None:
    """A run folder the fit can use: a valid run.toml with an under-water camera
    (InputError, one line naming the file), checked before any task starts."""
    from pipeline.config import load_run

    cfg = load_run(run_dir)
    if "underwater" not in cfg.cameras:
        raise InputError(f"{cfg.path}: no under-water track to fit ([camera.underwater] "
                         f"missing)")


def run_data(run_dir, root, quiet: bool = True) -> P.RunData:
    """Run the stages up to the measured track and entry state of one run (its cache)
    and return what the fit needs of it. InputError (one line, naming the file) when
    the run has no under-water track or too few usable samples in it."""
    from pipeline.stages import catalog as C
    from pipeline.stages import entry_state, track
    from pipeline.stages.wiring import Options, open_run

    check_run(run_dir)
    opts = Options(mc=0, quiet=quiet)
    cfg, paths, runner = open_run(run_dir, root, opts=opts)
    for st in [*track.stages(cfg, paths, opts), *entry_state.stages(cfg, paths, opts)]:
        runner.run(st)
    es = C.read_entry_state(paths)
    track_csv = paths.p(C.track("underwater"))
    tr = C.read_track_ok(track_csv, "underwater track", partial=True)
    try:
        t, th, dx, dy = P.aligned_track(tr["t_s"], tr["cg_x_mm"], tr["cg_y_mm"], tr["slope_deg"],
                                        cfg.camera("underwater").travel, C.track_shift_s(es),
                                        cfg.simulation.t_end_s)
    except ValueError as exc:
        raise InputError(f"{track_csv}: {exc}") from None
    return P.RunData(name=cfg.root.name, body=adapter.run_body(cfg), hydro=adapter.run_hydro(cfg),
                     entry=adapter.entry_state(es, str(paths.p(C.ENTRY_STATE))),
                     dt_s=cfg.simulation.dt_s, t_end_s=cfg.simulation.t_end_s,
                     sensor_from_tail_m=adapter.sensor_station(cfg), t_s=t, slope_deg=th,
                     dx_mm=dx, dy_mm=dy, sigma=P.track_sigmas(t, th, dx, dy))


def run_data_task(run_dir: str, root: str) -> dict:
    """:func:`run_data` as a Dask task: {"run": RunData} or {"error": one line}."""
    from pipeline.errors import WaterEntryError

    try:
        return {"run": run_data(run_dir, root)}
    except WaterEntryError as exc:
        return {"error": str(exc).splitlines()[0] if str(exc) else type(exc).__name__}


def evaluate_task(run: P.RunData, names: list, xs, jac: bool):
    """One run at K multiplier vectors: (residuals (K, m), Jacobian (K, m, p) or None);
    a failed simulation comes back as ModelError naming the run (one line)."""
    try:
        if jac:
            return P.residuals_and_jacobian(run, names, xs)
        return P.residuals_only(run, names, xs), None
    except (ValueError, ModelError) as exc:
        raise ModelError(f"{run.name}: simulation failed ({str(exc).splitlines()[0]})") from None


def errors_task(run: P.RunData, names: list, xs) -> list:
    return P.track_errors(run, names, xs)


def _bounds(names):
    lo, hi = [], []
    for n in names:
        c = coefficient(n)
        lo.append(max(c.bounds[0], 1e-3 * c.default) / c.default)
        hi.append(c.bounds[1] / c.default)
    return np.array(lo), np.array(hi)


def _jsonable(v):
    v = float(v)
    return v if math.isfinite(v) else None


def gather_runs(client, run_dirs, root) -> list[P.RunData]:
    """Every run's track stages as one Dask task each; InputError naming the first bad run."""
    futs = [client.submit(run_data_task, str(d), str(root), pure=False,
                          key=f"fit-data-{Path(d).resolve().name}-{i}")
            for i, d in enumerate(run_dirs)]
    out = client.gather(futs)
    for o in out:
        if "error" in o:
            raise InputError(o["error"])
    return [o["run"] for o in out]


def check_names(runs: list[P.RunData], names: list[str]) -> None:
    """Every named coefficient acts in every run's model (the pile-up factor needs
    Wagner's entry model): InputError naming the run otherwise."""
    for r in runs:
        off = inactive(r.hydro, names)
        if off:
            need = "; ".join(f"{n} needs {coefficient(n).needs_text}" for n in off)
            raise InputError(f"{r.name}: {need} ([simulation] of its run.toml)")


def run_fit(client, runs: list[P.RunData], names: list[str], holdout: str = "loo",
            n_boot: int = DEFAULT_BOOTSTRAP, seed: int = DEFAULT_BOOTSTRAP_SEED) -> dict:
    """The fit of ``names`` over ``runs`` on ``client`` -> the fit.json document."""
    futures = client.scatter(runs, broadcast=True)
    n = len(runs)

    def evaluate(points, jac):
        fs = [client.submit(evaluate_task, f, names, np.asarray(p, float), jac, pure=False)
              for f, p in zip(futures, points)]
        return client.gather(fs)

    def errors(points):
        fs = [client.submit(errors_task, f, names, np.asarray(p, float), pure=False)
              for f, p in zip(futures, points)]
        return client.gather(fs)

    lo, hi = _bounds(names)
    p = len(names)
    x0 = np.ones(p)
    f = E.fit(evaluate, n, x0, lo, hi)
    u = E.uncertainty(f.jac, f.r, f.x, names, lo, hi, nuisance=P.NUISANCE_PER_RUN * n)
    u = E.curvature_check(evaluate, n, f.x, f.jac, f.r, u, names, lo, hi)
    u = E.conditional_check(u, names)
    start = [(f.r[None, a:b], f.jac[None, a:b]) for a, b in f.run_slices]
    boot = E.bootstrap(evaluate, n, f.x, lo, hi, n_boot, seed, start) if n_boot > 1 else None
    loo = E.leave_one_out(evaluate, n, f.x, lo, hi, start) if holdout == "loo" and n > 1 else None
    pts = [np.stack([x0, f.x] + ([loo["x"][i]] if loo else [])) for i in range(n)]
    errs = errors(pts)
    d = P.defaults_of(names)
    coefs = {}
    for k, name in enumerate(names):
        c = coefficient(name)
        ok = bool(u["identifiable"][k])
        entry = {"value": _jsonable(f.x[k] * d[k]) if ok else None,
                 "std": _jsonable(u["std"][k] * d[k]) if ok else None,
                 "ci95": [_jsonable(v * d[k]) for v in u["ci95"][k]] if ok else None,
                 "identifiable": ok, "reason": u["reason"][k] or None,
                 "default": c.default, "unit": c.unit, "description": c.description,
                 "estimate_if_forced": _jsonable(f.x[k] * d[k]),
                 "at_bound": bool(np.isclose(f.x[k], lo[k]) or np.isclose(f.x[k], hi[k]))}
        if boot is not None:
            entry["bootstrap_std"] = _jsonable(boot["std"][k] * d[k])
            entry["bootstrap_ci95"] = [_jsonable(v * d[k]) for v in boot["ci95"][k]]
        coefs[name] = entry
    per_run = []
    for i, r in enumerate(runs):
        row = {"run": r.name, "n_samples": int(r.t_s.size),
               "t_span_s": [float(r.t_s[0]), float(r.t_s[-1])], "sigma": r.sigma,
               "before": errs[i][0], "after": errs[i][1]}
        if loo:
            row["loo"] = {**errs[i][2], "values": {name: _jsonable(loo["x"][i][k] * d[k])
                                                    for k, name in enumerate(names)}}
        per_run.append(row)
    return {
        "params": list(names),
        "coefficients": coefs,
        "correlation": [[_jsonable(v) for v in row] for row in u["corr"]],
        "chi2": u["chi2"], "dof": u["dof"], "reduced_chi2": _jsonable(u["s2"]),
        "singular_values": [float(v) for v in u["singular_values"]],
        "condition": _jsonable(u["condition"]),
        "least_squares": {"nfev": f.nfev, "status": f.status, "message": f.message},
        "bootstrap": None if boot is None else {"n": boot["n"], "seed": int(seed),
                                                "converged": boot["converged"]},
        "holdout": holdout,
        "runs": per_run,
        "model": {k: v for k, v in coefficient_values(runs[0].hydro).items()
                  if k not in names},
        "weights": "per run and series: the scatter of the measured series about a cubic in "
                   "time (the comparison's u_D), floored at "
                   f"{P.SIGMA_FLOOR_DEG:g} deg / {P.SIGMA_FLOOR_MM:g} mm",
    }
