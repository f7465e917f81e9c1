from pathlib import Path

import pytest

from pipeline.config import load_run
from pipeline.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "data" / "raw" / "paper-30deg-0.7MPa"


def test_shipped_run_loads():
    cfg = load_run(SHIPPED)
    # Experiment model of the paper (Experiment model section)
    assert cfg.vehicle.mass_kg == 65.1
    assert cfg.vehicle.cg_from_tail_m == 1.08
    assert cfg.vehicle.pitch_inertia_kgm2 == 33.56
    assert cfg.reference.entry_state["theta_deg"] == 59.93
    assert cfg.reference.table.is_file()


def _write(tmp_path, text):
    p = tmp_path / "run.toml"
    p.write_text(text)
    return p


BASE = """
[run]
name = "t"
[vehicle]
length_m = 2.0
mass_kg = {mass}
cg_from_tail_m = 1.08
pitch_inertia_kgm2 = 33.56
"""


def test_negative_mass_is_named(tmp_path):
    p = _write(tmp_path, BASE.format(mass=-1))
    with pytest.raises(ConfigError, match=r"run.toml: \[vehicle\] mass_kg must be > 0"):
        load_run(p)


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="run configuration not found"):
        load_run(tmp_path / "nope.toml")


def test_bad_toml(tmp_path):
    p = _write(tmp_path, "[run\nname=")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_run(p)


def test_camera_checks(tmp_path):
    text = BASE.format(mass=65.1) + """
[camera.onshore]
video = "a.mp4"
fps = 1000
sample_every = 0
mm_per_px = 4
origin_px = [0, 0]
travel = 1
water_line_y_mm = 0
t0_s = -0.3
"""
    with pytest.raises(ConfigError, match=r"\[camera.onshore\] sample_every must be an integer"):
        load_run(_write(tmp_path, text))
