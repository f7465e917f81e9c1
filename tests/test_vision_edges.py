"""The vision package's edges: its own camera model, no configuration types, no
CLI words, and the track-level length check of the on-shore path."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from pipeline.errors import InputError
from pipeline.model.geometry import Shape
from pipeline.vision import CameraModel, track_video
from pipeline.vision.body import Detection
from pipeline.vision.tracker import TRACKER, flag_track

VISION = Path(__file__).resolve().parents[1] / "pipeline" / "vision"


def _imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return out


def test_vision_reads_no_configuration_and_no_stage():
    for path in sorted(VISION.glob("*.py")):
        mods = _imports(path)
        assert not any(m == "pipeline.config" or m.startswith("pipeline.stages")
                       or m.startswith("pipeline.commands") for m in mods), path.name


def test_camera_model_from_its_name_and_shape():
    cam = CameraModel("underwater", 2.5, (10.0, 500.0), -100.0, 1000.0, 0.0, 5, 1,
                      Shape.paper(2.0), 1.08)
    assert cam.under_water and cam.medium == "water"
    assert cam.length_m == 2.0 and cam.cg_fraction == pytest.approx(0.54)
    # the surface 40 px above the origin row: the body is seen below it
    assert cam.usable_rows(1024) == (540.0, 1023.5)
    assert np.allclose(cam.px_to_mm(np.array([12.0, 496.0])), [5.0, 10.0])
    shore = CameraModel("onshore", 2.5, (10.0, 500.0), -100.0, 1000.0, 0.0, 5, 1,
                        Shape.paper(2.0), 1.08)
    assert not shore.under_water and shore.usable_rows(1024) == (-0.5, 540.0)


def test_sample_every_below_one_is_refused_in_library_words(tmp_path):
    cam = CameraModel("onshore", 2.5, (0.0, 0.0), 0.0, 1000.0, 0.0, 0, 1, Shape.paper(2.0), 1.08)
    with pytest.raises(InputError, match=r"^sample_every must be >= 1, got 0$"):
        track_video(tmp_path / "none.mp4", cam)


def _det(length_px: float, ok: bool = True) -> Detection:
    return Detection(head_px=np.array([length_px, 0.0]), tail_px=np.zeros(2), ok=ok,
                     reason="" if ok else "partly_visible", length_px=length_px)


def test_a_length_off_the_track_median_is_not_ok():
    # a rigid body: 276 px in every frame; one row 3.5 px long, one 2.9 px short
    lens = [276.0, 276.2, 275.8, 276.1, 275.9, 279.5, 273.1]
    dets = [(k, _det(x)) for k, x in enumerate(lens)] + [(7, _det(250.0, ok=False))]
    assert flag_track(dets) == 1
    assert [d.ok for _, d in dets] == [True] * 5 + [False, True, False]
    assert dets[5][1].reason == "length_mismatch" and dets[7][1].reason == "partly_visible"


def test_too_few_whole_rows_have_no_median_to_compare_with():
    dets = [(k, _det(x)) for k, x in enumerate([276.0, 290.0, 260.0])]
    assert TRACKER.length_min_rows > 3
    assert flag_track(dets) == 0 and all(d.ok for _, d in dets)
