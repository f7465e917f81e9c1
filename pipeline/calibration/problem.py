"""The residuals of a model fit: simulation against one run's measured under-water track.

Pure numerics (no file I/O, no CLI). A :class:`RunData` holds what the fit
needs of a run, as plain values: the body, the model choices, the run's
measured entry state, and the track's samples as the comparison stage aligns
them, with the comparison's own function (:func:`pipeline.compare.aligned_samples`:
data times minus the measured entry moment ``t_in_s``; slopes on the branch
(mod 360 deg) of the run's median slope, a sample with nose and tail swapped
dropped; CG displacements from the first sample, the data's X mapped onto the
travel), so that the errors before the fit are the ones validate reports.

The residuals are the comparison's own quantities at the track times, each
divided by its uncertainty (:func:`weighted_residuals`):

    r = ((theta_sim - theta_data) / sigma_slope,
         (dx_sim - dx_data - c_x) / sigma_cg_x, (dy_sim - dy_data - c_y) / sigma_cg_y)

where c_x, c_y are the run's mean displacement differences
(:data:`NUISANCE_PER_RUN` parameters profiled out): both displacements are
counted from the first track sample, whose own tracking error (often the
largest: the nose just under the surface, a short axis) would otherwise
shift every displacement of the run by the same amount. With the offsets
taken out, the shape of the trajectory constrains the coefficients, not
where its first sample put it.

with sigma the run's data uncertainty u_D of the comparison (the scatter of
each measured series about a cubic in time,
:func:`pipeline.uncertainty.scatter_about_fit`), floored at
``SIGMA_FLOOR_DEG`` / ``SIGMA_FLOOR_MM``. The coefficients are fitted as
multipliers of their defaults, x_k = value_k / default_k.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pipeline.compare import aligned_samples
from pipeline.model import Body, EntryState, HydroModel, simulate, simulate_batch
from pipeline.model.named import coefficient, with_coefficients
from pipeline.uncertainty import scatter_about_fit

SIGMA_FLOOR_DEG = 0.02     # slope [deg]: below the tracker's stated sub-pixel slope error
SIGMA_FLOOR_MM = 0.2       # CG displacement [mm]
FD_STEP = 1e-4             # forward-difference step of the Jacobian, in multipliers x
BATCH_FROM = 16            # cases from which one batch beats the single-case loop


@dataclass
class RunData:
    """One run as the fit sees it (plain values; it travels to the workers).

    t_s : track times on the simulation's clock [s from entry]
    slope_deg, dx_mm, dy_mm : measured slope [deg] and CG displacements from
        the first sample [mm] (x along the travel, y up)
    sigma : {"slope_deg", "dx_mm", "dy_mm"} the data uncertainty of each series
    """

    name: str
    body: Body
    hydro: HydroModel
    entry: EntryState
    dt_s: float
    t_end_s: float
    sensor_from_tail_m: float | None
    t_s: np.ndarray
    slope_deg: np.ndarray
    dx_mm: np.ndarray
    dy_mm: np.ndarray
    sigma: dict = field(default_factory=dict)

    @property
    def n_residuals(self) -> int:
        return 3 * self.t_s.size


def track_sigmas(t_s, slope_deg, dx_mm, dy_mm) -> dict:
    """The data uncertainty of each measured series: its scatter about a cubic in
    time (the comparison's u_D), floored; NaN scatter (too few samples) -> the floor."""
    out = {}
    for key, v, floor in (("slope_deg", slope_deg, SIGMA_FLOOR_DEG),
                          ("dx_mm", dx_mm, SIGMA_FLOOR_MM), ("dy_mm", dy_mm, SIGMA_FLOOR_MM)):
        s = scatter_about_fit(t_s, v)
        out[key] = float(max(s, floor)) if np.isfinite(s) else floor
    return out


def aligned_track(t_s, x_mm, y_mm, slope_deg, travel: int, t_shift_s: float, t_end_s: float):
    """Track samples as the comparison aligns them (:func:`pipeline.compare.aligned_samples`
    on [0, t_end_s] of the simulation clock). Returns (t, slope, dx, dy); ValueError
    with fewer than 3 rows."""
    a = aligned_samples(t_s, x_mm, y_mm, slope_deg, travel, t_shift_s, 0.0, t_end_s)
    n = a["t_s"].size
    if n + a["n_flipped"] < 3:
        raise ValueError(f"{n + a['n_flipped']} usable under-water samples inside the "
                         f"simulated span (3 needed)")
    if n < 3:
        raise ValueError("fewer than 3 under-water samples with a consistent slope")
    return a["t_s"], a["slope_deg"], a["dx_mm"], a["dy_mm"]


def simulate_cases(run: RunData, names, values) -> dict[str, np.ndarray]:
    """The run simulated for K coefficient vectors ``values`` (K, p) in one batch ->
    {slope_deg, dx_mm, dy_mm}: (K, n) each at the track times (displacements from
    the first track time)."""
    values = np.atleast_2d(np.asarray(values, float))
    k = values.shape[0]
    # up to the last track time only (whole steps; the records before it are the same)
    t_end = min(run.t_end_s, math.ceil(float(run.t_s[-1]) / run.dt_s + 1e-9) * run.dt_s + run.dt_s)
    if k >= BATCH_FROM:
        co = {n: values[:, j] for j, n in enumerate(names)}
        res = simulate_batch(run.body, [run.entry] * k, t_end_s=t_end, dt_s=run.dt_s,
                             hydro=run.hydro, sensor_from_tail_m=run.sensor_from_tail_m,
                             coefficients=co)
        ts, cols = res.t_s, res.columns
    else:       # a few cases: the single-case loop (the same numbers, less overhead)
        sims = [simulate(run.body, run.entry, t_end_s=t_end, dt_s=run.dt_s,
                         hydro=with_coefficients(run.hydro, dict(zip(names, row))),
                         sensor_from_tail_m=run.sensor_from_tail_m) for row in values]
        ts = sims[0]["t_s"]
        cols = {c: np.stack([s[c] for s in sims]) for c in ("theta_deg", "x_m", "y_m")}
    out = {}
    for key, col, scale in (("slope_deg", "theta_deg", 1.0), ("dx_mm", "x_m", 1e3),
                            ("dy_mm", "y_m", 1e3)):
        c = cols[col]
        v = np.stack([np.interp(run.t_s, ts, c[i]) for i in range(k)]) * scale
        out[key] = v if key == "slope_deg" else v - v[:, :1]
    return out


NUISANCE_PER_RUN = 2   # the offsets c_x, c_y of the displacements (module docstring)


def weighted_residuals(run: RunData, sim: dict) -> np.ndarray:
    """(K, 3 n) weighted residuals (see the module docstring) of simulated series (K, n)."""
    parts = []
    for key in ("slope_deg", "dx_mm", "dy_mm"):
        z = (sim[key] - getattr(run, key)[None, :]) / run.sigma[key]
        if key != "slope_deg":
            z = z - z.mean(axis=1, keepdims=True)
        parts.append(z)
    return np.concatenate(parts, axis=1)


def defaults_of(names) -> np.ndarray:
    return np.array([coefficient(n).default for n in names], float)


def residuals_and_jacobian(run: RunData, names, xs) -> tuple[np.ndarray, np.ndarray]:
    """Weighted residuals (K, m) and their Jacobian (K, m, p) with respect to the
    multipliers x at K points ``xs`` (K, p), from ONE batch of K (p + 1) simulations
    (forward differences of step ``FD_STEP``)."""
    xs = np.atleast_2d(np.asarray(xs, float))
    k, p = xs.shape
    d = defaults_of(names)
    hi = np.array([coefficient(n).bounds[1] for n in names]) / d
    step = np.where(xs + FD_STEP > hi, -FD_STEP, FD_STEP)    # backwards at an upper bound
    pts = np.repeat(xs[:, None, :], p + 1, axis=1)          # (K, p + 1, p)
    for j in range(p):
        pts[:, j + 1, j] += step[:, j]
    r = weighted_residuals(run, simulate_cases(run, names, (pts * d).reshape(-1, p)))
    r = r.reshape(k, p + 1, -1)
    jac = (r[:, 1:, :] - r[:, :1, :]) / step[:, :, None]     # (K, p, m)
    return r[:, 0, :], np.transpose(jac, (0, 2, 1))


def residuals_only(run: RunData, names, xs) -> np.ndarray:
    """Weighted residuals (K, m) at K multiplier vectors, one batch of K simulations."""
    xs = np.atleast_2d(np.asarray(xs, float))
    return weighted_residuals(run, simulate_cases(run, names, xs * defaults_of(names)))


def track_errors(run: RunData, names, xs) -> list[dict]:
    """At K multiplier vectors (one batch): RMS of the slope error [deg] and of the CG
    displacement error [mm] (the comparison's slope and CG metrics, the first sample
    excluded for the CG) and the weighted sum of squares chi2 of the run."""
    xs = np.atleast_2d(np.asarray(xs, float))
    sim = simulate_cases(run, names, xs * defaults_of(names))
    chi = weighted_residuals(run, sim)
    out = []
    for i in range(xs.shape[0]):
        ds = sim["slope_deg"][i] - run.slope_deg
        cg = np.hypot(sim["dx_mm"][i] - run.dx_mm, sim["dy_mm"][i] - run.dy_mm)[1:]
        out.append({"slope_rms_deg": float(np.sqrt(np.mean(ds * ds))),
                    "cg_rms_mm": float(np.sqrt(np.mean(cg * cg))),
                    "chi2": float(chi[i] @ chi[i]), "n": int(chi.shape[1])})
    return out
