"""The validation pipeline: stages wired together, caching and all their file I/O.

``waterentry validate RUN_DIR`` (see :mod:`pipeline.commands.validate`) runs,
in order, the stages a run folder supports:

==================  ==========================================  =====================================
stage               inputs                                      outputs (``data/processed/<run>/``)
==================  ==========================================  =====================================
track_onshore       ``[camera.onshore] video``                  track_onshore.csv
track_underwater    ``[camera.underwater] video``               track_underwater.csv
entry_state         track_onshore.csv (or the published state)  entry_state.json
accel               ``[accelerometer] mcap``, entry_state.json  accel.csv, accel_summary.json
simulate            entry_state.json                            sim.csv, sim_2dt.csv
simulate_published  [reference.entry_state] (measured runs)     sim_published.csv
monte_carlo         entry_state.json (+ data times)             mc_band.csv, mc_paths.csv, mc_summary.json
compare             all of the above, the reference table       comparison.json
frames              videos, tracks                              frame_onshore.png, frame_underwater.png
report              all of the above                            ``reports/<run>/report.html``, ``.pdf``
==================  ==========================================  =====================================

A stage whose section is missing from run.toml is skipped (no on-shore
camera: the entry state is the run's published ``[reference.entry_state]``,
said so in the report; no accelerometer: no measured loads). A stage whose
section is present but whose file is missing fails with a one-line error
naming the stage and the file: nothing is faked.

Caching (:mod:`pipeline.stages.runner`): each stage has a key, the SHA-256
of its name, the code version (package version + the source of the modules
it runs), its slice of the configuration and the SHA-256 of each input file.
``manifest.json`` in the processed folder records the key and the hashes of
the outputs; a stage reruns only when its key changed or one of its outputs
is missing or altered. Every output is written atomically, and the manifest
is updated after each stage, so a failing stage leaves the previous outputs
(and the previous report) in place.

Layout: :mod:`~pipeline.stages.runner` (stage, cache, manifest),
:mod:`~pipeline.stages.catalog` (every processed file named once, with its
reader), one module per stage (``track``, ``entry_state``, ``accel``,
``simulate``, ``monte_carlo``, ``compare``, ``frames``, ``report``), each with
a pure compute function the commands call too and a ``stages(cfg, paths,
opts)`` that returns the stages it contributes to this run (none when they do
not apply), and :mod:`~pipeline.stages.wiring` (the order, :func:`validate`).

Folders: ``root`` (default: the current working directory) holds
``data/processed/<run>/`` and ``reports/<run>/``, where ``<run>`` is the run
folder's name. Both can be overridden.
"""


from importlib import import_module

# The names of the package, each from its module; imported on first use, so that a
# command needing one stage (``waterentry simulate``) does not load OpenCV and
# matplotlib for the others.
_EXPORTS = {
    "Paths": "catalog", "Runner": "runner", "Stage": "runner", "canonical_json": "runner",
    "clean_json": "runner", "code_version": "runner", "DEFAULT_MC": "defaults",
    "DEFAULT_SEED": "defaults", "MissingRunFile": "wiring", "Options": "wiring",
    "Result": "wiring", "build_stages": "wiring", "run_stages": "wiring", "validate": "wiring",
}
__all__ = list(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'pipeline.stages' has no attribute {name!r}")
    return getattr(import_module(f"pipeline.stages.{_EXPORTS[name]}"), name)
