"""Stage report: the processed folder -> reports/<run>/report.html and report.pdf.

:func:`context` reads every processed file the report shows into the plain
dict :func:`pipeline.report.writer.write_report` takes.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from pipeline.config import RunConfig
from pipeline.vision.calibrate import load_calibration
from pipeline.vision.images import png_rgb
from pipeline.errors import InputError
from pipeline.ioutil import read_json
from pipeline.stages import catalog as C
from pipeline.stages.runner import Stage
from pipeline.tables import read_csv


def _read_png_rgb(path: Path, max_px: int = 640):
    """A frame PNG as RGB, at most ``max_px`` wide or high (the report shows it a few
    inches wide)."""
    try:
        return png_rgb(path.read_bytes(), max_px)
    except ValueError as exc:
        raise InputError(f"{path}: {exc}") from None


def _mc(paths: C.Paths) -> dict | None:
    if not (paths.p(C.MC_BAND).is_file() and paths.p(C.MC_SUMMARY).is_file()):
        return None
    b = read_csv(paths.p(C.MC_BAND), "Monte Carlo band")
    mc = {c: b[c].to_numpy(float) for c in b.columns}
    pth = read_csv(paths.p(C.MC_PATHS), "Monte Carlo paths", ("sample", "x_m", "y_m"))
    k = int(pth["sample"].max()) + 1
    mc["paths_x_m"] = pth["x_m"].to_numpy(float).reshape(k, -1)
    mc["paths_y_m"] = pth["y_m"].to_numpy(float).reshape(k, -1)
    return mc


def _tracks(cfg: RunConfig, paths: C.Paths, es: dict) -> tuple:
    import pandas as pd

    track_uw = onshore = None
    uw = paths.p(C.track("underwater"))
    if uw.is_file() and "underwater" in cfg.cameras:
        tr = C.read_track_ok(uw, "underwater track", partial=True)
        track_uw = pd.DataFrame({"t_s": tr["t_s"] - C.track_shift_s(es),
                                 "slope_deg": tr["slope_deg"]})
    on = paths.p(C.track("onshore"))
    samples = fit = None
    if es.get("source") == "measured" and on.is_file():
        tr = C.read_track_ok(on, "on-shore track")
        cam = cfg.camera("onshore")
        onshore = {"x_m": cam.travel * (tr["cg_x_mm"].to_numpy(float) - es["x_mm"]) / 1e3,
                   "y_m": (tr["cg_y_mm"].to_numpy(float) - es["y_mm"]) / 1e3}
        t = tr["t_s"].to_numpy(float)
        sel = (t >= es["t_first_s"] - 1e-9) & (t <= es["t_last_s"] + 1e-9)
        samples = {k: tr[k].to_numpy(float)[sel] for k in ("t_s", "cg_x_mm", "cg_y_mm",
                                                            "slope_deg")}
        fit = {k: float(es[k]) for k in ("t_in_s", "x_mm", "y_mm", "vx_ms", "vy_ms",
                                         "theta_deg", "omega_degs", "g_ms2")}
        fit["travel"] = cam.travel
    return track_uw, onshore, samples, fit


def _accel(cfg: RunConfig, paths: C.Paths, t_end_s: float) -> tuple:
    acc = cfg.accelerometer
    if acc is None:
        return (None, "No accelerometer in this run: the simulated specific force is at the CG.",
                None)
    note, cfc = "", None
    if paths.p(C.ACCEL_SUMMARY).is_file():
        sm = read_json(paths.p(C.ACCEL_SUMMARY), "accelerometer summary")
        cfc = sm.get("cfc")
        note = (f"Accelerometer {sm.get('mcap', '')} ({sm.get('encoding', '')}, "
                f"{sm.get('message_count', '-')} messages at {sm.get('sample_rate_hz', 0):.0f} Hz), "
                f"station {acc.sensor_from_tail_m:g} m from the tail, filtered "
                f"to CFC {sm.get('cfc', '-')} (SAE J211, -3 dB at {sm.get('f_3db_hz', 0):g} Hz, "
                f"zero phase); time base: {(sm.get('time_base') or {}).get('detail', '-')}.")
    table = None
    if paths.p(C.ACCEL).is_file():
        table = C.read_accel(paths.p(C.ACCEL))
        table = table[(table["t_s"] >= -0.01) & (table["t_s"] <= t_end_s)]
    return table, note, cfc


def _entry_note(es: dict) -> str:
    if es.get("source") == "measured":
        return (f"Measured: ballistic regression (Eqs. 23-25) of the on-shore track, "
                f"{es.get('n_samples')} samples ({es.get('sampling')} sampling), residual RMS "
                f"{es.get('residual_rms_mm', float('nan')):.2f} mm; the simulation starts from it.")
    return ("Published: the run has no on-shore camera, so the simulation starts from the "
            "run's published entry state [reference.entry_state]; it is not measured here.")


def model_settings(cfg: RunConfig) -> dict:
    """The [simulation] settings the run's simulations ran with (the simulate stages'
    configuration), for the report's line naming the model used."""
    s = cfg.simulation
    return {"wetted": s.wetted, "entry_model": s.entry_model, "base_term": s.base_term}


def context(cfg: RunConfig, paths: C.Paths) -> dict:
    """Everything the report writers need, read from the processed folder."""
    # the report package loads matplotlib (0.7 s): imported when a report is made,
    # not with the stages (a cached validate, the other commands)
    from pipeline.report.writer import ASSUMPTIONS
    es = C.read_entry_state(paths)
    sim = C.read_sim(paths.p(C.SIM))
    measured = es.get("source") == "measured"
    sim_pub = None
    if measured and paths.p(C.SIM_PUBLISHED).is_file():
        sim_pub = C.read_sim(paths.p(C.SIM_PUBLISHED))
    track_uw, onshore, samples, fit = _tracks(cfg, paths, es)
    accel, accel_note, accel_cfc = _accel(cfg, paths, float(sim["t_s"].iloc[-1]))
    frames = {}
    for name in C.CAMERAS:
        p = paths.p(C.frame(name))
        if name in cfg.cameras and p.is_file():
            frames[name] = _read_png_rgb(p)
    calibrations = []
    for name in C.CAMERAS:
        if name in cfg.cameras and cfg.camera(name).calibration is not None:
            path = cfg.camera(name).calibration
            _, doc = load_calibration(path)
            calibrations.append([name, C.rel_to_run(cfg, path), f"{doc['reprojection_rms_px']:.3f}",
                                 str(doc["n_views"]), f"{100 * doc['coverage']:.0f} %"
                                 + (" (forced)" if doc.get("warnings") else "")])
    ref_peak = None
    if cfg.reference.peak_radial_g is not None:
        ref_peak = {"value_g": cfg.reference.peak_radial_g, "time_s": cfg.reference.peak_time_s}
    return {
        "run": {"name": cfg.name, "description": cfg.description, "synthetic": cfg.synthetic},
        "provenance": read_json(paths.p(C.PROVENANCE), "provenance"),
        "entry_state": {"note": _entry_note(es), "measured": es if measured else None,
                        "published": cfg.reference.entry_state},
        "comparison": read_json(paths.p(C.COMPARISON), "comparison"),
        "sim": sim, "sim_published": sim_pub, "mc": _mc(paths),
        "track_underwater": track_uw,
        "onshore_cg": onshore, "onshore_samples": samples, "regression": fit,
        "accel": accel, "accel_note": accel_note, "accel_cfc": accel_cfc, "ref_peak": ref_peak,
        "frames": frames, "calibrations": calibrations, "model": model_settings(cfg),
        "assumptions": ASSUMPTIONS,
    }


def stage(cfg: RunConfig, paths: C.Paths) -> Stage:
    """The report stage; its inputs are the processed files present when it is built."""
    inputs = {n: paths.p(n) for n in C.report_inputs() if paths.p(n).is_file()}
    html, pdf = paths.html, paths.pdf

    def run():
        from pipeline.report.writer import write_report  # matplotlib: see context()
        write_report(context(cfg, paths), html, pdf)
    return Stage("report", inputs, {"name": cfg.name, "description": cfg.description,
                                    "synthetic": cfg.synthetic, "model": model_settings(cfg),
                                    "reference": dataclasses.asdict(cfg.reference)},
                 ["pipeline.report", "pipeline.vision.images", *C.STAGE_CODE],
                 {"html": html, "pdf": pdf}, run)
