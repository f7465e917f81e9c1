"""Stage compare: simulation vs tracks, reference table, loads and truth -> comparison.json.

The V&V 20 assembly: for each compared series and peak, the comparison error
with its numerical (Richardson on the run at 2 dt), input (Monte Carlo) and
data uncertainties (:mod:`pipeline.uncertainty`); the verdict against the
run's ``[tolerances]`` (:func:`pipeline.compare.evaluate_tolerances`).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from pipeline import compare as K
from pipeline import uncertainty as U
from pipeline.adapter import sensor_station
from pipeline.config import RunConfig
from pipeline.errors import InputError
from pipeline.ioutil import write_json
from pipeline.stages import catalog as C
from pipeline.stages.data import data_inputs, data_sources, peak_sign
from pipeline.stages.runner import Stage, clean_json
from pipeline.stages.simulate import has_published_run, sim_inputs
from pipeline.stages.truth import truth_check

PRE_ENTRY_WINDOW_S = (-0.08, -0.02)


def accel_noise_g(t_s: np.ndarray, filtered_g: np.ndarray) -> float:
    """Data uncertainty of a filtered channel: its standard deviation in free flight.

    Before the entry the specific force is nearly constant (ballistic flight),
    so the scatter of the filtered signal in ``PRE_ENTRY_WINDOW_S`` (clear of
    the record's start and of the impact, which the zero-phase filter spreads
    a few ms back in time) is its noise floor. 0 when the log holds fewer than
    100 samples there.
    """
    w = (t_s >= PRE_ENTRY_WINDOW_S[0]) & (t_s <= PRE_ENTRY_WINDOW_S[1])
    if np.count_nonzero(w) < 100:
        return 0.0
    return float(np.std(filtered_g[w], ddof=1))


def _sim_at(df, col, t):
    return np.interp(t, df["t_s"].to_numpy(float), df[col].to_numpy(float))


def compare_trajectories(sim, sim2, data: dict, mc: dict | None) -> tuple[dict, dict]:
    """Every data source against the simulation -> (trajectory results, V&V 20 series)."""
    st = sim["t_s"].to_numpy(float)
    traj, vv = {}, {}
    for name, src in data.items():
        travel = src["travel"]
        how = "camera [travel]"
        if travel is None:
            travel = K.infer_travel(st, sim["x_m"], src["t_s"], src["x_mm"], src["shift"])
            how = "inferred from the direction of motion"
        try:
            r = K.compare_trajectory(st, sim["x_m"], sim["y_m"], sim["theta_deg"], src["t_s"],
                                     src["x_mm"], src["y_mm"], src["slope_deg"], travel=travel,
                                     t_shift_s=src["shift"])
        except ValueError as exc:
            raise InputError(f"{src['file']}: {exc}") from None
        r["travel_from"] = how
        traj[name] = r
        s = r["series"]
        t = np.asarray(s["t_s"])
        # u_num: Richardson on the run at 2 dt; u_input: Monte Carlo std; u_D: scatter about a fit
        th2 = _sim_at(sim2, "theta_deg", t)
        x2 = (_sim_at(sim2, "x_m", t) - _sim_at(sim2, "x_m", t[:1])) * 1e3
        y2 = (_sim_at(sim2, "y_m", t) - _sim_at(sim2, "y_m", t[:1])) * 1e3
        msrc = (mc or {}).get("sources", {}).get(name)

        def u_in(key):
            if msrc is None:
                return np.zeros(t.size)
            return np.interp(t, np.asarray(msrc["t_s"], float), np.asarray(msrc[key], float))
        series = (("slope_deg", s["slope_sim_deg"], s["slope_data_deg"], th2, "slope_deg_std"),
                  ("cg_dx_mm", s["dx_sim_mm"], s["dx_data_mm"], x2, "dx_mm_std"),
                  ("cg_dy_mm", s["dy_sim_mm"], s["dy_data_mm"], y2, "dy_mm_std"))
        for qname, sv, dv, s2, ukey in series:
            u_d = U.scatter_about_fit(t, dv)
            vv[f"{name}.{qname}"] = U.vv20_series(
                sv, dv, U.richardson_uncertainty(sv, s2), u_in(ukey),
                0.0 if not math.isfinite(u_d) else u_d)
    return traj, vv


def simulated_peaks(sim, sim2, sign: int) -> dict:
    """Radial and axial peaks of the simulation with their numerical uncertainty."""
    st = sim["t_s"].to_numpy(float)
    out = {}
    for chan, s in (("radial", sign), ("axial", -1)):
        v, tp = K.find_peak(st, sim[f"{chan}_g"], s)
        v2, _ = K.find_peak(sim2["t_s"], sim2[f"{chan}_g"], s)
        out[chan] = {"value_g": v, "time_s": tp, "u_num_g": float(U.richardson_uncertainty(v, v2))}
    return out


def compare_peaks(cfg: RunConfig, sim_peaks: dict, span: tuple[float, float], accel,
                  mc: dict | None, vv: dict) -> dict:
    """Simulated peaks vs the accelerometer and the published reference; adds to ``vv``."""
    sgn = peak_sign(cfg)
    mpk = (mc or {}).get("peaks", {})
    peaks = {}
    if accel is not None:
        ta = accel["t_s"].to_numpy(float)
        win = (ta >= span[0]) & (ta <= span[1])
        peaks["accel"] = {}
        for chan, s in (("radial", sgn), ("axial", -1)):
            dv, dt_ = K.find_peak(ta[win], accel[f"{chan}_g"].to_numpy(float)[win], s)
            p = K.compare_peak(sim_peaks[chan]["value_g"], sim_peaks[chan]["time_s"], dv, dt_)
            peaks["accel"][chan] = p
            vv[f"accel.{chan}_peak_g"] = U.vv20(
                p["sim_g"], p["data_g"], sim_peaks[chan]["u_num_g"],
                (mpk.get(chan) or {}).get("value_std_g") or 0.0,
                accel_noise_g(ta, accel[f"{chan}_g"].to_numpy(float)))
    if cfg.reference.peak_radial_g is not None:
        p = K.compare_peak(sim_peaks["radial"]["value_g"], sim_peaks["radial"]["time_s"],
                           cfg.reference.peak_radial_g, cfg.reference.peak_time_s)
        peaks["reference"] = {"radial": p}
        vv["reference.radial_peak_g"] = U.vv20(
            p["sim_g"], p["data_g"], sim_peaks["radial"]["u_num_g"],
            (mpk.get("radial") or {}).get("value_std_g") or 0.0, 0.0)
        if p["time_error_s"] is not None:
            vv["reference.radial_peak_time_s"] = U.vv20(
                p["sim_time_s"], p["data_time_s"], 0.0,
                (mpk.get("radial") or {}).get("time_std_s") or 0.0, 0.0)
    return peaks


def compare_published(sp_df, traj: dict, sign: int) -> dict:
    """The same model from the published entry state against the same data (information)."""
    out = {}
    for name, r in traj.items():
        q = K.compare_trajectory(sp_df["t_s"], sp_df["x_m"], sp_df["y_m"], sp_df["theta_deg"],
                                 r["series"]["t_s"], r["series"]["dx_data_mm"],
                                 r["series"]["dy_data_mm"], r["series"]["slope_data_deg"],
                                 travel=1)
        q.pop("series")
        q["travel"] = r["travel"]  # the series are already mapped onto the travel
        out[name] = q
    v, tp = K.find_peak(sp_df["t_s"], sp_df["radial_g"], sign)
    out["radial_peak"] = {"value_g": v, "time_s": tp}
    return out


def comparison(cfg: RunConfig, paths: C.Paths) -> dict:
    """Everything comparison.json holds, from the processed folder."""
    es = C.read_entry_state(paths)
    sim = C.read_sim(paths.p(C.SIM))
    sim2 = C.read_sim(paths.p(C.SIM_2DT), "simulation at 2 dt")
    mc = C.read_optional_json(paths.p(C.MC_SUMMARY), "Monte Carlo summary")
    st = sim["t_s"].to_numpy(float)
    traj, vv = compare_trajectories(sim, sim2, data_sources(cfg, es, paths), mc)
    sim_peaks = simulated_peaks(sim, sim2, peak_sign(cfg))
    accel = C.read_accel(paths.p(C.ACCEL)) if cfg.accelerometer is not None else None
    peaks = compare_peaks(cfg, sim_peaks, (st[0], st[-1]), accel, mc, vv)
    measured = es.get("source") == "measured"
    entry = None
    if measured and cfg.reference.entry_state is not None:
        entry = K.compare_entry_state(es, cfg.reference.entry_state)
    from_published = None
    spp = paths.p(C.SIM_PUBLISHED)
    if measured and spp.is_file():
        from_published = compare_published(
            C.read_sim(spp, "simulation from the published entry state"), traj, peak_sign(cfg))
    comp = {
        "run": cfg.name,
        "synthetic": cfg.synthetic,
        "entry_state_source": es.get("source"),
        "trajectory": traj,
        "simulated_peaks": sim_peaks,
        "peaks": peaks,
        "entry_state": entry,
        "from_published_entry_state": from_published,
        "vv20": vv,
        "mc": None if mc is None else {
            "n": mc["n"], "seed": mc["seed"], "n_overturned": mc["n_overturned"],
            "peaks": mc["peaks"], "final_theta_deg": mc["final_theta_deg"]},
        "sensor_from_tail_m": sensor_station(cfg),
        "truth": truth_check(cfg, paths, es),
    }
    comp["verdict"] = K.evaluate_tolerances(comp, cfg.tolerances)
    return clean_json(comp)


def _inputs(cfg: RunConfig, paths: C.Paths) -> dict[str, Path]:
    P = paths.p
    out = {**sim_inputs(cfg, paths), **data_inputs(cfg, paths), "sim": P(C.SIM),
           "sim_2dt": P(C.SIM_2DT)}
    if cfg.accelerometer is not None:
        out["accel"] = P(C.ACCEL)
    if has_published_run(cfg):
        out["sim_published"] = P(C.SIM_PUBLISHED)
    out.update(C.truth_files(cfg))
    for name in C.CAMERAS:
        if name in cfg.cameras:
            out[f"track_{name}"] = P(C.track(name))
    return out


def stages(cfg: RunConfig, paths: C.Paths, opts) -> list[Stage]:
    out = paths.p(C.COMPARISON)
    config = {
        "tolerances": cfg.tolerances,
        "reference": {"peak_radial_g": cfg.reference.peak_radial_g,
                      "peak_time_s": cfg.reference.peak_time_s,
                      "entry_state": cfg.reference.entry_state},
        "cameras": {n: dataclasses.asdict(c) for n, c in sorted(cfg.cameras.items())},
        "sensor_from_tail_m": sensor_station(cfg), "name": cfg.name, "synthetic": cfg.synthetic}
    return [Stage("compare", _inputs(cfg, paths), config,
                  ["pipeline.compare", "pipeline.uncertainty", *C.STAGE_CODE],
                  {"comparison": out}, lambda: write_json(out, comparison(cfg, paths)),
                  optional={"mc_summary": paths.p(C.MC_SUMMARY)})]
