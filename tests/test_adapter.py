"""One adapter from a run to the model: the same checks for validate, simulate and the studies."""

import json
import math

import pytest

from pipeline import adapter
from pipeline.cli import main
from pipeline.config import Vehicle, Water
from pipeline.errors import ConfigError, InputError
from pipeline.stages import accel as accel_stage
from pipeline.stages import monte_carlo
from test_validate import make_run

STATE = {"vx_ms": 21.7, "vy_ms": 19.48, "omega_degs": 25.43, "theta_deg": 59.93}


def test_entry_state_checks_alpha_against_theta_and_velocity():
    # alpha = theta - atan2(vy, vx): 59.93 - 41.91 = 18.02 deg
    gamma = math.degrees(math.atan2(19.48, 21.7))
    e = adapter.entry_state({**STATE, "alpha_deg": 59.93 - gamma}, "es.json")
    assert math.degrees(e.alpha_rad) == pytest.approx(59.93 - gamma, abs=1e-12)
    with pytest.raises(InputError, match=r"^es\.json: alpha_deg 10 disagrees with theta_deg"):
        adapter.entry_state({**STATE, "alpha_deg": 10.0}, "es.json")


@pytest.mark.parametrize("bad, msg", [
    ({"vx_ms": 21.7}, "entry state lacks vy_ms, omega_degs, theta_deg"),
    ({**STATE, "theta_deg": float("nan")}, "theta_deg must be a finite number"),
    ({**STATE, "vx_ms": True}, "vx_ms must be a finite number"),
    ({**STATE, "vx_ms": 0.0, "vy_ms": 0.0}, "the entry velocity is zero"),
    ([1, 2], "must be a JSON object"),
])
def test_entry_state_rejects_bad_mappings(bad, msg):
    with pytest.raises(InputError, match=msg):
        adapter.entry_state(bad, "es.json")


def test_shape_table_must_end_at_the_vehicle_length(tmp_path):
    (tmp_path / "shape.csv").write_text("x_m,r_m\n0,0.05\n1.0,0.1\n1.8,0.0\n")
    v = Vehicle(2.0, 65.1, 1.08, 33.56, shape_csv=tmp_path / "shape.csv")
    with pytest.raises(ConfigError, match=r"^run\.toml: \[vehicle\] shape_csv ends at x = 1\.8 m "
                                          r"but length_m is 2 m$"):
        adapter.make_body(v, Water(), "run.toml")


@pytest.mark.parametrize("text, msg", [
    (None, "shape table not found"),
    ("", r"shape table cannot be read as CSV \(empty file\)"),
    ("x_m,r_m\n", "shape table has no rows"),
    ("x_m,r_m\n0,0.05\n1.0,abc\n", "shape table holds non-numeric values"),
    ("x_m\n0\n1\n", "shape table needs two columns x_m, r_m"),
    ("x_m,r_m\n0,0.05\n1.0\n", "shape table needs two columns x_m, r_m"),
])
def test_shape_table_errors_name_the_file(tmp_path, text, msg):
    path = tmp_path / "shape.csv"
    if text is not None:
        path.write_text(text)
    with pytest.raises(InputError, match=r"^" + str(path).replace(".", r"\.") + ": " + msg):
        adapter.read_shape_csv(path)


def test_a_shape_table_is_read_without_pandas(tmp_path):
    # the tracker reads the body's shape before it decodes the video; pandas
    # is imported meanwhile in a thread, not before (a third of a second)
    import subprocess
    import sys

    path = tmp_path / "shape.csv"
    path.write_text("x_m,r_m\n0,0.05\n\n1.0,0.1\n2.0,0.0\n")
    code = ("import sys; from pipeline.adapter import read_shape_csv; "
            f"s = read_shape_csv({str(path)!r}); "
            "print('pandas' in sys.modules, s.length_m)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "2.0"]


def test_validate_applies_the_same_checks_as_simulate(tmp_path, capsys):
    """A published state whose alpha_deg contradicts theta and the velocity: both commands
    refuse it with the same one-line reason (before, only simulate checked)."""
    run = make_run(tmp_path)
    toml = run / "run.toml"
    toml.write_text(toml.read_text().replace("alpha_deg = 18.02", "alpha_deg = 12.0"))
    es = tmp_path / "es.json"
    es.write_text(json.dumps({**STATE, "alpha_deg": 12.0}))
    rc_sim = main(["simulate", "--run", str(run), "--state", str(es), "--out",
                   str(tmp_path / "sim.csv")])
    err_sim = capsys.readouterr().err
    rc_val = main(["validate", str(run), "--root", str(tmp_path / "root"), "--mc", "0",
                   "--quiet"])
    err_val = capsys.readouterr().err
    assert rc_sim == rc_val == 2
    for err in (err_sim, err_val):
        assert len(err.strip().splitlines()) == 1
        assert "alpha_deg 12 disagrees with theta_deg and the velocity direction" in err
    assert not (tmp_path / "sim.csv").exists()
    assert not (tmp_path / "root" / "data" / "processed" / "mini" / "sim.csv").exists()


def test_filter_class_one_place(tmp_path):
    from pipeline.config import load_run

    run = make_run(tmp_path)
    toml = run / "run.toml"
    base = toml.read_text()
    toml.write_text(base + '\n[accelerometer]\nmcap = "reference/table1.csv"\n'
                           'sensor_from_tail_m = 1.75\n')
    cfg = load_run(run)
    assert accel_stage.filter_class(cfg) == 60            # the reader's default
    assert accel_stage.filter_class(cfg, 180) == 180      # an explicit class wins
    toml.write_text(base + '\n[accelerometer]\nmcap = "reference/table1.csv"\n'
                           'sensor_from_tail_m = 1.75\ncfc = 600\n')
    cfg = load_run(run)
    assert accel_stage.filter_class(cfg) == 600           # the run's class
    assert accel_stage.filter_class(cfg, 1000) == 1000


def test_monte_carlo_applies_with_a_covariance_and_two_samples():
    stds = {f"{k}_std": 0.1 for k in STATE}
    assert monte_carlo.applies(200, {**STATE, **stds})
    assert not monte_carlo.applies(1, {**STATE, **stds})
    assert not monte_carlo.applies(0, {**STATE, **stds})
    assert not monte_carlo.applies(200, STATE)
