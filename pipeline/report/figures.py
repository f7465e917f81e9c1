"""Figures of the validation report (like the paper's Figs. 13-15), deterministic.

Every function takes plain arrays / DataFrames / dicts (the stage layer reads
the files) and returns a :class:`matplotlib.figure.Figure`. Figures are drawn
under :func:`report_style`, a fixed style independent of the user's
matplotlibrc, so two runs give identical bytes.

Inputs (see :mod:`pipeline.stages` for where they come from):

- ``sim``: sim.csv as a DataFrame (``t_s, x_m, y_m, theta_deg, ..., axial_g, radial_g``);
- ``mc``: Monte Carlo band dict: ``t_s`` and, per column (``x_m``, ``y_m``,
  ``theta_deg``, ``axial_g``, ``radial_g``), ``{col}_lo`` / ``{col}_hi``
  arrays (2.5 / 97.5 percentiles), or None;
- ``traj``: the comparison's trajectory results (source -> dict with
  ``series`` in displacements from the first data sample, mm).
"""

from __future__ import annotations

import contextlib
from typing import Mapping

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

STYLE = {
    "figure.figsize": (7.5, 4.6),
    "figure.dpi": 100,
    "savefig.dpi": 110,
    "font.family": "DejaVu Sans",
    "font.size": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "svg.hashsalt": "waterentry",
    "svg.fonttype": "none",
    "pdf.fonttype": 3,
    "path.simplify": False,
}
COLORS = {"sim": "#c0392b", "band": "#f1948a", "track": "#1f618d", "ref": "#111111",
          "accel": "#1e8449", "onshore": "#7d3c98"}
SOURCE_LABEL = {"reference": "reference table", "track": "underwater camera track"}


@contextlib.contextmanager
def report_style():
    """A fixed matplotlib style (defaults + STYLE), whatever the user's rc says."""
    with matplotlib.rc_context():
        matplotlib.rcdefaults()
        matplotlib.rcParams.update(STYLE)
        yield


def _finish(fig, ax, ylabel: str, title: str, legend_loc: str):
    """Time axis, labels, legend and layout of a one-axes figure against time."""
    ax.set_xlabel("time from water entry [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(loc=legend_loc, fontsize=7)
    fig.tight_layout()
    return fig


def _band(ax, t, lo, hi, label="simulation 95 % band (Monte Carlo)"):
    ax.fill_between(t, lo, hi, color=COLORS["band"], alpha=0.45, lw=0, label=label,
                    rasterized=True)


def trajectory_figure(sim, traj: Mapping[str, dict], mc: Mapping | None = None,
                      onshore: Mapping | None = None, sim_published=None):
    """CG path in the simulation's frame (x along the travel, y up) [m], like Fig. 13.

    The measured series (displacements from their first sample) are placed on
    the simulated CG position at that sample's time, so that shapes compare.
    The Monte Carlo band is drawn as the envelope of the sampled paths
    (``mc['paths_x_m']``, ``mc['paths_y_m']`` thin lines) when given.
    """
    fig, ax = plt.subplots()
    t = np.asarray(sim["t_s"])
    if mc is not None and mc.get("paths_x_m") is not None:
        px, py = np.asarray(mc["paths_x_m"]), np.asarray(mc["paths_y_m"])
        for i in range(px.shape[0]):
            ax.plot(px[i], py[i], color=COLORS["band"], lw=0.5, alpha=0.35, rasterized=True,
                    label="Monte Carlo paths (entry-state uncertainty)" if i == 0 else None)
    ax.plot(sim["x_m"], sim["y_m"], color=COLORS["sim"], lw=1.8, label="simulation")
    if sim_published is not None:
        ax.plot(sim_published["x_m"], sim_published["y_m"], color=COLORS["sim"], lw=1.0, ls="--",
                label="simulation from the published entry state")
    if onshore is not None:
        ax.plot(onshore["x_m"], onshore["y_m"], ".", color=COLORS["onshore"], ms=4,
                label="on-shore camera track (CG)")
    marks = {"reference": ("s", COLORS["ref"]), "track": ("o", COLORS["track"])}
    for src, res in traj.items():
        s = res["series"]
        t0 = s["t_s"][0]
        x0 = float(np.interp(t0, t, sim["x_m"]))
        y0 = float(np.interp(t0, t, sim["y_m"]))
        m, c = marks.get(src, ("^", "#555555"))
        ax.plot(x0 + np.asarray(s["dx_data_mm"]) / 1000.0, y0 + np.asarray(s["dy_data_mm"]) / 1000.0,
                m, mfc="none", color=c, ms=5, label=SOURCE_LABEL.get(src, src))
    ax.axhline(0.0, color="#2e86c1", lw=0.8, ls="--")
    # frame the water entry (the on-shore flight runs out of view on the left)
    xs = [np.asarray(sim["x_m"], float)]
    ys = [np.asarray(sim["y_m"], float)]
    for line in ax.lines[-len(traj):] if traj else []:
        xs.append(np.asarray(line.get_xdata(), float))
        ys.append(np.asarray(line.get_ydata(), float))
    xa, ya = np.concatenate(xs), np.concatenate(ys)
    pad = 0.15 * max(np.ptp(xa), np.ptp(ya), 0.5)
    ax.set_xlim(min(xa.min(), 0.0) - 3 * pad, xa.max() + pad)
    ax.set_ylim(ya.min() - pad, max(ya.max(), 0.0) + 2 * pad)
    ax.set_xlabel("x along the travel from the CG at entry [m]")
    ax.set_ylabel("y up [m]")
    ax.set_aspect("equal", adjustable="box")
    ax.set_title("Centre-of-gravity trajectory")
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    return fig


def slope_figure(sim, traj: Mapping[str, dict], mc: Mapping | None = None, track=None,
                 sim_published=None):
    """Slope angle against time [deg], like Fig. 14."""
    fig, ax = plt.subplots()
    if mc is not None:
        _band(ax, mc["t_s"], mc["theta_deg_lo"], mc["theta_deg_hi"])
    ax.plot(sim["t_s"], sim["theta_deg"], color=COLORS["sim"], lw=1.8, label="simulation")
    if sim_published is not None:
        ax.plot(sim_published["t_s"], sim_published["theta_deg"], color=COLORS["sim"], lw=1.0,
                ls="--", label="simulation from the published entry state")
    if track is not None and len(track):
        ax.plot(track["t_s"], track["slope_deg"], ".", color=COLORS["track"], ms=3, alpha=0.6,
                label="underwater camera (all samples)")
    if "reference" in traj:
        s = traj["reference"]["series"]
        ax.plot(s["t_s"], s["slope_data_deg"], "s", mfc="none", color=COLORS["ref"], ms=5,
                label="reference table")
    return _finish(fig, ax, "slope angle below the travel [deg]", "Slope angle", "lower right")


def loads_figure(sim, mc: Mapping | None = None, accel=None, ref_peak: Mapping | None = None):
    """Axial and radial specific force at the sensor [g], like Fig. 15."""
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7.5, 6.0))
    for ax, col, name in ((axes[0], "axial_g", "axial (x, toward the nose)"),
                          (axes[1], "radial_g", "radial (y, up in the plane of motion)")):
        if accel is not None:
            ax.plot(accel["t_s"], accel[col], color=COLORS["accel"], lw=0.8, rasterized=True,
                    label="accelerometer (CFC filtered)")
        if mc is not None:
            _band(ax, mc["t_s"], mc[f"{col}_lo"], mc[f"{col}_hi"])
        ax.plot(sim["t_s"], sim[col], color=COLORS["sim"], lw=1.5, label="simulation")
        ax.set_ylabel(f"{name} [g]")
        if col == "radial_g" and ref_peak is not None and ref_peak.get("value_g") is not None:
            tp = ref_peak.get("time_s")
            if tp is not None:
                ax.plot([tp], [ref_peak["value_g"]], "kv", ms=8, label="reference peak")
            else:
                ax.axhline(ref_peak["value_g"], color="k", ls=":", label="reference peak")
        ax.legend(loc="lower right", fontsize=7)
    t_end = float(np.asarray(sim["t_s"])[-1])
    axes[1].set_xlim(min(-0.005, float(np.asarray(sim["t_s"])[0])), t_end)
    axes[1].set_xlabel("time from water entry [s]")
    axes[0].set_title("Loads at the accelerometer station")
    fig.tight_layout()
    return fig


def frame_figure(images: Mapping[str, np.ndarray]):
    """One frame per camera with the detected head, tail and CG drawn (RGB arrays)."""
    n = max(len(images), 1)
    fig, axes = plt.subplots(1, n, figsize=(3.8 * n, 4.0), squeeze=False)
    for ax, (name, img) in zip(axes[0], images.items()):
        ax.imshow(img, interpolation="nearest")
        ax.set_title(f"{name} camera: detected head, tail and CG", fontsize=8)
        ax.set_axis_off()
    fig.tight_layout()
    return fig


# ------------------------------------------------------------------ document figures

MARKS = {"reference": ("s", COLORS["ref"]), "track": ("o", COLORS["track"])}


def _placed(sim, series: Mapping, col: str, dcol: str) -> tuple[np.ndarray, np.ndarray]:
    """A measured displacement series placed on the simulated position at its first time."""
    t = np.asarray(series["t_s"], float)
    x0 = float(np.interp(t[0], np.asarray(sim["t_s"], float), np.asarray(sim[col], float)))
    return t, x0 + np.asarray(series[dcol], float) / 1000.0


def history_panels_figure(sim, traj: Mapping[str, dict], mc: Mapping | None = None):
    """Slope, CG x and CG y against time, simulation with its band and the data
    (the paper's Figs. 13-15 as one panel set)."""
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(7.5, 8.2))
    rows = (("theta_deg", None, "slope angle [deg]"), ("x_m", "dx_data_mm", "CG x along the travel [m]"),
            ("y_m", "dy_data_mm", "CG y up [m]"))
    for ax, (col, dcol, label) in zip(axes, rows):
        if mc is not None:
            _band(ax, mc["t_s"], mc[f"{col}_lo"], mc[f"{col}_hi"])
        ax.plot(sim["t_s"], sim[col], color=COLORS["sim"], lw=1.6, label="simulation")
        for src, res in traj.items():
            s = res["series"]
            m, c = MARKS.get(src, ("^", "#555555"))
            if dcol is None:
                t, y = np.asarray(s["t_s"]), np.asarray(s["slope_data_deg"])
            else:
                t, y = _placed(sim, s, col, dcol)
            ax.plot(t, y, m, mfc="none", color=c, ms=4.5, label=SOURCE_LABEL.get(src, src))
        ax.set_ylabel(label)
        ax.legend(loc="best", fontsize=7)
    axes[-1].set_xlabel("time from water entry [s]")
    axes[0].set_title("Slope and CG position against time (the paper's Figs. 13-15)")
    fig.tight_layout()
    return fig


def slope_error_figure(traj: Mapping[str, dict], mc: Mapping | None = None):
    """Measured minus simulated slope against time, with the simulation's 95 % band
    about itself: an offset built up in the first milliseconds shows as a level."""
    fig, ax = plt.subplots(figsize=(7.5, 3.8))
    for src, res in traj.items():
        s = res["series"]
        m, c = MARKS.get(src, ("^", "#555555"))
        d = np.asarray(s["slope_data_deg"], float) - np.asarray(s["slope_sim_deg"], float)
        ax.plot(s["t_s"], d, m + "-", mfc="none", color=c, ms=4.5, lw=0.8,
                label=f"{SOURCE_LABEL.get(src, src)} - simulation (RMS {res['slope_rms_deg']:.2f}°)")
    if mc is not None:
        half = 0.5 * (np.asarray(mc["theta_deg_hi"]) - np.asarray(mc["theta_deg_lo"]))
        ax.fill_between(mc["t_s"], -half, half, color=COLORS["band"], alpha=0.45, lw=0,
                        label="half-width of the simulation's 95 % band")
    ax.axhline(0.0, color="k", lw=0.8)
    return _finish(fig, ax, "measured - simulated slope [deg]", "Slope error against time", "best")


def regression_figure(samples: Mapping, fit: Mapping):
    """The on-shore samples (CG x, CG y, slope) with the fitted ballistic flight
    (Eqs. 23-25) and their residuals.

    samples: ``t_s, cg_x_mm, cg_y_mm, slope_deg`` (arrays); fit: ``t_in_s, x_mm,
    y_mm, vx_ms, vy_ms, theta_deg, omega_degs, g_ms2, travel``."""
    t = np.asarray(samples["t_s"], float)
    tt = np.linspace(min(t.min(), fit["t_in_s"]), max(t.max(), fit["t_in_s"]), 200)

    def model(tau):
        tau = np.asarray(tau, float) - fit["t_in_s"]
        return (fit["x_mm"] + fit["travel"] * 1000.0 * fit["vx_ms"] * tau,
                fit["y_mm"] - 1000.0 * (fit["vy_ms"] * tau + 0.5 * fit["g_ms2"] * tau ** 2),
                fit["theta_deg"] + fit["omega_degs"] * tau)

    data = (np.asarray(samples["cg_x_mm"], float), np.asarray(samples["cg_y_mm"], float),
            np.asarray(samples["slope_deg"], float))
    names = (("CG x [mm]", "Eq. 23"), ("CG y [mm]", "Eq. 24"), ("slope [deg]", "Eq. 25"))
    fig, axes = plt.subplots(2, 3, figsize=(7.5, 4.8), sharex=True,
                             gridspec_kw={"height_ratios": [2.2, 1.0]})
    for k, ((label, eq), d) in enumerate(zip(names, data)):
        ax, rx = axes[0, k], axes[1, k]
        ax.plot(tt, model(tt)[k], color=COLORS["sim"], lw=1.2, label=f"fit ({eq})")
        ax.plot(t, d, "o", mfc="none", color=COLORS["onshore"], ms=4, label="on-shore samples")
        ax.axvline(fit["t_in_s"], color="#2e86c1", lw=0.8, ls="--")
        ax.set_title(label, fontsize=8)
        r = d - model(t)[k]
        rx.axhline(0.0, color="k", lw=0.6)
        rx.plot(t, r, "o-", mfc="none", color=COLORS["onshore"], ms=3.5, lw=0.6)
        rx.set_ylabel("residual [deg]" if k == 2 else "residual [mm]", fontsize=7)
        rx.set_xlabel("time [s]", fontsize=7)
        if k == 0:
            ax.legend(fontsize=6.5, loc="best")
    fig.suptitle("Ballistic regression of the on-shore samples to the entry (dashed: entry)",
                 fontsize=9)
    fig.tight_layout()
    return fig


def accel_raw_figure(accel, cfc: int | None, t_window=(-0.01, None)):
    """Raw and filtered accelerometer channels together."""
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7.5, 5.2))
    t = np.asarray(accel["t_s"], float)
    lo = t_window[0] if t_window[0] is not None else t[0]
    hi = t_window[1] if t_window[1] is not None else t[-1]
    sel = (t >= lo) & (t <= hi)
    name = f"CFC {cfc}" if cfc else "filtered"
    for ax, col, label in ((axes[0], "axial", "axial [g]"), (axes[1], "radial", "radial [g]")):
        ax.plot(t[sel], np.asarray(accel[f"{col}_raw_g"])[sel], color="#aab7b8", lw=0.4,
                rasterized=True, label="raw")
        ax.plot(t[sel], np.asarray(accel[f"{col}_g"])[sel], color=COLORS["accel"], lw=1.1,
                rasterized=True, label=f"{name} (SAE J211, zero phase)")
        ax.set_ylabel(label)
        ax.legend(loc="lower right", fontsize=7)
    axes[1].set_xlabel("time from water entry [s]")
    axes[0].set_title(f"Accelerometer: raw and {name} (dense samples drawn as an image)")
    fig.tight_layout()
    return fig
