"""Camera calibration: lens, distortion and the trajectory plane, with OpenCV.

A camera on a test range is a pinhole with a distorted lens, neither square to
the trajectory plane nor level. This module turns images of a chessboard into
the map from image pixels to millimetres of that plane, and an orthographic
*rectified* view of the plane in which the tracker works unchanged:

1. **Corners** of a board with ``cols`` x ``rows`` inner corners:
   ``cv2.findChessboardCornersSB`` (sub-pixel by itself), else
   ``cv2.findChessboardCorners`` refined by ``cv2.cornerSubPix``.
2. **Intrinsics** from views of the board moved around in front of the
   camera (images, or frames of a video picked for coverage and sharpness):
   ``cv2.calibrateCameraExtended`` with k3 fixed at 0 (``CALIB_FIX_K3``: with
   an ordinary lens a free k3 trades against k1); overall and per-view
   reprojection RMS; the fraction of the frame the corners covered.
3. **The plane** from one image of the board lying in the trajectory plane:
   its inner corner nearest the image's bottom-left is the world origin
   (``plane_origin_mm``), x along the board towards the image's right, y up.
   The corners are undistorted (``cv2.undistortPoints`` with termination
   criteria, to 1e-9) and a homography maps plane millimetres to normalised
   image coordinates; ``cv2.solvePnP`` (``SOLVEPNP_IPPE``, made for planar
   targets) gives the pose for the record.
4. **Rectified view** (:func:`rectified_view`): plane millimetres on a
   square grid at the local scale of the image centre, cut to the largest
   axis-aligned rectangle that the camera sees entirely, and the two maps
   that ``cv2.remap`` needs to resample each frame onto it (computed once).

Quality gates (:func:`quality_problems`): fewer than 8 usable views, an RMS
above 0.5 px, or corners covering less than half of the frame.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from pipeline.errors import InputError
from pipeline.progress import Progress

UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
MIN_VIEWS = 8
MAX_RMS_PX = 0.5
MIN_COVERAGE = 0.5
COVERAGE_GRID = 32        # the frame is judged on a 32 x 32 grid of cells
FORMAT = "waterentry camera calibration 1"


class CalibrationError(InputError):
    """A calibration input or result that cannot be used (one line)."""


class QualityError(CalibrationError):
    """A calibration that fails a quality gate (it may still be accepted, forced)."""


@dataclass(frozen=True)
class Board:
    """A chessboard: ``cols`` x ``rows`` INNER corners, squares of ``square_mm``."""

    cols: int
    rows: int
    square_mm: float

    def __post_init__(self):
        if self.cols < 3 or self.rows < 3 or self.cols == self.rows:
            raise CalibrationError(f"board {self.cols}x{self.rows}: needs at least 3 x 3 inner "
                                   f"corners and an unequal count (so its orientation is known)")
        if not self.square_mm > 0:
            raise CalibrationError(f"square size must be > 0 mm, got {self.square_mm}")

    def object_points(self) -> np.ndarray:
        """Corners in board millimetres in the detector's order (row-major), (N, 3)."""
        j, i = np.mgrid[0:self.rows, 0:self.cols]
        return np.column_stack([i.ravel() * self.square_mm, j.ravel() * self.square_mm,
                                np.zeros(i.size)]).astype(np.float32)


def to_gray(img: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if img.ndim == 3 else img


def find_corners(gray: np.ndarray, board: Board) -> np.ndarray | None:
    """Sub-pixel inner corners (N, 2) in the detector's row-major order, or None."""
    size = (board.cols, board.rows)
    ok, c = cv2.findChessboardCornersSB(
        gray, size, flags=cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY)
    if ok and c is not None and len(c) == board.cols * board.rows:
        return c.reshape(-1, 2).astype(np.float64)
    ok, c = cv2.findChessboardCorners(gray, size, flags=cv2.CALIB_CB_ADAPTIVE_THRESH
                                      | cv2.CALIB_CB_NORMALIZE_IMAGE)
    if not ok or c is None:
        return None
    c = cv2.cornerSubPix(gray, c, (5, 5), (-1, -1),
                         (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 50, 1e-4))
    return c.reshape(-1, 2).astype(np.float64)


def sharpness(gray: np.ndarray, corners: np.ndarray) -> float:
    """Variance of the Laplacian inside the corners' bounding box (higher: sharper)."""
    x0, y0 = np.floor(corners.min(axis=0)).astype(int)
    x1, y1 = np.ceil(corners.max(axis=0)).astype(int) + 1
    roi = gray[max(y0, 0):y1, max(x0, 0):x1]
    return float(cv2.Laplacian(roi, cv2.CV_64F).var()) if roi.size else 0.0


def coverage_mask(corners_list, image_size) -> np.ndarray:
    """Cells of a COVERAGE_GRID x COVERAGE_GRID grid inside any view's board outline."""
    w, h = image_size
    mask = np.zeros((COVERAGE_GRID, COVERAGE_GRID), np.uint8)
    for c in corners_list:
        hull = cv2.convexHull((c * [COVERAGE_GRID / w, COVERAGE_GRID / h]).astype(np.float32))
        cv2.fillConvexPoly(mask, np.rint(hull).astype(np.int32), 1)
    return mask


def coverage(corners_list, image_size) -> float:
    """Fraction of the frame inside the board outline of at least one view."""
    return float(coverage_mask(corners_list, image_size).mean()) if corners_list else 0.0


def pick_views(found: list[tuple[str, np.ndarray, float]], image_size,
               max_views: int = 30) -> list[tuple[str, np.ndarray, float]]:
    """Greedy choice among many candidate views (a video): each next view adds the
    most new frame cells, sharpness breaking ties; views adding nothing are
    kept only while fewer than MIN_VIEWS are chosen."""
    chosen: list = []
    covered = np.zeros((COVERAGE_GRID, COVERAGE_GRID), bool)
    rest = list(found)
    while rest and len(chosen) < max_views:
        gains = [(int((coverage_mask([c], image_size).astype(bool) & ~covered).sum()), s, k)
                 for k, (_, c, s) in enumerate(rest)]
        gain, _, k = max(gains)
        if gain == 0 and len(chosen) >= MIN_VIEWS:
            break
        view = rest.pop(k)
        covered |= coverage_mask([view[1]], image_size).astype(bool)
        chosen.append(view)
    return chosen


@dataclass(frozen=True)
class Intrinsics:
    """A calibrated lens: camera matrix [px], distortion (k1, k2, p1, p2, k3)."""

    k: np.ndarray
    dist: np.ndarray
    image_size: tuple[int, int]           # (width, height)
    rms_px: float
    per_view: list = field(default_factory=list)   # [(name, rms_px)]
    coverage: float = 0.0


def calibrate_intrinsics(views: list[tuple[str, np.ndarray]], board: Board,
                         image_size) -> Intrinsics:
    """``cv2.calibrateCameraExtended`` over the views (name, corners), k3 fixed at 0."""
    if len(views) < 3:
        raise CalibrationError(f"only {len(views)} usable views of the board; a calibration "
                               f"needs at least 3 (and {MIN_VIEWS} to pass its quality gate)")
    obj = [board.object_points() for _ in views]
    img = [c.reshape(-1, 1, 2).astype(np.float32) for _, c in views]
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-12)
    rms, k, dist, _, _, _, _, per = cv2.calibrateCameraExtended(
        obj, img, tuple(int(v) for v in image_size), None, None,
        flags=cv2.CALIB_FIX_K3, criteria=crit)
    return Intrinsics(k=np.asarray(k, float), dist=np.asarray(dist, float).ravel()[:5],
                      image_size=(int(image_size[0]), int(image_size[1])), rms_px=float(rms),
                      per_view=[(n, float(e)) for (n, _), e in zip(views, np.ravel(per))],
                      coverage=coverage([c for _, c in views], image_size))


def undistort_normalised(uv, k, dist) -> np.ndarray:
    """Distorted pixels (N, 2) -> undistorted normalised coordinates (N, 2)."""
    pts = np.asarray(uv, np.float64).reshape(-1, 1, 2)
    return cv2.undistortPoints(pts, k, dist, criteria=UNDISTORT_CRITERIA).reshape(-1, 2)


def distort_normalised(xy, k, dist) -> np.ndarray:
    """Normalised coordinates (N, 2) -> distorted pixels (N, 2)."""
    xy = np.asarray(xy, np.float64).reshape(-1, 2)
    pts = np.column_stack([xy, np.ones(len(xy))]).reshape(-1, 1, 3)
    uv, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), k, dist)
    return uv.reshape(-1, 2)


def plane_grid(corners: np.ndarray, board: Board, image_height: int,
               origin_mm=(0.0, 0.0)) -> np.ndarray:
    """World plane coordinates [mm] (N, 2) of detected corners (row-major order):
    the grid corner nearest the image's bottom-left at ``origin_mm``, x along
    the board towards the image's right, y along the other board axis (up)."""
    g = corners.reshape(board.rows, board.cols, 2)
    ends = {(0, 0): g[0, 0], (0, 1): g[0, -1], (1, 0): g[-1, 0], (1, 1): g[-1, -1]}
    bl = np.array([0.0, image_height - 1.0])
    (er, ec) = min(ends, key=lambda k: float(np.hypot(*(ends[k] - bl))))
    r_idx = np.arange(board.rows) if er == 0 else np.arange(board.rows)[::-1]
    c_idx = np.arange(board.cols) if ec == 0 else np.arange(board.cols)[::-1]
    # steps along the columns index and along the rows index, from the origin corner
    o = g[r_idx[0], c_idx[0]]
    along_c = g[r_idx[0], c_idx[1]] - o
    along_r = g[r_idx[1], c_idx[0]] - o
    i_pos = np.empty(board.cols)
    i_pos[c_idx] = np.arange(board.cols)       # steps from the origin along the columns
    j_pos = np.empty(board.rows)
    j_pos[r_idx] = np.arange(board.rows)
    jj, ii = np.meshgrid(j_pos, i_pos, indexing="ij")
    if along_c[0] >= along_r[0]:               # the columns run towards the image's right
        x, y = ii, jj
    else:
        x, y = jj, ii
    s = board.square_mm
    return np.column_stack([origin_mm[0] + s * x.ravel(), origin_mm[1] + s * y.ravel()])


@dataclass(frozen=True)
class PlaneFit:
    homography: np.ndarray       # plane mm -> normalised image coordinates
    rvec: np.ndarray
    tvec: np.ndarray
    rms_px: float                # reprojection RMS of the plane corners
    origin_mm: tuple[float, float]
    local_mm_per_px: float       # scale at the board's centre


def fit_plane(corners: np.ndarray, board: Board, intr: Intrinsics,
              origin_mm=(0.0, 0.0)) -> PlaneFit:
    """Homography and pose of the trajectory plane from the board lying in it."""
    world = plane_grid(corners, board, intr.image_size[1], origin_mm)
    norm = undistort_normalised(corners, intr.k, intr.dist)
    h, _ = cv2.findHomography(world, norm, 0)
    if h is None:
        raise CalibrationError("the plane board's corners give no homography")
    h = h / h[2, 2]
    obj = np.column_stack([world, np.zeros(len(world))])
    ok, rvec, tvec = cv2.solvePnP(obj, corners.reshape(-1, 1, 2), intr.k, intr.dist,
                                  flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        rvec = tvec = np.full(3, np.nan)
    back = distort_normalised(_apply_h(h, world), intr.k, intr.dist)
    rms = float(np.sqrt(np.mean(np.sum((back - corners) ** 2, axis=1))))
    cal = Calibration(intr.k, intr.dist, intr.image_size, h)
    scale = float(cal.local_scale_mm_per_px(corners.mean(axis=0, keepdims=True))[0])
    return PlaneFit(h, np.ravel(rvec), np.ravel(tvec), rms, tuple(map(float, origin_mm)), scale)


def _apply_h(h: np.ndarray, xy) -> np.ndarray:
    xy = np.asarray(xy, float).reshape(-1, 2)
    p = np.column_stack([xy, np.ones(len(xy))]) @ h.T
    return p[:, :2] / p[:, 2:3]


def local_scale_mm_per_px(to_plane, uv) -> np.ndarray:
    """Plane millimetres per pixel around pixels ``uv`` (N, 2) of a pixels -> plane [mm]
    mapping ``to_plane``: the square root of its Jacobian's determinant (the area
    ratio), by differences over half a pixel."""
    uv = np.asarray(uv, float).reshape(-1, 2)
    p0, px, py = (to_plane(uv + d) for d in ([0, 0], [0.5, 0], [0, 0.5]))
    jx, jy = (px - p0) / 0.5, (py - p0) / 0.5
    return np.sqrt(np.abs(jx[:, 0] * jy[:, 1] - jx[:, 1] * jy[:, 0]))


@dataclass(frozen=True)
class Calibration:
    """Pixels <-> plane millimetres of one calibrated camera."""

    k: np.ndarray
    dist: np.ndarray
    image_size: tuple[int, int]
    homography: np.ndarray       # plane mm -> normalised image coordinates

    def image_to_plane(self, uv) -> np.ndarray:
        """Distorted pixels (N, 2) -> plane millimetres (N, 2)."""
        n = undistort_normalised(uv, self.k, self.dist)
        return _apply_h(np.linalg.inv(self.homography), n)

    def plane_to_image(self, xy) -> np.ndarray:
        """Plane millimetres (N, 2) -> distorted pixels (N, 2)."""
        return distort_normalised(_apply_h(self.homography, xy), self.k, self.dist)

    def local_scale_mm_per_px(self, uv) -> np.ndarray:
        """Plane millimetres per pixel around pixels (N, 2) (:func:`local_scale_mm_per_px`)."""
        return local_scale_mm_per_px(self.image_to_plane, uv)


@dataclass(frozen=True)
class RectifiedView:
    """An orthographic view of the plane: ``x = (u - u0) s``, ``y = (v0 - v) s``,
    and the maps that resample a camera frame onto it (``cv2.remap``)."""

    width: int
    height: int
    mm_per_px: float
    origin_px: tuple[float, float]
    map_u: np.ndarray = field(repr=False)
    map_v: np.ndarray = field(repr=False)
    image_size: tuple[int, int] = (0, 0)   # (width, height) of the camera's frames

    def rectify(self, frame: np.ndarray) -> np.ndarray:
        return cv2.remap(frame, self.map_u, self.map_v, cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE)

    __call__ = rectify


def _largest_rectangle(mask: np.ndarray) -> tuple[int, int, int, int]:
    """Largest axis-aligned all-True rectangle of a boolean mask: (r0, r1, c0, c1)."""
    h, w = mask.shape
    heights = np.zeros(w, int)
    best = (0, (0, 0, 0, 0))
    for r in range(h):
        heights = np.where(mask[r], heights + 1, 0)
        stack: list[int] = []
        for c in range(w + 1):
            cur = heights[c] if c < w else 0
            while stack and heights[stack[-1]] >= cur:
                top = stack.pop()
                left = stack[-1] + 1 if stack else 0
                area = int(heights[top]) * (c - left)
                if area > best[0]:
                    best = (area, (r - int(heights[top]) + 1, r + 1, left, c))
            stack.append(c)
    return best[1]


def rectified_view(cal: Calibration, mm_per_px: float | None = None,
                   max_pixels: int = 4_000_000) -> RectifiedView:
    """The rectified view the camera sees entirely (see the module docstring)."""
    w, h = cal.image_size
    s = float(mm_per_px or cal.local_scale_mm_per_px([[(w - 1) / 2, (h - 1) / 2]])[0])
    u = np.linspace(0, w - 1, 65)
    v = np.linspace(0, h - 1, 65)
    border = np.vstack([np.column_stack([u, np.zeros_like(u)]),
                        np.column_stack([u, np.full_like(u, h - 1.0)]),
                        np.column_stack([np.zeros_like(v), v]),
                        np.column_stack([np.full_like(v, w - 1.0), v])])
    xy = cal.image_to_plane(border)
    x0, x1 = float(xy[:, 0].min()), float(xy[:, 0].max())
    y0, y1 = float(xy[:, 1].min()), float(xy[:, 1].max())
    # a coarse raster of the plane: which cells does the camera see?
    step = 4
    gw = int(math.ceil((x1 - x0) / (s * step))) + 1
    gh = int(math.ceil((y1 - y0) / (s * step))) + 1
    gx, gy = np.meshgrid(x0 + s * step * np.arange(gw), y1 - s * step * np.arange(gh))
    uv = cal.plane_to_image(np.column_stack([gx.ravel(), gy.ravel()])).reshape(gh, gw, 2)
    seen = ((uv[..., 0] >= 0) & (uv[..., 0] <= w - 1) & (uv[..., 1] >= 0)
            & (uv[..., 1] <= h - 1))
    r0, r1, c0, c1 = _largest_rectangle(seen)
    if r1 - r0 < 2 or c1 - c0 < 2:
        raise CalibrationError("the calibrated view of the plane is degenerate")
    # inside the coarse cells: shrink by one cell on each side to stay within view
    xa, xb = x0 + s * step * (c0 + 1), x0 + s * step * (c1 - 2)
    ya, yb = y1 - s * step * (r1 - 2), y1 - s * step * (r0 + 1)
    rw, rh = int((xb - xa) / s) + 1, int((yb - ya) / s) + 1
    if rw * rh > max_pixels:
        raise CalibrationError(f"the rectified view would be {rw} x {rh} px; give a coarser "
                               f"mm_per_px")
    u0, v0 = -xa / s, yb / s
    px, py = np.meshgrid(np.arange(rw, dtype=float), np.arange(rh, dtype=float))
    plane = np.column_stack([((px - u0) * s).ravel(), ((v0 - py) * s).ravel()])
    img = cal.plane_to_image(plane)
    return RectifiedView(rw, rh, s, (float(u0), float(v0)),
                         img[:, 0].reshape(rh, rw).astype(np.float32),
                         img[:, 1].reshape(rh, rw).astype(np.float32), (int(w), int(h)))


# --------------------------------------------------------------------------- files

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff"}


def read_image(path: Path) -> np.ndarray:
    """A still image as grey uint8 (CalibrationError naming the file)."""
    if not path.is_file():
        raise CalibrationError(f"{path}: image not found")
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise CalibrationError(f"{path}: not a readable image")
    return img


def image_views(paths: list[Path], board: Board, quiet: bool = True):
    """(views [(name, corners, sharpness)], image_size) of still images; every
    image must show the whole board."""
    views, size = [], None
    with Progress(len(paths), "calibrate: corners", enabled=not quiet) as bar:
        for p in paths:
            gray = read_image(p)
            sz = (gray.shape[1], gray.shape[0])
            if size is not None and sz != size:
                raise CalibrationError(f"{p}: image is {sz[0]} x {sz[1]} px, the others "
                                       f"{size[0]} x {size[1]}")
            size = sz
            c = find_corners(gray, board)
            if c is None:
                raise CalibrationError(f"{p}: no {board.cols}x{board.rows} chessboard found "
                                       f"(check the board's inner-corner count)")
            views.append((p.name, c, sharpness(gray, c)))
            bar.update()
    return views, size


def video_views(path: Path, board: Board, candidates: int = 60, quiet: bool = True):
    """(views, image_size) from up to ``candidates`` frames spread over a video
    (decoded in order, never seeking); frames without the board are skipped."""
    if not path.is_file():
        raise CalibrationError(f"{path}: video not found")
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise CalibrationError(f"{path}: not a readable video or image")
    try:
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) or 0
        step = max(1, n // candidates) if n > 0 else 1
        views, size, i = [], None, 0
        with Progress(min(n, candidates * step) // step or None, "calibrate: frames",
                      enabled=not quiet) as bar:
            while len(views) < candidates and cap.grab():
                if i % step == 0:
                    ok, frame = cap.retrieve()
                    if ok:
                        gray = to_gray(frame)
                        size = (gray.shape[1], gray.shape[0])
                        c = find_corners(gray, board)
                        if c is not None:
                            views.append((f"{path.name}#{i}", c, sharpness(gray, c)))
                    bar.update()
                i += 1
    finally:
        cap.release()
    if i == 0:
        raise CalibrationError(f"{path}: the video decodes no frame")
    if not views:
        raise CalibrationError(f"{path}: no {board.cols}x{board.rows} chessboard in any of "
                               f"the frames looked at: not a board video, or check the "
                               f"board's inner-corner count")
    return views, size


def collect_views(paths: list[Path], board: Board, quiet: bool = True):
    """Views of the board from images and videos (videos: picked for coverage
    and sharpness). Returns ([(name, corners)], image_size)."""
    stills = [p for p in paths if p.suffix.lower() in IMAGE_SUFFIXES]
    views, size = image_views(stills, board, quiet) if stills else ([], None)
    for p in (p for p in paths if p.suffix.lower() not in IMAGE_SUFFIXES):
        vv, sz = video_views(p, board, quiet=quiet)
        if size is not None and sz != size:
            raise CalibrationError(f"{p}: frames are {sz[0]} x {sz[1]} px, the images "
                                   f"{size[0]} x {size[1]}")
        size = sz
        views += pick_views(vv, sz)
    return [(n, c) for n, c, _ in views], size


def calibrate_camera(inputs: list[Path], plane_image: Path, board: Board, camera: str,
                     plane_origin_mm=(0.0, 0.0), plane_square_mm: float | None = None,
                     force: bool = False, quiet: bool = True) -> dict:
    """The whole calibration of one camera (module docstring) as its JSON document.

    Raises CalibrationError on a board not found, a quality gate failed
    (unless ``force``: then the document carries the warnings)."""
    views, size = collect_views(inputs, board, quiet)
    intr = calibrate_intrinsics(views, board, size)
    problems = quality_problems(intr, len(views))
    if problems and not force:
        raise QualityError(problems[0] + (f" (and {len(problems) - 1} more)"
                                          if len(problems) > 1 else ""))
    gray = read_image(plane_image)
    if (gray.shape[1], gray.shape[0]) != tuple(size):
        raise CalibrationError(f"{plane_image}: plane image is {gray.shape[1]} x "
                               f"{gray.shape[0]} px, the views {size[0]} x {size[1]}")
    pboard = Board(board.cols, board.rows, plane_square_mm or board.square_mm)
    c = find_corners(gray, pboard)
    if c is None:
        raise CalibrationError(f"{plane_image}: no {board.cols}x{board.rows} chessboard in "
                               f"the plane image")
    plane = fit_plane(c, pboard, intr, plane_origin_mm)
    sources = {"views": [n for n, _ in views], "plane_image": plane_image.name,
               "plane_square_mm": pboard.square_mm}
    return calibration_document(intr, plane, board, camera, sources,
                                [f"forced: {p}" for p in problems])


# --------------------------------------------------------------------------- file

def quality_problems(intr: Intrinsics, n_views: int) -> list[str]:
    """The gates a calibration must pass, each failure as advice."""
    out = []
    if n_views < MIN_VIEWS:
        out.append(f"only {n_views} usable views of the board (need {MIN_VIEWS}): take more "
                   f"views, moving and tilting the board")
    if intr.rms_px > MAX_RMS_PX:
        out.append(f"reprojection RMS {intr.rms_px:.3g} px is above {MAX_RMS_PX} px: drop "
                   f"blurred views or check the board size and square")
    if intr.coverage < MIN_COVERAGE:
        out.append(f"the corners cover {intr.coverage:.0%} of the frame (need "
                   f"{MIN_COVERAGE:.0%}): show the board near the frame's corners and edges")
    return out


def calibration_document(intr: Intrinsics, plane: PlaneFit, board: Board, camera: str,
                         sources: dict, warnings: list[str]) -> dict:
    """The JSON content of a calibration file (``docs/formats.md``)."""
    return {
        "format": FORMAT,
        "camera": camera,
        "image_size": list(intr.image_size),
        "camera_matrix": intr.k.tolist(),
        "dist_coeffs": [float(v) for v in intr.dist],
        "distortion_model": "OpenCV k1, k2, p1, p2, k3 (k3 fixed at 0)",
        "board": {"cols": board.cols, "rows": board.rows, "square_mm": board.square_mm},
        "reprojection_rms_px": intr.rms_px,
        "per_view_rms_px": [{"view": n, "rms_px": e} for n, e in intr.per_view],
        "n_views": len(intr.per_view),
        "coverage": intr.coverage,
        "plane": {
            "homography_mm_to_normalised": plane.homography.tolist(),
            "rvec": [float(v) for v in plane.rvec], "tvec_mm": [float(v) for v in plane.tvec],
            "reprojection_rms_px": plane.rms_px,
            "origin_mm": list(plane.origin_mm),
            "mm_per_px_at_board": plane.local_mm_per_px,
        },
        "sources": sources,
        "warnings": list(warnings),
    }


def load_calibration(path: str | Path) -> tuple[Calibration, dict]:
    """A calibration file -> (Calibration, the document). CalibrationError if unusable."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise CalibrationError(f"{path}: calibration file not found") from None
    except (OSError, ValueError) as exc:
        raise CalibrationError(f"{path}: not a readable calibration file ({exc})") from None
    try:
        if doc.get("format") != FORMAT:
            raise CalibrationError(f"{path}: not a waterentry calibration file (format "
                                   f"{doc.get('format')!r})")
        k = np.array(doc["camera_matrix"], float).reshape(3, 3)
        dist = np.array(doc["dist_coeffs"], float).ravel()
        size = tuple(int(v) for v in doc["image_size"])
        h = np.array(doc["plane"]["homography_mm_to_normalised"], float).reshape(3, 3)
    except (KeyError, TypeError, ValueError) as exc:
        raise CalibrationError(f"{path}: calibration file lacks or garbles {exc}") from None
    if not (np.all(np.isfinite(k)) and np.all(np.isfinite(dist)) and np.all(np.isfinite(h))):
        raise CalibrationError(f"{path}: calibration holds NaN or infinite numbers")
    return Calibration(k, dist, (size[0], size[1]), h), doc
