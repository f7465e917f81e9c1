"""provenance.json: input SHA-256, package and code versions, configuration, options."""

from __future__ import annotations

import sys
from importlib import metadata

from pipeline import __version__
from pipeline.config import RunConfig
from pipeline.ioutil import write_json
from pipeline.stages import catalog as C
from pipeline.stages.runner import Runner, clean_json, code_version, module_source_hash

ALL_MODULES = ["pipeline.model", "pipeline.vision", "pipeline.kinematics", "pipeline.sensors",
               "pipeline.compare", "pipeline.uncertainty", "pipeline.report", "pipeline.stages",
               "pipeline.config", "pipeline.adapter", "pipeline.tables", "pipeline.cfc",
               "pipeline.onset"]

LIBRARIES = ("numpy", "scipy", "pandas", "matplotlib", "opencv-python-headless", "mcap",
             "mcap-ros2-support")


def library_versions() -> dict[str, str]:
    out = {}
    for lib in LIBRARIES:
        try:
            out[lib] = metadata.version(lib)
        except metadata.PackageNotFoundError:
            out[lib] = "not installed"
    return out


def write_provenance(cfg: RunConfig, paths: C.Paths, runner: Runner, opts) -> None:
    """provenance.json beside the stage outputs."""
    inputs = []
    for label, p in C.run_inputs(cfg).items():
        C.require_file(p, label)
        inputs.append({"label": label, "file": C.rel_to_run(cfg, p),
                       "sha256": runner.file_hash(p), "bytes": p.stat().st_size})
    prov = {
        "run": cfg.name,
        "package_version": __version__,
        "code_version": code_version(ALL_MODULES),
        "modules": {m: module_source_hash(m)[:16] for m in ALL_MODULES},
        "inputs": inputs,
        "config_text": cfg.path.read_text(encoding="utf-8"),
        "python": f"{sys.version_info.major}.{sys.version_info.minor}",
        "libraries": library_versions(),
        "options": {"mc": opts.mc, "seed": opts.seed, "cfc": opts.cfc},
    }
    if cfg.model.coefficients is not None:       # [model] coefficients: the values used
        from pipeline.adapter import run_coefficients

        prov["model_coefficients"] = {"file": C.rel_to_run(cfg, cfg.model.coefficients),
                                      "values": run_coefficients(cfg)}
    write_json(paths.p(C.PROVENANCE), clean_json(prov))
