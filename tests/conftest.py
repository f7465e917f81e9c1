"""Shared helpers of the tests: the run.toml text of their hand-made runs, and the
rendered runs that more than one test module reads (made once per session).

The tests import the helpers by name (``from conftest import run_toml``), as
they do their other helper modules.
"""

from __future__ import annotations

import pytest

# the shipped run's vehicle (the paper's body), in nearly every hand-made run
VEHICLE = {"length_m": 2.0, "mass_kg": 65.1, "cg_from_tail_m": 1.08, "pitch_inertia_kgm2": 33.56}
WATER = {"density_kgm3": 1000.0, "g_ms2": 9.81}


def run_toml(name: str, sections: dict | None = None, vehicle: dict | None = None,
             **run) -> str:
    """run.toml text: [run] with ``name`` and the keys ``run``, [vehicle] the shipped
    vehicle with the keys of ``vehicle`` changed or added, then each of ``sections``
    ({"camera.onshore": {...}, ...}) in order."""
    from pipeline.synth.runfolder import toml_section  # the writer of synth's run.toml

    doc = {"run": {"name": name, **run}, "vehicle": {**VEHICLE, **(vehicle or {})},
           **(sections or {})}
    return "".join(toml_section(sec, keys) for sec, keys in doc.items())


def camera_section(video: str, fps, sample_every: int, mm_per_px: float, origin_px,
                   water_line_y_mm: float, t0_s: float, travel: int | None = 1, **more) -> dict:
    """A [camera.*] section: the video, its clock and the plane's scale and origin."""
    out = {"video": video, "fps": fps, "sample_every": sample_every, "mm_per_px": mm_per_px,
           "origin_px": list(origin_px)}
    if travel is not None:
        out["travel"] = travel
    return {**out, "water_line_y_mm": water_line_y_mm, "t0_s": t0_s, **more}


# --mc of the one validation of the small paper run that several modules read
PAPER_SMALL_MC = 20


@pytest.fixture(scope="session")
def paper_small(tmp_path_factory):
    """Scenario paper (seed 0) at half image size with a shortened under-water window,
    rendered once: the tests only read the run folder."""
    from pipeline.synth.runfolder import write_run
    from pipeline.synth.scenarios import make_scenario

    d = tmp_path_factory.mktemp("paper-small") / "paper-small"
    write_run(d, make_scenario("paper", 0, scale=0.5, underwater_s=0.12))
    return d


@pytest.fixture(scope="session")
def paper_small_validated(paper_small, tmp_path_factory):
    """``waterentry validate`` of :func:`paper_small` with --mc PAPER_SMALL_MC, once:
    (exit status, root of its data/processed/ and reports/). Read only."""
    from pipeline.cli import main

    root = tmp_path_factory.mktemp("paper-small-root")
    rc = main(["validate", str(paper_small), "--root", str(root), "--mc", str(PAPER_SMALL_MC),
               "--quiet"])
    return rc, root


@pytest.fixture(scope="session")
def steep_small(tmp_path_factory):
    """``waterentry synth --scenario steep --seed 3 --small``, written once; read only
    (copy it to change it)."""
    from pipeline.cli import main

    run = tmp_path_factory.mktemp("steep-small") / "run"
    assert main(["synth", str(run), "--scenario", "steep", "--seed", "3", "--small",
                 "--quiet"]) == 0
    return run
