"""Synthetic scenarios: vehicle, exact truth kinematics, cameras and looks.

A :class:`Scenario` holds everything needed to render a run: the vehicle, the
ground-truth :class:`~pipeline.synth.kinematics.Truth`, two
:class:`SynthCamera` (``onshore``, ``underwater``) and the accelerometer
settings. :func:`make_scenario` builds one by name and seed; the same name and
seed always give the same scenario.

Camera world frame (the contract of ``docs/formats.md``):
``x_mm = (u - u0) * mm_per_px``, ``y_mm = (v0 - v) * mm_per_px`` with ``u`` the
column and ``v`` the row of a pixel centre (pixel (0, 0) is centred at u = v = 0).
A camera sees the global frame (X along the travel, Y up, surface Y = 0) as
``u = u_x0 + travel * 1000 X / mm_per_px`` and ``v = v_y0 - 1000 Y / mm_per_px``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline.model.geometry import Shape
from pipeline.synth.names import SCENARIOS
from pipeline.synth.kinematics import (EntryState, TableFit, Truth, decelerating_path,
                                       fit_table_path)

SHIPPED_RUN = Path(__file__).resolve().parents[2] / "data" / "raw" / "paper-30deg-0.7MPa"
TABLE1_CSV = SHIPPED_RUN / "reference" / "table1.csv"

PAPER_ENTRY = EntryState(vx_ms=21.7, vy_ms=19.48, omega_degs=25.43, theta_deg=59.93)
PAPER_ALPHA_DEG = 18.02  # published; theta - atan(vy/vx) = 18.016
PAPER_LENGTH_M, PAPER_CG_M, PAPER_G_MS2 = 2.0, 1.08, 9.81
# the under-water path of scenario paper, fitted once through Table 1 (write_paper_fit)
PAPER_PATH_JSON = Path(__file__).resolve().parent / "paper_path.json"


@dataclass
class SynthCamera:
    """One synthetic high-speed camera (all lengths in mm unless named)."""

    name: str
    width: int
    height: int
    mm_per_px: float
    travel: int          # +1: the body moves toward +x of the camera frame
    u_x0: float          # column of global X = 0 (the entry point)
    v_y0: float          # row of the free surface (global Y = 0)
    origin_px: tuple[float, float]  # (u0, v0) of the camera world frame
    fps: float
    n_frames: int
    t0_s: float          # time of frame 0 relative to water entry
    sample_every: int
    exposure_s: float
    underwater: bool
    look: dict = field(default_factory=dict)

    @property
    def water_line_y_mm(self) -> float:
        return (self.origin_px[1] - self.v_y0) * self.mm_per_px

    def frame_time(self, i) -> np.ndarray:
        """Centre of the exposure of frame i [s from entry]."""
        return self.t0_s + np.asarray(i, float) / self.fps

    def to_px(self, x_m, y_m):
        """Global (X, Y) [m] -> pixel (u, v)."""
        k = 1000.0 / self.mm_per_px
        return self.u_x0 + self.travel * k * np.asarray(x_m), self.v_y0 - k * np.asarray(y_m)

    def to_mm(self, x_m, y_m):
        """Global (X, Y) [m] -> camera world frame (x_mm, y_mm)."""
        u, v = self.to_px(x_m, y_m)
        return (u - self.origin_px[0]) * self.mm_per_px, (self.origin_px[1] - v) * self.mm_per_px


@dataclass
class Scenario:
    name: str
    seed: int
    description: str
    published: bool           # truth drawn through published data (scenario paper)
    shape: Shape
    mass_kg: float
    cg_from_tail_m: float
    pitch_inertia_kgm2: float
    density_kgm3: float
    g_ms2: float
    truth: Truth
    cameras: dict[str, SynthCamera]
    sensor_from_tail_m: float
    accel_rate_hz: float
    accel_window_s: tuple[float, float]
    accel_noise_g: float
    ringing: list[tuple[float, float, float]]  # (frequency Hz, amplitude g, decay s)
    fit_info: dict = field(default_factory=dict)
    options: dict = field(default_factory=dict)  # make_scenario's arguments
    rigs: dict = field(default_factory=dict)     # camera -> synth.rig.RigCamera (a real lens)

    @property
    def length_m(self) -> float:
        return self.shape.length_m

    @property
    def entry(self) -> EntryState:
        return self.truth.entry

    def camera(self, name: str) -> SynthCamera:
        return self.cameras[name]


def _body_extent(truth: Truth, times: np.ndarray, r_m: float):
    """Bounding box (Xmin, Xmax, Ymin, Ymax) [m] of the body over ``times``."""
    hx, hy = truth.points(times, truth.length_m)
    tx, ty = truth.points(times, 0.0)
    xs = np.concatenate([hx, tx])
    ys = np.concatenate([hy, ty])
    return xs.min() - r_m, xs.max() + r_m, ys.min() - r_m, ys.max() + r_m


def _frame(box, width, height, margin_px, step=0.25, lo=2.0, hi=8.0):
    """Smallest mm/px (a multiple of ``step``) that fits ``box`` [m] in the image."""
    need = max((box[1] - box[0]) * 1000 / (width - 2 * margin_px),
               (box[3] - box[2]) * 1000 / (height - 2 * margin_px))
    mmpp = max(lo, math.ceil(need / step) * step)
    if mmpp > hi:
        raise ValueError(f"camera framing needs {need:.2f} mm/px > {hi:g}")
    return mmpp


def _place(truth, times, width, height, travel, margin_px, rng, jitter_px, lo, hi,
           surface_row=None):
    """Camera placement: returns mm_per_px, u_x0, v_y0 framing the body over ``times``."""
    box = _body_extent(truth, times, 0.15)
    if surface_row is not None:  # under water: from the body's lowest point up to a
        box = (box[0], box[1], box[2], surface_row)  # band of reflection above the surface
    else:  # on shore: a strip of water below the water line
        box = (box[0], box[1], min(box[2], -0.35), box[3])
    mmpp = _frame(box, width, height, margin_px, lo=lo, hi=hi)
    k = 1000.0 / mmpp
    xc = 0.5 * (box[0] + box[1])
    yc = 0.5 * (box[2] + box[3])
    uc = 0.5 * (width - 1) + rng.uniform(-jitter_px, jitter_px)
    vc = 0.5 * (height - 1) + rng.uniform(-jitter_px, jitter_px)
    u_x0 = round(uc - travel * k * xc, 1)
    v_y0 = round(vc + k * yc, 1)
    return mmpp, u_x0, v_y0


LOOKS = {
    # on shore: sky gradient or wall; under water: pool of given brightness/turbidity
    "sky": dict(kind="sky", top=205, bottom=150, clouds=18, water=70, water_tex=14, body=45,
                highlight=60, noise=2.0, vignette=0.18, tint=(1.06, 1.0, 0.94)),
    "overcast": dict(kind="sky", top=170, bottom=160, clouds=8, water=80, water_tex=10, body=55,
                     highlight=35, noise=3.0, vignette=0.25, tint=(1.0, 1.0, 1.0)),
    "wall": dict(kind="wall", top=185, bottom=165, clouds=10, water=90, water_tex=18, body=35,
                 highlight=70, noise=2.5, vignette=0.12, tint=(0.92, 1.0, 1.08)),
    "pool": dict(kind="pool", water=42, gradient=22, turbid=10, bubbles=175, bubble_front=0.4,
                 body=105, highlight=45, reflect=0.55, noise=3.0, vignette=0.3,
                 tint=(1.08, 1.0, 0.86)),
    "murky": dict(kind="pool", water=30, gradient=12, turbid=16, bubbles=120, bubble_front=0.5,
                  body=72, highlight=22, reflect=0.35, noise=6.0, vignette=0.4,
                  tint=(0.95, 1.0, 0.8)),
    "clear": dict(kind="pool", water=60, gradient=35, turbid=6, bubbles=215, bubble_front=0.35,
                  body=95, highlight=55, reflect=0.7, noise=2.0, vignette=0.2,
                  tint=(1.12, 1.04, 0.85)),
}

# name -> (description, build parameters)


def _jit(rng, v, rel):
    return float(v * (1.0 + rng.uniform(-rel, rel)))


# The synthetic scenarios' parameters: the entry state (value, relative jitter
# of the seed) as vx [m/s], vy [m/s], omega [deg/s], theta [deg]; the
# decelerating path; the looks (on shore, under water); the directions of
# travel; the body (length m, mass kg, CG m, inertia kg m^2) and the sensor
# station [m]; the image size; the on-shore window [s]. Unnamed keys keep the
# experiment vehicle's values.
SYNTH_SCENARIOS = {
    "steep": dict(entry=((11.0, 0.1), (23.5, 0.05), (-15.0, 0.2), (71.0, 0.03)),
                  path=dict(tau_speed_s=0.15, d_gamma_deg=8.0, tau_gamma_s=0.06,
                            d_theta_deg=6.0, tau_theta_s=0.05),
                  looks=("sky", "pool"), travel=(-1, 1), on_window=0.26),
    "shallow": dict(entry=((24.0, 0.05), (16.0, 0.05), (40.0, 0.2), (42.0, 0.04)),
                    path=dict(tau_speed_s=0.10, d_gamma_deg=25.0, tau_gamma_s=0.05,
                              d_theta_deg=32.0, tau_theta_s=0.065),
                    looks=("overcast", "clear"), body=(1.5, 27.5, 0.81, 10.6), sensor=1.3,
                    on_window=0.24),
    "murky": dict(entry=((21.7, 0.05), (19.5, 0.05), (25.0, 0.2), (60.0, 0.03)),
                  path=dict(tau_speed_s=0.13, d_gamma_deg=22.0, tau_gamma_s=0.055,
                            d_theta_deg=28.0, tau_theta_s=0.065),
                  looks=("overcast", "murky")),
    "bright": dict(entry=((19.0, 0.05), (21.0, 0.05), (10.0, 0.3), (55.0, 0.04)),
                   path=dict(tau_speed_s=0.14, d_gamma_deg=18.0, tau_gamma_s=0.06,
                             d_theta_deg=24.0, tau_theta_s=0.06),
                   looks=("wall", "clear"), travel=(1, 1), size=(1280, 800), on_window=0.22),
}


def fit_paper_table() -> TableFit:
    """Fit the under-water path of scenario ``paper`` through Table 1 afresh.

    The penalised fit is ill-conditioned (smoothing weights of 1e-9), so its
    last digits depend on the machine's LAPACK; scenario ``paper`` therefore
    renders from the stored result (:func:`paper_fit`), and this function is
    only there to write and check that file."""
    import pandas as pd  # local: only this function reads a table

    tab = pd.read_csv(TABLE1_CSV)
    return fit_table_path(PAPER_ENTRY, PAPER_LENGTH_M, PAPER_CG_M, PAPER_G_MS2,
                          tab["t_s"].to_numpy(), tab["slope_deg"].to_numpy(),
                          tab["x_mm"].to_numpy(), tab["y_mm"].to_numpy(), travel=-1)


def paper_fit() -> TableFit:
    """The stored fit of :func:`fit_paper_table` (``paper_path.json``), the same
    bits on every machine, so that the shipped run renders byte for byte."""
    d = json.loads(PAPER_PATH_JSON.read_text())
    return TableFit.from_dict(d, PAPER_ENTRY, PAPER_LENGTH_M, PAPER_CG_M, PAPER_G_MS2)


def write_paper_fit(path: Path = PAPER_PATH_JSON) -> None:
    """Refit Table 1 and store the result (a maintainer's step when Table 1 or
    the fit changes; the shipped run's truth must then be rendered again)."""
    d = dict(source="fit_paper_table(): penalised quintic B-splines through Table 1 "
                    "(pipeline.synth.kinematics.fit_table_path)", **fit_paper_table().to_dict())
    path.write_text(json.dumps(d, indent=1) + "\n")


def _onshore_camera(truth, size_on, scale: float, on_window: float, on_travel: int,
                    on_look: str, seed: int, rng, fps: float, hi: float) -> "SynthCamera":
    """The on-shore camera: the longest flight window (up to ``on_window`` s) before
    the entry, and 20 ms after, that fits at <= ``hi`` mm/px."""
    # on shore: flight window before entry and 20 ms after
    w, h = (max(64, int(round(size_on[0] * scale))), max(64, int(round(size_on[1] * scale))))
    while True:  # the longest flight window (up to on_window) that fits at <= 8 mm/px
        t0_on = -round(on_window * fps) / fps
        try:
            mm_on, ux_on, vy_on = _place(truth, np.linspace(t0_on, 0.0, 64), w, h, on_travel,
                                         24 * scale, np.random.default_rng([seed, 1]),
                                         20 * scale, 2.0, hi)
            break
        except ValueError:
            if on_window <= 0.03:
                raise
            on_window = round(on_window - 0.01, 3)
    n_on = int(round(-t0_on * fps)) + 20
    # the paper samples every 50th frame; a short window keeps at least 5 samples in the air
    on_every = int(min(50, max(1, round(-t0_on * fps) // 5)))
    look_on = dict(LOOKS[on_look], name=on_look)
    origin_on = (float(round(w * rng.uniform(0.04, 0.12))), float(round(h * rng.uniform(0.86, 0.95))))
    return SynthCamera("onshore", w, h, mm_on, on_travel, ux_on, vy_on, origin_on, fps,
                       n_on, t0_on, on_every, 0.4e-3, False, look_on)


def make_scenario(name: str, seed: int = 0, scale: float = 1.0,
                  onshore_s: float | None = None, underwater_s: float | None = None,
                  physics_truth: dict[str, float] | None = None) -> Scenario:
    """Build scenario ``name`` (see :data:`SCENARIOS`) for ``seed``.

    ``physics_truth`` ({named coefficient: value}) replaces the scenario's
    under-water path by the project's model with those coefficients, from the
    same entry state (:mod:`pipeline.synth.physics`).

    ``scale`` (0 < scale <= 1) shrinks both images (mm/px grows by 1/scale);
    ``onshore_s`` / ``underwater_s`` shorten the on-shore window (seconds of
    flight before entry; 0.02 s after entry are always kept) and the under-water
    window (seconds after entry). Both are meant for small test runs.
    """
    if name not in SCENARIOS:
        raise KeyError(name)
    if not 0.1 <= scale <= 1.0:
        raise ValueError(f"scale must be in [0.1, 1], got {scale}")
    rng = np.random.default_rng([seed, sum(map(ord, name))])
    fit_info: dict = {}
    length, mass, cg, inertia = 2.0, 65.1, 1.08, 33.56
    g = 9.81
    on_look, uw_look = "sky", "pool"
    on_travel, uw_travel = 1, -1
    size_on = size_uw = (1024, 1024)
    on_window = 0.26
    sensor = 1.75
    if name == "paper":
        entry = PAPER_ENTRY
        fit = paper_fit()
        truth = fit.truth
        fit_info = dict(table_x_offset_mm=fit.x_offset_mm, table_y_offset_mm=fit.y_offset_mm,
                        table_slope_rms_deg=fit.slope_rms_deg, table_cg_rms_mm=fit.cg_rms_mm)
        desc = ("Rendering of published data, not a recording: the entry state and Table 1 of "
                "the source paper (launch angle 30 deg, 0.7 MPa), drawn as synthetic footage.")
    else:
        par = SYNTH_SCENARIOS[name]
        entry = EntryState(*(_jit(rng, v, rel) for v, rel in par["entry"]))
        kw = par["path"]
        on_look, uw_look = par["looks"]
        on_travel, uw_travel = par.get("travel", (on_travel, uw_travel))
        length, mass, cg, inertia = par.get("body", (length, mass, cg, inertia))
        sensor = par.get("sensor", sensor)
        size_on = size_uw = par.get("size", size_on)
        on_window = par.get("on_window", on_window)
        truth = decelerating_path(entry, length, cg, g, **kw)
        desc = f"Synthetic run, scenario {name}: {SCENARIOS[name]}. Not a recording."
    options = dict(scale=scale, onshore_s=onshore_s, underwater_s=underwater_s)
    if physics_truth:      # the model's own truth: only on request (synth --physics-truth)
        from pipeline.synth.physics import physics_truth as model_truth

        truth = model_truth(entry, Shape.paper(length), mass, cg, inertia, 1000.0, g,
                            dict(physics_truth))
        options["physics_truth"] = {k: float(v) for k, v in physics_truth.items()}
        desc += (" Under water the truth is the project's model with "
                 + ", ".join(f"{k} = {v:g}" for k, v in physics_truth.items()) + ".")
    if onshore_s is not None:
        on_window = float(onshore_s)
    uw_window = 0.16 if underwater_s is None else float(underwater_s)

    fps = 1000.0
    hi = 8.0 / scale
    cams = {"onshore": _onshore_camera(truth, size_on, scale, on_window, on_travel, on_look,
                                       seed, rng, fps, hi)}
    # under water: the body from the surface down, window starts at entry
    n_uw = int(round(uw_window * fps))
    w, h = (max(64, int(round(size_uw[0] * scale))), max(64, int(round(size_uw[1] * scale))))
    times_uw = np.linspace(0.02, 0.105 if name == "paper" else 0.09, 32)
    mm_uw, ux_uw, vy_uw = _place(truth, times_uw, w, h, uw_travel, 16 * scale, rng, 12 * scale,
                                 2.0, hi, surface_row=0.45)
    # keep a band above the surface for the reflection: shift down if needed
    min_band = 0.12 * h
    if vy_uw < min_band:
        vy_uw = round(min_band, 1)
    if name == "paper":
        # the camera frame of Table 1: x = x_off - 1000 X, y = y_off + 1000 Y
        origin_uw = (round(ux_uw - fit_info["table_x_offset_mm"] / mm_uw, 3),
                     round(vy_uw + fit_info["table_y_offset_mm"] / mm_uw, 3))
    else:
        origin_uw = (float(round(w * rng.uniform(0.05, 0.3))), float(round(h * rng.uniform(0.7, 0.95))))
    look_uw = dict(LOOKS[uw_look], name=uw_look)
    cams["underwater"] = SynthCamera("underwater", w, h, mm_uw, uw_travel, ux_uw, vy_uw, origin_uw,
                                     fps, n_uw, 0.0, 5, 0.5e-3, True, look_uw)
    ringing = [(float(rng.uniform(3000, 3600)), float(rng.uniform(2.0, 4.0)), 0.012),
               (float(rng.uniform(4200, 4900)), float(rng.uniform(1.0, 2.5)), 0.008)]
    return Scenario(name=name, seed=int(seed), description=desc, published=(name == "paper"),
                    shape=Shape.paper(length), mass_kg=mass, cg_from_tail_m=cg,
                    pitch_inertia_kgm2=inertia, density_kgm3=1000.0, g_ms2=g, truth=truth,
                    cameras=cams, sensor_from_tail_m=sensor, accel_rate_hz=20000.0,
                    accel_window_s=(-0.1, 0.2), accel_noise_g=0.25, ringing=ringing,
                    fit_info=fit_info, options=options)


def truth_row(scenario: Scenario, camera_name: str, frame_index: int) -> dict:
    """The truth of one frame: the columns of ``truth/<camera>.csv``."""
    return truth_rows(scenario, camera_name, np.array([frame_index]))[0]


def truth_rows(scenario: Scenario, camera_name: str, frames=None) -> list[dict]:
    """Truth rows (``t_s, frame, head_x_mm, ..., slope_deg, visible``) for frames."""
    cam = scenario.camera(camera_name)
    frames = np.arange(cam.n_frames) if frames is None else np.asarray(frames, int)
    t = cam.frame_time(frames)
    tr = scenario.truth
    L = tr.length_m
    hx, hy = cam.to_mm(*tr.points(t, L))
    tx, ty = cam.to_mm(*tr.points(t, 0.0))
    cx, cy = cam.to_mm(*tr.points(t, tr.cg_from_tail_m))
    th = np.degrees(tr.state(t)["theta"])
    vis = visible_fraction(scenario, cam, t)
    return [dict(t_s=float(t[i]), frame=int(frames[i]), head_x_mm=float(hx[i]),
                 head_y_mm=float(hy[i]), tail_x_mm=float(tx[i]), tail_y_mm=float(ty[i]),
                 cg_x_mm=float(cx[i]), cg_y_mm=float(cy[i]), slope_deg=float(th[i]),
                 visible=float(vis[i])) for i in range(len(frames))]


def visible_fraction(scenario: Scenario, cam: SynthCamera, t, n: int = 401) -> np.ndarray:
    """Fraction of the body length inside the picture and on the camera's side of
    the free surface (above it on shore, below it under water), at times t."""
    t = np.atleast_1d(np.asarray(t, float))
    st = np.linspace(0.0, scenario.length_m, n)
    s = scenario.truth.state(t)
    d = st[None, :] - scenario.cg_from_tail_m
    x = s["x"][:, None] + d * np.cos(s["theta"])[:, None]
    y = s["y"][:, None] - d * np.sin(s["theta"])[:, None]
    u, v = cam.to_px(x, y)
    inside = (u >= -0.5) & (u <= cam.width - 0.5) & (v >= -0.5) & (v <= cam.height - 0.5)
    side = (y < 0.0) if cam.underwater else (y >= 0.0)
    return np.round(np.mean(inside & side, axis=1), 4)

def silhouette_in_view(scenario: Scenario, cam: SynthCamera, t, n: int = 201) -> np.ndarray:
    """True where the whole silhouette (not only the axis, as in ``visible``) is
    inside the picture and on the camera's side of the free surface, at times t.

    A body whose axis is all under water may still have the upper corner of its
    stern face above the surface; ``visible`` is then 1 and this is False. The
    surface itself is not the camera's side: at the entry instant (the nose
    on the surface) the body is not wholly in view of either camera.
    """
    t = np.atleast_1d(np.asarray(t, float))
    st = np.linspace(0.0, scenario.length_m, n)
    r = scenario.shape.radius(st)
    s = scenario.truth.state(t)
    d = st[None, :] - scenario.cg_from_tail_m
    c, sn = np.cos(s["theta"])[:, None], np.sin(s["theta"])[:, None]
    ok = np.ones(t.shape, bool)
    for side_sign in (-1.0, 1.0):
        # the outline: axis point +- r along the normal of the axis (x, y) = (sin, cos)
        x = s["x"][:, None] + d * c + side_sign * r[None, :] * sn
        y = s["y"][:, None] - d * sn + side_sign * r[None, :] * c
        u, v = cam.to_px(x, y)
        inside = (u >= -0.5) & (u <= cam.width - 0.5) & (v >= -0.5) & (v <= cam.height - 0.5)
        side = (y < 0.0) if cam.underwater else (y > 0.0)
        ok &= np.all(inside & side, axis=1)
    return ok

