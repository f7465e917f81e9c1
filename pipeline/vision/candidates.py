"""Body candidates in a frame's foreground (no prediction, or the prediction failed).

The foreground is block-averaged so the body stays about six blocks wide,
split into connected regions of either polarity and of several grey-level
windows, and each region is scored against the known silhouette: its second
moments along and across its principal axis (image moments, not
``minAreaRect``/``fitEllipse``, whose angle conventions changed between
OpenCV versions), its area, and the distance to the predicted position.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.vision.body import BodyModel


@dataclass(frozen=True)
class CandidateTuning:
    """Thresholds and score weights of :func:`find_candidates`."""

    blocks_per_radius: float = 3.0   # block size = r_max / this ...
    max_block: int = 8               # ... at most this many pixels
    noise_sigmas: float = 5.0        # foreground threshold [noise sigma of a block]
    contrast_share: float = 0.3      # ... and this share of the body contrast (or of the top)
    top_percentile: float = 99.9     # the frame's strongest foreground without a contrast
    window_ratio: float = 3.0        # grey-level windows [lo, ratio * lo] ...
    window_reach: float = 0.8        # ... up to this share of the top ...
    window_step: float = 1.7         # ... lo growing by this factor
    min_blocks: float = 6.0          # smallest region [blocks] ...
    min_area: float = 0.08           # ... and share of the body's area
    across_range: tuple[float, float] = (0.2, 5.0)  # across-axis moment / the body's
    w_across: float = 1.5            # score weights: |log| of the across-axis moment ratio,
    w_long: float = 2.0              # a region longer than the body,
    w_short: float = 0.4             # shorter than the body,
    w_area: float = 0.5              # |log| of the area ratio,
    w_distance: float = 2.0          # distance to the prediction [body lengths]
    max_candidates: int = 3


CANDIDATES = CandidateTuning()


@dataclass
class Candidate:
    center: np.ndarray   # (u, v)
    direction: np.ndarray  # unit (eu, ev), sign arbitrary
    polarity: int
    score: float
    var_along: float
    var_across: float


def moments_axis(m) -> tuple[np.ndarray, np.ndarray, float, float] | None:
    if m["m00"] <= 0:
        return None
    cu, cv = m["m10"] / m["m00"], m["m01"] / m["m00"]
    mu20, mu02, mu11 = m["mu20"] / m["m00"], m["mu02"] / m["m00"], m["mu11"] / m["m00"]
    # principal axis from the covariance matrix [[mu20, mu11], [mu11, mu02]]
    ang = 0.5 * np.arctan2(2.0 * mu11, mu20 - mu02)
    tr = mu20 + mu02
    disc = np.sqrt(max(((mu20 - mu02) / 2.0) ** 2 + mu11 ** 2, 0.0))
    return (np.array([cu, cv]), np.array([np.cos(ang), np.sin(ang)]),
            tr / 2.0 + disc, max(tr / 2.0 - disc, 1e-6))


def reduction_factor(body: BodyModel) -> int:
    """Block size of the candidate search: the body stays >= ~6 blocks wide."""
    return int(np.clip(round(body.r_max_px / CANDIDATES.blocks_per_radius), 1,
                       CANDIDATES.max_block))


def find_candidates(d: np.ndarray, origin: tuple[int, int], sigma: float, body: BodyModel,
                    contrast: float | None, polarity: int | None,
                    predicted_center: np.ndarray | None,
                    max_candidates: int = CANDIDATES.max_candidates,
                    reduced: bool = False) -> list[Candidate]:
    """Body candidates in the foreground ``d`` (a crop whose corner is ``origin``).

    ``d`` may hold NaN where the camera cannot see the body; with ``reduced``
    it is already block-averaged by :func:`reduction_factor` (``origin`` then
    in full-resolution pixels). Returns at most ``max_candidates``
    candidates, best score first.
    """
    import cv2

    h, w = d.shape
    f = reduction_factor(body)
    dz = np.nan_to_num(d, nan=0.0)
    if reduced:
        ds = dz
    elif f > 1:
        hh, ww = h // f, w // f
        if hh < 2 or ww < 2:
            return []
        ds = cv2.resize(dz[:hh * f, :ww * f], (ww, hh), interpolation=cv2.INTER_AREA)
    else:
        ds = dz
    k = CANDIDATES
    sig = sigma / f
    thr = k.noise_sigmas * sig
    # grey-level windows: "more than thr" finds a body that is the strongest
    # thing in view; windows [lo, 3 lo] find a faint body next to a much
    # brighter (or darker) distractor of the same polarity, such as a bubble
    # cloud, whose level lies above the window
    if contrast is not None and np.isfinite(contrast):
        windows = [(max(thr, k.contrast_share * abs(contrast)), np.inf)]
    else:
        top = float(np.percentile(np.abs(ds), k.top_percentile))
        windows = [(max(thr, k.contrast_share * top), np.inf)]
        lo = thr
        while lo * k.window_ratio < k.window_reach * top:
            windows.append((lo, k.window_ratio * lo))
            lo *= k.window_step
    exp_area = body.area_px2 / f ** 2
    cands: list[Candidate] = []
    for pol, (lo, hi) in [(p_, w_) for p_ in ((polarity,) if polarity else (1, -1))
                          for w_ in windows]:
        pds = pol * ds
        mask = ((pds > lo) & (pds < hi)).astype(np.uint8)
        n, lab, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        big = np.flatnonzero(stats[1:, cv2.CC_STAT_AREA] >= max(k.min_blocks, k.min_area * exp_area)) + 1
        for i in big:
            area = stats[i, cv2.CC_STAT_AREA]
            x0, y0 = stats[i, cv2.CC_STAT_LEFT], stats[i, cv2.CC_STAT_TOP]
            bw, bh = stats[i, cv2.CC_STAT_WIDTH], stats[i, cv2.CC_STAT_HEIGHT]
            sub = (lab[y0:y0 + bh, x0:x0 + bw] == i).astype(np.uint8)
            ax = moments_axis(cv2.moments(sub, binaryImage=True))
            if ax is None:
                continue
            c, e, l1, l2 = ax
            c = (c + np.array([x0, y0]) + 0.5) * f - 0.5 + np.array(origin)
            l1 *= f * f
            l2 *= f * f
            r_across = l2 / body.var_across_px2
            if not k.across_range[0] < r_across < k.across_range[1]:
                continue
            r_along = l1 / body.var_along_px2
            score = k.w_across * abs(np.log(r_across))
            score += (k.w_long * max(0.0, np.log(r_along))
                      + k.w_short * max(0.0, -np.log(r_along)))
            score += k.w_area * abs(np.log(area / exp_area))
            if predicted_center is not None:
                score += k.w_distance * np.hypot(*(c - predicted_center)) / body.length_px
            cands.append(Candidate(c, e, pol, float(score), float(l1), float(l2)))
    cands.sort(key=lambda cd: cd.score)
    return cands[:max_candidates]


