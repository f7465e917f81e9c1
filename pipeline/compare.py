"""Simulation against experiment: trajectory, slope, loads and entry state.

Pure numerics on arrays and plain mappings (no file I/O). The stage layer
(:mod:`pipeline.stages.compare`) reads the files and passes columns in.

Alignment of a measured trajectory with the simulation (docs/report.md):

- The simulation's frame: x forward along the horizontal travel, y up,
  origin at the CG at entry, time 0 at water entry (sim.csv, docs/model.md).
- A measured track or a reference table is in a camera's world frame whose
  X axis may run against the travel (``travel = -1``; the paper's Table 1
  does) and whose origin is arbitrary. Both are therefore compared as
  displacements from the first data sample: the data's
  ``(travel * (X - X0), Y - Y0)`` against the simulation's
  ``(x(t) - x(t0), y(t) - y(t0))`` at the same times.
- ``t_shift_s`` is subtracted from the data times to reach simulation time
  (the measured entry moment ``t_in_s`` for tracks timed on the cameras'
  nominal clock; 0 for a published table, already timed from entry).
- Slopes are taken on the branch (mod 360 deg) of the series' median slope,
  and a sample more than ``SLOPE_JUMP_DEG`` from the median of its five
  neighbours (nose and tail swapped) is dropped (``n_flipped``).
  :func:`aligned_samples` is this alignment, for the comparison and for the
  fit of the model's coefficients (:mod:`pipeline.calibration.problem`).

Metrics (angles in degrees, positions in millimetres):

- slope: RMS and maximum of ``theta_sim - theta_data`` at the data times;
- slope change: the same on ``theta(t) - theta(t0)`` (removes a constant
  offset, e.g. built in the first milliseconds the model does not resolve);
- CG: RMS and maximum of the distance between the displacement vectors.

Peaks: the extreme of a load channel in the direction of the reference sign
(the radial overload is negative, -25 g for the shipped run), its value and
time, and relative error ``(S - D) / |D|``.
"""

from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

# tolerance key in run.toml [tolerances] -> metric name inside a trajectory
# or peak comparison, and how the metric is compared (absolute value <= tol)
TRAJECTORY_TOLERANCES = {
    "slope_rms_deg": "slope_rms_deg",
    "slope_max_deg": "slope_max_deg",
    "slope_change_rms_deg": "slope_change_rms_deg",
    "cg_rms_mm": "cg_rms_mm",
    "cg_max_mm": "cg_max_mm",
}
PEAK_TOLERANCES = {
    "peak_radial_rel": ("radial", "rel_error"),
    "peak_radial_g": ("radial", "error_g"),
    "peak_time_s": ("radial", "time_error_s"),
    "peak_axial_rel": ("axial", "rel_error"),
}
ENTRY_TOLERANCES = {"entry_state_sigma": "max_abs_z"}
SLOPE_JUMP_DEG = 30.0      # a sample this far from its neighbours' slope is dropped


def _finite_1d(name: str, a) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {a.shape}")
    return a


def rms(a) -> float:
    """Root mean square of a 1-D array (NaN for an empty one)."""
    a = np.asarray(a, dtype=float)
    return float(np.sqrt(np.mean(a * a))) if a.size else float("nan")


def max_abs(a) -> float:
    a = np.asarray(a, dtype=float)
    return float(np.max(np.abs(a))) if a.size else float("nan")


def unwrap_slopes(th_deg) -> np.ndarray:
    """Slopes [deg] on the branch (mod 360) of the median one, so that a track whose
    angles run on another turn (-295 for 65) compares with the simulation; a slope
    already on that branch is returned unchanged."""
    th = np.asarray(th_deg, float)
    if th.size == 0:
        return th.copy()
    ref = float(np.median(np.mod(th, 360.0)))
    return th - 360.0 * np.round((th - ref) / 360.0)


def consistent_slopes(th_deg, limit_deg: float = SLOPE_JUMP_DEG) -> np.ndarray:
    """True where a sample's slope (mod 360) is within ``limit_deg`` of the median of
    its five neighbours: a sample with nose and tail swapped (180 deg off) is dropped."""
    th = unwrap_slopes(th_deg)
    n = th.size
    keep = np.ones(n, bool)
    for i in range(n):
        nb = th[max(0, i - 2):i + 3]
        keep[i] = abs(th[i] - np.median(nb)) <= limit_deg
    return keep


def aligned_samples(data_t_s, data_x_mm, data_y_mm, data_slope_deg, travel: int,
                    t_shift_s: float, t_lo_s: float, t_hi_s: float) -> dict:
    """Measured samples as the comparison aligns them (the module docstring).

    Data times [s] minus ``t_shift_s``; the finite rows inside [t_lo_s, t_hi_s]
    (the simulated span) in time order; slopes [deg] on the median's branch,
    the flipped ones dropped; CG displacements [mm] from the first kept
    sample, X along the ``travel``. Returns {t_s, slope_deg, dx_mm, dy_mm}
    (arrays), ``n_outside`` (finite rows outside the span) and ``n_flipped``.
    """
    if travel not in (1, -1):
        raise ValueError(f"travel must be +1 or -1, got {travel!r}")
    dt = _finite_1d("data_t_s", data_t_s) - float(t_shift_s)
    dx = _finite_1d("data_x_mm", data_x_mm)
    dy = _finite_1d("data_y_mm", data_y_mm)
    dth = _finite_1d("data_slope_deg", data_slope_deg)
    if not (dt.size == dx.size == dy.size == dth.size):
        raise ValueError("data columns must have the same length")
    good = np.isfinite(dt) & np.isfinite(dx) & np.isfinite(dy) & np.isfinite(dth)
    inside = good & (dt >= t_lo_s) & (dt <= t_hi_s)
    order = np.argsort(dt[inside], kind="stable")
    t, x, y, th = (v[inside][order] for v in (dt, dx, dy, dth))
    keep = consistent_slopes(th)
    t, x, y, th = (v[keep] for v in (t, x, y, unwrap_slopes(th)))
    return {"t_s": t, "slope_deg": th,
            "dx_mm": travel * (x - x[0]) if t.size else x, "dy_mm": y - y[0] if t.size else y,
            "n_outside": int(np.count_nonzero(good & ~inside)),
            "n_flipped": int(np.count_nonzero(~keep))}


def _sim_columns(sim_t_s, sim_x_m, sim_y_m, sim_theta_deg):
    """Checked simulation columns: time [s], CG [mm], slope [deg]; time strictly increasing."""
    st = _finite_1d("sim_t_s", sim_t_s)
    sx = _finite_1d("sim_x_m", sim_x_m) * 1000.0
    sy = _finite_1d("sim_y_m", sim_y_m) * 1000.0
    sth = _finite_1d("sim_theta_deg", sim_theta_deg)
    if not (st.size == sx.size == sy.size == sth.size) or st.size < 2:
        raise ValueError("simulation columns must have the same length (>= 2)")
    if np.any(np.diff(st) <= 0):
        raise ValueError("simulation time must increase strictly")
    return st, sx, sy, sth


def compare_trajectory(sim_t_s, sim_x_m, sim_y_m, sim_theta_deg,
                       data_t_s, data_x_mm, data_y_mm, data_slope_deg,
                       travel: int = 1, t_shift_s: float = 0.0) -> dict:
    """Compare a simulated CG path and slope with measured samples.

    Parameters
    ----------
    sim_t_s, sim_x_m, sim_y_m, sim_theta_deg : array_like
        Simulation time [s from entry], CG position [m] (x along the travel,
        y up) and slope angle [deg], increasing time.
    data_t_s, data_x_mm, data_y_mm, data_slope_deg : array_like
        Measured samples: time [s], CG in the camera world frame [mm]
        (origin arbitrary), slope [deg]. NaN rows are dropped.
    travel : +1 or -1
        Direction of the travel along the data's X axis (-1: X runs against
        the travel, as the paper's Table 1).
    t_shift_s : float
        Subtracted from the data times to get simulation time [s].

    Returns
    -------
    dict with the scalar metrics (``n``, ``t_first_s``, ``slope_rms_deg``,
    ``slope_max_deg``, ``slope_change_rms_deg``, ``slope_change_max_deg``,
    ``cg_rms_mm``, ``cg_max_mm``, ``n_outside``; ``n_flipped`` when samples with
    nose and tail swapped were dropped) and ``series``: per-sample
    lists (``t_s``, simulated and measured slope and displacement [mm]) for
    figures.
    """
    st, sx, sy, sth = _sim_columns(sim_t_s, sim_x_m, sim_y_m, sim_theta_deg)
    a = aligned_samples(data_t_s, data_x_mm, data_y_mm, data_slope_deg, travel, t_shift_s,
                        st[0], st[-1])
    t, th = a["t_s"], a["slope_deg"]
    if t.size == 0:
        raise ValueError("no data sample falls inside the simulated time span")

    s_x = np.interp(t, st, sx)
    s_y = np.interp(t, st, sy)
    s_th = np.interp(t, st, sth)
    # displacements from the first data sample, data X mapped onto the travel
    d_sim = np.stack([s_x - s_x[0], s_y - s_y[0]], axis=1)
    d_dat = np.stack([a["dx_mm"], a["dy_mm"]], axis=1)
    cg_err = np.hypot(*(d_sim - d_dat).T)
    slope_err = s_th - th
    change_err = (s_th - s_th[0]) - (th - th[0])
    out = {
        "n": int(t.size),
        "n_outside": a["n_outside"],
        "t_first_s": float(t[0]),
        "travel": int(travel),
        "t_shift_s": float(t_shift_s),
        "slope_rms_deg": rms(slope_err),
        "slope_max_deg": max_abs(slope_err),
        "slope_mean_deg": float(np.mean(slope_err)),
        "slope_change_rms_deg": rms(change_err[1:]) if t.size > 1 else float("nan"),
        "slope_change_max_deg": max_abs(change_err[1:]) if t.size > 1 else float("nan"),
        "cg_rms_mm": rms(cg_err[1:]) if t.size > 1 else float("nan"),
        "cg_max_mm": max_abs(cg_err[1:]) if t.size > 1 else float("nan"),
        "series": {
            "t_s": t.tolist(),
            "slope_sim_deg": s_th.tolist(),
            "slope_data_deg": th.tolist(),
            "dx_sim_mm": d_sim[:, 0].tolist(),
            "dy_sim_mm": d_sim[:, 1].tolist(),
            "dx_data_mm": d_dat[:, 0].tolist(),
            "dy_data_mm": d_dat[:, 1].tolist(),
        },
    }
    if a["n_flipped"]:      # reported only where it happened (older comparisons have none)
        out["n_flipped"] = a["n_flipped"]
    return out


def infer_travel(sim_t_s, sim_x_m, data_t_s, data_x_mm, t_shift_s: float = 0.0) -> int:
    """Sign (+1/-1) that makes the data's X displacement run with the simulated travel.

    Used only when a reference table does not say which way its X axis runs:
    the sign of the correlation of the data's X displacement with the
    simulated one at the data times.
    """
    st = np.asarray(sim_t_s, float)
    dt = np.asarray(data_t_s, float) - t_shift_s
    dx = np.asarray(data_x_mm, float)
    ok = np.isfinite(dt) & np.isfinite(dx) & (dt >= st[0]) & (dt <= st[-1])
    if np.count_nonzero(ok) < 2:
        return 1
    sx = np.interp(dt[ok], st, np.asarray(sim_x_m, float))
    c = float(np.dot(sx - sx[0], dx[ok] - dx[ok][0]))
    return -1 if c < 0 else 1


def find_peak(t_s, values, sign: int = -1) -> tuple[float, float]:
    """Extreme of ``values`` in the direction ``sign`` and its time.

    ``sign = -1`` finds the most negative value (the radial overload of a
    nose-down entry), ``+1`` the most positive. NaN samples are ignored.
    Returns ``(value, time)``.
    """
    t = np.asarray(t_s, float)
    v = np.asarray(values, float)
    ok = np.isfinite(t) & np.isfinite(v)
    if not np.any(ok):
        raise ValueError("no finite sample to find a peak in")
    t, v = t[ok], v[ok]
    i = int(np.argmin(v) if sign < 0 else np.argmax(v))
    return float(v[i]), float(t[i])


def compare_peak(sim_value: float, sim_time_s: float, data_value: float,
                 data_time_s: float | None) -> dict:
    """Peak load of the simulation ``S`` against a measured or published ``D``.

    Returns value error ``S - D`` [g], relative error ``(S - D)/|D|`` and time
    error ``t_S - t_D`` [s] (None where the data give no time).
    """
    err = sim_value - data_value
    rel = err / abs(data_value) if data_value != 0 else float("nan")
    return {
        "sim_g": float(sim_value),
        "sim_time_s": float(sim_time_s),
        "data_g": float(data_value),
        "data_time_s": None if data_time_s is None else float(data_time_s),
        "error_g": float(err),
        "rel_error": float(rel),
        "time_error_s": None if data_time_s is None else float(sim_time_s - data_time_s),
    }


ENTRY_KEYS = ("vx_ms", "vy_ms", "omega_degs", "theta_deg", "alpha_deg")


def compare_entry_state(measured: Mapping[str, float], published: Mapping[str, float],
                        keys: Sequence[str] = ENTRY_KEYS) -> dict:
    """Measured entry state (with ``*_std``) against a published one.

    For each key present in both: measured value, its std, published value,
    difference and ``z = difference / std`` (None where no std is given).
    ``max_abs_z`` summarises; ``within_1std`` / ``within_2std`` count keys.
    """
    rows = {}
    zs = []
    for k in keys:
        if k not in measured or k not in published:
            continue
        m = float(measured[k])
        p = float(published[k])
        s = measured.get(f"{k}_std")
        s = None if s is None or not math.isfinite(float(s)) else float(s)
        z = (m - p) / s if s not in (None, 0.0) else None
        if z is not None:
            zs.append(abs(z))
        rows[k] = {"measured": m, "std": s, "published": p, "difference": m - p, "z": z}
    return {
        "keys": rows,
        "max_abs_z": max(zs) if zs else None,
        "within_1std": sum(1 for z in zs if z <= 1.0),
        "within_2std": sum(1 for z in zs if z <= 2.0),
        "n_with_std": len(zs),
    }


def evaluate_tolerances(comparison: Mapping, tolerances: Mapping[str, float]) -> dict:
    """Check the metrics of a comparison against the run's ``[tolerances]``.

    ``comparison`` holds ``trajectory`` (source name -> :func:`compare_trajectory`
    result), ``peaks`` (source name -> {"radial": compare_peak, "axial": ...})
    and optionally ``entry_state`` (:func:`compare_entry_state`). Each
    tolerance applies to every source that has the metric; a check passes when
    ``|metric| <= tolerance``. Keys that no source can evaluate are listed as
    ``not_evaluated``.

    Returns ``{"checks": [...], "passed": bool, "not_evaluated": [...]}``.
    """
    checks = []
    used = set()
    for key, tol in tolerances.items():
        tol = float(tol)
        if key in TRAJECTORY_TOLERANCES:
            metric = TRAJECTORY_TOLERANCES[key]
            for src, res in (comparison.get("trajectory") or {}).items():
                v = res.get(metric)
                if v is None or not math.isfinite(v):
                    continue
                checks.append(_check(f"{src}.{metric}", key, v, tol))
                used.add(key)
        elif key in PEAK_TOLERANCES:
            chan, metric = PEAK_TOLERANCES[key]
            for src, res in (comparison.get("peaks") or {}).items():
                p = res.get(chan)
                v = None if p is None else p.get(metric)
                if v is None or not math.isfinite(v):
                    continue
                checks.append(_check(f"{src}.{chan}.{metric}", key, v, tol))
                used.add(key)
        elif key in ENTRY_TOLERANCES:
            es = comparison.get("entry_state")
            v = None if es is None else es.get(ENTRY_TOLERANCES[key])
            if v is not None and math.isfinite(v):
                checks.append(_check(f"entry_state.{ENTRY_TOLERANCES[key]}", key, v, tol))
                used.add(key)
    not_eval = [k for k in tolerances if k not in used]
    return {"checks": checks, "passed": all(c["passed"] for c in checks),
            "not_evaluated": not_eval}


def _check(name: str, key: str, value: float, tol: float) -> dict:
    return {"name": name, "tolerance_key": key, "value": float(value), "tolerance": tol,
            "passed": bool(abs(value) <= tol)}
