"""What the tracker needs to know of a camera view and of the body it films.

A :class:`CameraModel` is built by the caller (from a run's configuration,
see ``pipeline.adapter.vision_camera``, or directly); the vision package reads
no configuration of its own.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from pipeline.model.geometry import Shape


def looks_from_below(name: str) -> bool:
    """True for a camera whose name says it is under water ("under" in it)."""
    return "under" in name.lower()


@dataclass(frozen=True)
class CameraModel:
    """One camera's view of the vehicle.

    Parameters
    ----------
    name : str
        Camera name (``onshore``, ``underwater``); for messages and the
        progress bar.
    mm_per_px : float
        Image scale [mm/px].
    origin_px : (float, float)
        Pixel ``(u0, v0)`` of the world origin: ``x = (u - u0) mm_per_px``,
        ``y = (v0 - v) mm_per_px`` [mm].
    water_line_y_mm : float
        World ``y`` of the free surface [mm].
    fps : float
        The camera's real frame rate [1/s] (``t = t0_s + frame / fps``).
    t0_s : float
        Time of frame 0 [s].
    sample_every : int
        Default sampling: every ``sample_every``-th decoded frame.
    travel : int
        Direction of travel along ``x`` (+1 or -1) for the slope (Eq. 22).
    shape : Shape
        The body's outline (radius along the axis).
    cg_from_tail_m : float
        CG station from the tail [m] (Eq. 21).
    length_m : float, optional
        Nominal body length [m] for the CG fraction; default the shape's.
    under_water : bool, optional
        Whether the camera looks from below the surface; default from the
        name (:func:`looks_from_below`).
    rectify : callable, optional
        A calibrated camera's frame -> its orthographic view of the trajectory
        plane (:class:`pipeline.vision.calibrate.RectifiedView`); the scale and
        the origin are then the rectified view's, and every decoded frame goes
        through it before it is measured.
    """

    name: str
    mm_per_px: float
    origin_px: tuple[float, float]
    water_line_y_mm: float
    fps: float
    t0_s: float
    sample_every: int
    travel: int
    shape: Shape
    cg_from_tail_m: float
    length_m: float | None = None
    under_water: bool | None = None
    rectify: Callable | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        if self.length_m is None:
            object.__setattr__(self, "length_m", self.shape.length_m)
        if self.under_water is None:
            object.__setattr__(self, "under_water", looks_from_below(self.name))

    @property
    def medium(self) -> str:
        """'water' for a camera under the surface, else 'air'."""
        return "water" if self.under_water else "air"

    @property
    def cg_fraction(self) -> float:
        """CG station as a fraction of the length from the tail (Eq. 21)."""
        return self.cg_from_tail_m / self.length_m

    def usable_rows(self, height: int, medium: str | None = None) -> tuple[float, float]:
        """Image rows (v range) where the body can be seen by this camera.

        Under water the free surface at ``water_line_y_mm`` is a mirror seen
        from below: above it lies the inverted reflection, never the body. On
        shore the body is hidden below the water line. A line out of the
        picture leaves the whole picture usable.
        """
        medium = medium or self.medium
        v_wl = self.origin_px[1] - self.water_line_y_mm / self.mm_per_px
        if medium == "water":
            return (max(v_wl, -0.5), height - 0.5)
        return (-0.5, min(v_wl, height - 0.5))

    def px_to_mm(self, uv: np.ndarray) -> np.ndarray:
        """World frame of ``docs/formats.md``: x = (u - u0) mpp, y = (v0 - v) mpp [mm]."""
        u0, v0 = self.origin_px
        uv = np.asarray(uv, float)
        return np.stack([(uv[..., 0] - u0) * self.mm_per_px,
                         (v0 - uv[..., 1]) * self.mm_per_px], axis=-1)
