"""A synthetic camera rig: a lens with distortion, tilted and turned against the
trajectory plane, and the calibration images a test day starts with.

World frame: the trajectory plane is ``Z = 0`` with ``X`` [mm] to the right
along the travel and ``Y`` [mm] up (the camera world frame of
``docs/formats.md``); ``Z`` points towards the camera. The camera is a pinhole
(OpenCV's model: camera matrix K, distortion k1, k2, p1, p2, k3) placed at
``distance_mm`` from a target point of the plane, looking at it, then turned by
``yaw_deg`` (about the camera's vertical axis), ``tilt_deg`` (about its
horizontal axis) and ``roll_deg`` (about its optical axis).

- :func:`look_at_plane` builds a :class:`RigCamera`;
- :meth:`RigCamera.project` maps world points to distorted pixels and
  :meth:`RigCamera.plane_points` pixels back to the plane;
- :func:`render_board` draws a chessboard at any pose through the lens
  (supersampled 4 x 4 per pixel: exact area coverage to 1/16);
- :func:`board_poses` spreads views over the frame for an intrinsic
  calibration; :func:`plane_board_pose` lays the board in the plane;
- :func:`warp_maps` / :func:`through_rig` turn an orthographic rendering of
  the plane into the rig's view with ``cv2.remap``.

Nothing here is used by the measurement: it makes footage and board images
with a known camera for the tests of ``waterentry calibrate``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from pipeline.vision.calibrate import local_scale_mm_per_px


def _rot(axis: int, deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    i, j = [(1, 2), (0, 2), (0, 1)][axis]
    r = np.eye(3)
    r[i, i] = r[j, j] = c
    r[i, j], r[j, i] = -s, s
    if axis == 1:
        r[i, j], r[j, i] = s, -s
    return r


@dataclass(frozen=True)
class RigCamera:
    """A distorted pinhole camera; ``r_wc`` and ``t_wc`` map world to camera
    coordinates (``x_c = R x_w + t``, mm)."""

    width: int
    height: int
    k: np.ndarray = field(repr=False)          # 3 x 3 camera matrix [px]
    dist: np.ndarray = field(repr=False)       # k1, k2, p1, p2, k3
    r_wc: np.ndarray = field(repr=False)
    t_wc: np.ndarray = field(repr=False)

    @property
    def centre_mm(self) -> np.ndarray:
        """Optical centre in world coordinates [mm]."""
        return -self.r_wc.T @ self.t_wc

    def project(self, xyz_mm) -> np.ndarray:
        """World points (N, 3) [mm] -> distorted pixels (N, 2)."""
        pts = np.asarray(xyz_mm, float).reshape(-1, 1, 3)
        rvec, _ = cv2.Rodrigues(self.r_wc)
        uv, _ = cv2.projectPoints(pts, rvec, self.t_wc, self.k, self.dist)
        return uv.reshape(-1, 2)

    def rays(self, uv) -> np.ndarray:
        """Pixels (N, 2) -> undistorted normalised rays (N, 3) in camera coordinates."""
        pts = np.asarray(uv, np.float64).reshape(-1, 1, 2)
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
        n = cv2.undistortPoints(pts, self.k, self.dist, criteria=crit).reshape(-1, 2)
        return np.column_stack([n, np.ones(len(n))])

    def plane_points(self, uv, rays: np.ndarray | None = None) -> np.ndarray:
        """Pixels (N, 2) -> points of the plane Z = 0 (N, 2) [mm]; NaN behind the camera."""
        d = (self.rays(uv) if rays is None else rays) @ self.r_wc  # world directions (rows)
        c = self.centre_mm
        with np.errstate(divide="ignore", invalid="ignore"):
            s = -c[2] / d[:, 2]
        s = np.where(s > 0, s, np.nan)
        return c[:2] + s[:, None] * d[:, :2]

    def local_scale_mm_per_px(self, uv) -> np.ndarray:
        """Plane millimetres per pixel around pixels (N, 2): the calibration's measure
        (:func:`pipeline.vision.calibrate.local_scale_mm_per_px`) on the true mapping."""
        return local_scale_mm_per_px(self.plane_points, uv)


def look_at_plane(width: int, height: int, hfov_deg: float, target_mm=(0.0, 0.0),
                  distance_mm: float = 5000.0, yaw_deg: float = 0.0, tilt_deg: float = 0.0,
                  roll_deg: float = 0.0, dist=(0.0, 0.0, 0.0, 0.0, 0.0),
                  principal_offset_px=(0.0, 0.0), aspect: float = 1.0) -> RigCamera:
    """A camera ``distance_mm`` from ``target_mm`` of the plane, looking at it,
    then turned by yaw, tilt and roll [deg]; horizontal field ``hfov_deg``."""
    fx = 0.5 * width / math.tan(math.radians(hfov_deg) / 2.0)
    k = np.array([[fx, 0.0, (width - 1) / 2.0 + principal_offset_px[0]],
                  [0.0, fx * aspect, (height - 1) / 2.0 + principal_offset_px[1]],
                  [0.0, 0.0, 1.0]])
    r0 = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])  # square to the plane
    r = _rot(2, roll_deg) @ _rot(0, tilt_deg) @ _rot(1, yaw_deg) @ r0
    axis = r.T @ np.array([0.0, 0.0, 1.0])            # optical axis in world coordinates
    target = np.array([target_mm[0], target_mm[1], 0.0])
    centre = target - distance_mm * axis
    return RigCamera(width, height, k, np.asarray(dist, float), r, -r @ centre)


# --------------------------------------------------------------------------- boards

@dataclass(frozen=True)
class BoardPose:
    """A chessboard's pose in camera coordinates: its outer corner ``origin_c``
    [mm] and unit vectors along its columns (``ex``) and rows (``ey``)."""

    origin_c: np.ndarray
    ex: np.ndarray
    ey: np.ndarray


def _sub_rays(cam: RigCamera, ss: int) -> np.ndarray:
    """Undistorted rays of ss x ss sub-pixel samples of every pixel, (H*W*ss*ss, 3).

    The lens is undistorted exactly at every pixel centre and interpolated
    bilinearly in between (the map is smooth: under 1e-3 px)."""
    gu = np.arange(-1.0, cam.width + 1.0)
    gv = np.arange(-1.0, cam.height + 1.0)
    guu, gvv = np.meshgrid(gu, gv)
    grid = cam.rays(np.column_stack([guu.ravel(), gvv.ravel()]))[:, :2]
    grid = grid.reshape(len(gv), len(gu), 2)
    off = (np.arange(ss) + 0.5) / ss - 0.5
    u = (np.arange(cam.width)[:, None] + off[None, :]).ravel()
    v = (np.arange(cam.height)[:, None] + off[None, :]).ravel()
    fu, fv = u + 1.0, v + 1.0
    iu, iv = np.floor(fu).astype(int), np.floor(fv).astype(int)
    au, av = (fu - iu)[None, :, None], (fv - iv)[:, None, None]
    g00 = grid[iv][:, iu]
    g01 = grid[iv][:, iu + 1]
    g10 = grid[iv + 1][:, iu]
    g11 = grid[iv + 1][:, iu + 1]
    n = (1 - av) * ((1 - au) * g00 + au * g01) + av * ((1 - au) * g10 + au * g11)
    n = n.reshape(-1, 2)
    return np.column_stack([n, np.ones(len(n))])


_RAY_CACHE: dict = {}


def render_board(cam: RigCamera, pose: BoardPose, cols: int, rows: int, square_mm: float,
                 rng: np.random.Generator | None = None, noise_grey: float = 1.5,
                 background: float = 110.0, ss: int = 4) -> np.ndarray:
    """Grey uint8 image of a chessboard with ``cols`` x ``rows`` inner corners
    (squares of ``square_mm``, a white margin of one square) seen through the lens."""
    key = (cam.width, cam.height, cam.k.tobytes(), cam.dist.tobytes(), ss)  # the lens, not the object
    if key not in _RAY_CACHE:
        _RAY_CACHE.clear()
        _RAY_CACHE[key] = _sub_rays(cam, ss)
    rays = _RAY_CACHE[key]
    n = np.cross(pose.ex, pose.ey)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (pose.origin_c @ n) / (rays @ n)
    # board coordinates of the ray's hit: (s ray - origin) . e / square
    bx = (s * (rays @ pose.ex) - pose.origin_c @ pose.ex) / square_mm
    by = (s * (rays @ pose.ey) - pose.origin_c @ pose.ey) / square_mm
    # squares 0 .. cols (cols + 1 of them) across, the margin one square further out
    inside = (bx >= 0) & (bx < cols + 1) & (by >= 0) & (by < rows + 1) & (s > 0)
    margin = (bx >= -1) & (bx < cols + 2) & (by >= -1) & (by < rows + 2) & (s > 0)
    dark = ((np.floor(bx) + np.floor(by)) % 2 == 0) & inside
    val = np.where(margin, 235.0, background)
    val = np.where(dark, 25.0, val)
    img = val.reshape(cam.height, ss, cam.width, ss).mean(axis=(1, 3))
    if rng is not None and noise_grey > 0:
        img = img + rng.normal(0.0, noise_grey, img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def board_corners_world(pose: BoardPose, cols: int, rows: int, square_mm: float) -> np.ndarray:
    """Inner corners of a board at ``pose`` in camera coordinates, (rows*cols, 3)."""
    i, j = np.meshgrid(np.arange(1, cols + 1), np.arange(1, rows + 1))
    return (pose.origin_c + square_mm * (i.ravel()[:, None] * pose.ex
                                          + j.ravel()[:, None] * pose.ey))


def board_poses(cam: RigCamera, cols: int, rows: int, square_mm: float, n: int,
                rng: np.random.Generator, fill: float = 0.45,
                max_tilt_deg: float = 40.0) -> list[BoardPose]:
    """``n`` poses of a hand-held board in front of the camera: centred on a
    3 x 3 grid of frame positions (then at random), filling about ``fill`` of
    the frame width, tilted by up to ``max_tilt_deg``, every corner in view."""
    fx = cam.k[0, 0]
    w_mm = (cols + 3) * square_mm
    depth = fx * w_mm / (fill * cam.width)
    grid = [(gx, gy) for gy in (0.2, 0.5, 0.8) for gx in (0.2, 0.5, 0.8)]
    out: list[BoardPose] = []
    tries = 0
    while len(out) < n and tries < 50 * n:
        tries += 1
        k = len(out)
        gx, gy = grid[k] if k < len(grid) else (rng.uniform(0.15, 0.85), rng.uniform(0.15, 0.85))
        z = depth * rng.uniform(0.85, 1.2)
        ray = cam.rays([[gx * cam.width, gy * cam.height]])[0]
        centre = ray * z
        r = (_rot(0, rng.uniform(-max_tilt_deg, max_tilt_deg))
             @ _rot(1, rng.uniform(-max_tilt_deg, max_tilt_deg)) @ _rot(2, rng.uniform(-20, 20)))
        ex, ey = r @ np.array([1.0, 0.0, 0.0]), r @ np.array([0.0, 1.0, 0.0])
        origin = centre - 0.5 * square_mm * ((cols + 1) * ex + (rows + 1) * ey)
        pose = BoardPose(origin, ex, ey)
        corners = board_corners_world(pose, cols, rows, square_mm)
        # every corner (and a square around it) must be in view
        outer = board_corners_world(BoardPose(origin - square_mm * (ex + ey), ex, ey),
                                    cols + 2, rows + 2, square_mm)
        uv = _project_camera(cam, np.vstack([corners, outer]))
        if np.all((uv[:, 0] > 2) & (uv[:, 0] < cam.width - 3) & (uv[:, 1] > 2)
                  & (uv[:, 1] < cam.height - 3)):
            out.append(pose)
    return out


def _project_camera(cam: RigCamera, xyz_c: np.ndarray) -> np.ndarray:
    """Camera-coordinate points (N, 3) -> distorted pixels."""
    uv, _ = cv2.projectPoints(np.asarray(xyz_c, float).reshape(-1, 1, 3), np.zeros(3),
                              np.zeros(3), cam.k, cam.dist)
    return uv.reshape(-1, 2)


def plane_board_pose(cam: RigCamera, origin_mm=(0.0, 0.0), square_mm: float = 100.0) -> BoardPose:
    """The board lying in the trajectory plane, its rows along world +X, its
    first inner corner at ``origin_mm`` (X, Y) [mm]: columns along +X, rows
    along +Y (up)."""
    o = np.array([origin_mm[0] - square_mm, origin_mm[1] - square_mm, 0.0])
    to_c = lambda v: cam.r_wc @ v  # noqa: E731 - a direction in camera coordinates
    return BoardPose(cam.r_wc @ o + cam.t_wc, to_c(np.array([1.0, 0.0, 0.0])),
                     to_c(np.array([0.0, 1.0, 0.0])))


# --------------------------------------------------------------------------- footage

@dataclass(frozen=True)
class OrthoView:
    """An orthographic view of the plane: ``x = (u - u0) s``, ``y = (v0 - v) s``."""

    width: int
    height: int
    mm_per_px: float
    origin_px: tuple[float, float]


def ortho_cover(cam: RigCamera, oversample: float = 1.3, margin_px: int = 4) -> OrthoView:
    """The orthographic view that covers everything the rig sees, at
    ``oversample`` times its finest local scale."""
    u = np.linspace(0, cam.width - 1, 33)
    v = np.linspace(0, cam.height - 1, 33)
    border = np.vstack([np.column_stack([u, np.zeros_like(u)]),
                        np.column_stack([u, np.full_like(u, cam.height - 1)]),
                        np.column_stack([np.zeros_like(v), v]),
                        np.column_stack([np.full_like(v, cam.width - 1), v])])
    xy = cam.plane_points(border)
    uu, vv = np.meshgrid(u, v)
    s = float(np.nanmin(cam.local_scale_mm_per_px(np.column_stack([uu.ravel(), vv.ravel()]))))
    s /= oversample
    x0, x1 = np.nanmin(xy[:, 0]), np.nanmax(xy[:, 0])
    y0, y1 = np.nanmin(xy[:, 1]), np.nanmax(xy[:, 1])
    w = int(math.ceil((x1 - x0) / s)) + 2 * margin_px + 1
    h = int(math.ceil((y1 - y0) / s)) + 2 * margin_px + 1
    return OrthoView(w, h, s, (margin_px - x0 / s, margin_px + y1 / s))


def warp_maps(cam: RigCamera, view: OrthoView) -> tuple[np.ndarray, np.ndarray]:
    """For every rig pixel, the orthographic view's pixel it sees (float32 maps)."""
    uu, vv = np.meshgrid(np.arange(cam.width, dtype=float), np.arange(cam.height, dtype=float))
    xy = cam.plane_points(np.column_stack([uu.ravel(), vv.ravel()]))
    mu = view.origin_px[0] + xy[:, 0] / view.mm_per_px
    mv = view.origin_px[1] - xy[:, 1] / view.mm_per_px
    return (mu.reshape(cam.height, cam.width).astype(np.float32),
            mv.reshape(cam.height, cam.width).astype(np.float32))


def through_rig(ortho_frame: np.ndarray, maps: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """An orthographic frame as the rig sees it."""
    return cv2.remap(ortho_frame, maps[0], maps[1], cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE)


# --------------------------------------------------------------------------- board sets

def write_board_set(folder, cam: RigCamera, cols: int, rows: int, square_mm: float,
                    n_views: int, seed: int, plane_square_mm: float | None = None,
                    plane_origin_mm=(0.0, 0.0), noise_grey: float = 1.5) -> dict:
    """PNG images for ``waterentry calibrate``: ``views/view_NN.png`` (a hand-held
    board) and ``plane.png`` (the board in the trajectory plane). Returns the
    paths {"views": [...], "plane": path}."""
    from pathlib import Path

    folder = Path(folder)
    (folder / "views").mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng([seed, 7])
    views = []
    for i, pose in enumerate(board_poses(cam, cols, rows, square_mm, n_views, rng)):
        p = folder / "views" / f"view_{i:02d}.png"
        cv2.imwrite(str(p), render_board(cam, pose, cols, rows, square_mm, rng, noise_grey))
        views.append(p)
    ps = plane_square_mm or square_mm
    plane = folder / "plane.png"
    cv2.imwrite(str(plane), render_board(cam, plane_board_pose(cam, plane_origin_mm, ps),
                                         cols, rows, ps, rng, noise_grey))
    return {"views": views, "plane": plane}


# --------------------------------------------------------------------------- scenario rigs

RIG_KEYS = {"hfov": 65.0, "k1": -0.25, "k2": 0.08, "p1": 0.0, "p2": 0.0, "yaw": 12.0,
            "tilt": 5.0, "roll": 2.0}


def parse_rig(text: str) -> tuple[str, dict]:
    """``CAMERA[:key=value,...]`` (keys of :data:`RIG_KEYS`; the others keep their
    default) -> (camera name, parameters). ValueError on a bad spec."""
    name, _, rest = text.partition(":")
    params = dict(RIG_KEYS)
    for item in filter(None, (p.strip() for p in rest.split(","))):
        k, _, v = item.partition("=")
        if k not in RIG_KEYS:
            raise ValueError(f"unknown camera-model key {k!r}; known: {', '.join(RIG_KEYS)}")
        try:
            params[k] = float(v)
        except ValueError:
            raise ValueError(f"camera-model key {k}: not a number ({v!r})") from None
    if not 10.0 <= params["hfov"] <= 120.0:
        raise ValueError(f"camera-model hfov must be within 10-120 deg, got {params['hfov']:g}")
    return name.strip(), params


def rig_for(cam, params: dict) -> RigCamera:
    """A rig camera of the same image size as the orthographic scenario camera
    ``cam``, aimed at the world point at its frame centre and placed so that its
    horizontal field there is the camera's frame width."""
    cx, cy = (cam.width - 1) / 2.0, (cam.height - 1) / 2.0
    target = ((cx - cam.origin_px[0]) * cam.mm_per_px, (cam.origin_px[1] - cy) * cam.mm_per_px)
    width_mm = cam.width * cam.mm_per_px
    distance = 0.5 * width_mm / math.tan(math.radians(params["hfov"]) / 2.0)
    return look_at_plane(cam.width, cam.height, params["hfov"], target, distance,
                         params["yaw"], params["tilt"], params["roll"],
                         (params["k1"], params["k2"], params["p1"], params["p2"], 0.0))


def cover_camera(cam, rig: RigCamera):
    """The orthographic scenario camera whose frames, warped through ``rig``, are
    the rig's footage: the same world frame, covering all the rig sees, finer."""
    import dataclasses

    view = ortho_cover(rig)
    s, s2 = cam.mm_per_px, view.mm_per_px
    u0, v0 = cam.origin_px
    u2, v2 = view.origin_px
    return dataclasses.replace(cam, width=view.width, height=view.height, mm_per_px=s2,
                               origin_px=(u2, v2), u_x0=u2 + (cam.u_x0 - u0) * s / s2,
                               v_y0=v2 - (v0 - cam.v_y0) * s / s2), view


def board_square_mm(rig: RigCamera, px: float = 32.0) -> float:
    """A plane-board square of about ``px`` pixels at the frame centre [mm], rounded to 10 mm."""
    s = float(rig.local_scale_mm_per_px([[(rig.width - 1) / 2, (rig.height - 1) / 2]])[0])
    return max(10.0, round(px * s / 10.0) * 10.0)
