"""`waterentry accel` end to end on small MCAP logs with known pulses.

Oracle: half-sine pulses through the same CFC filter (tests/test_sensors.py
builds the logs); bad inputs give one line on stderr, exit 2, nothing written.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pandas as pd
import pytest

from conftest import run_toml
from pipeline.cli import main
from pipeline.sensors import cfc_filter, extrema
from test_sensors import FS, pulse_log, write_json_mcap, write_ros2_mcap

def accel_run_toml(cfc=None) -> str:
    """A run with only an accelerometer (and a CFC class when given)."""
    acc = {"mcap": "accel.mcap", "topic": "/accel", "sensor_from_tail_m": 1.75}
    return run_toml("accel-cli", {"accelerometer": acc if cfc is None else {**acc, "cfc": cfc}})


def make_run(tmp_path, cfc=None):
    p = tmp_path / "run.toml"
    p.write_text(accel_run_toml(cfc))
    return p


def make_log(tmp_path, name="accel.mcap", ros2=False, entry_ns=1_000_000_000, n=None):
    t, t_ns, a, clean = pulse_log(t_entry=entry_ns * 1e-9)
    if n is not None:
        t, t_ns, a = t[:n], t_ns[:n], a[:, :n]
    p = tmp_path / name
    (write_ros2_mcap if ros2 else write_json_mcap)(p, t_ns, *a)
    return p, t, clean


@pytest.mark.parametrize("ros2", [False, True], ids=["json", "ros2"])
def test_cli_outputs(tmp_path, capsys, ros2):
    run = make_run(tmp_path, cfc=180)
    log, t, clean = make_log(tmp_path, ros2=ros2)
    out = tmp_path / "out" / "accel.csv"
    rc = main(["accel", str(log), "--run", str(run), "--out", str(out),
               "--entry-log-time-ns", "1000000000"])
    assert rc == 0
    df = pd.read_csv(out)
    assert list(df.columns[:3]) == ["t_s", "axial_g", "radial_g"]
    assert {"axial_raw_g", "radial_raw_g", "lateral_raw_g"} <= set(df.columns)
    np.testing.assert_allclose(df["t_s"], t, atol=1e-9)
    summary = json.loads((tmp_path / "out" / "accel_summary.json").read_text())
    assert summary == json.loads(capsys.readouterr().out)
    assert summary["cfc"] == 180 and summary["sample_rate_hz"] == pytest.approx(FS)
    assert summary["message_count"] == t.size
    assert summary["time_base"]["source"] == "run"
    ref = extrema(t, cfc_filter(clean[1], FS, 180))
    assert summary["min_radial_g"] == pytest.approx(ref["min"], rel=0.02)
    for k in ("min_axial_g", "min_axial_time_s", "max_axial_g", "max_axial_time_s",
              "min_radial_time_s", "max_radial_g", "max_radial_time_s"):
        assert k in summary


def test_cli_default_class_onset_and_entry_state(tmp_path, capsys):
    run = make_run(tmp_path)
    log, _, _ = make_log(tmp_path, entry_ns=3_000_000_000)
    out = tmp_path / "a.csv"
    assert main(["accel", str(log), "--run", str(run), "--out", str(out),
                 "--detect-onset"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["cfc"] == 60  # documented default
    assert s["time_base"]["source"] == "onset"
    assert s["time_base"]["entry_log_time_s"] == pytest.approx(3.0, abs=1e-3)
    es = tmp_path / "entry_state.json"
    es.write_text(json.dumps({"t_in_s": 0.004}))
    assert main(["accel", str(log), "--run", str(run), "--out", str(out), "--cfc", "600",
                 "--entry-log-time-ns", "3000000000", "--entry-state", str(es)]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["cfc"] == 600 and s["t_start_s"] == pytest.approx(-0.104, abs=1e-9)


def _fails(tmp_path, capsys, argv, pattern):
    out = tmp_path / "bad" / "accel.csv"
    rc = main(["accel", *argv, "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    assert re.search(pattern, err), err
    assert not (tmp_path / "bad").exists() or not any((tmp_path / "bad").iterdir())


def test_cli_bad_inputs(tmp_path, capsys):
    run = str(make_run(tmp_path))
    log, _, _ = make_log(tmp_path, n=2000)
    entry = ["--entry-log-time-ns", "1000000000"]
    _fails(tmp_path, capsys, [str(tmp_path / "no.mcap"), "--run", run, *entry],
           r"no\.mcap: accelerometer log not found")
    data = log.read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) - 300])
    _fails(tmp_path, capsys, [str(tmp_path / "cut.mcap"), "--run", run, *entry],
           r"cut\.mcap: not a readable MCAP file, truncated or corrupt")
    _fails(tmp_path, capsys, [str(log), "--run", run, "--topic", "/imu", *entry],
           r"accel\.mcap: topic '/imu' not in the log; topics present: /accel")
    _fails(tmp_path, capsys, [str(log), "--run", run],
           r"accel\.mcap: no water-entry time")
    # 20 kHz carries every class; at 5 kHz CFC 600 must be refused
    t_ns = 10**9 + np.arange(500) * 200_000
    write_json_mcap(tmp_path / "slow.mcap", t_ns, *np.zeros((3, 500)))
    _fails(tmp_path, capsys, [str(tmp_path / "slow.mcap"), "--run", run, "--cfc", "600", *entry],
           r"slow\.mcap: sample rate 5000 Hz cannot carry CFC 600")
    t_ns[300] = t_ns[299] - 10
    write_json_mcap(tmp_path / "back.mcap", t_ns, *np.zeros((3, 500)))
    _fails(tmp_path, capsys, [str(tmp_path / "back.mcap"), "--run", run, *entry],
           r"back\.mcap: topic /accel: log_time goes backwards at message 300")
