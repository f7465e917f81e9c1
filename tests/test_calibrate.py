"""`waterentry calibrate` on board images drawn through a known lens.

Oracle: pipeline.synth.rig, a pinhole camera with barrel distortion (k1 =
-0.25, k2 = 0.08), turned 12 deg in yaw, 5 deg in tilt and 2 deg in roll
against the trajectory plane (a 65 deg lens at 4 m), whose board images are
area-sampled 4 x 4 per pixel. Targets from the rig issue: reprojection RMS <
0.2 px; world errors below one pixel's worth of the local scale.
"""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from conftest import camera_section, run_toml
from pipeline.cli import main
from pipeline.synth.rig import look_at_plane, write_board_set
from pipeline.vision.calibrate import (Board, find_corners, load_calibration,
                                       rectified_view)

W, H = 640, 480
COLS, ROWS, SQUARE = 9, 6, 30.0
PLANE_SQUARE, ORIGIN = 150.0, (300.0, 200.0)
RUN_TOML = run_toml("rig", {"camera.onshore": camera_section(
    "onshore.mp4", 1000, 10, 8.0, [0, 480], 0.0, -0.2, travel=None)})


def rig_camera():
    return look_at_plane(W, H, 65.0, target_mm=(1500.0, 900.0), distance_mm=4000.0,
                         yaw_deg=12.0, tilt_deg=5.0, roll_deg=2.0,
                         dist=(-0.25, 0.08, 0.0, 0.0, 0.0))


@pytest.fixture(scope="module")
def board_set(tmp_path_factory):
    root = tmp_path_factory.mktemp("rig")
    (root / "run.toml").write_text(RUN_TOML)
    files = write_board_set(root / "boards", rig_camera(), COLS, ROWS, SQUARE, 12, seed=3,
                            plane_square_mm=PLANE_SQUARE, plane_origin_mm=ORIGIN)
    return root, files


def _calibrate(root, views, plane, *extra):
    return main(["calibrate", *map(str, views), "--run", str(root / "run.toml"), "--camera",
                 "onshore", "--board", f"{COLS}x{ROWS}", "--square-mm", str(SQUARE),
                 "--plane", str(plane), "--plane-square-mm", str(PLANE_SQUARE),
                 "--plane-origin-mm", f"{ORIGIN[0]},{ORIGIN[1]}", "--quiet", *extra])


def test_calibration_recovers_lens_and_plane(board_set, capsys):
    root, files = board_set
    assert _calibrate(root, files["views"], files["plane"]) == 0
    out = capsys.readouterr().out
    assert '[camera.onshore] calibration = "calibration/onshore.json"' in out
    cal, doc = load_calibration(root / "calibration" / "onshore.json")
    cam = rig_camera()
    assert doc["reprojection_rms_px"] < 0.2
    assert doc["n_views"] == 12 and len(doc["per_view_rms_px"]) == 12
    assert doc["coverage"] >= 0.5
    assert doc["plane"]["reprojection_rms_px"] < 0.2
    assert doc["warnings"] == []
    np.testing.assert_allclose(cal.k[0, 0], cam.k[0, 0], rtol=0.01)
    np.testing.assert_allclose(cal.dist[:2], cam.dist[:2], atol=0.01)
    # world millimetres over the whole frame against the rig's own ray casting
    uu, vv = np.meshgrid(np.linspace(2, W - 3, 25), np.linspace(2, H - 3, 19))
    uv = np.column_stack([uu.ravel(), vv.ravel()])
    err = np.hypot(*(cal.image_to_plane(uv) - cam.plane_points(uv)).T)
    px = err / cam.local_scale_mm_per_px(uv)
    assert np.sqrt(np.mean(px ** 2)) < 0.5 and px.max() < 1.0
    # and back: plane -> image
    back = cal.plane_to_image(cam.plane_points(uv))
    assert np.sqrt(np.mean(np.sum((back - uv) ** 2, axis=1))) < 0.5


def test_rectified_view_is_orthographic(board_set, tmp_path):
    root, files = board_set
    out = tmp_path / "cal.json"
    assert _calibrate(root, files["views"], files["plane"], "--out", str(out)) == 0
    cal, _ = load_calibration(out)
    rv = rectified_view(cal)
    img = cv2.imread(str(files["plane"]), cv2.IMREAD_GRAYSCALE)
    rect = rv.rectify(img)
    assert rect.shape == (rv.height, rv.width)
    c = find_corners(rect, Board(COLS, ROWS, PLANE_SQUARE))
    assert c is not None
    xy = np.column_stack([(c[:, 0] - rv.origin_px[0]) * rv.mm_per_px,
                          (rv.origin_px[1] - c[:, 1]) * rv.mm_per_px])
    # the board's corners lie on the world grid of the plane board
    gx = (xy[:, 0] - ORIGIN[0]) / PLANE_SQUARE
    gy = (xy[:, 1] - ORIGIN[1]) / PLANE_SQUARE
    off = np.hypot(gx - np.rint(gx), gy - np.rint(gy)) * PLANE_SQUARE / rv.mm_per_px
    assert np.sqrt(np.mean(off ** 2)) < 0.5
    assert set(np.rint(gx).astype(int)) == set(range(COLS))
    assert set(np.rint(gy).astype(int)) == set(range(ROWS))
    # every rectified pixel is inside the camera's frame
    assert rv.map_u.min() >= 0 and rv.map_u.max() <= W - 1
    assert rv.map_v.min() >= 0 and rv.map_v.max() <= H - 1


def test_views_from_a_video(board_set, tmp_path, capsys):
    root, files = board_set
    video = tmp_path / "boards.avi"
    vw = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (W, H), True)
    blank = np.full((H, W, 3), 110, np.uint8)
    for p in files["views"]:
        img = cv2.cvtColor(cv2.imread(str(p), cv2.IMREAD_GRAYSCALE), cv2.COLOR_GRAY2BGR)
        for frame in (img, img, blank):
            vw.write(frame)
    vw.release()
    out = tmp_path / "cal.json"
    assert _calibrate(root, [video], files["plane"], "--out", str(out)) == 0
    doc = json.loads(out.read_text())
    assert doc["reprojection_rms_px"] < 0.2 and doc["n_views"] >= 8
    assert all("#" in v for v in doc["sources"]["views"])


def test_quality_gates_refuse_unless_forced(board_set, tmp_path, capsys):
    root, files = board_set
    out = tmp_path / "few.json"
    assert _calibrate(root, files["views"][:5], files["plane"], "--out", str(out)) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "usable views" in err and "--force" in err
    assert not out.exists()
    assert _calibrate(root, files["views"][:5], files["plane"], "--out", str(out),
                      "--force") == 0
    doc = json.loads(out.read_text())
    assert any("usable views" in w for w in doc["warnings"])
    assert "warning" in capsys.readouterr().err


def test_bad_inputs_are_one_line_errors(board_set, tmp_path, capsys):
    root, files = board_set
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((H, W), 120, np.uint8))
    notimg = tmp_path / "text.png"
    notimg.write_text("not an image")
    notboard = tmp_path / "grey.avi"
    vw = cv2.VideoWriter(str(notboard), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (W, H), True)
    for _ in range(5):
        vw.write(np.full((H, W, 3), 90, np.uint8))
    vw.release()
    views = list(files["views"])
    cases = [
        ([*views, blank], files["plane"], "blank.png"),
        ([*views, notimg], files["plane"], "text.png"),
        ([*views, tmp_path / "missing.png"], files["plane"], "missing.png"),
        ([notboard], files["plane"], "grey.avi"),
        (views, blank, "blank.png"),
    ]
    for v, plane, name in cases:
        out = tmp_path / "x.json"
        rc = _calibrate(root, v, plane, "--out", str(out))
        err = capsys.readouterr().err
        assert rc == 2, name
        assert len(err.strip().splitlines()) == 1 and name in err and "Traceback" not in err
        assert not out.exists()
    rc = main(["calibrate", str(views[0]), "--run", str(root / "run.toml"), "--camera",
               "onshore", "--board", "9by6", "--square-mm", "30", "--plane", str(blank)])
    assert rc == 2 and "--board" in capsys.readouterr().err
    rc = main(["calibrate", str(views[0]), "--run", str(root / "run.toml"), "--camera",
               "nope", "--board", "9x6", "--square-mm", "30", "--plane", str(blank)])
    assert rc == 2 and "camera.nope" in capsys.readouterr().err
