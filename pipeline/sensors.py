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

from pipeline.cfc import (CFC_CLASSES, DEFAULT_CFC, DESIGN_FACTOR, MIN_RATE_PER_CFC,  # noqa: F401
                          cfc_coefficients, cfc_filter, cfc_filter_difference_equation,
                          cfc_gain_db, cfc_padlen, check_cfc)
from pipeline.constants import G0
from pipeline.errors import InputError
from pipeline.onset import Onset, detect_impact_onset  # noqa: F401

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
        detail = (str(exc).strip().splitlines() or [kind])[0]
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

    msgs = [r for r in records if isinstance(r, Message) and r.channel_id in ids]
    if not msgs:
        raise InputError(f"{path}: topic '{topic}' holds no messages")
    t_ns, vals = _decode_messages(path, topic, kind, schema, msgs)
    n = len(msgs)
    _check_samples(path, topic, t_ns, vals)
    return AccelLog(path=path, topic=topic, encoding=kind,
                    schema_name=schema.name if schema is not None else "",
                    log_time_ns=t_ns, t_s=t_ns * 1e-9,
                    ax_ms2=vals["ax_ms2"], ay_ms2=vals["ay_ms2"], az_ms2=vals["az_ms2"],
                    message_count=n, topics=topics, metadata=metadata)


def _decoder(path: Path, topic: str, kind: str, schema):
    if kind == "ros2":
        from mcap_ros2.decoder import DecoderFactory
        try:
            return DecoderFactory().decoder_for("cdr", schema)
        except Exception as exc:
            raise InputError(f"{path}: topic {topic}: cannot parse the {ROS2_IMU} schema "
                             f"({type(exc).__name__})") from None
    return lambda data: json.loads(data.decode("utf-8"))


def _decode_messages(path: Path, topic: str, kind: str, schema, msgs):
    """(log_time [ns], {field: values}) of the topic's messages, one-line errors."""
    decode = _decoder(path, topic, kind, schema)
    fmap = FIELD_MAP[kind]
    n = len(msgs)
    unestimated = 0
    t_ns = np.empty(n, dtype=np.int64)
    vals = {k: np.empty(n, dtype=float) for k in fmap}
    for i, m in enumerate(msgs):
        t_ns[i] = m.log_time
        try:
            obj = decode(m.data)
            if kind == "ros2" and float(obj.linear_acceleration_covariance[0]) == -1.0:
                unestimated += 1  # sensor_msgs/Imu: covariance[0] = -1 means "no estimate"
            for k, keys in fmap.items():
                v = _get(obj, keys)
                if isinstance(v, bool) or not isinstance(v, (int, float)):
                    raise TypeError(f"{'.'.join(keys)} is {type(v).__name__}")
                vals[k][i] = float(v)
        except Exception as exc:
            detail = (str(exc).strip().splitlines() or [""])[0]
            raise InputError(f"{path}: topic {topic}: message {i} does not decode as "
                             f"{kind} ({type(exc).__name__}: {detail})") from None
    if unestimated:
        raise InputError(f"{path}: topic {topic}: {unestimated} of {n} Imu messages mark "
                         f"linear_acceleration as not estimated (covariance[0] = -1)")
    return t_ns, vals


def _check_samples(path: Path, topic: str, t_ns: np.ndarray, vals: dict) -> None:
    """Finite values, strictly increasing log times (one-line errors)."""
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


# --------------------------------------------------------------------------- peaks

def extrema(t_s, y) -> dict:
    """Minimum and maximum of a sampled channel and their times.

    The extreme sample is refined by the parabola through it and its two
    neighbours (value and time), unless it lies at an end of the record.
    Returns ``{"min", "t_min_s", "max", "t_max_s"}``.
    """
    t = np.asarray(t_s, dtype=float)
    y = np.asarray(y, dtype=float)
    out = {}
    for name, i in (("min", int(np.argmin(y))), ("max", int(np.argmax(y)))):
        v, tv = float(y[i]), float(t[i])
        if 0 < i < y.size - 1:
            y0, y1, y2 = y[i - 1], y[i], y[i + 1]
            den = y0 - 2.0 * y1 + y2
            if den != 0.0:
                d = 0.5 * (y0 - y2) / den  # vertex offset in samples, |d| <= 0.5
                v = float(y1 - 0.25 * (y0 - y2) * d)
                tv = float(t[i] + d * 0.5 * (t[i + 1] - t[i - 1]))
        out[name], out[f"t_{name}_s"] = v, tv
    return out


# --------------------------------------------------------------------------- processing

@dataclass(frozen=True)
class AccelResult:
    """A processed log: time from entry, filtered and raw channels in g, summary."""

    t_s: np.ndarray
    filtered_g: dict
    raw_g: dict
    summary: dict

    def columns(self) -> dict:
        """Output table ``t_s, axial_g, radial_g, lateral_g, axial_raw_g, radial_raw_g,
        lateral_raw_g`` (``docs/accelerometer.md``)."""
        cols = {"t_s": self.t_s}
        cols.update({f"{k}_g": v for k, v in self.filtered_g.items()})
        cols.update({f"{k}_raw_g": v for k, v in self.raw_g.items()})
        return cols


def entry_log_time_from_metadata(log: AccelLog) -> int | None:
    """Nominal water-entry time on the log's clock [ns] from the ``waterentry`` metadata."""
    md = log.metadata.get("waterentry", {})
    v = md.get("entry_log_time_ns")
    if v is None:
        return None
    try:
        return int(str(v).strip())
    except ValueError:
        raise InputError(f"{log.path}: metadata waterentry.entry_log_time_ns is not an "
                         f"integer ({v!r})") from None


def _time_base(log: AccelLog, raw: dict, fs: float, entry_log_time_ns, t_in_s: float,
               detect_onset: bool, force_onset: bool) -> tuple[int, dict]:
    """The water entry on the log's clock [ns] and the summary's ``time_base``."""
    if detect_onset:
        try:
            on = detect_impact_onset(log.t_s, raw["axial"], raw["radial"], fs)
        except ValueError as exc:
            raise InputError(f"{log.path}: topic {log.topic}: {exc}") from None
        if on.ambiguous and not force_onset:
            raise InputError(f"{log.path}: topic {log.topic}: ambiguous impact onset at "
                             f"t = {on.t_s:.6g} s ({on.ambiguous}); give the entry log time, "
                             f"or force the onset")
        t0_ns = int(log.log_time_ns[on.index])
        base = {"source": "onset", "entry_log_time_s": t0_ns * 1e-9,
                "detail": "water entry taken as the impact onset detected in the signal"
                          + (" (forced although ambiguous)" if on.ambiguous else ""),
                **on.summary()}
    else:
        if entry_log_time_ns is None:
            entry_log_time_ns = entry_log_time_from_metadata(log)
            origin = "the log's waterentry metadata"
        else:
            origin = "given"
        if entry_log_time_ns is None:
            raise InputError(f"{log.path}: no water-entry time: the log has no 'waterentry' "
                             f"metadata with entry_log_time_ns; give the entry log time or "
                             f"ask for onset detection")
        t0_ns = int(entry_log_time_ns) + int(round(float(t_in_s) * 1e9))
        base = {"source": "run", "entry_log_time_s": t0_ns * 1e-9,
                "nominal_entry_log_time_ns": int(entry_log_time_ns), "t_in_s": float(t_in_s),
                "detail": f"nominal entry from {origin}, shifted by the measured t_in"}
    return t0_ns, base


def process_accel(log: AccelLog, cfc: int = DEFAULT_CFC, entry_log_time_ns: int | None = None,
                  t_in_s: float = 0.0, detect_onset: bool = False,
                  force_onset: bool = False) -> AccelResult:
    """Filter a log, put it on the water-entry time base and summarise its extremes.

    Time base (``summary["time_base"]``):

    - ``run``: ``t = log_time - (entry_log_time + t_in)``, with the nominal
      entry on the log's clock from ``entry_log_time_ns`` (given) or the log's
      ``waterentry`` metadata, and ``t_in_s`` the measured entry moment on the
      cameras' clock (``entry_state.json``; 0 when not measured);
    - ``onset`` (``detect_onset``): the entry is the impact onset found in the
      signal by :func:`pipeline.onset.detect_impact_onset`; an ambiguous onset
      is an error unless ``force_onset`` (then the summary says why it is
      ambiguous). The summary carries the onset's confidence figures.

    Raises
    ------
    InputError
        A class the sample rate cannot carry, a sampling gap, no entry time.
    """
    fs = log.sample_rate_hz
    if log.message_count < 16:
        raise InputError(f"{log.path}: topic {log.topic}: only {log.message_count} messages, "
                         f"too few to filter")
    dt = np.diff(log.log_time_ns)
    med = float(np.median(dt))
    if dt.max() > 1.5 * med:
        i = int(np.argmax(dt))
        raise InputError(f"{log.path}: topic {log.topic}: sampling gap of {dt[i] * 1e-6:.3g} ms "
                         f"at message {i + 1} (nominal step {med * 1e-6:.3g} ms)")
    try:
        check_cfc(cfc, fs)
    except ValueError as exc:
        raise InputError(f"{log.path}: {exc}") from None
    raw = {name: log.channel_g(name) for name in CHANNELS}
    filt = {name: cfc_filter(v, fs, cfc) for name, v in raw.items()}
    t0_ns, base = _time_base(log, raw, fs, entry_log_time_ns, t_in_s, detect_onset, force_onset)
    t = (log.log_time_ns - t0_ns) * 1e-9
    summary = {
        "cfc": int(cfc),
        "f_3db_hz": CFC_CLASSES[cfc],
        "filter": (f"SAE J211 CFC {cfc}: 2-pole Butterworth (design {DESIGN_FACTOR['SAE']} x "
                   f"CFC) forward and backward (scipy.signal.sosfiltfilt), odd extension of "
                   f"{cfc_padlen(cfc, fs, log.message_count)} samples at each end"),
        "sample_rate_hz": fs,
        "message_count": int(log.message_count),
        "topic": log.topic,
        "topics": list(log.topics),
        "encoding": log.encoding,
        "schema": log.schema_name,
        "time_base": base,
        "t_start_s": float(t[0]),
        "t_end_s": float(t[-1]),
    }
    for name in CHANNELS:
        for kind, series in (("", filt[name]), ("raw_", raw[name])):
            e = extrema(t, series)
            summary[f"min_{kind}{name}_g"] = e["min"]
            summary[f"min_{kind}{name}_time_s"] = e["t_min_s"]
            summary[f"max_{kind}{name}_g"] = e["max"]
            summary[f"max_{kind}{name}_time_s"] = e["t_max_s"]
        lo, hi = summary[f"min_{name}_g"], summary[f"max_{name}_g"]
        pk = "min" if abs(lo) >= abs(hi) else "max"
        summary[f"peak_{name}_g"] = summary[f"{pk}_{name}_g"]
        summary[f"peak_{name}_time_s"] = summary[f"{pk}_{name}_time_s"]
    return AccelResult(t_s=t, filtered_g=filt, raw_g=raw, summary=summary)
