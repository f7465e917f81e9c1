"""Synthetic experiment runs with exact ground truth.

The project ships no real test footage; this package renders its own: an
on-shore and an under-water high-speed video, an accelerometer MCAP log and
the exact truth behind them. The truth never comes from the project's
simulator (:mod:`pipeline.model` dynamics): on shore it is an exact ballistic
flight with a constant pitch rate, under water a smooth kinematic curve
(through the paper's Table 1 for scenario ``paper``). Only the body outline
is taken from :class:`pipeline.model.geometry.Shape`.

Python API (stable; tests and other tools code against it)
---------------------------------------------------------
``make_scenario(name, seed=0, scale=1.0, onshore_s=None, underwater_s=None) -> Scenario``
    Scenario by name (:data:`SCENARIOS`: paper, steep, shallow, murky, bright).
    ``scale`` < 1 gives smaller images (mm/px grows as 1/scale); ``onshore_s``
    and ``underwater_s`` shorten the videos. Deterministic in (name, seed, ...).
``Scenario``
    ``.cameras["onshore" | "underwater"]`` (:class:`SynthCamera`: ``width``,
    ``height``, ``mm_per_px``, ``origin_px`` = (u0, v0), ``travel``,
    ``water_line_y_mm``, ``fps``, ``n_frames``, ``t0_s``, ``sample_every``,
    ``frame_time(i)``, ``to_px(X, Y)``, ``to_mm(X, Y)``);
    ``.truth`` (:class:`~pipeline.synth.kinematics.Truth`: ``state(t)`` gives
    CG position/velocity/acceleration and slope/rate/rate-of-rate at times t
    [s from entry] in the global frame, ``points(t, station_m)``,
    ``specific_force(t, station_m)``); ``.entry`` (EntryState); ``.shape``,
    ``.length_m``, ``.cg_from_tail_m``, ``.sensor_from_tail_m``; ``.options``
    (the make_scenario arguments); ``.fit_info`` (Table 1 fit, scenario paper).
``render_frame(scenario, camera_name, frame_index, noise=True) -> np.ndarray``
    One frame, (height, width, 3) uint8 BGR, as VideoCapture.read() gives it.
    Frames are independent and deterministic (random access).
``truth_row(scenario, camera_name, frame_index) -> dict``
    ``t_s, frame, head_x_mm, head_y_mm, tail_x_mm, tail_y_mm, cg_x_mm,
    cg_y_mm, slope_deg, visible`` in that camera's world frame
    (``truth_rows(scenario, camera_name, frames=None)`` for many).
``entry_state_json(scenario) -> dict``
    The content of ``truth/entry_state.json``.
``write_run(out_dir, scenario, accel_format="json", quiet=True) -> dict``
    A whole run folder (what ``waterentry synth`` writes); returns
    {relative path: bytes}.
``accel_signal(scenario)``, ``true_peaks(scenario, signal)``,
``write_accel_mcap_json(path, log_time_ns, a_ms2, topic="/accel")``,
``write_accel_mcap_ros2(path, log_time_ns, a_ms2, omega_z_rads=None, topic="/accel")``
    The accelerometer log and its writers (``docs/formats.md``).

``make_clip(seed, family=None, camera="underwater", small=False, codec=None) -> Clip``
    A clip of the tracking corpus (``waterentry synth --look random``;
    :mod:`pipeline.synth.corpus`, families in :data:`FAMILIES`); seeds 0-999
    are the tuning range, seeds >= 1000 the evaluation range.
    ``Clip.ends(frames)`` gives head and tail pixels, ``Clip.outline(frame)``
    the silhouette; ``corpus_truth_rows(clip)`` the rows of its truth CSV;
    ``ClipRenderer(clip).render(i)`` frame i (uint8 BGR), drawn by
    :mod:`pipeline.synth.looks`; ``write_corpus_run(out_dir, clips, command)`` (:mod:`pipeline.synth.corpus_run`)
    the run folder.

Conventions (``docs/formats.md``): camera world frame
``x_mm = (u - u0) * mm_per_px``, ``y_mm = (v0 - v) * mm_per_px``; head = nose
tip, tail = centre of the stern face; ``slope_deg`` below the direction of
travel, unwrapped; frame i is exposed around ``t0_s + i / fps`` [s from the
water entry]; ``visible`` = fraction of the body length inside the picture and
on the camera's side of the free surface.

Example::

    from pipeline.synth import make_scenario, render_frame, truth_row
    sc = make_scenario("paper", seed=0, scale=0.5)
    img = render_frame(sc, "underwater", 60)
    row = truth_row(sc, "underwater", 60)   # row["slope_deg"], row["cg_x_mm"], ...
"""

import importlib

# lazy exports (PEP 562): importing the package stays light for the command line
_EXPORTS = {
    "accel_signal": "accel", "true_peaks": "accel", "write_accel_mcap_json": "accel",
    "write_accel_mcap_ros2": "accel", "EntryState": "kinematics", "Truth": "kinematics",
    "render_frame": "render", "entry_state_json": "runfolder", "write_run": "runfolder",
    "SCENARIOS": "scenarios", "Scenario": "scenarios", "SynthCamera": "scenarios",
    "make_scenario": "scenarios", "truth_row": "scenarios", "truth_rows": "scenarios",
    "visible_fraction": "scenarios", "silhouette_in_view": "scenarios",
    "FAMILIES": "names", "Clip": "corpus", "make_clip": "corpus",
    "write_corpus_run": "corpus_run", "ClipRenderer": "looks",
}
_ALIASES = {"corpus_truth_rows": ("corpus", "truth_rows")}
__all__ = sorted([*_EXPORTS, *_ALIASES])


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"pipeline.synth.{_EXPORTS[name]}"), name)
    if name in _ALIASES:
        mod, attr = _ALIASES[name]
        return getattr(importlib.import_module(f"pipeline.synth.{mod}"), attr)
    raise AttributeError(f"module 'pipeline.synth' has no attribute {name!r}")
