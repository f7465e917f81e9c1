"""Stage runner: caching on input/config/code hashes, atomic failure, manifest."""

import json

import pytest

from pipeline import stages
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
    monkeypatch.setitem(stages._SOURCE_HASHES, "pipeline.compare", "edited")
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
    mean, cov = stages.entry_covariance(es)
    # reordered to (vx, vy, omega, theta)
    assert mean.tolist() == [1.0, 2.0, 3.0, 4.0]
    assert np.diag(cov).tolist() == [1.0, 2.0, 3.0, 4.0]
    es2 = {"vx_ms": 1.0, "vy_ms": 2.0, "omega_degs": 3.0, "theta_deg": 4.0,
           "vx_ms_std": 0.1, "vy_ms_std": 0.2, "omega_degs_std": 1.0, "theta_deg_std": 0.5}
    assert np.allclose(np.diag(stages.entry_covariance(es2)[1]), [0.01, 0.04, 1.0, 0.25])
    del es2["theta_deg_std"]
    assert stages.entry_covariance(es2) is None


def test_accel_noise_floor_before_entry():
    import numpy as np
    rng = np.random.default_rng(0)
    t = np.arange(-0.1, 0.1, 5e-5)
    # free flight: constant 0.2 g plus white noise of 0.3 g; a -25 g pulse after entry
    y = 0.2 + rng.normal(0, 0.3, t.size) - 25 * np.exp(-((t - 0.06) / 0.01) ** 2)
    assert stages.accel_noise_g(t, y) == pytest.approx(0.3, rel=0.05)
    short = t > -0.021  # no sample in the pre-entry window
    assert stages.accel_noise_g(t[short], y[short]) == 0.0
