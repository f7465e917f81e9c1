"""`waterentry simulate`: outputs, option handling and one-line errors (exit 2)."""

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline.cli import main
from pipeline.model import COLUMNS, default_coefficient_table, Shape

RUN = Path(__file__).resolve().parents[1] / "data" / "raw" / "paper-30deg-0.7MPa"
STATE = {"vx_ms": 21.7, "vy_ms": 19.48, "omega_degs": 25.43, "theta_deg": 59.93,
         "alpha_deg": 18.02, "x_mm": 0.0, "y_mm": 0.0, "vx_ms_std": 0.2}


def _run(args, capsys):
    rc = main(["simulate", *args])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


@pytest.fixture
def state_json(tmp_path):
    p = tmp_path / "entry_state.json"
    p.write_text(json.dumps(STATE))
    return p


def test_state_file_and_options_give_the_same_csv(tmp_path, state_json, capsys):
    out1 = tmp_path / "a" / "sim.csv"
    rc, so, _ = _run(["--run", str(RUN / "run.toml"), "--state", str(state_json),
                      "--t-end", "0.03", "--out", str(out1)], capsys)
    assert rc == 0 and "full immersion" in so
    df = pd.read_csv(out1)
    assert list(df.columns[:len(COLUMNS)]) == list(COLUMNS)
    assert df["t_s"].iloc[-1] == pytest.approx(0.03) and len(df) == 301
    assert df["theta_deg"].iloc[0] == pytest.approx(59.93)
    assert df["alpha_deg"].iloc[0] == pytest.approx(18.02, abs=0.01)
    speed = float(np.hypot(21.7, 19.48))
    alpha = float(np.degrees(np.arctan2(19.48, 21.7)))
    out2 = tmp_path / "b.csv"
    rc, _, _ = _run(["--run", str(RUN), "--speed", repr(speed), "--slope", "59.93",
                     "--alpha", repr(59.93 - alpha), "--omega", "25.43", "--t-end", "0.03",
                     "--out", str(out2)], capsys)
    assert rc == 0
    assert np.allclose(pd.read_csv(out2)[list(COLUMNS)], df[list(COLUMNS)], atol=1e-7)


def test_options_change_the_model(tmp_path, state_json, capsys):
    base = ["--run", str(RUN), "--state", str(state_json), "--t-end", "0.04", "--dt", "2e-4"]
    rc, _, _ = _run(base + ["--out", str(tmp_path / "g.csv")], capsys)
    rc2, _, _ = _run(base + ["--wetted", "axial", "--out", str(tmp_path / "a.csv")], capsys)
    assert rc == rc2 == 0
    g, a = pd.read_csv(tmp_path / "g.csv"), pd.read_csv(tmp_path / "a.csv")
    assert len(g) == 201
    assert abs(g["immersed_m"].iloc[-1] - a["immersed_m"].iloc[-1]) > 0.05
    # a user coefficient table (here the default one written out) drives table mode
    t = default_coefficient_table(Shape.paper(), 1.08)
    csv = tmp_path / "coef.csv"
    pd.DataFrame(t.to_rows()).to_csv(csv, index=False)
    rc3, so, _ = _run(base + ["--coefficients", str(csv), "--out", str(tmp_path / "t.csv")],
                      capsys)
    assert rc3 == 0 and "table viscous" in so
    rc4, _, _ = _run(base + ["--viscous", "table", "--out", str(tmp_path / "t2.csv")], capsys)
    assert rc4 == 0
    assert np.allclose(pd.read_csv(tmp_path / "t.csv")["theta_deg"],
                       pd.read_csv(tmp_path / "t2.csv")["theta_deg"], atol=1e-6)


def _bad_state(tmp_path, **changes):
    st = {**STATE, **changes}
    st = {k: v for k, v in st.items() if v is not None}
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(st))
    return p


@pytest.mark.parametrize("make_args, msg", [
    (lambda d: ["--state", str(_bad_state(d, vy_ms=None))], "lacks vy_ms"),
    (lambda d: ["--state", str(_bad_state(d, alpha_deg=18.5))], "alpha_deg 18.5 disagrees"),
    (lambda d: ["--state", str(_bad_state(d, theta_deg="sixty"))], "theta_deg must be a finite"),
    (lambda d: ["--state", str(d / "missing.json")], "missing.json: entry state not found"),
    (lambda d: ["--state", str(_bad_state(d)), "--dt", "0"], "--dt must be > 0"),
    (lambda d: ["--state", str(_bad_state(d)), "--dt=-1e-4"], "--dt must be > 0"),
    (lambda d: ["--speed", "20", "--slope", "60"], "missing --alpha --omega"),
    (lambda d: ["--state", str(_bad_state(d)), "--speed", "20"], "not both"),
    (lambda d: ["--speed", "-3", "--slope", "60", "--alpha", "0", "--omega", "0"],
     "--speed must be > 0"),
    (lambda d: ["--state", str(_bad_state(d)), "--coefficients", str(d / "nope.csv")],
     "nope.csv: coefficient table not found"),
])
def test_bad_input_one_line_exit_2(tmp_path, capsys, make_args, msg):
    out = tmp_path / "sim.csv"
    rc, so, err = _run(["--run", str(RUN), *make_args(tmp_path), "--out", str(out)], capsys)
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and msg in lines[0], err
    assert not out.exists()                      # no partial output


def test_corrupt_json_and_bad_run(tmp_path, capsys):
    p = tmp_path / "s.json"
    p.write_text("{not json")
    rc, _, err = _run(["--run", str(RUN), "--state", str(p), "--out", str(tmp_path / "o.csv")],
                      capsys)
    assert rc == 2 and "not valid JSON" in err
    run = tmp_path / "run"
    shutil.copytree(RUN, run)
    toml = run / "run.toml"
    toml.write_text(toml.read_text().replace("mass_kg = 65.1", "mass_kg = -65.1"))
    rc, _, err = _run(["--run", str(toml), "--state", str(_bad_state(tmp_path)),
                       "--out", str(tmp_path / "o.csv")], capsys)
    assert rc == 2 and "mass_kg must be > 0" in err and len(err.strip().splitlines()) == 1
    rc, _, err = _run(["--run", str(tmp_path / "none.toml"), "--state", str(p),
                       "--out", str(tmp_path / "o.csv")], capsys)
    assert rc == 2 and "run configuration not found" in err
    assert not (tmp_path / "o.csv").exists()


def test_bad_coefficient_and_shape_tables(tmp_path, capsys):
    csv = tmp_path / "coef.csv"
    csv.write_text("speed_ms,alpha_deg,cd_m2,cl_m2\n1,0,0.1,0\n")
    rc, _, err = _run(["--run", str(RUN), "--state", str(_bad_state(tmp_path)),
                       "--coefficients", str(csv), "--out", str(tmp_path / "o.csv")], capsys)
    assert rc == 2 and "lacks column(s) mz_m3" in err
    csv.write_text("speed_ms,alpha_deg,cd_m2,cl_m2,mz_m3\n1,0,0.1,0,0\n1,90,0.1,0,0\n5,0,1,1,1\n")
    rc, _, err = _run(["--run", str(RUN), "--state", str(_bad_state(tmp_path)),
                       "--coefficients", str(csv), "--out", str(tmp_path / "o.csv")], capsys)
    assert rc == 2 and "full grid" in err
    run = tmp_path / "run"
    shutil.copytree(RUN, run)
    (run / "shape.csv").write_text("x_m,r_m\n0,0.1\n1.5,0.1\n2.0,-0.1\n")
    toml = run / "run.toml"
    toml.write_text(toml.read_text().replace("pitch_inertia_kgm2 = 33.56",
                                             "pitch_inertia_kgm2 = 33.56\nshape_csv = \"shape.csv\""))
    rc, _, err = _run(["--run", str(toml), "--state", str(_bad_state(tmp_path)),
                       "--out", str(tmp_path / "o.csv")], capsys)
    assert rc == 2 and "shape.csv" in err and "radius must be >= 0" in err
    assert not (tmp_path / "o.csv").exists()


def test_shape_csv_is_used(tmp_path, capsys):
    # a table of the paper contour gives the paper body's result
    run = tmp_path / "run"
    shutil.copytree(RUN, run)
    x = np.unique(np.concatenate([np.linspace(0, 2, 801), [0.225, 2 - 0.1 / np.tan(np.radians(15))]]))
    pd.DataFrame({"x_m": x, "r_m": Shape.paper().radius(x)}).to_csv(run / "shape.csv", index=False)
    toml = run / "run.toml"
    toml.write_text(toml.read_text().replace("pitch_inertia_kgm2 = 33.56",
                                             "pitch_inertia_kgm2 = 33.56\nshape_csv = \"shape.csv\""))
    base = ["--state", str(_bad_state(tmp_path)), "--t-end", "0.05", "--dt", "2e-4"]
    assert _run(["--run", str(toml), *base, "--out", str(tmp_path / "s.csv")], capsys)[0] == 0
    assert _run(["--run", str(RUN), *base, "--out", str(tmp_path / "p.csv")], capsys)[0] == 0
    a, b = pd.read_csv(tmp_path / "s.csv"), pd.read_csv(tmp_path / "p.csv")
    assert np.allclose(a["theta_deg"], b["theta_deg"], atol=2e-3)


def test_entry_model_and_base_term_reach_the_model(tmp_path, state_json, capsys):
    # the Wagner nose wets faster than the geometric crossing; the base term acts
    # only after full immersion (0.0896 s on this entry state)
    base = ["--run", str(RUN), "--state", str(state_json), "--dt", "2e-4"]
    outs = {}
    for name, extra in (("g", []), ("w", ["--entry-model", "wagner"]), ("b", ["--base-term"])):
        rc, so, _ = _run(base + ["--t-end", "0.12", *extra, "--out", str(tmp_path / f"{name}.csv")],
                         capsys)
        assert rc == 0
        outs[name] = pd.read_csv(tmp_path / f"{name}.csv")
    assert "wagner entry model" in so or "base term" in so
    g, w, b = outs["g"], outs["w"], outs["b"]
    early = g["t_s"] < 0.01
    assert np.all(w["immersed_m"][early][1:] > g["immersed_m"][early][1:])
    before = g["immersed_m"] < 2.0
    np.testing.assert_array_equal(b["radial_g"][before], g["radial_g"][before])
    assert np.max(np.abs(b["theta_deg"] - g["theta_deg"])) > 0.01


def test_bad_entry_model_in_run_toml_is_one_line(tmp_path, state_json, capsys):
    run = tmp_path / "run"
    shutil.copytree(RUN, run, ignore=shutil.ignore_patterns("*.mp4"))
    toml = run / "run.toml"
    toml.write_text(toml.read_text().replace('wetted = "geometric"',
                                             'wetted = "geometric"\nentry_model = "slam"'))
    rc, so, err = _run(["--run", str(run), "--state", str(state_json), "--t-end", "0.01",
                        "--out", str(tmp_path / "x.csv")], capsys)
    assert rc == 2 and "entry_model" in err and "run.toml" in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.csv").exists()
