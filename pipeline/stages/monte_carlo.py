"""Stage monte_carlo: entry-state covariance -> mc_band.csv, mc_paths.csv, mc_summary.json.

N simulations from entry states drawn from the covariance of entry_state.json
(:mod:`pipeline.uncertainty`): the band of each quantity, a few sampled
paths, and the input uncertainty of every compared series and peak. The
stage applies (:func:`applies`, the one place that decides) when N >= 2 and
the entry state carries a covariance or ``*_std`` keys.
"""

from __future__ import annotations

import numpy as np

from pipeline import adapter
from pipeline.config import RunConfig
from pipeline.errors import InputError
from pipeline.ioutil import write_csv, write_json
from pipeline.parallel import map_chunks, open_client
from pipeline.stages import catalog as C
from pipeline.stages.data import data_inputs, data_sources, peak_sign
from pipeline.stages.entry_state import MC_KEYS, covariance
from pipeline.stages.runner import Stage, clean_json
from pipeline.stages.simulate import sim_inputs, simulate_states
from pipeline.uncertainty import band, sample_entry_states

MC_COLUMNS = ("x_m", "y_m", "theta_deg", "axial_g", "radial_g")
MC_RECORD_EVERY = 5  # Monte Carlo records every 5th step (0.5 ms at dt = 1e-4 s)
MC_PATHS = 40        # sampled paths kept for the trajectory figure
PATH_STEP = 4        # every 4th record of a kept path
MAX_CASES_PER_TASK = 5000  # memory of one Dask task's records


def applies(n: int, es: dict) -> bool:
    """The Monte Carlo runs with at least 2 samples and an entry-state covariance."""
    return n >= 2 and covariance(es) is not None


def _interp_rows(t_grid: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Linear interpolation of every row of ``values`` (N, T) at times ``t`` -> (N, len(t))."""
    i = np.clip(np.searchsorted(t_grid, t) - 1, 0, t_grid.size - 2)
    w = (t - t_grid[i]) / (t_grid[i + 1] - t_grid[i])
    return values[:, i] * (1 - w) + values[:, i + 1] * w


def _data_times(src: dict, t_lo: float, t_hi: float) -> np.ndarray:
    t = np.asarray(src["t_s"], float) - src["shift"]
    ok = np.isfinite(t) & np.isfinite(src["x_mm"]) & np.isfinite(src["y_mm"]) \
        & np.isfinite(src["slope_deg"]) & (t >= t_lo) & (t <= t_hi)
    return np.sort(t[ok], kind="stable")


def source_spreads(t: np.ndarray, cols: dict, data: dict) -> dict:
    """Standard deviations of the compared quantities at each data source's times."""
    sources = {}
    for name, src in data.items():
        td = _data_times(src, t[0], t[-1])
        if td.size < 2:
            continue
        th = _interp_rows(t, cols["theta_deg"], td)
        dx = (_interp_rows(t, cols["x_m"], td) - _interp_rows(t, cols["x_m"], td[:1])) * 1e3
        dy = (_interp_rows(t, cols["y_m"], td) - _interp_rows(t, cols["y_m"], td[:1])) * 1e3
        sources[name] = {"t_s": td, "slope_deg_std": np.std(th, axis=0, ddof=1),
                         "slope_change_deg_std": np.std(th - th[:, :1], axis=0, ddof=1),
                         "dx_mm_std": np.std(dx, axis=0, ddof=1),
                         "dy_mm_std": np.std(dy, axis=0, ddof=1)}
    return sources


def peak_spreads(t: np.ndarray, cols: dict, sign: int) -> dict:
    """Mean, spread and 95 % range of the radial and axial peaks over the samples."""
    peaks = {}
    n = cols["x_m"].shape[0]
    for chan, s in (("radial", sign), ("axial", -1)):
        v = cols[f"{chan}_g"]
        i = np.argmin(v, axis=1) if s < 0 else np.argmax(v, axis=1)
        pv = v[np.arange(n), i]
        pt = t[i]
        peaks[chan] = {"sign": s, "value_mean_g": np.mean(pv), "value_std_g": np.std(pv, ddof=1),
                       "time_mean_s": np.mean(pt), "time_std_s": np.std(pt, ddof=1),
                       "value_p2_5_g": np.percentile(pv, 2.5), "value_p97_5_g": np.percentile(pv, 97.5)}
    return peaks


def columns_of_runs(cfg: RunConfig, states: np.ndarray):
    """(t [s], {column: (N, T)}, overturned (N,)) of the sampled entry states."""
    res = simulate_states(cfg, states, record_every=MC_RECORD_EVERY)
    return (np.asarray(res.t_s, float), {c: np.asarray(res[c], float) for c in MC_COLUMNS},
            np.asarray(res.overturned, bool))


def sample_runs(cfg: RunConfig, states: np.ndarray, client=None):
    """:func:`columns_of_runs` in this process, or cut into Dask tasks on ``client``
    (the same values: each case is integrated on its own)."""
    if client is None:
        return columns_of_runs(cfg, states)
    parts = map_chunks(client, columns_of_runs, len(states),
                       lambda a, b: (cfg, states[a:b]), max_chunk=MAX_CASES_PER_TASK)
    return (parts[0][0], {c: np.concatenate([p[1][c] for p in parts]) for c in MC_COLUMNS},
            np.concatenate([p[2] for p in parts]))


def monte_carlo(cfg: RunConfig, es: dict, data: dict, n: int, seed: int, client=None):
    """Entry-state covariance -> N simulations -> (band table, paths table, summary);
    with a Dask ``client`` the simulations are split into tasks."""
    import pandas as pd

    mc = covariance(es)
    if mc is None:
        raise InputError("the entry state has no covariance and no *_std keys")
    mean, cov = mc
    samples = sample_entry_states(mean, cov, n, seed=seed)
    t, cols, overturned = sample_runs(cfg, samples, client)
    table = {"t_s": t}
    for c, v in cols.items():
        b = band(v)
        table[f"{c}_lo"], table[f"{c}_hi"], table[f"{c}_std"] = b["lo"], b["hi"], b["std"]
    k = min(MC_PATHS, n)
    tp = t[::PATH_STEP]
    pth = pd.DataFrame({
        "sample": np.repeat(np.arange(k), tp.size), "t_s": np.tile(tp, k),
        "x_m": cols["x_m"][:k, ::PATH_STEP].ravel(), "y_m": cols["y_m"][:k, ::PATH_STEP].ravel()})
    summary = {
        "n": int(n), "seed": int(seed), "keys": list(MC_KEYS), "mean": mean, "cov": cov,
        "record_every": MC_RECORD_EVERY,
        "n_overturned": int(np.count_nonzero(overturned)),
        "final_theta_deg": {"p2_5": np.percentile(cols["theta_deg"][:, -1], 2.5),
                            "p97_5": np.percentile(cols["theta_deg"][:, -1], 97.5)},
        "sources": source_spreads(t, cols, data), "peaks": peak_spreads(t, cols, peak_sign(cfg)),
    }
    return pd.DataFrame(table), pth, clean_json(summary)


def stages(cfg: RunConfig, paths: C.Paths, opts) -> list[Stage]:
    P = paths.p
    outputs = {"band": P(C.MC_BAND), "paths": P(C.MC_PATHS), "summary": P(C.MC_SUMMARY)}

    def run():
        es = C.read_entry_state(paths)
        data = data_sources(cfg, es, paths)  # read the data first: a bad file fails before any write
        if opts.workers is None and opts.scheduler is None:
            table, pth, summary = monte_carlo(cfg, es, data, opts.mc, opts.seed)
        else:
            with open_client(opts.workers, opts.scheduler) as client:
                table, pth, summary = monte_carlo(cfg, es, data, opts.mc, opts.seed, client)
        write_csv(outputs["band"], table)
        write_csv(outputs["paths"], pth)
        write_json(outputs["summary"], summary)
    return [Stage(
        "monte_carlo", {**sim_inputs(cfg, paths), **data_inputs(cfg, paths)},
        {**adapter.model_inputs(cfg), "n": opts.mc, "seed": opts.seed, "peak_sign": peak_sign(cfg)},
        ["pipeline.model", "pipeline.uncertainty", *C.STAGE_CODE], outputs,
        run, applies=lambda: applies(opts.mc, C.read_entry_state(paths)))]
