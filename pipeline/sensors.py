"""Accelerometer logs: MCAP readers, SAE J211 / ISO 6487 CFC filter, peaks.

Readers return canonical data (:class:`AccelLog`): times in seconds from the
MCAP ``log_time`` (ns), specific force ``ax_ms2, ay_ms2, az_ms2`` in m/s^2 in
the sensor frame (x toward the nose, y up in the plane of motion, z completing
a right-handed frame). Each source's field names are mapped to these names in
one place (:data:`FIELD_MAP`), and m/s^2 become g in one place
(:func:`ms2_to_g`, standard gravity 9.80665 m/s^2). The project's channel names
are ``axial`` = sensor x and ``radial`` = sensor y (:data:`CHANNELS`).

Supported encodings (``docs/formats.md``, ``docs/accelerometer.md``):

- ``json``: message encoding ``json``, schema encoding ``jsonschema``,
  messages ``{"ax": .., "ay": .., "az": ..}`` in m/s^2;
- ``ros2``: ROS 2 ``sensor_msgs/msg/Imu`` (message encoding ``cdr``, schema
  encoding ``ros2msg``), ``linear_acceleration`` in m/s^2, decoded by
  mcap-ros2-support.

Every problem with a file raises :class:`pipeline.errors.InputError` with a
one-line message naming the file.

References
----------
.. [1] SAE J211/1, Instrumentation for impact test, Part 1: electronic
   instrumentation, Appendix C (digital CFC filter).
.. [2] ISO 6487, Road vehicles - measurement techniques in impact tests.
"""

from __future__ import annotations

import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline.config import G0
from pipeline.errors import InputError

# --------------------------------------------------------------------------- mapping

#: source encoding -> project field -> path of the value inside a decoded message
FIELD_MAP: dict[str, dict[str, tuple[str, ...]]] = {
    "json": {"ax_ms2": ("ax",), "ay_ms2": ("ay",), "az_ms2": ("az",)},
    "ros2": {"ax_ms2": ("linear_acceleration", "x"),
             "ay_ms2": ("linear_acceleration", "y"),
             "az_ms2": ("linear_acceleration", "z")},
}

#: project channel name -> sensor-frame field
CHANNELS: dict[str, str] = {"axial": "ax_ms2", "radial": "ay_ms2", "lateral": "az_ms2"}

ROS2_IMU = "sensor_msgs/msg/Imu"

#: CFC class -> nominal -3 dB frequency of the forward-backward filter [Hz] (SAE J211)
CFC_CLASSES: dict[int, float] = {60: 100.0, 180: 300.0, 600: 1000.0, 1000: 1650.0}
DEFAULT_CFC = 60
MIN_RATE_PER_CFC = 10.0  # SAE J211: sample rate >= 10 x the CFC number


def ms2_to_g(a_ms2):
    """Specific force in m/s^2 -> g (standard gravity 9.80665 m/s^2). The one conversion."""
    return np.asarray(a_ms2, dtype=float) / G0


# --------------------------------------------------------------------------- reader

@dataclass(frozen=True)
class AccelLog:
    """Canonical accelerometer log (one topic of one MCAP file).

    Attributes
    ----------
    path : Path            the MCAP file
    topic : str            the topic read
    encoding : str         ``"json"`` or ``"ros2"``
    schema_name : str      the schema record's name
    log_time_ns : ndarray  int64, MCAP log_time of each message [ns]
    t_s : ndarray          log_time in seconds (float) [s]
    ax_ms2, ay_ms2, az_ms2 : ndarray   specific force, sensor frame [m/s^2]
    message_count : int    messages on the topic
    topics : tuple[str]    every topic of the file (sorted)
    metadata : dict        MCAP metadata records, name -> {key: value}
    """

    path: Path
    topic: str
    encoding: str
    schema_name: str
    log_time_ns: np.ndarray
    t_s: np.ndarray
    ax_ms2: np.ndarray
    ay_ms2: np.ndarray
    az_ms2: np.ndarray
    message_count: int
    topics: tuple[str, ...]
    metadata: dict = field(default_factory=dict)

    @property
    def sample_rate_hz(self) -> float:
        """Sample rate from the median log_time step [Hz]."""
        return sample_rate_hz(self.log_time_ns)

    def channel_ms2(self, name: str) -> np.ndarray:
        """A project channel (``axial``, ``radial``, ``lateral``) in m/s^2."""
        return getattr(self, CHANNELS[name])

    def channel_g(self, name: str) -> np.ndarray:
        """A project channel (``axial``, ``radial``, ``lateral``) in g."""
        return ms2_to_g(self.channel_ms2(name))


def sample_rate_hz(log_time_ns) -> float:
    """Sample rate [Hz] from the median step of integer nanosecond times."""
    t = np.asarray(log_time_ns, dtype=np.int64)
    if t.size < 2:
        return float("nan")
    return 1e9 / float(np.median(np.diff(t)))


def _read_records(path: Path):
    """All records of an MCAP file in file order (chunks broken up, CRCs checked)."""
    from mcap.stream_reader import StreamReader

    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{path}: accelerometer log not found") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read accelerometer log ({exc.strerror})") from None
    if not data:
        raise InputError(f"{path}: accelerometer log is empty (0 bytes)")
    try:
        return list(StreamReader(io.BytesIO(data), validate_crcs=True).records)
    except Exception as exc:  # any parse failure of a damaged file
        kind = type(exc).__name__
        detail = str(exc).splitlines()[0] if str(exc) else kind
        if kind == "EndOfFile" or "EndOfFile" in detail:
            detail = "the file ends early"
        raise InputError(f"{path}: not a readable MCAP file, truncated or corrupt "
                         f"({kind}: {detail})") from None


def _schema_kind(path: Path, topic: str, channel, schema) -> str:
    """Which of the known encodings a channel uses, or a one-line InputError."""
    enc = channel.message_encoding
    name = schema.name if schema is not None else ""
    s_enc = schema.encoding if schema is not None else ""
    if enc == "json" and s_enc == "jsonschema":
        try:
            doc = json.loads(schema.data.decode("utf-8"))
            props = doc.get("properties", {}) if isinstance(doc, dict) else {}
        except (UnicodeDecodeError, json.JSONDecodeError):
            raise InputError(f"{path}: topic {topic}: jsonschema schema '{name}' is not "
                             f"valid JSON") from None
        missing = [k for k in ("ax", "ay", "az") if k not in props]
        if missing:
            raise InputError(f"{path}: topic {topic}: unknown schema '{name}' (jsonschema "
                             f"without properties {', '.join(missing)}); expected "
                             f"{{ax, ay, az}} in m/s^2 or {ROS2_IMU}")
        return "json"
    if enc == "cdr" and s_enc == "ros2msg" and name == ROS2_IMU:
        return "ros2"
    raise InputError(f"{path}: topic {topic}: unknown schema '{name}' (message encoding "
                     f"'{enc}', schema encoding '{s_enc}'); expected json+jsonschema "
                     f"{{ax, ay, az}} or cdr+ros2msg {ROS2_IMU}")


def _get(obj, keys: tuple[str, ...]):
    for k in keys:
        obj = obj[k] if isinstance(obj, dict) else getattr(obj, k)
    return obj


def read_accel_mcap(path: str | Path, topic: str = "/accel") -> AccelLog:
    """Read one accelerometer topic of an MCAP file into canonical arrays.

    Parameters
    ----------
    path : str or Path
        The MCAP file.
    topic : str
        Topic to read (default ``/accel``).

    Returns
    -------
    AccelLog
        Times from log_time [ns -> s], specific force in m/s^2 (sensor frame).

    Raises
    ------
    InputError
        Missing, empty, truncated or corrupt file; a topic that is not there
        (the message lists the topics that are); an unknown schema; a message
        that does not decode; NaN or infinite values; times that go backwards
        or repeat; no messages on the topic.
    """
    from mcap.records import Channel, Message, Metadata, Schema

    path = Path(path)
    records = _read_records(path)
    schemas = {r.id: r for r in records if isinstance(r, Schema)}
    channels = {r.id: r for r in records if isinstance(r, Channel)}
    metadata = {r.name: dict(r.metadata) for r in records if isinstance(r, Metadata)}
    topics = tuple(sorted({c.topic for c in channels.values()}))
    ids = [c.id for c in channels.values() if c.topic == topic]
    if not ids:
        listed = ", ".join(topics) if topics else "none"
        raise InputError(f"{path}: topic '{topic}' not in the log; topics present: {listed}")
    chan = channels[ids[0]]
    schema = schemas.get(chan.schema_id)
    kind = _schema_kind(path, topic, chan, schema)
    fmap = FIELD_MAP[kind]

    msgs = [r for r in records if isinstance(r, Message) and r.channel_id in ids]
    if not msgs:
        raise InputError(f"{path}: topic '{topic}' holds no messages")
    if kind == "ros2":
        from mcap_ros2.decoder import DecoderFactory
        try:
            decode = DecoderFactory().decoder_for("cdr", schema)
        except Exception as exc:
            raise InputError(f"{path}: topic {topic}: cannot parse the {ROS2_IMU} schema "
                             f"({type(exc).__name__})") from None
    else:
        def decode(data: bytes):
            return json.loads(data.decode("utf-8"))

    n = len(msgs)
    t_ns = np.empty(n, dtype=np.int64)
    vals = {k: np.empty(n, dtype=float) for k in fmap}
    for i, m in enumerate(msgs):
        t_ns[i] = m.log_time
        try:
            obj = decode(m.data)
            for k, keys in fmap.items():
                v = _get(obj, keys)
                if isinstance(v, bool) or not isinstance(v, (int, float)):
                    raise TypeError(f"{'.'.join(keys)} is {type(v).__name__}")
                vals[k][i] = float(v)
        except Exception as exc:
            raise InputError(f"{path}: topic {topic}: message {i} does not decode as "
                             f"{kind} ({type(exc).__name__}: {exc})") from None

    for k, v in vals.items():
        bad = ~np.isfinite(v)
        if bad.any():
            i = int(np.argmax(bad))
            raise InputError(f"{path}: topic {topic}: {int(bad.sum())} NaN or infinite "
                             f"{k.split('_')[0]} values (first at message {i})")
    dt = np.diff(t_ns)
    if (dt < 0).any():
        i = int(np.argmax(dt < 0)) + 1
        raise InputError(f"{path}: topic {topic}: log_time goes backwards at message {i} "
                         f"({t_ns[i - 1]} -> {t_ns[i]} ns)")
    if (dt == 0).any():
        i = int(np.argmax(dt == 0)) + 1
        raise InputError(f"{path}: topic {topic}: log_time repeats at message {i} "
                         f"({t_ns[i]} ns)")
    return AccelLog(path=path, topic=topic, encoding=kind,
                    schema_name=schema.name if schema is not None else "",
                    log_time_ns=t_ns, t_s=t_ns * 1e-9,
                    ax_ms2=vals["ax_ms2"], ay_ms2=vals["ay_ms2"], az_ms2=vals["az_ms2"],
                    message_count=n, topics=topics, metadata=metadata)
