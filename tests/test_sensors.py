"""Tests of pipeline.sensors: MCAP readers (both encodings), CFC filter, peaks.

Oracles: values written into small MCAP fixtures by the mcap / mcap_ros2
writers (exact round trip); the SAE J211 difference equation; the analytic
response of a 2-pole Butterworth run forward and backward.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from mcap.writer import CompressionType, Writer
from mcap_ros2.writer import Writer as Ros2Writer

from pipeline.errors import InputError
from pipeline.sensors import read_accel_mcap

IMU_MSGDEF = """std_msgs/Header header
geometry_msgs/Quaternion orientation
float64[9] orientation_covariance
geometry_msgs/Vector3 angular_velocity
float64[9] angular_velocity_covariance
geometry_msgs/Vector3 linear_acceleration
float64[9] linear_acceleration_covariance
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: geometry_msgs/Quaternion
float64 x
float64 y
float64 z
float64 w
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
"""

JSON_SCHEMA = {
    "type": "object",
    "properties": {"ax": {"type": "number"}, "ay": {"type": "number"}, "az": {"type": "number"}},
    "required": ["ax", "ay", "az"],
}


def write_json_mcap(path, t_ns, ax, ay, az, topic="/accel", schema=JSON_SCHEMA,
                    schema_name="waterentry.Accel", extra_topics=(), raw_values=None):
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile="", library="test")
        sid = w.register_schema(schema_name, "jsonschema", json.dumps(schema).encode())
        cid = w.register_channel(topic, "json", sid)
        for name in extra_topics:
            w.register_channel(name, "json", sid)
        for i, t in enumerate(t_ns):
            if raw_values is not None:
                data = raw_values[i]
            else:
                data = json.dumps({"ax": float(ax[i]), "ay": float(ay[i]),
                                   "az": float(az[i])}).encode()
            w.add_message(cid, log_time=int(t), data=data, publish_time=int(t))
        w.finish()


def write_ros2_mcap(path, t_ns, ax, ay, az, topic="/accel"):
    with open(path, "wb") as f:
        w = Ros2Writer(f)
        schema = w.register_msgdef("sensor_msgs/msg/Imu", IMU_MSGDEF)
        for t, x, y, z in zip(t_ns, ax, ay, az):
            t = int(t)
            msg = {"header": {"stamp": {"sec": t // 10**9, "nanosec": t % 10**9},
                              "frame_id": "accel"},
                   "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
                   "orientation_covariance": [-1.0] + [0.0] * 8,
                   "angular_velocity": {"x": 0.0, "y": 0.0, "z": 0.0},
                   "angular_velocity_covariance": [-1.0] + [0.0] * 8,
                   "linear_acceleration": {"x": float(x), "y": float(y), "z": float(z)},
                   "linear_acceleration_covariance": [0.0] * 9}
            w.write_message(topic, schema, msg, log_time=t, publish_time=t)
        w.finish()


def _signal(n=400, fs=10_000.0, seed=0):
    rng = np.random.default_rng(seed)
    t_ns = 2_000_000_000 + np.arange(n, dtype=np.int64) * int(round(1e9 / fs))
    ax, ay, az = rng.normal(0.0, 50.0, (3, n))
    return t_ns, ax, ay, az


@pytest.mark.parametrize("writer", [write_json_mcap, write_ros2_mcap])
def test_round_trip_exact(tmp_path, writer):
    # oracle: the values written; float64 survives JSON repr and CDR exactly
    t_ns, ax, ay, az = _signal()
    p = tmp_path / "a.mcap"
    writer(p, t_ns, ax, ay, az)
    log = read_accel_mcap(p)
    assert log.encoding == ("json" if writer is write_json_mcap else "ros2")
    assert log.message_count == t_ns.size and log.topics == ("/accel",)
    np.testing.assert_array_equal(log.log_time_ns, t_ns)
    np.testing.assert_array_equal(log.ax_ms2, ax)
    np.testing.assert_array_equal(log.ay_ms2, ay)
    np.testing.assert_array_equal(log.az_ms2, az)
    assert log.sample_rate_hz == pytest.approx(10_000.0, rel=1e-12)
    np.testing.assert_allclose(log.channel_g("radial"), ay / 9.80665, rtol=1e-15)
