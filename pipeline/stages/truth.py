"""A synthetic run's measurements against its exact truth (part of comparison.json)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline import compare as K
from pipeline import adapter
from pipeline.config import RunConfig
from pipeline.ioutil import read_json
from pipeline.stages import catalog as C
from pipeline.tables import read_csv

TRUTH_TRACK_COLUMNS = ("frame", "head_x_mm", "head_y_mm", "tail_x_mm", "tail_y_mm", "slope_deg",
                       "visible")


def _rms(v) -> float:
    # as np.mean of the pandas Series itself: its reduction, NaN handling included
    return float(np.sqrt(np.mean(v ** 2)))


def track_vs_truth(track_csv: Path, truth_csv: Path, mm_per_px: float) -> dict | None:
    """Head, tail and slope errors of a track on the frames with the whole body in view,
    and the CG error of the partly visible rows placed from one end."""
    tr = C.read_track_csv(track_csv, "track")
    tu = read_csv(truth_csv, "truth track", TRUTH_TRACK_COLUMNS)
    m = tr.merge(tu, on="frame", suffixes=("", "_true"))
    full = m[m["visible_true"] >= 0.999]
    meas = full[full["ok"] == 1]
    if full.empty:
        return None
    out = {"frames_full_view": int(len(full)), "ok_fraction_full_view": len(meas) / len(full)}
    if not meas.empty:
        px = mm_per_px
        eh = np.hypot(meas["head_x_mm"] - meas["head_x_mm_true"],
                      meas["head_y_mm"] - meas["head_y_mm_true"]) / px
        et = np.hypot(meas["tail_x_mm"] - meas["tail_x_mm_true"],
                      meas["tail_y_mm"] - meas["tail_y_mm_true"]) / px
        out.update({"head_rms_px": _rms(eh), "tail_rms_px": _rms(et),
                    "slope_rms_deg": _rms(meas["slope_deg"] - meas["slope_deg_true"])})
    part = C.usable_rows(m, partial=True)
    part = part[part["ok"] != 1]
    if not part.empty and "cg_x_mm_true" in part.columns:
        ecg = np.hypot(part["cg_x_mm"] - part["cg_x_mm_true"], part["cg_y_mm"] - part["cg_y_mm_true"])
        out.update({"partial_rows": int(len(part)), "partial_cg_rms_mm": _rms(ecg),
                    "partial_slope_rms_deg": _rms(part["slope_deg"] - part["slope_deg_true"])})
    return out


def _accel_vs_truth(files: dict, paths: C.Paths) -> dict:
    ta = read_json(C.require_file(files["truth.accel"], "[truth] accel"), "truth accel")
    acc = C.read_accel(paths.p(C.ACCEL))
    t = acc["t_s"].to_numpy(float)
    lo, hi = ta.get("window_s", [t[0], t[-1]])
    win = (t >= lo) & (t <= hi)
    out = {}
    for chan in ("radial", "axial"):
        if f"peak_{chan}_g" not in ta:
            continue
        tv = float(ta[f"peak_{chan}_g"])
        v, tp = K.find_peak(t[win], acc[f"{chan}_g"].to_numpy(float)[win], -1 if tv < 0 else 1)
        out[chan] = K.compare_peak(v, tp, tv, ta.get(f"peak_{chan}_time_s"))
    return out


def truth_check(cfg: RunConfig, paths: C.Paths, es: dict) -> dict | None:
    """A synthetic run: the pipeline's measurements against the exact truth."""
    files = C.truth_files(cfg)
    if not files:
        return None
    out: dict = {}
    if "truth.entry_state" in files and es.get("source") == "measured":
        te = read_json(C.require_file(files["truth.entry_state"], "[truth] entry_state"),
                       "truth entry state")
        out["entry_state"] = K.compare_entry_state(es, te)
    for cam in C.CAMERAS:
        key = f"truth.{cam}"
        track_csv = paths.p(C.track(cam))
        if key in files and cam in cfg.cameras and track_csv.is_file():
            r = track_vs_truth(track_csv, C.require_file(files[key], f"[truth] {cam}"),
                               adapter.camera_scale_mm_per_px(cfg, cam))
            if r is not None:
                out[f"track_{cam}"] = r
    if "truth.accel" in files and cfg.accelerometer is not None:
        out["accel"] = _accel_vs_truth(files, paths)
    return out
