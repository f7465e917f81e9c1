"""Simulate a water entry from an entry state and write sim.csv.

waterentry simulate --run RUN.toml (--state entry_state.json |
    --speed V --slope DEG --alpha DEG --omega DEG_S) [--t-end 0.15] [--dt 1e-4]
    [--wetted geometric|axial] [--entry-model geometric|wagner] [--base-term]
    [--viscous strip|table|none] [--coefficients CSV] --out sim.csv

The body, the water and the accelerometer station come from the run's
run.toml; the entry state from entry_state.json (keys vx_ms, vy_ms downward
positive, omega_degs, theta_deg, optional alpha_deg checked against theta and
the velocity direction) or from the four options. sim.csv columns, in this
order, then any others: t_s, x_m, y_m, theta_deg, alpha_deg, omega_degs, u_ms,
w_ms, immersed_m, axial_g, radial_g (docs/model.md).

The model objects come from :mod:`pipeline.adapter` and the simulation is
:func:`pipeline.stages.simulate.simulate_entry`, as in ``waterentry validate``:
with ``--state data/processed/<run>/entry_state.json`` and no other option,
the same sim.csv as the validate stage, byte for byte.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from pipeline import adapter
from pipeline.config import load_run
from pipeline.errors import InputError
from pipeline.ioutil import read_json, write_csv
from pipeline.model import EntryState
from pipeline.stages.simulate import sim_frame, simulate_entry


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--run", required=True, metavar="RUN.toml",
                   help="run configuration (or the run folder holding run.toml)")
    p.add_argument("--state", metavar="JSON", help="entry_state.json")
    p.add_argument("--speed", type=float, metavar="V", help="entry speed [m/s]")
    p.add_argument("--slope", type=float, metavar="DEG",
                   help="slope below the horizontal direction of travel [deg], nose down > 0")
    p.add_argument("--alpha", type=float, metavar="DEG",
                   help="angle of attack, theta - path angle [deg] (nose below the velocity > 0)")
    p.add_argument("--omega", type=float, metavar="DEG_S",
                   help="pitch rate d theta/dt [deg/s] (nose down > 0)")
    p.add_argument("--t-end", type=float, default=None, metavar="S",
                   help="end time [s] (default: the run's [simulation] t_end_s, 0.15)")
    p.add_argument("--dt", type=float, default=None, metavar="S",
                   help="RK4 time step [s] (default: the run's [simulation] dt_s, 1e-4)")
    p.add_argument("--wetted", choices=("geometric", "axial"), default=None,
                   help="wetted length: geometric (axis crossing the surface) or axial "
                        "(the paper's dx_a = u dt); default: the run's [simulation] wetted")
    p.add_argument("--entry-model", choices=("geometric", "wagner"), default=None,
                   help="entry model of the nose: geometric (the axis crossing the surface) "
                        "or wagner (Wagner pile-up, docs/model.md); default: the run's "
                        "[simulation] entry_model")
    p.add_argument("--base-term", action="store_true", default=None,
                   help="keep the slender-body base term of the stern after full immersion "
                        "(default: the run's [simulation] base_term)")
    p.add_argument("--viscous", choices=("strip", "table", "none"), default=None,
                   help="viscous loads: strip (default), table (Eqs. 15-18) or none")
    p.add_argument("--coefficients", metavar="CSV",
                   help="viscous-only coefficient table (docs/model.md); implies --viscous table")
    p.add_argument("--out", required=True, metavar="sim.csv", help="output CSV")


def hydro_from_options(wetted: str, viscous: str | None, coefficients: str | None,
                       entry_model: str = "geometric", base_term: bool = False):
    table = None
    if coefficients is not None:
        if viscous not in (None, "table"):
            raise InputError(f"--coefficients needs --viscous table, got --viscous {viscous}")
        table = adapter.read_coefficient_csv(Path(coefficients))
        viscous = "table"
    return adapter.hydro_model(wetted, viscous or "strip", table, entry_model, base_term)


def entry_from_options(args) -> EntryState:
    """The entry state of --state or of the four options --speed --slope --alpha --omega."""
    four = (args.speed, args.slope, args.alpha, args.omega)
    if args.state is not None and any(v is not None for v in four):
        raise InputError("give either --state or --speed/--slope/--alpha/--omega, not both")
    if args.state is not None:
        path = Path(args.state)
        return adapter.entry_state(read_json(path, "entry state"), str(path))
    names = ("--speed", "--slope", "--alpha", "--omega")
    missing = [n for n, v in zip(names, four) if v is None]
    if missing:
        raise InputError(f"give --state or all of --speed --slope --alpha --omega "
                         f"(missing {' '.join(missing)})")
    for n, v in zip(names, four):
        if not math.isfinite(v):
            raise InputError(f"{n} must be finite, got {v}")
    if args.speed <= 0:
        raise InputError(f"--speed must be > 0, got {args.speed:g}")
    return EntryState.from_degrees(args.speed, args.slope, args.alpha, args.omega)


def run(args) -> int:
    cfg = load_run(args.run)
    entry = entry_from_options(args)
    t_end = cfg.simulation.t_end_s if args.t_end is None else args.t_end
    dt = cfg.simulation.dt_s if args.dt is None else args.dt
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"--dt must be > 0, got {dt:g}")
    if not (math.isfinite(t_end) and t_end > 0):
        raise InputError(f"--t-end must be > 0, got {t_end:g}")
    if dt > t_end:
        raise InputError(f"--dt ({dt:g} s) must not exceed --t-end ({t_end:g} s)")
    wetted = args.wetted or cfg.simulation.wetted
    entry_model = args.entry_model or cfg.simulation.entry_model
    base_term = cfg.simulation.base_term if args.base_term is None else args.base_term
    hydro = hydro_from_options(wetted, args.viscous, args.coefficients, entry_model, base_term)
    res = simulate_entry(cfg, entry, dt_s=dt, t_end_s=t_end, hydro=hydro)
    write_csv(args.out, sim_frame(res))
    ev = res.events

    def fmt(v):
        return "none" if math.isnan(v) else f"{v:.4f} s"
    print(f"simulated {t_end:g} s at dt {dt:g} s ({wetted} wetted length, "
          f"{entry_model} entry model{', base term' if base_term else ''}, "
          f"{hydro.viscous} viscous loads): contact {fmt(ev['t_contact_s'])}, "
          f"full immersion {fmt(ev['t_full_s'])}, overturn {fmt(ev['t_overturn_s'])}; "
          f"wrote {args.out}")
    return 0
