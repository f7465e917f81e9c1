"""Rigid-body kinematics of the on-shore track: Eqs. 21-25 of the source paper.

Conventions (``docs/formats.md``, ``docs/entry-state.md``):

- world frame of a camera: x to the right, y up, millimetres at the boundary
  (track columns ``*_mm``), metres inside;
- head = nose tip, tail = centre of the flat stern face; the CG lies on the
  tail->head segment at ``cg_fraction = cg_from_tail_m / length_m``;
- slope: angle of the tail->head vector below the horizontal direction of
  travel (``travel = +1`` moves toward +x, ``-1`` toward -x), unwrapped along a
  sequence: 0 = level, 90 = nose straight down, > 90 = past vertical.

References
----------
.. [1] The source paper, "Experiment data processing", Eqs. 21-25.
"""

from __future__ import annotations

import numpy as np


def slope_from_vector(dx, dy, travel: int = 1, unwrap: bool = True) -> np.ndarray:
    """Slope angle [deg] of the tail->head vector (dx, dy) (Eq. 22 with atan2).

    Parameters
    ----------
    dx, dy : array_like
        Head minus tail, world frame (y up), any common length unit.
    travel : int
        +1 if the body travels toward +x, -1 toward -x.
    unwrap : bool
        Unwrap along axis 0 so that the sequence is continuous (NaN entries are
        skipped and stay NaN). The first finite sample is in (-180, 180].

    Returns
    -------
    slope_deg : ndarray
        Angle below the horizontal direction of travel [deg]; 90 = nose down.
    """
    if travel not in (1, -1):
        raise ValueError(f"travel must be +1 or -1, got {travel!r}")
    dx = np.asarray(dx, dtype=float)
    dy = np.asarray(dy, dtype=float)
    # Eq. 22: theta = atan(dY / dX); atan2 keeps the quadrant, and the sign flips
    # make it "below the direction of travel" (nose-down positive).
    ang = np.arctan2(0.0 - dy, travel * dx)  # 0.0 - dy: no -0.0, so level = 0 not -180
    if unwrap and ang.ndim >= 1 and ang.shape[0] > 1:
        ang = _unwrap_finite(ang)
    return np.degrees(ang)


def _unwrap_finite(ang: np.ndarray) -> np.ndarray:
    """np.unwrap along axis 0, skipping NaN entries (they stay NaN)."""
    out = np.array(ang, dtype=float, copy=True)
    flat = out.reshape(out.shape[0], -1)
    for j in range(flat.shape[1]):
        col = flat[:, j]
        good = np.isfinite(col)
        if good.sum() > 1:
            col[good] = np.unwrap(col[good])
    return flat.reshape(out.shape)


def cg_and_slope(head_xy, tail_xy, cg_fraction: float, travel: int = 1,
                 unwrap: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """CG position (Eq. 21) and slope angle (Eq. 22) from head and tail points.

    Parameters
    ----------
    head_xy, tail_xy : array_like, shape (..., 2)
        Nose tip and stern-face centre, world frame (y up), any common unit
        (the result has the same unit). A sequence is stacked along axis 0.
    cg_fraction : float
        ``cg_from_tail_m / length_m``: where the CG lies on tail->head, 0..1.
        The paper's Eq. 21, ``(1.08/2) head + (0.92/2) tail``, is the case
        ``cg_fraction = 1.08 / 2``.
    travel : int
        +1 if the body travels toward +x, -1 toward -x.
    unwrap : bool
        Unwrap the slope along axis 0 (NaN rows skipped).

    Returns
    -------
    cg_xy : ndarray, shape (..., 2)
        CG position, same unit as the inputs.
    slope_deg : ndarray, shape (...)
        Slope angle below the horizontal direction of travel [deg].
    """
    head = np.asarray(head_xy, dtype=float)
    tail = np.asarray(tail_xy, dtype=float)
    if head.shape != tail.shape or head.shape[-1:] != (2,):
        raise ValueError(f"head_xy and tail_xy must have the same shape (..., 2), "
                         f"got {head.shape} and {tail.shape}")
    f = float(cg_fraction)
    if not 0.0 <= f <= 1.0:
        raise ValueError(f"cg_fraction must lie in 0..1, got {f}")
    cg = tail + f * (head - tail)  # Eq. 21: f * head + (1 - f) * tail
    d = head - tail
    slope = slope_from_vector(d[..., 0], d[..., 1], travel=travel, unwrap=unwrap)
    return cg, slope
