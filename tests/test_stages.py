"""Stage runner: caching on input/config/code hashes, atomic failure, manifest."""

import json

import pytest

from pipeline import stages
from pipeline.stages import catalog, compare, entry_state, runner
from pipeline.errors import InputError
from pipeline.ioutil import write_text


def _stage(tmp_path, calls, config=None, fail=False, name="double"):
    src = tmp_path / "in.txt"
    out = tmp_path / "proc" / "out.txt"

    def run():
        calls.append(name)
        if fail:
            raise InputError(f"{src}: pretend the input is corrupt")
        write_text(out, src.read_text() * 2)

    return stages.Stage(name, {"src": src}, config or {"k": 1}, ["pipeline.compare"],
                        {"out": out}, run)


@pytest.fixture
def setup(tmp_path):
    (tmp_path / "in.txt").write_text("abc")
    return tmp_path


def _runner(tmp_path, **kw):
    return stages.Runner(tmp_path / "proc", tmp_path, quiet=True, **kw)


def test_runs_once_then_cached(setup):
    calls = []
    assert _runner(setup).run(_stage(setup, calls)) is True
    assert (setup / "proc" / "out.txt").read_text() == "abcabc"
    r = _runner(setup)  # a new process: reads the manifest back
    assert r.run(_stage(setup, calls)) is False
    assert calls == ["double"] and r.cached == ["double"]
    man = json.loads((setup / "proc" / "manifest.json").read_text())
    assert set(man["stages"]["double"]["outputs"]) == {"out"}


@pytest.mark.parametrize("change", ["input", "config", "output_deleted", "output_edited", "force"])
def test_reruns_when_something_changed(setup, change):
    calls = []
    _runner(setup).run(_stage(setup, calls))
    cfg = None
    kw = {}
    if change == "input":
        (setup / "in.txt").write_text("xyz")
    elif change == "config":
        cfg = {"k": 2}
    elif change == "output_deleted":
        (setup / "proc" / "out.txt").unlink()
    elif change == "output_edited":
        (setup / "proc" / "out.txt").write_text("tampered")
    else:
        kw["force"] = True
    assert _runner(setup, **kw).run(_stage(setup, calls, config=cfg)) is True
    assert calls == ["double", "double"]


def test_code_version_in_key(setup, monkeypatch):
    calls = []
    _runner(setup).run(_stage(setup, calls))
    # a changed source of the stage's module changes the key
    monkeypatch.setitem(runner._SOURCE_HASHES, "pipeline.compare", "edited")
    assert _runner(setup).run(_stage(setup, calls)) is True


def test_failing_stage_keeps_previous_output_and_names_stage(setup):
    calls = []
    _runner(setup).run(_stage(setup, calls))
    before = (setup / "proc" / "out.txt").read_bytes()
    man_before = (setup / "proc" / "manifest.json").read_bytes()
    (setup / "in.txt").write_text("changed")
    with pytest.raises(InputError, match=r"^stage double: .*in\.txt: pretend the input is corrupt$"):
        _runner(setup).run(_stage(setup, calls, fail=True))
    assert (setup / "proc" / "out.txt").read_bytes() == before
    assert (setup / "proc" / "manifest.json").read_bytes() == man_before
    assert sorted(p.name for p in (setup / "proc").iterdir()) == ["manifest.json", "out.txt"]


def test_missing_input_names_stage_and_file(setup):
    (setup / "in.txt").unlink()
    with pytest.raises(InputError, match=r"^stage double: input file not found: .*in\.txt$"):
        _runner(setup).run(_stage(setup, []))


def test_corrupt_manifest_means_rerun(setup):
    calls = []
    _runner(setup).run(_stage(setup, calls))
    (setup / "proc" / "manifest.json").write_text("{not json")
    assert _runner(setup).run(_stage(setup, calls)) is True


def test_clean_json_and_canonical():
    import numpy as np
    assert stages.clean_json({"a": float("nan"), "b": np.float64(2.5), "c": [np.int64(3)],
                              "d": np.array([1.0, np.inf])}) == {"a": None, "b": 2.5, "c": [3],
                                                                 "d": [1.0, None]}
    assert stages.canonical_json({"b": 1, "a": 2}) == '{"a":2,"b":1}'


def test_entry_covariance_from_cov_block_and_stds():
    import numpy as np
    es = {"vx_ms": 1.0, "vy_ms": 2.0, "omega_degs": 3.0, "theta_deg": 4.0,
          "cov": {"keys": ["t_in_s", "theta_deg", "vx_ms", "vy_ms", "omega_degs"],
                  "matrix": np.diag([9.0, 4.0, 1.0, 2.0, 3.0]).tolist()}}
    mean, cov = entry_state.covariance(es)
    # reordered to (vx, vy, omega, theta)
    assert mean.tolist() == [1.0, 2.0, 3.0, 4.0]
    assert np.diag(cov).tolist() == [1.0, 2.0, 3.0, 4.0]
    es2 = {"vx_ms": 1.0, "vy_ms": 2.0, "omega_degs": 3.0, "theta_deg": 4.0,
           "vx_ms_std": 0.1, "vy_ms_std": 0.2, "omega_degs_std": 1.0, "theta_deg_std": 0.5}
    assert np.allclose(np.diag(entry_state.covariance(es2)[1]), [0.01, 0.04, 1.0, 0.25])
    del es2["theta_deg_std"]
    assert entry_state.covariance(es2) is None


def test_accel_noise_floor_before_entry():
    import numpy as np
    rng = np.random.default_rng(0)
    t = np.arange(-0.1, 0.1, 5e-5)
    # free flight: constant 0.2 g plus white noise of 0.3 g; a -25 g pulse after entry
    y = 0.2 + rng.normal(0, 0.3, t.size) - 25 * np.exp(-((t - 0.06) / 0.01) ** 2)
    assert compare.accel_noise_g(t, y) == pytest.approx(0.3, rel=0.05)
    short = t > -0.021  # no sample in the pre-entry window
    assert compare.accel_noise_g(t[short], y[short]) == 0.0


def test_compare_wires_the_underwater_track_with_its_time_shift(tmp_path):
    """A track that IS the simulation, seen by a camera with X against the travel and a
    clock 3 ms off (measured t_in), compares with zero error (exact oracle)."""
    import numpy as np
    import pandas as pd

    from pipeline.config import load_run
    from pipeline.ioutil import write_csv, write_json

    run = tmp_path / "run"
    run.mkdir()
    (run / "run.toml").write_text(
        '[run]\nname = "t"\n[vehicle]\nlength_m = 2.0\nmass_kg = 65.1\ncg_from_tail_m = 1.08\n'
        'pitch_inertia_kgm2 = 33.56\n[camera.underwater]\nvideo = "uw.mp4"\nfps = 1000.0\n'
        'sample_every = 5\nmm_per_px = 3.0\norigin_px = [0.0, 0.0]\ntravel = -1\n'
        'water_line_y_mm = 0.0\nt0_s = 0.0\n[tolerances]\nslope_rms_deg = 0.01\n')
    cfg = load_run(run)
    paths = stages.Paths.for_run(run, root=tmp_path)
    t = np.linspace(0, 0.15, 1501)
    sim = pd.DataFrame({"t_s": t, "x_m": 20 * t - 30 * t**2, "y_m": -15 * t, "theta_deg": 60 + 300 * t,
                        "alpha_deg": 0 * t, "omega_degs": 0 * t + 300, "u_ms": 0 * t, "w_ms": 0 * t,
                        "immersed_m": 0 * t, "axial_g": -5 * np.sin(20 * t),
                        "radial_g": -20 * np.sin(20 * t)})
    write_csv(paths.p("sim.csv"), sim)
    write_csv(paths.p("sim_2dt.csv"), sim)
    t_in = 0.003
    write_json(paths.p("entry_state.json"), {"source": "measured", "t_in_s": t_in, "vx_ms": 20.0,
                                             "vy_ms": 15.0, "omega_degs": 300.0, "theta_deg": 60.0})
    tc = np.arange(0.01, 0.12, 0.005)  # sim time of the samples
    xs = np.interp(tc, t, sim.x_m) * 1000
    track = pd.DataFrame({"t_s": tc + t_in, "frame": np.arange(tc.size) * 5,
                          "head_x_mm": 0.0, "head_y_mm": 0.0, "tail_x_mm": 0.0, "tail_y_mm": 0.0,
                          "cg_x_mm": 5000 - xs, "cg_y_mm": 800 + np.interp(tc, t, sim.y_m) * 1000,
                          "slope_deg": np.interp(tc, t, sim.theta_deg), "ok": 1})
    track.loc[3, "ok"] = 0
    track.loc[3, "slope_deg"] = 0.0  # a rejected row must not count
    write_csv(paths.p("track_underwater.csv"), track)
    comp = compare.comparison(cfg, paths)
    tr = comp["trajectory"]["track"]
    assert tr["n"] == tc.size - 1 and tr["travel"] == -1 and tr["t_shift_s"] == t_in
    assert tr["slope_rms_deg"] == pytest.approx(0.0, abs=1e-6)
    assert tr["cg_rms_mm"] == pytest.approx(0.0, abs=1e-5)
    assert comp["verdict"]["checks"][0]["name"] == "track.slope_rms_deg"
    assert comp["verdict"]["passed"] is True
    assert comp["simulated_peaks"]["radial"]["time_s"] == pytest.approx(np.pi / 40, abs=1e-4)


def test_usable_rows_take_partly_visible_rows_placed_from_one_end():
    import numpy as np
    import pandas as pd

    df = pd.DataFrame({
        "ok": [1, 0, 0, 0, 0],
        "cg_from": ["ends", "nose_and_length", "tail_and_length", "nose_and_length", np.nan],
        "cg_x_mm": [1.0, 2.0, 3.0, np.nan, 5.0],
        "cg_y_mm": [1.0, 2.0, 3.0, 4.0, 5.0],
        "slope_deg": [60.0, 61.0, 62.0, 63.0, 64.0],
    })
    assert list(catalog.usable_rows(df).index) == [0]
    # a partial row counts only with a finite CG and slope; unmeasured rows never
    assert list(catalog.usable_rows(df, partial=True).index) == [0, 1, 2]


def test_a_stage_that_does_not_apply_leaves_no_old_output(setup):
    calls = []
    st = _stage(setup, calls)
    assert _runner(setup).run(st) is True and (setup / "proc" / "out.txt").is_file()
    st.applies = lambda: False
    r = _runner(setup)
    assert r.run(st) is False and r.skipped == ["double"] and calls == ["double"]
    assert not (setup / "proc" / "out.txt").exists()
    manifest = json.loads((setup / "proc" / "manifest.json").read_text())
    assert "double" not in manifest["stages"]


def test_optional_input_counts_only_when_present(setup):
    calls = []
    st = _stage(setup, calls)
    st.optional = {"extra": setup / "extra.txt"}
    assert _runner(setup).run(st) is True          # no extra file: runs all the same
    assert _runner(setup).run(st) is False         # and is cached
    (setup / "extra.txt").write_text("x")
    assert _runner(setup).run(st) is True          # the file appears: the key changes
    assert _runner(setup).run(st) is False
    assert calls == ["double", "double"]
