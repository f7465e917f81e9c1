"""Video stage: frame-exact sampling and head/tail extraction (Eqs. 21-22).

Library API
-----------
``track_video(video_path, camera, every=None, overlay=None, quiet=True)``
    -> ``pandas.DataFrame``, one row per sampled frame, columns in this order::

        t_s, frame, head_x_mm, head_y_mm, tail_x_mm, tail_y_mm,
        cg_x_mm, cg_y_mm, slope_deg, ok,
        reason, cg_from, visible, length_mm, head_u_px, head_v_px, tail_u_px,
        tail_v_px, fit_rms, contrast

    ``camera`` is a :class:`pipeline.vision.camera.CameraModel` (the view
    and the body's outline and CG station; the caller builds it from its
    configuration). World frame, head, tail, CG and slope
    as in ``docs/formats.md``: ``x_mm = (u - u0) * mm_per_px``,
    ``y_mm = (v0 - v) * mm_per_px``; CG at ``cg_from_tail_m`` along
    tail->head (Eq. 21); slope below the horizontal direction of travel with
    atan2, unwrapped along the track (Eq. 22), both from
    :func:`pipeline.kinematics.cg_and_slope`. ``t_s = t0_s + frame / fps``
    (configured fps), ``frame`` counts decoded frames from 0.
    ``ok = 1`` when the whole body was in usable view and measured; otherwise
    ``reason`` says why (``partly_visible``, ``no_end_visible``,
    ``not_found``, ``no_contrast``, ``poor_fit``, ``length_mismatch``,
    ``orientation_unsure``); numbers are given where one end could still be
    measured (``partly_visible``) and, flagged ``poor_fit``, where the width
    profile did not fit (do not use those). ``cg_from`` says how the CG was
    obtained: ``ends`` (both ends measured), ``nose_and_length`` or
    ``tail_and_length`` (one end measured, the other and the CG from the
    known length along the measured axis), empty where nothing was measured.
    Under water the measurement uses the silhouette edges only
    (:mod:`pipeline.vision.underwater`); there ``reason`` may also be
    ``no_support``, ``too_little_visible``, ``end_hidden`` (the whole body
    in view, one end's outline hidden: numbers from the other end) or
    ``off_track`` (both ends measured, the mid-point off the track's motion
    or too few measured rows about it to confirm it: numbers kept), and
    ``length_mismatch`` also where two refits at the known length settle
    apart, fitting as well (numbers kept).
    ``df.attrs``: ``frames_decoded``, ``frames_in_header``, ``fps_file``,
    ``every``, ``medium``, ``warnings`` (fps disagreement, truncation).
``track_frames(frames, background, camera, parallel=True)``
    The same on ``(frame_index, grey image)`` pairs already in memory. On
    shore a sequence of 200 frames or more is measured in two pieces, the
    second in a forked worker where the platform allows (the rows are the
    same either way); ``parallel=False`` measures one by one in one piece.
``draw_detection(frame, head_px, tail_px, ok, cg_fraction, label)`` and
``draw_track_row(frame, row, cg_fraction)``
    Draw axis, head (red), tail (blue) and CG (yellow) on a frame (BGR copy);
    ``row`` is a row of the track table. The report uses it for one frame
    per camera.
``side_by_side(left, right)``, ``png_bytes(img)``, ``png_rgb(data, max_px=None)``
    Still images for the documents (:mod:`pipeline.vision.images`): two
    views on one canvas, a frame as PNG bytes and PNG bytes as RGB.
``read_frame(video_path, index, gray=False)``
    Frame ``index`` counted from the start of the file (no seeking), to draw
    a row of ``track.csv`` on the very frame it was measured on.

Method: :mod:`pipeline.vision.background` (temporal median background,
noise from the frame itself), :mod:`pipeline.vision.candidates` (body
candidates), :mod:`pipeline.vision.strip` (strips along the axis, width
profile, edges, stern face), :mod:`pipeline.vision.fitting` (robust fits,
the width-profile fit), :mod:`pipeline.vision.detect` (one frame's
measurement and its flags), :mod:`pipeline.vision.tracker` (the running
on-shore track), :mod:`pipeline.vision.pieces` (long sequences in parallel
pieces), :mod:`pipeline.vision.underwater` (the under-water method),
:mod:`pipeline.vision.video` (frame-exact decoding without seeking). See
``docs/tracking.md``.
"""

from pipeline.vision.camera import CameraModel, looks_from_below
from pipeline.vision.images import png_bytes, png_rgb, side_by_side
from pipeline.vision.overlay import draw_detection, draw_track_row
from pipeline.vision.track import COLUMNS, EXTRA_COLUMNS, track_frames, track_video
from pipeline.vision.video import read_frame

__all__ = ["COLUMNS", "EXTRA_COLUMNS", "CameraModel", "draw_detection", "draw_track_row",
           "looks_from_below", "png_bytes", "png_rgb", "read_frame", "side_by_side",
           "track_frames", "track_video"]
