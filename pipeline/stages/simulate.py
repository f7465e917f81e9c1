"""Stages simulate, simulate_published: an entry state -> sim.csv, sim_2dt.csv, sim_published.csv.

sim.csv at the run's step, sim_2dt.csv at twice the step (the numerical
uncertainty), sim_published.csv from the run's published entry state when
the state is measured (information). ``waterentry simulate`` calls
:func:`simulate_entry` and :func:`sim_frame` as the stage does. The model objects come from
:mod:`pipeline.adapter`.
"""

from __future__ import annotations

import numpy as np

from pipeline import adapter
from pipeline.config import RunConfig
from pipeline.errors import InputError, ModelError
from pipeline.ioutil import write_csv
from pipeline.model import EntryState, HydroModel, simulate, simulate_batch
from pipeline.stages import catalog as C
from pipeline.stages.entry_state import MC_KEYS, published
from pipeline.stages.runner import Stage

MODULES = ["pipeline.model", *C.STAGE_CODE]


def simulate_entry(cfg: RunConfig, entry: EntryState, dt_s: float | None = None,
                   t_end_s: float | None = None, hydro: HydroModel | None = None):
    """One simulation of the run's body from ``entry`` -> the model's SimResult.

    dt_s, t_end_s [s] default to the run's [simulation]; hydro to its HydroModel.
    """
    dt = cfg.simulation.dt_s if dt_s is None else dt_s
    t_end = cfg.simulation.t_end_s if t_end_s is None else t_end_s
    try:
        return simulate(adapter.run_body(cfg), entry, t_end_s=t_end, dt_s=dt,
                        hydro=adapter.run_hydro(cfg) if hydro is None else hydro,
                        sensor_from_tail_m=adapter.sensor_station(cfg))
    except ValueError as exc:
        raise InputError(f"{cfg.path}: {exc}") from None


def sim_frame(res):
    """A SimResult as the sim.csv DataFrame; ModelError when empty or not finite."""
    df = res.to_frame()
    if df.empty or not df.notna().all(axis=None):
        raise ModelError("the simulation produced no or non-finite records")
    return df


def simulate_frame(cfg: RunConfig, entry: EntryState, **kw):
    """:func:`simulate_entry` (same keywords) as a sim.csv DataFrame."""
    return sim_frame(simulate_entry(cfg, entry, **kw))


def simulate_states(cfg: RunConfig, states: np.ndarray, record_every: int = 1):
    """N simulations at once; ``states`` rows are (vx_ms, vy_ms, omega_degs, theta_deg)."""
    entries = [adapter.entry_state(dict(zip(MC_KEYS, row)), "Monte Carlo sample")
               for row in states]
    return simulate_batch(adapter.run_body(cfg), entries, t_end_s=cfg.simulation.t_end_s,
                          dt_s=cfg.simulation.dt_s, hydro=adapter.run_hydro(cfg),
                          sensor_from_tail_m=adapter.sensor_station(cfg),
                          record_every=record_every)


def sim_inputs(cfg: RunConfig, paths: C.Paths) -> dict:
    """The files a simulation of the run reads: the entry state and the shape table."""
    out = {"entry_state": paths.p(C.ENTRY_STATE)}
    if cfg.vehicle.shape_csv is not None:
        out["shape"] = cfg.vehicle.shape_csv
    if cfg.model.coefficients is not None:
        out["coefficients"] = cfg.model.coefficients
    return out


def has_published_run(cfg: RunConfig) -> bool:
    """A measured entry state beside a published one: simulate both."""
    return "onshore" in cfg.cameras and cfg.reference.entry_state is not None


def stages(cfg: RunConfig, paths: C.Paths, opts) -> list[Stage]:
    P = paths.p
    inputs = sim_inputs(cfg, paths)
    model_cfg = adapter.model_inputs(cfg)

    def run():
        es_json = P(C.ENTRY_STATE)
        entry = adapter.entry_state(C.read_entry_state(paths), str(es_json))
        df = simulate_frame(cfg, entry)
        df2 = simulate_frame(cfg, entry, dt_s=2.0 * cfg.simulation.dt_s)
        write_csv(P(C.SIM), df)
        write_csv(P(C.SIM_2DT), df2)

    out = [Stage("simulate", inputs, model_cfg, MODULES,
                 {"sim": P(C.SIM), "sim_2dt": P(C.SIM_2DT)}, run)]
    if has_published_run(cfg):
        def run_published():
            entry = adapter.entry_state(published(cfg), f"{cfg.path} [reference.entry_state]")
            write_csv(P(C.SIM_PUBLISHED), simulate_frame(cfg, entry))
        out.append(Stage("simulate_published",
                         {k: v for k, v in inputs.items() if k != "entry_state"},
                         {**model_cfg, "published": cfg.reference.entry_state}, MODULES,
                         {"sim": P(C.SIM_PUBLISHED)}, run_published))
    return out
