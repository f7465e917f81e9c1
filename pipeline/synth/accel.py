"""Synthetic accelerometer log: specific force from the truth, noise, ringing.

The clean signal is the specific force at the sensor station computed from the
truth kinematics (:meth:`pipeline.synth.kinematics.Truth.specific_force`), in
the sensor frame (x toward the nose, y up in the plane of motion, z completing
a right-handed frame). The "measured" signal adds white noise and a
structural ringing: damped sines of 3-5 kHz excited at the water entry, which
a CFC 60..600 filter removes. The lateral channel z holds noise only.

Clock: ``log_time`` [ns] = ``ENTRY_LOG_TIME_NS + round(t * 1e9)`` with t [s]
from the water entry, i.e. the entry is at exactly 1 s of log time.

Writers:
- :func:`write_accel_mcap_json`: topic ``/accel``, message encoding ``json``,
  schema encoding ``jsonschema``, messages ``{"ax":..,"ay":..,"az":..}`` m/s^2;
- :func:`write_accel_mcap_ros2`: ROS 2 ``sensor_msgs/msg/Imu`` (CDR, schema
  encoding ``ros2msg``) via mcap-ros2-support; ``linear_acceleration`` m/s^2,
  ``angular_velocity`` rad/s (z: minus the slope rate), no orientation
  estimate (orientation_covariance[0] = -1).
Both write one metadata record ``waterentry`` (synthetic flag, entry log time).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.constants import G0
from pipeline.ioutil import atomic_path
from pipeline.synth.scenarios import Scenario

ENTRY_LOG_TIME_NS = 1_000_000_000

ACCEL_JSON_SCHEMA = {
    "title": "waterentry accelerometer sample",
    "description": "specific force in the sensor frame (x toward the nose, y up in the plane "
                   "of motion, z completing a right-handed frame)",
    "type": "object",
    "properties": {
        "ax": {"type": "number", "description": "m/s^2"},
        "ay": {"type": "number", "description": "m/s^2"},
        "az": {"type": "number", "description": "m/s^2"},
    },
    "required": ["ax", "ay", "az"],
}

IMU_MSGDEF = """\
std_msgs/Header header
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


@dataclass(frozen=True)
class AccelSignal:
    t_s: np.ndarray          # time from entry [s]
    clean_ms2: np.ndarray    # (n, 2): true axial, radial specific force [m/s^2]
    meas_ms2: np.ndarray     # (n, 3): ax, ay, az as logged [m/s^2]
    omega_rads: np.ndarray   # slope rate [rad/s]

    @property
    def log_time_ns(self) -> np.ndarray:
        return ENTRY_LOG_TIME_NS + np.round(self.t_s * 1e9).astype(np.int64)


def accel_signal(sc: Scenario) -> AccelSignal:
    """Sample the accelerometer at ``sc.accel_rate_hz`` over ``sc.accel_window_s``."""
    t0, t1 = sc.accel_window_s
    n = int(round((t1 - t0) * sc.accel_rate_hz)) + 1
    k = np.arange(n)
    t = t0 + k / sc.accel_rate_hz
    along, across = sc.truth.specific_force(t, sc.sensor_from_tail_m)
    rng = np.random.default_rng([sc.seed, 4242])
    sig = sc.accel_noise_g * G0
    meas = np.empty((n, 3))
    ring = np.zeros(n)
    after = t >= 0.0
    for f_hz, amp_g, decay_s in sc.ringing:
        ph = rng.uniform(0, 2 * math.pi)
        # damped structural mode excited by the slam at entry
        ring += np.where(after, amp_g * G0 * np.exp(-np.maximum(t, 0) / decay_s)
                         * np.sin(2 * math.pi * f_hz * t + ph), 0.0)
    meas[:, 0] = along + 0.6 * ring + sig * rng.standard_normal(n)
    meas[:, 1] = across + ring + sig * rng.standard_normal(n)
    meas[:, 2] = 0.3 * ring + sig * rng.standard_normal(n)
    omega = sc.truth.state(t)["omega"]
    return AccelSignal(t, np.column_stack([along, across]), meas, omega)


def true_peaks(sc: Scenario, sig: AccelSignal, window_s: tuple[float, float] = (0.0, 0.16)) -> dict:
    """Truth/accel.json content: the extreme (largest magnitude, signed) of the clean
    axial and radial specific force after entry, and when it happens."""
    sel = (sig.t_s >= window_s[0]) & (sig.t_s <= window_s[1])
    out = {
        "sensor_from_tail_m": sc.sensor_from_tail_m,
        "sample_rate_hz": sc.accel_rate_hz,
        "entry_log_time_ns": ENTRY_LOG_TIME_NS,
        "window_s": list(window_s),
        "units": "g (standard gravity 9.80665 m/s^2); times in s from the water entry",
    }
    for j, name in enumerate(("axial", "radial")):
        x = sig.clean_ms2[sel, j]
        tt = sig.t_s[sel]
        i = int(np.argmax(np.abs(x)))
        out[f"peak_{name}_g"] = round(float(x[i] / G0), 6)
        out[f"peak_{name}_time_s"] = round(float(tt[i]), 6)
        out[f"min_{name}_g"] = round(float(x.min() / G0), 6)
        out[f"min_{name}_time_s"] = round(float(tt[int(np.argmin(x))]), 6)
        out[f"max_{name}_g"] = round(float(x.max() / G0), 6)
        out[f"max_{name}_time_s"] = round(float(tt[int(np.argmax(x))]), 6)
    out["noise_g"] = sc.accel_noise_g
    out["ringing"] = [{"frequency_hz": round(f, 3), "amplitude_g": round(a, 4), "decay_s": d}
                      for f, a, d in sc.ringing]
    return out


def _metadata(sc: Scenario) -> dict[str, str]:
    return {"synthetic": "true", "scenario": sc.name, "seed": str(sc.seed),
            "entry_log_time_ns": str(ENTRY_LOG_TIME_NS),
            "frame": "x toward the nose, y up in the plane of motion, z right-handed"}


def write_accel_mcap_json(path, log_time_ns, a_ms2, topic: str = "/accel",
                          metadata: dict[str, str] | None = None) -> None:
    """JSON-encoded MCAP accelerometer log, written atomically.

    ``a_ms2``: (n, 3) specific force [m/s^2]; ``log_time_ns``: (n,) int."""
    from mcap.writer import CompressionType, Writer

    a_ms2 = np.asarray(a_ms2, float)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile="", library="waterentry synth")
        sid = w.register_schema(name="waterentry/Accel", encoding="jsonschema",
                                data=json.dumps(ACCEL_JSON_SCHEMA).encode())
        cid = w.register_channel(topic=topic, message_encoding="json", schema_id=sid)
        if metadata:
            w.add_metadata("waterentry", metadata)
        for i, (ln, a) in enumerate(zip(np.asarray(log_time_ns, np.int64), a_ms2)):
            data = json.dumps({"ax": round(float(a[0]), 5), "ay": round(float(a[1]), 5),
                               "az": round(float(a[2]), 5)}).encode()
            w.add_message(cid, log_time=int(ln), data=data, publish_time=int(ln), sequence=i)
        w.finish()


def write_accel_mcap_ros2(path, log_time_ns, a_ms2, omega_z_rads=None, topic: str = "/accel",
                          frame_id: str = "accel", metadata: dict[str, str] | None = None) -> None:
    """ROS 2 ``sensor_msgs/msg/Imu`` MCAP log (mcap-ros2-support), written atomically."""
    from mcap_ros2.writer import Writer

    a_ms2 = np.asarray(a_ms2, float)
    n = len(a_ms2)
    wz = np.zeros(n) if omega_z_rads is None else np.asarray(omega_z_rads, float)
    no_est = [-1.0] + [0.0] * 8
    var_a = [0.0] * 9
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        w = Writer(f)
        schema = w.register_msgdef("sensor_msgs/msg/Imu", IMU_MSGDEF)
        if metadata:
            w.add_metadata("waterentry", metadata)
        for i, ln in enumerate(np.asarray(log_time_ns, np.int64)):
            ln = int(ln)
            msg = {
                "header": {"stamp": {"sec": ln // 1_000_000_000, "nanosec": ln % 1_000_000_000},
                           "frame_id": frame_id},
                "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
                "orientation_covariance": no_est,
                "angular_velocity": {"x": 0.0, "y": 0.0, "z": float(wz[i])},
                "angular_velocity_covariance": var_a,
                "linear_acceleration": {"x": float(a_ms2[i, 0]), "y": float(a_ms2[i, 1]),
                                        "z": float(a_ms2[i, 2])},
                "linear_acceleration_covariance": var_a,
            }
            w.write_message(topic, schema, msg, log_time=ln, publish_time=ln, sequence=i)
        w.finish()


def write_accel(sc: Scenario, path: Path, fmt: str = "json", topic: str = "/accel") -> AccelSignal:
    """Write the scenario's accelerometer log; returns the signal."""
    sig = accel_signal(sc)
    md = _metadata(sc)
    if fmt == "json":
        write_accel_mcap_json(path, sig.log_time_ns, sig.meas_ms2, topic, md)
    elif fmt == "ros2":
        # body z = e_x x e_y points out of the plane; theta grows clockwise about it
        write_accel_mcap_ros2(path, sig.log_time_ns, sig.meas_ms2, -sig.omega_rads, topic,
                              metadata=md)
    else:
        raise ValueError(f"unknown accelerometer format {fmt!r}")
    return sig
