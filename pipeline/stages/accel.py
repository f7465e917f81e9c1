"""Stage accel: the accelerometer log -> accel.csv and accel_summary.json.

Reads the run's accelerometer topic, applies the SAE J211 CFC filter and puts
the time on the water-entry base (:mod:`pipeline.sensors`): the log's nominal
entry time shifted by the measured ``t_in_s`` of the on-shore regression (0
for a published state). ``waterentry accel`` calls :func:`process` as the
stage does; :func:`filter_class` is the one place the filter class is chosen.
"""

from __future__ import annotations

from pathlib import Path

from pipeline.config import RunConfig
from pipeline.ioutil import write_csv, write_json
from pipeline.sensors import (DEFAULT_CFC, entry_log_time_from_metadata, process_accel,
                              read_accel_mcap)
from pipeline.stages import catalog as C
from pipeline.stages.runner import Stage, clean_json

DEFAULT_TOPIC = "/accel"


def filter_class(cfg: RunConfig, cfc: int | None = None) -> int:
    """CFC of the run: ``cfc`` when given, else [accelerometer] cfc, else the reader's default."""
    if cfc:
        return int(cfc)
    acc = cfg.accelerometer
    return acc.cfc if acc is not None and acc.cfc else DEFAULT_CFC


def process(cfg: RunConfig, mcap: Path, t_in_s: float = 0.0, cfc: int | None = None,
            topic: str | None = None, entry_log_time_ns: int | None = None,
            detect_onset: bool = False, force_onset: bool = False):
    """A log of the run -> (accel.csv DataFrame, summary mapping)."""
    import pandas as pd

    acc = cfg.accelerometer
    topic = topic or (acc.topic if acc is not None else DEFAULT_TOPIC)
    log = read_accel_mcap(mcap, topic)
    if (entry_log_time_ns is None and not detect_onset and acc is not None
            and entry_log_time_from_metadata(log) is None):
        entry_log_time_ns = acc.entry_log_time_ns  # run.toml's, where the log has none
    res = process_accel(log, filter_class(cfg, cfc), entry_log_time_ns=entry_log_time_ns,
                        t_in_s=t_in_s, detect_onset=detect_onset, force_onset=force_onset)
    summary = dict(res.summary)
    summary["mcap"] = C.rel_to_run(cfg, mcap)
    summary["run"] = cfg.name
    if acc is not None:
        summary["sensor_from_tail_m"] = acc.sensor_from_tail_m
    return pd.DataFrame(res.columns()), clean_json(summary)


def write(out_csv: Path, out_summary: Path, table, summary: dict) -> None:
    write_csv(out_csv, table)
    write_json(out_summary, summary)


def stages(cfg: RunConfig, paths: C.Paths, opts) -> list[Stage]:
    acc = cfg.accelerometer
    if acc is None:
        return []
    es_json, out, summary = paths.p(C.ENTRY_STATE), paths.p(C.ACCEL), paths.p(C.ACCEL_SUMMARY)

    def run():
        es = C.read_entry_state(paths)
        mcap = C.require_file(acc.mcap, "[accelerometer] mcap")
        if acc.time_base == "onset":  # the log's clock is not the cameras': find the entry
            write(out, summary, *process(cfg, mcap, 0.0, opts.cfc, detect_onset=True))
        else:
            write(out, summary, *process(cfg, mcap, C.track_shift_s(es), opts.cfc))
    return [Stage(
        "accel", {"mcap": acc.mcap, "entry_state": es_json},
        {"accelerometer": {"mcap": C.rel_to_run(cfg, acc.mcap), "topic": acc.topic,
                           "sensor_from_tail_m": acc.sensor_from_tail_m,
                           "cfc": filter_class(cfg, opts.cfc), "time_base": acc.time_base,
                           "entry_log_time_ns": acc.entry_log_time_ns}},
        ["pipeline.sensors", "pipeline.cfc", "pipeline.onset", *C.STAGE_CODE], {"accel": out, "summary": summary}, run)]
