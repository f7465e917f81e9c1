"""The under-water tracker on scenes of :mod:`uw_scenes` (a renderer of their own).

Dense bubble wakes along the rear body and behind the stern, light rays,
marine snow, other water colours, a pitch-over through the vertical with the
body coming in through the top border, a close-up leaving through a border
with an air cavity round the nose, FFV1 with strong noise. Oracle: the
poses the scenes are drawn at.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import uw_scenes  # noqa: E402

_CACHE: dict = {}


def _tracked(name: str, tmp_path_factory) -> tuple[pd.DataFrame, pd.DataFrame]:
    if name not in _CACHE:
        folder = tmp_path_factory.mktemp(name)
        truth = uw_scenes.write_scene(folder, uw_scenes.SCENES[name])
        out = folder / "track.csv"
        r = subprocess.run([sys.executable, "-m", "pipeline.cli", "track",
                            str(folder / "underwater.avi"), "--run", str(folder / "run.toml"),
                            "--camera", "underwater", "--every", "1", "--out", str(out),
                            "--quiet"], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        _CACHE[name] = (pd.read_csv(out), truth)
    return _CACHE[name]


def _errors(df: pd.DataFrame, truth: pd.DataFrame):
    T = truth.set_index("frame").loc[df["frame"]].reset_index()
    eh = np.hypot(df.head_u_px - T.hu, df.head_v_px - T.hv).to_numpy()
    et = np.hypot(df.tail_u_px - T.tu, df.tail_v_px - T.tv).to_numpy()
    return eh, et, T["full"].to_numpy(bool)


@pytest.mark.parametrize("name", ["pitch", "ffv1"])
def test_an_end_in_view_is_never_called_partly_visible(name, tmp_path_factory):
    # with the whole outline in view an end whose edges are hidden by the
    # wake is `end_hidden`, not `partly_visible` (the body is all in view);
    # the other end and the known length still place the CG
    df, truth = _tracked(name, tmp_path_factory)
    _, _, full = _errors(df, truth)
    reason = df["reason"].astype("string").fillna("").to_numpy(str)
    assert full.sum() >= 20
    assert not np.any(full & (reason == "partly_visible")), df[full][["frame", "reason"]]
    hidden = reason == "end_hidden"
    assert hidden.any()
    cg_from = df["cg_from"].astype("string").fillna("").to_numpy(str)
    assert np.all(np.isin(cg_from[hidden], ["nose_and_length", "tail_and_length"]))
    assert np.all(df["ok"].to_numpy()[hidden] == 0)


@pytest.mark.parametrize("name", ["closeup", "pitch"])
def test_no_wrong_ok(name, tmp_path_factory):
    # what is flagged ok is right: no end more than 3 px off
    df, truth = _tracked(name, tmp_path_factory)
    eh, et, _ = _errors(df, truth)
    ok = df["ok"].to_numpy() == 1
    # enough ok rows for the check to mean something: 14 in the pitch scene
    # (15 before the tail check made one row without a stern face, its
    # widths narrower than the rows with one, end_hidden: 1.4 px off)
    assert ok.sum() >= 14
    assert np.all(eh[ok] < 3.0) and np.all(et[ok] < 3.0)


def test_close_up_ends_within_target(tmp_path_factory):
    # the body 80 % of the frame width, an air cavity round the nose: head
    # and tail < 1 px RMS on the frames with the whole body in view
    df, truth = _tracked("closeup", tmp_path_factory)
    eh, et, full = _errors(df, truth)
    m = full & np.isfinite(eh)
    assert m.sum() >= 25
    assert np.sqrt(np.mean(eh[m] ** 2)) < 1.0 and np.sqrt(np.mean(et[m] ** 2)) < 1.0


@pytest.mark.xfail(strict=True, reason="not met: dense wakes along the body hide the stern "
                   "outline and pull the axis; the close-up's nose near the border "
                   "(docs/tracking.md, under water, limits)")
@pytest.mark.parametrize("name", ["wake", "ffv1", "pitch", "closeup"])
def test_targets_with_dense_wakes(name, tmp_path_factory):
    df, truth = _tracked(name, tmp_path_factory)
    eh, et, full = _errors(df, truth)
    ok = df["ok"].to_numpy() == 1
    assert ok[full].mean() >= 0.98
    assert np.all(eh[ok] < 3.0) and np.all(et[ok] < 3.0)
    assert np.sqrt(np.mean(eh[ok] ** 2)) < 1.0 and np.sqrt(np.mean(et[ok] ** 2)) < 1.0
