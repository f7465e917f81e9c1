"""Optimal initial pitch rate for zero angle of attack after entry (Eq. 26, Table 2)."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline import studies_report as rep
from pipeline.errors import InputError
from pipeline.ioutil import write_csv, write_json
from pipeline.model import control
from pipeline.model.conventions import slope_to_aero
from pipeline.parallel import default_workers as parallel_default_workers
from pipeline.parallel import map_chunks
from pipeline.progress import Progress
from pipeline.studies.cases import CaseSet, simulate_cases, summarise
from pipeline.studies.output import (_clean_out, _plot_cases, _provenance, _provenance_block,
                                     _write_cases_and_summary)
from pipeline.studies.setup import (StudySetup, least_squares_slope, paper_omega_project,
                                    paper_slope_project)


@dataclass
class OptimizeResult:
    setup: StudySetup
    alphas_deg: list[float]
    T_s: float
    objective: str
    tol_rads: float
    golden: list[control.SearchResult]
    brent: list[control.SearchResult] | None
    rounds: int
    grids: list[control.UnimodalityCheck] | None
    optimal: CaseSet
    table2: "object"        # pandas DataFrame
    slope_rads_per_deg: float
    warnings: list[str]
    summary: "object"


def objective_batch(setup: StudySetup, alpha0_deg: np.ndarray, omega0_rads: np.ndarray,
                    T_s: float, objective: str = "immersion") -> np.ndarray:
    """Eq. 26 objective U [rad] for N (alpha0, omega0) pairs (one simulation call).

    For the ``"immersion"`` objective the cases are first run to a shorter
    horizon, 1.25 L / V (about 1.25 times the time to full immersion), and only
    those not yet fully immersed are run on to T. With a fixed step the
    trajectory up to any time does not depend on the end time, so this gives
    exactly the values of runs to T.
    """
    a0 = np.atleast_1d(np.asarray(alpha0_deg, float))
    w0 = np.atleast_1d(np.asarray(omega0_rads, float))
    a0, w0 = np.broadcast_arrays(a0, w0)
    names = [str(i) for i in range(a0.size)]
    if objective == "immersion":
        t1 = min(T_s, 1.25 * setup.vehicle.length_m / setup.speed_ms)
        cs = simulate_cases(setup, a0, np.degrees(w0), t1, names=names)
        alpha_full = cs.alpha_full_deg.copy()
        alpha_end = cs.alpha_deg[:, -1].copy()
        late = ~np.isfinite(alpha_full)
        if late.any() and t1 < T_s:
            cs2 = simulate_cases(setup, a0[late], np.degrees(w0[late]), T_s,
                                 names=[names[i] for i in np.flatnonzero(late)])
            alpha_full[late] = cs2.alpha_full_deg
            alpha_end[late] = cs2.alpha_deg[:, -1]
        full = np.isfinite(alpha_full)
        return control.objective_values(np.radians(np.nan_to_num(alpha_full)), full,
                                        np.radians(alpha_end), objective=objective)
    cs = simulate_cases(setup, a0, np.degrees(w0), T_s, names=names)
    return control.objective_values(np.radians(np.nan_to_num(cs.alpha_full_deg)),
                                    np.isfinite(cs.alpha_full_deg),
                                    np.radians(cs.alpha_deg[:, -1]), objective=objective)


_WORKER_SETUP: StudySetup | None = None


def _worker_init(setup: StudySetup) -> None:
    global _WORKER_SETUP
    _WORKER_SETUP = setup


def _worker_objective(job):
    a0, w0, T_s, objective = job
    return objective_batch(_WORKER_SETUP, a0, w0, T_s, objective)


class ObjectivePool:
    """Evaluates :func:`objective_batch` split over ``workers`` processes.

    The cases of one call are cut into contiguous chunks, one per worker; the
    values do not depend on the split (each case is integrated on its own).
    With ``workers <= 1`` everything runs in this process. Use as a context
    manager; create it before starting threads (the workers are forked).
    """

    def __init__(self, setup: StudySetup, workers: int = 1, client=None):
        self.setup = setup
        self.workers = max(1, int(workers))
        self.client = client        # a Dask client: the chunks are its tasks instead
        self._pool = None

    def __enter__(self):
        if self.workers > 1 and self.client is None:
            import multiprocessing as mp

            try:
                ctx = mp.get_context("fork")
            except ValueError:  # no fork on this platform: run in-process
                self.workers = 1
            else:
                self._pool = ctx.Pool(self.workers, initializer=_worker_init,
                                      initargs=(self.setup,))
        return self

    def __exit__(self, *exc):
        if self._pool is not None:
            self._pool.terminate()
            self._pool.join()
            self._pool = None
        return False

    def __call__(self, alpha0_deg, omega0_rads, T_s: float, objective: str) -> np.ndarray:
        a0 = np.atleast_1d(np.asarray(alpha0_deg, float))
        w0 = np.atleast_1d(np.asarray(omega0_rads, float))
        if self.client is not None and a0.size >= 2:
            return np.concatenate(map_chunks(
                self.client, objective_batch, a0.size,
                lambda i, j: (self.setup, a0[i:j], w0[i:j], T_s, objective)))
        if self._pool is None or a0.size < 2:
            return objective_batch(self.setup, a0, w0, T_s, objective)
        k = min(self.workers, a0.size)
        jobs = [(a, w, T_s, objective)
                for a, w in zip(np.array_split(a0, k), np.array_split(w0, k))]
        return np.concatenate(self._pool.map(_worker_objective, jobs))


def default_workers() -> int:
    """Worker processes for the optimisation: the usable cores, at most 2."""
    return min(2, parallel_default_workers())


def run_optimize(setup: StudySetup, alphas_deg: list[float], T_s: float = 0.2,
                 objective: str = "immersion", tol_rads: float = control.PAPER_TOL_RADS,
                 grid: int = 41, brent: bool = True, progress: bool = True,
                 workers: int | None = None, client=None) -> OptimizeResult:
    """Eq. 26 for each alpha0: golden section and Brent in lockstep, grid check, re-simulation.

    workers : processes sharing each round of evaluations (default
    :func:`default_workers`); client : a Dask client whose tasks share them
    instead. The results depend on neither.
    """
    workers = default_workers() if workers is None else workers
    a, b = control.bounds_for_horizon(T_s)
    # golden section: 2 evaluations in Step 1, one per iteration, one at the end
    rounds = None
    if 0 < tol_rads < b - a:
        rounds = 3 + math.ceil(math.log(tol_rads / (b - a)) / math.log(control.GOLDEN_HIGH))
    with ObjectivePool(setup, workers, client) as pool, \
            Progress(rounds, "Eq. 26 search rounds", enabled=progress) as bar:
        return _run_optimize(setup, alphas_deg, T_s, objective, tol_rads, grid, brent, pool, bar)


def _run_optimize(setup, alphas_deg, T_s, objective, tol_rads, grid, brent, pool, bar):
    import pandas as pd

    if not alphas_deg:
        raise InputError("no initial angles of attack given")
    if any(abs(a) >= 90 for a in alphas_deg):
        raise InputError(f"initial angles of attack must be within (-90, 90) deg, got {alphas_deg}")
    a, b = control.bounds_for_horizon(T_s)
    n = len(alphas_deg)
    alphas = np.asarray(alphas_deg, float)

    def U_batch(lanes: np.ndarray, xs: np.ndarray) -> np.ndarray:
        bar.update()
        return pool(alphas[lanes % n], xs, T_s, objective)

    searches = [lambda U: control.golden_section(U, a, b, tol=tol_rads)] * n
    if brent:
        searches += [lambda U: control.brent_bounded(U, a, b, xatol=min(1e-5, tol_rads / 10))] * n
    results, rounds = control.lockstep(searches, U_batch)
    golden = results[:n]
    brents = results[n:] if brent else None

    grids, notes = _grid_checks(pool, alphas, golden, a, b, grid, T_s, objective)

    w_opt = np.array([g.x for g in golden])
    optimal = simulate_cases(setup, alphas, np.degrees(w_opt), T_s,
                             names=[f"optimal_alpha0_{x:+g}deg" for x in alphas])
    rows = [_table2_row(alphas[i], golden[i], brents[i] if brents else None, optimal, i,
                        grids[i] if grids else None) for i in range(n)]
    table2 = pd.DataFrame(rows)
    slope, _ = least_squares_slope(alphas, w_opt)
    summary = summarise(optimal)
    return OptimizeResult(setup=setup, alphas_deg=list(map(float, alphas_deg)), T_s=T_s,
                          objective=objective, tol_rads=tol_rads, golden=golden, brent=brents,
                          rounds=rounds, grids=grids, optimal=optimal, table2=table2,
                          slope_rads_per_deg=slope, warnings=notes, summary=summary)


def _grid_checks(pool, alphas, golden, a, b, grid, T_s, objective):
    """The objective on a grid of [a, b] for every alpha0: unimodality and bracket checks.

    Returns (list of :class:`control.UnimodalityCheck` or None, warning texts).
    """
    notes: list[str] = []
    if not grid:
        return None, notes
    n = alphas.size
    xs = np.linspace(a, b, grid)
    A = np.repeat(alphas, grid)
    X = np.tile(xs, n)
    U = pool(A, X, T_s, objective).reshape(n, grid)
    grids = []
    for i in range(n):
        mins = control.local_minima(U[i])
        chk = control.UnimodalityCheck(x=xs, U=U[i], local_minima=mins,
                                       unimodal=bool(mins.size == 1),
                                       x_best=float(xs[int(np.argmin(U[i]))]))
        grids.append(chk)
        if not chk.unimodal:
            msg = (f"alpha0 = {alphas[i]:+g} deg: the objective has {mins.size} local minima "
                   f"on a {grid}-point grid of [{a:.4f}, {b:.4f}] rad/s "
                   f"(at {', '.join(f'{xs[j]:.3f}' for j in mins)}); the golden section "
                   "may have found a local one")
            notes.append(msg)
            warnings.warn(msg, stacklevel=3)
        lo, hi = chk.bracket()
        if not (lo - 1e-12 <= golden[i].x <= hi + 1e-12) and chk.unimodal:
            msg = (f"alpha0 = {alphas[i]:+g} deg: golden-section optimum {golden[i].x:.4f} rad/s "
                   f"lies outside the grid's best bracket [{lo:.4f}, {hi:.4f}]")
            notes.append(msg)
            warnings.warn(msg, stacklevel=3)
    return grids, notes


def _table2_row(alpha0: float, golden, brent, optimal: CaseSet, i: int, grid) -> dict:
    """One row of table2.csv."""
    pw = paper_omega_project(alpha0)
    return {
        "alpha0_deg": alpha0,
        "omega_opt_rads": golden.x,
        "omega_opt_degs": math.degrees(golden.x),
        "omega_brent_rads": brent.x if brent else math.nan,
        "golden_minus_brent_rads": golden.x - brent.x if brent else math.nan,
        "objective_deg": math.degrees(golden.fun),
        "alpha_full_deg": optimal.alpha_full_deg[i],
        "full_immersion_time_s": optimal.t_full_s[i],
        "alpha_T_deg": optimal.alpha_deg[i, -1],
        "paper_alpha0_deg": -alpha0 if math.isfinite(pw) else math.nan,
        "paper_omega_rads": -pw if math.isfinite(pw) else math.nan,
        "paper_omega_project_rads": pw,
        "minus_paper_rads": golden.x - pw,
        "golden_nfev": golden.nfev,
        "brent_nfev": brent.nfev if brent else 0,
        "grid_unimodal": grid.unimodal if grid else None,
    }


def write_optimize(out_dir, res: OptimizeResult) -> list[Path]:
    """Write table2.csv, the grid, case CSVs, figures, HTML and PDF of an optimisation."""
    import pandas as pd

    out = Path(out_dir)
    cs = res.optimal
    written = []
    _clean_out(out, {f"{n}.csv" for n in cs.names})
    write_csv(out / "table2.csv", res.table2)
    written.append(out / "table2.csv")
    if res.grids:
        g = pd.DataFrame({
            "alpha0_deg": np.repeat(res.alphas_deg, res.grids[0].x.size),
            "omega0_rads": np.concatenate([c.x for c in res.grids]),
            "objective_deg": np.degrees(np.concatenate([c.U for c in res.grids])),
        })
        write_csv(out / "objective_grid.csv", g)
        written.append(out / "objective_grid.csv")
    written += _write_cases_and_summary(out, cs, res.summary)
    labels = [f"α0 = {a:+g}°, ω0* = {g.x:+.4f} rad/s" for a, g in zip(res.alphas_deg, res.golden)]
    plot_cases = _plot_cases(cs, labels)
    grids = None
    if res.grids:
        grids = [{"label": f"α0 = {a:+g}°", "omega_rads": c.x, "U_deg": np.degrees(c.U),
                  "omega_opt_rads": g.x}
                 for a, c, g in zip(res.alphas_deg, res.grids, res.golden)]

    def make_figures():
        figs = rep.case_figures(plot_cases, "Optimal initial pitch rate")
        if grids:
            figs.append(("objective", rep.objective_figure(
                grids, "Eq. 26 objective on the unimodality grid")))
        return figs

    title = (f"Optimal initial pitch rate (Eq. 26), {res.setup.speed_ms:g} m/s, "
             f"slope {res.setup.slope_deg:g}°")
    text = _optimize_blocks(res) + [_provenance_block()]
    pngs = rep.write_study(out, title, text, make_figures,
                           lambda stem: f"Optimal initial pitch rate: {rep.caption(stem, 24)}")
    written += [out / f"{stem}.png" for stem, _ in pngs]
    params = {"alphas_deg": res.alphas_deg, "T_s": res.T_s, "objective": res.objective,
              "tol_rads": res.tol_rads, "grid": int(res.grids[0].x.size) if res.grids else 0,
              "brent": res.brent is not None, **res.setup.describe()}
    write_json(out / "provenance.json", _provenance("optimize", params))
    written += [out / "index.html", out / "report.pdf", out / "provenance.json"]
    return written


def _optimize_blocks(res: OptimizeResult) -> list[tuple]:
    s = res.setup
    a, b = control.bounds_for_horizon(res.T_s)
    obj = ("|α| at full immersion" if res.objective == "immersion" else f"|α| at T = {res.T_s:g} s")
    cols = ["α0 [°]", "ω0* golden [rad/s]", "ω0* Brent [rad/s]", "golden − Brent [rad/s]",
            "U(ω0*) [°]", "full immersion [s]", "paper (mapped) [rad/s]", "− paper [rad/s]",
            "unimodal grid"]
    rows = [[r.alpha0_deg, r.omega_opt_rads, r.omega_brent_rads, r.golden_minus_brent_rads,
             r.objective_deg, r.full_immersion_time_s, r.paper_omega_project_rads,
             r.minus_paper_rads, r.grid_unimodal]
            for r in res.table2.itertuples(index=False)]
    # the same rows in the paper's own signs (aerodynamic convention), beside its values
    t2 = res.table2
    a_aero, w_aero = slope_to_aero(t2["alpha0_deg"].to_numpy(float),
                                   t2["omega_opt_rads"].to_numpy(float))
    _, w_paper = slope_to_aero(t2["alpha0_deg"].to_numpy(float),
                               t2["paper_omega_project_rads"].to_numpy(float))
    cols_aero = ["α0 [°] (paper's signs)", "ω0* here [rad/s] (paper's signs)",
                 "ω0* paper's Table 2 [rad/s]", "here − paper [rad/s]"]
    rows_aero = [[a + 0.0, w, p, w - p] for a, w, p in zip(a_aero, w_aero, w_paper)]
    blocks = [
        ("p", f"Entry at {s.speed_ms:g} m/s with a slope angle of {s.slope_deg:g}°, {s.source}, "
              f"step {s.dt_s:g} s, wetted length {s.wetted}. Objective U(ω0) = {obj}; search "
              f"interval [−π/T, π/T] = [{a:.4f}, {b:.4f}] rad/s with T = {res.T_s:g} s; "
              f"golden section to {res.tol_rads:g} rad/s, {res.rounds} batched rounds."),
        ("p", "Slope convention (α > 0 nose below the velocity, ω > 0 nose-down). The paper's "
              "Table 2 uses the opposite signs for both; its values appear here mapped, "
              "(α, ω) → (−α, −ω)."),
        ("h2", "Table 2"),
        ("p", "In the project's slope convention:"),
        ("table", cols, rows),
        ("p", "The same optima in the paper's sign convention (aerodynamic: α > 0 nose above "
              "the velocity, ω > 0 nose-up), beside the paper's Table 2:"),
        ("table", cols_aero, rows_aero),
        ("p", f"d(ω0*)/d(α0) by least squares: {res.slope_rads_per_deg:.4f} (rad/s)/° "
              f"(paper: {paper_slope_project():.4f}, same sign in both conventions)."),
    ]
    for w in res.warnings:
        blocks.append(("warn", "Warning: " + w))
    return blocks


def optimize_text(res: OptimizeResult) -> str:
    lines = [f"{'alpha0':>7} {'golden':>10} {'brent':>10} {'|diff|':>9} {'U [deg]':>9} "
             f"{'paper':>9} {'-paper':>8}"]
    for r in res.table2.itertuples(index=False):
        lines.append(f"{r.alpha0_deg:7.2f} {r.omega_opt_rads:10.5f} {r.omega_brent_rads:10.5f} "
                     f"{abs(r.golden_minus_brent_rads):9.2e} {r.objective_deg:9.5f} "
                     f"{r.paper_omega_project_rads:9.4f} {r.minus_paper_rads:8.4f}")
    lines.append(f"slope d(omega*)/d(alpha0) = {res.slope_rads_per_deg:.4f} (rad/s)/deg "
                 f"(paper {paper_slope_project():.4f}); {res.rounds} batched rounds")
    return "\n".join(lines)
