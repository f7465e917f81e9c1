"""Orientation of an under-water track by its motion (step 7): the body moves nose first."""

from __future__ import annotations

import numpy as np

from pipeline.vision.body import Detection
from pipeline.vision.fitting import line_fit
from pipeline.vision.underwater_params import PARAMS, UnderwaterParams


def swap(det: Detection) -> Detection:
    """The other orientation of a detection, carrying this one as its ``alt``."""
    alt = det.alt
    det.alt = None
    alt.alt = det
    return alt


def _seen_point(det: Detection) -> np.ndarray:
    if det.cg_from == "nose_and_length":
        return det.head_px
    if det.cg_from == "tail_and_length":
        return det.tail_px
    return 0.5 * (det.head_px + det.tail_px)


def _runs(dets: list) -> list:
    """Runs of measured detections (indices) whose axis keeps its sense."""
    runs, cur = [], []
    prev = None
    for i, (_, d) in enumerate(dets):
        if d.head_px is None:
            if cur:
                runs.append(cur)
            cur, prev = [], None
            continue
        u = d.head_px - d.tail_px
        if prev is not None and float(u @ (prev.head_px - prev.tail_px)) < 0:
            runs.append(cur)
            cur = []
        cur.append(i)
        prev = d
    if cur:
        runs.append(cur)
    return runs


def _motion(dets: list, i: int, j: int, axis_of: int):
    """Displacement of a common point from detection i to j along the axis (tail -> head)
    of detection ``axis_of``; None without a common point."""
    di, dj, d = dets[i][1], dets[j][1], dets[axis_of][1]
    if di.head_px is None or dj.head_px is None or d.head_px is None:
        return None   # dropped above (measured the wrong way only)
    u = d.head_px - d.tail_px
    u = u / np.hypot(*u)
    if di.cg_from != dj.cg_from:
        return None   # a different end in view: no common point
    return float((_seen_point(dj) - _seen_point(di)) @ u)


def _mid_velocity(k0: int, ks: np.ndarray, mids: np.ndarray, p: UnderwaterParams = PARAMS):
    """Velocity [px per frame] of the mid-point about frame ``k0``, or None.

    ``ks`` (n,), ``mids`` (n, 2): the frames and mid-points of the
    detections with both ends measured, across runs: their mid-points do
    not depend on the orientation, so frames measured either way round all
    count. The ``2 vel_frames`` of them nearest in time, so that a lone
    detection long before or after (a reflection before the entry, say)
    does not lever the line. A robust line per coordinate against the frame
    number; None with fewer than ``vel_min_points`` of them or a span under
    ``vel_min_span`` frames.
    """
    if ks.size < p.vel_min_points:
        return None
    order = np.argsort(np.abs(ks - k0), kind="stable")[:2 * p.vel_frames]
    k = ks[order] - k0
    if k.max() - k.min() < p.vel_min_span:
        return None
    mid = mids[order]
    w = np.ones(order.size)
    return np.array([line_fit(k, mid[:, 0], w)[1], line_fit(k, mid[:, 1], w)[1]])


def _run_vote(dets: list, run: list, measured: list, p: UnderwaterParams = PARAMS) -> float:
    """Motion along the axis over a run [px] (``measured``: indices measured at the start).

    Where frames with both ends measured lie about the run, the mid-point's
    velocity over them (:func:`_mid_velocity`, across runs) times the
    frames of the run, projected on each frame's axis: a body moving a
    pixel a frame or less, measured to a pixel, splits into short runs
    whose own motion is noise. Else the motion of a common point from frame
    to frame within the run.
    """
    ends = [i for i in measured if dets[i][1].cg_from == "ends"]
    ks = np.array([dets[j][0] for j in ends], float)
    mids = np.array([0.5 * (dets[j][1].head_px + dets[j][1].tail_px) for j in ends]).reshape(-1, 2)
    vote, used = 0.0, 0
    for n_, i in enumerate(run):
        v = _mid_velocity(dets[i][0], ks, mids, p)
        if v is None:
            continue
        d = dets[i][1]
        u = d.head_px - d.tail_px
        gap = (dets[run[n_ + 1]][0] - dets[i][0]) if n_ + 1 < len(run) else (
            dets[i][0] - dets[run[n_ - 1]][0] if n_ > 0 else 1)
        vote += float(v @ u) / float(np.hypot(*u)) * gap
        used += 1
    if used:
        return vote
    vote, pairs = 0.0, 0
    for i, j in zip(run[:-1], run[1:]):
        m = _motion(dets, i, j, i)
        if m is not None:
            vote, pairs = vote + m, pairs + 1
    if pairs:
        return vote
    # no two frames of the run share a point (a lone frame between
    # unmeasured ones, say): the motion of each of its frames with both ends
    # measured from the nearest such frames before and after it (their
    # mid-points do not depend on the orientation)
    before = [j for j in ends if j < run[0]]
    after = [j for j in ends if j > run[-1]]
    for i in run:
        if dets[i][1].cg_from != "ends":
            continue
        for a, b in ((before[-1] if before else None, i), (i, after[0] if after else None)):
            if a is not None and b is not None:
                m = _motion(dets, a, b, i)
                vote += 0.0 if m is None else m
    return vote


def orient_by_motion(dets: list, p: UnderwaterParams = PARAMS) -> int:
    """Fix the orientation of whole runs of frames by the direction of motion.

    A body entering the water moves nose first: between two frames its
    measured point (the visible end, or the mid-point) moves along tail ->
    head. ``dets`` is the list of ``(frame, Detection)``; a run is a sequence
    of measured frames whose axis keeps its sense. Where the summed motion
    along the axis of a run is negative, every detection of the run is
    replaced by its other orientation (``Detection.alt``; a detection without
    one is dropped, ``reason = orientation_unsure``). Where the summed motion
    exceeds ``motion_min_px`` either way, a detection flagged only for an
    orientation its width profile could not tell (``orientation_unsure``,
    both ends measured) is kept as measured (``ok``). Returns the number of
    detections swapped.
    """
    measured = [i for i, (_, d) in enumerate(dets) if d.head_px is not None]
    swapped = 0
    for run in _runs(dets):
        vote = _run_vote(dets, run, measured, p)
        if vote < 0:
            for i in run:
                k, d = dets[i]
                if d.alt is not None:
                    dets[i] = (k, swap(d))
                    swapped += 1
                else:
                    # measured the wrong way round, the other way not at all
                    dets[i] = (k, Detection(reason="orientation_unsure", visible=d.visible))
        if abs(vote) > p.motion_min_px:
            # the motion settles the run's orientation: a frame whose only
            # flaw was an orientation its profile could not tell is measured
            for i in run:
                d = dets[i][1]
                if d.reason == "orientation_unsure" and d.cg_from == "ends":
                    d.ok, d.reason = True, ""
    return swapped


def confirm_stern(dets: list, length_px: float, p: UnderwaterParams = PARAMS) -> int:
    """Withhold ``ok`` from a whole body whose tail the track does not confirm.

    Without the stern face the tail rests on the narrowing stern profile
    alone, which bubbles along the stern cone, a highlight along the outline
    (its inner edge taken for the silhouette's) or the refit at the known
    length drag along the axis. Where the track has ``amp_ref_rows`` ok rows
    or more whose tail is on the face, the median of their width amplitudes
    (fitted edge widths over the known profile) is what this footage's
    blur, scale and shading give a correctly placed silhouette; an ok row
    without a face whose widths come out narrower by ``eroded_amp`` and by
    ``amp_spread`` times the robust spread (1.4826 MAD) of those rows has
    its edges inside the outline, and its tail is not trusted. Such a
    row becomes ``end_hidden`` with its CG from the nose and the known
    length along the measured axis (``nose_and_length``, the tail placed
    there). Measured on tuning clips (docs/tracking.md, method step 9).
    Applied once the orientation is settled (after :func:`orient_by_motion`),
    so the tracking itself does not change. ``dets`` is changed in place;
    returns the number of rows changed.
    """
    ref = np.array([d.width_amp for _, d in dets if d.ok and d.stern_face])
    if ref.size < p.amp_ref_rows:
        return 0
    mid = float(np.median(ref))
    spread = 1.4826 * float(np.median(np.abs(ref - mid)))
    floor = mid - max(p.eroded_amp, p.amp_spread * spread)
    n = 0
    for _, d in dets:
        if not d.ok or d.stern_face or not d.width_amp < floor:
            continue
        u = d.head_px - d.tail_px
        u = u / np.hypot(*u)
        d.ok, d.reason, d.cg_from = False, "end_hidden", "nose_and_length"
        d.tail_px = d.head_px - length_px * u
        d.length_px = float(length_px)
        n += 1
    return n


TUKEY_C = 4.685   # the biweight's tuning constant (95 % efficiency for Gaussian noise)


def smooth_mid(k: np.ndarray, mid: np.ndarray, k0: float, p: UnderwaterParams = PARAMS):
    """The mid-point at frame ``k0`` from a quadratic in time through ``(k, mid)`` [px].

    Tukey-biweight reweighted least squares (``motion_iter`` passes), so
    that a few rows off the motion do not move it; returns the fitted
    ``(u, v)`` at ``k0``, the robust scale of the residuals (1.4826
    times the median distance, at least ``motion_scale_floor_px``) and the
    leverage of ``k0`` (``[(X^T W X)^-1]_00`` with ``W`` the final weights,
    each at most 1: the variance of the fitted value there in units of the
    scale squared; small amid the rows, larger toward their ends).
    """
    X = np.stack([np.ones_like(k), k - k0, (k - k0) ** 2], axis=1)
    w = np.ones(len(k))
    beta = np.zeros((3, 2))
    scale = p.motion_scale_floor_px
    for _ in range(p.motion_iter):
        sw = np.sqrt(w)[:, None]
        beta = np.linalg.lstsq(X * sw, mid * sw, rcond=None)[0]
        r = np.hypot(*(mid - X @ beta).T)
        scale = max(1.4826 * float(np.median(r)), p.motion_scale_floor_px)
        u = r / (TUKEY_C * scale)
        w = np.where(u < 1.0, (1.0 - u * u) ** 2, 0.0)
        if np.count_nonzero(w) < 3:
            break
    A = (X * w[:, None]).T @ X
    try:
        lev = float(np.linalg.inv(A)[0, 0])
    except np.linalg.LinAlgError:
        lev = float("inf")
    return beta[0], scale, lev


def confirm_motion(dets: list, p: UnderwaterParams = PARAMS) -> int:
    """Withhold ``ok`` from a whole body whose position the track's motion does not confirm.

    A rigid body's mid-point moves smoothly from frame to frame. Both ends
    can slide along the axis together, the length kept (onto a bubble
    trail behind the stern and a faint nose, say), and then every check of
    one frame passes. For each ok row, the mid-points of the other measured
    rows within ``motion_window`` sampling steps (``motion_min_rows`` of them
    at least, ``motion_side_rows`` of them on either side) give a robust
    quadratic in time (:func:`smooth_mid`); where the row's mid-point lies
    off it by more than ``off_track_px`` and ``off_track_spread`` times the
    fit's robust scale and ``sqrt(1 + leverage)``, the row becomes
    ``off_track`` (``ok = 0``, its numbers kept). So does an ok row with
    fewer than ``motion_min_rows`` measured rows within ``motion_window``
    sampling steps of it (the step of the sampled frames, measured or not):
    no track confirms it. A track of ``motion_min_rows`` measured rows or
    fewer is not judged at all. Measured on tuning clips (docs/tracking.md,
    method step 10). All rows are judged on the track as it was measured;
    ``dets`` is changed in place; returns the number of rows changed.
    """
    rows = [i for i, (_, d) in enumerate(dets) if d.head_px is not None and d.cg_from]
    if len(rows) <= p.motion_min_rows:
        return 0
    k = np.array([dets[i][0] for i in rows], float)
    mid = np.array([0.5 * (dets[i][1].head_px + dets[i][1].tail_px) for i in rows])
    step = float(np.median(np.diff(k))) if len(k) > 1 else 1.0
    reach = p.motion_window * max(step, 1.0)
    # the lone-row test counts in sampling steps (every sampled frame,
    # measured or not): the gaps between measured rows, which ``reach``
    # follows, widen where the track is found only now and then
    k_all = np.array([kk for kk, _ in dets], float)
    sampled = float(np.median(np.diff(k_all))) if len(k_all) > 1 else 1.0
    off = []
    for j, i in enumerate(rows):
        if not dets[i][1].ok:
            continue
        if np.count_nonzero(np.abs(k - k[j]) <= p.motion_window * max(sampled, 1.0)) - 1 \
                < p.motion_min_rows:
            # too few measured rows about it: no track confirms it
            off.append(i)
            continue
        near = np.abs(k - k[j]) <= reach
        near[j] = False
        if np.count_nonzero(near) < p.motion_min_rows or min(
                np.count_nonzero(near & (k < k[j])),
                np.count_nonzero(near & (k > k[j]))) < p.motion_side_rows:
            continue   # too few rows about it, or too few on one side (an extrapolation)
        at, scale, lev = smooth_mid(k[near], mid[near], k[j], p)
        # a new point's residual has the variance scale^2 (1 + lev): a row
        # near the end of the rows about it is allowed more
        if np.hypot(*(mid[j] - at)) > max(p.off_track_px,
                                          p.off_track_spread * scale * np.sqrt(1.0 + lev)):
            off.append(i)
    for i in off:
        d = dets[i][1]
        d.ok, d.reason = False, "off_track"
    return len(off)


def confirm_placement(dets: list, p: UnderwaterParams = PARAMS) -> int:
    """Withhold ``ok`` from a whole body whose placement along its axis the edges leave open.

    Where the free fit came out longer or shorter than the known length, the
    silhouette is refitted at the known length from either end
    (:meth:`~pipeline.vision.underwater_fit.SilhouetteFit.refine`). Two refits
    that settle more than ``refit_apart_px`` apart with rms values within
    ``refit_margin`` of each other (``Detection.ends_apart``) are two
    placements the edges cannot choose between: the row becomes
    ``length_mismatch`` (``ok = 0``, its numbers kept). A track-level rule, so
    that the tracking itself runs as before (such a row still seeds the next
    prediction). ``dets`` is changed in place; returns the number of rows
    changed.
    """
    n = 0
    for _, d in dets:
        if d.ok and d.ends_apart > p.refit_apart_px:
            d.ok, d.reason = False, "length_mismatch"
            n += 1
    return n


def finish_track(dets: list, length_px: float, p: UnderwaterParams = PARAMS) -> None:
    """The track-level rules of an under-water track, in place: the orientation of
    its runs by their motion, the tail check of the ok rows (:func:`confirm_stern`),
    the placement check (:func:`confirm_placement`), then the check of their
    positions against the motion (:func:`confirm_motion`)."""
    orient_by_motion(dets, p)
    confirm_stern(dets, length_px, p)
    confirm_placement(dets, p)
    confirm_motion(dets, p)
