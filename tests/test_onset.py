"""Impact-onset detection (pipeline.onset) on logs a test range produces.

Oracle: logs built here with a known entry at t = 0: a radial slam that rises
with a 3 ms time constant to about 20 g and an axial deceleration, white noise,
3.3 and 4 kHz structural ringing after the entry (or throughout), gravity
steps (1 g on the launcher, 0 g in free flight), a launch shock and a launch
boost. Tolerances: the onset within 1 ms of the entry (the detection walks
back to within 3 noise of the level; the filter spreads an edge by ~0.5 ms)
and inside its own reported uncertainty plus one millisecond of filter spread.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from mcap.writer import CompressionType, Writer

from pipeline.cli import main
from pipeline.onset import OnsetParams, detect_impact_onset
from test_accel_cli import accel_run_toml

FS = 20_000.0
G0 = 9.80665
ENTRY_NS = 5_000_000_000


def entry_log(seed=0, noise_g=1.5, ring_g=20.0, t0=-0.4, t1=0.2, gravity=True, shock=None,
              boost=None, ring_before=0.0):
    """(t [s from entry], axial [g], radial [g])."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(round((t1 - t0) * FS))) / FS + t0
    u = np.clip(t, 0.0, None)
    after = t >= 0
    radial = np.where(after, -20.0 * (1 - np.exp(-u / 0.003)) * np.exp(-u / 0.08), 0.0)
    axial = np.where(after, -8.0 * (1 - np.exp(-u / 0.01)), 0.0)
    if gravity:  # 1 g on the launcher until the launch at -0.3 s, free flight after
        radial = radial + np.where(t < -0.3, 1.0, 0.0)
    if shock is not None:  # 2 ms half sine
        ts, amp = shock
        v = (t - ts) / 0.002
        axial = axial + np.where((v >= 0) & (v <= 1), amp * np.sin(np.pi * np.clip(v, 0, 1)), 0.0)
    if boost is not None:
        tb, amp, dur = boost
        axial = axial + np.where((t >= tb) & (t <= tb + dur), amp, 0.0)
    modes = ring_g * (np.sin(2 * np.pi * 4000 * t) + 0.5 * np.sin(2 * np.pi * 3300 * t))
    ring = np.where(after, np.exp(-u / 0.03), ring_before) * modes
    axial = axial + 0.5 * ring + noise_g * rng.standard_normal(t.size)
    radial = radial + ring + noise_g * rng.standard_normal(t.size)
    return t, axial, radial


CASES = {
    "noise 1.5 g, 4 kHz ringing": {},
    "noise 3 g": dict(noise_g=3.0),
    "ringing before the entry too": dict(ring_before=0.3),
    "launch shock 40 g": dict(shock=(-0.3, 40.0)),
    "launch shock 60 g near the entry": dict(shock=(-0.05, 60.0)),
    "no gravity step, quiet": dict(gravity=False, noise_g=0.1, ring_g=3.0),
}


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_onset_found_at_the_entry(case, seed):
    t, ax, ay = entry_log(seed, **CASES[case])
    on = detect_impact_onset(t, ax, ay, FS)
    assert on.ambiguous == ""
    assert abs(on.t_s) < 1e-3
    assert -on.uncertainty_s - 1e-3 <= on.t_s <= on.uncertainty_s + 1e-3
    assert 0 < on.index < t.size - 1
    assert on.snr > 10
    # the threshold comes from the pre-entry noise after filtering (CFC 600 passes
    # about a fifth of white noise's standard deviation at 20 kHz), not from a constant
    noise = CASES[case].get("noise_g", 1.5)
    assert 0.1 * noise < on.noise_g[1] < 0.5 * noise


def test_threshold_follows_the_noise():
    quiet = detect_impact_onset(*entry_log(0, noise_g=0.2), FS)
    loud = detect_impact_onset(*entry_log(0, noise_g=2.0), FS)
    assert loud.threshold_g[1] == pytest.approx(10 * quiet.threshold_g[1], rel=0.3)


def test_a_launch_boost_as_large_as_the_impact_is_ambiguous():
    t, ax, ay = entry_log(0, boost=(-0.35, 15.0, 0.05))
    on = detect_impact_onset(t, ax, ay, FS)
    assert "second event" in on.ambiguous
    assert on.runner_up_g > 0.5 * on.step_g
    assert on.runner_up_t_s == pytest.approx(-0.35, abs=0.02)


def test_an_entry_at_the_start_of_the_record_is_ambiguous_and_never_the_first_sample():
    t, ax, ay = entry_log(0, t0=-0.004)
    on = detect_impact_onset(t, ax, ay, FS)
    assert on.ambiguous
    assert 0 < on.index < t.size - 1


def test_an_entry_at_the_end_of_the_record():
    # 3 ms of impact cannot confirm a sustained change: no onset at the last samples
    t, ax, ay = entry_log(0, t0=-0.3, t1=0.003)
    with pytest.raises(ValueError, match="no impact"):
        detect_impact_onset(t, ax, ay, FS)
    t, ax, ay = entry_log(0, t0=-0.3, t1=0.015)
    on = detect_impact_onset(t, ax, ay, FS)
    assert abs(on.t_s) < 1e-3 and on.index < t.size - 1


def test_no_impact_and_too_short():
    t, ax, ay = entry_log(0, t1=-0.01)  # the record ends before the entry
    with pytest.raises(ValueError, match="no impact"):
        detect_impact_onset(t, ax, ay, FS)
    with pytest.raises(ValueError, match="too short"):
        detect_impact_onset(t[:100], ax[:100], ay[:100], FS)


def test_params_are_honoured():
    t, ax, ay = entry_log(0)
    strict = detect_impact_onset(t, ax, ay, FS, OnsetParams(min_snr=1e6))
    assert "pre-entry noise" in strict.ambiguous


# --------------------------------------------------------------------------- CLI

RUN_TOML = accel_run_toml()


def write_two_topic_mcap(path, t, ax, ay):
    """JSON accelerometer on /accel and a second, busy topic /gyro in one file."""
    schema = {"type": "object", "properties": {k: {"type": "number"} for k in ("ax", "ay", "az")}}
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile="", library="test")
        sid = w.register_schema("accel", "jsonschema", json.dumps(schema).encode())
        acc = w.register_channel("/accel", "json", sid)
        gyro = w.register_channel("/gyro", "json", sid)
        for i, ti in enumerate(t):
            ns = ENTRY_NS + int(round(ti * 1e9))
            msg = {"ax": float(ax[i] * G0), "ay": float(ay[i] * G0), "az": 0.0}
            w.add_message(acc, log_time=ns, data=json.dumps(msg).encode(), publish_time=ns)
            if i % 2 == 0:
                g = {"ax": 50.0, "ay": -50.0, "az": float(i % 7)}
                w.add_message(gyro, log_time=ns, data=json.dumps(g).encode(), publish_time=ns)
        w.finish()


def _run(tmp_path, log_kw, *extra):
    (tmp_path / "run.toml").write_text(RUN_TOML)
    t, ax, ay = entry_log(0, **log_kw)
    write_two_topic_mcap(tmp_path / "accel.mcap", t, ax, ay)
    out = tmp_path / "out" / "accel.csv"
    argv = ["accel", str(tmp_path / "accel.mcap"), "--run", str(tmp_path / "run.toml"),
            "--detect-onset", "--out", str(out), *extra]
    return main(argv), out


def test_cli_onset_on_a_noisy_two_topic_log(tmp_path, capsys):
    rc, out = _run(tmp_path, {})
    assert rc == 0
    s = json.loads(capsys.readouterr().out)
    tb = s["time_base"]
    assert tb["source"] == "onset"
    assert abs(tb["entry_log_time_s"] - ENTRY_NS * 1e-9) < 1e-3
    assert tb["onset_ambiguous"] == "" and tb["onset_snr"] > 10
    assert 0 < tb["onset_uncertainty_s"] < 2e-3
    assert s["topics"] == ["/accel", "/gyro"]


def test_cli_ambiguous_onset_stops_unless_forced(tmp_path, capsys):
    rc, out = _run(tmp_path, dict(boost=(-0.35, 15.0, 0.05)))
    err = capsys.readouterr().err
    assert rc == 2 and not out.exists()
    assert len(err.strip().splitlines()) == 1 and "ambiguous impact onset" in err
    assert "accel.mcap" in err and "Traceback" not in err
    rc, out = _run(tmp_path, dict(boost=(-0.35, 15.0, 0.05)), "--force-onset")
    assert rc == 0 and out.exists()
    tb = json.loads(capsys.readouterr().out)["time_base"]
    assert "second event" in tb["onset_ambiguous"] and "forced" in tb["detail"]


def test_cli_force_onset_needs_detect_onset(tmp_path, capsys):
    (tmp_path / "run.toml").write_text(RUN_TOML)
    rc = main(["accel", str(tmp_path / "accel.mcap"), "--run", str(tmp_path / "run.toml"),
               "--force-onset", "--out", str(tmp_path / "a.csv")])
    assert rc == 2 and "--force-onset goes with --detect-onset" in capsys.readouterr().err
