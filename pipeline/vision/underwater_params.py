"""Tuning constants of the under-water measurement, grouped by the step they belong to.

The steps are those of :mod:`pipeline.vision.underwater`. Lengths are in
pixels (``_px``), in body radii (``_r``, of the cylinder radius ``R``) or in
body lengths (``_L``); shares are of columns or of a score.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class UnderwaterParams:
    """All tuning constants of the under-water method (one frozen set, :data:`PARAMS`)."""

    # 1. coherent edges (the search after a loss)
    median_ksize: int = 5               # px, speckle suppression (keeps straight edges in place)
    surface_pad_px: int = 2             # rows under the water line also left out
    bottom_pad_px: int = 1              # rows above the lower limit of the view left out
    search_blur_sigma: float = 1.2      # px, before the gradient of the search
    coherence_sigma: float = 4.0        # px, structure-tensor window
    coherence_min: float = 0.6          # edges with a less coherent gradient are speckle
    search_border_px: int = 7           # erosion of the usable view (kernel size)
    canny_high_pct: float = 97.0        # percentile of the gradient magnitude: Canny's high threshold
    canny_low_ratio: float = 0.4        # low threshold / high
    # 2. line pairs
    hough_step_deg: float = 0.5         # angle bins (pairs need 4 deg; the strip refines the axis)
    hough_votes_px: int = 20            # votes: the larger of this and a share of L
    hough_votes_L: float = 0.08
    hough_len_px: float = 20.0          # shortest segment: the larger of this and a share of L
    hough_len_L: float = 0.12
    hough_gap_px: float = 5.0           # longest gap in a segment: the larger of this and a share of L
    hough_gap_L: float = 0.02
    max_segments: int = 80
    search_relax: float = 0.5           # votes and length of a second pass where the first pairs none
    pair_parallel_deg: float = 4.0      # two edges of one body are this parallel
    pair_sep_r: tuple = (1.6, 2.3)      # and this far apart (the diameter is 2)
    pair_overlap_L: float = 0.1         # overlapping along the axis by at least this
    single_edges: int = 4               # longest single edges giving axes R to either side
    single_edge_L: float = 0.2          # at least this long
    single_edge_score: float = 0.25     # score per pixel of a single edge (a pair's is 1)
    distinct_cos: float = 0.99          # axes closer than R and more parallel are one
    max_axes: int = 4
    # 3. axis from ridge pairs in the strip
    ridge_win_px: int = 9               # across the axis: local mean removed from the gradient
    ridge_along_px: int = 3             # along: straight edges persist
    ridge_slack_px: int = 3             # max filter across: tolerate an axis a pixel off
    pair_reach_px: int = 16             # offsets of the axis searched either side
    pair_min_cols: int = 10             # columns with a distinct pair needed for a line
    pair_keep_pct: float = 50.0         # the stronger half of them carry it
    ransac_tries: int = 60
    ransac_span: float = 0.1            # two samples this far apart (share of the columns)
    ransac_inlier_px: float = 1.5
    ransac_refits: int = 2
    pair_apart_r: float = 0.25          # two axis lines this far apart somewhere are two answers
    # 4. edge template
    strip_half_r: float = 1.6           # strip half-width: this many radii plus strip_pad_px
    strip_pad_px: float = 10.0
    search_pad_px: float = 8.0          # strip beyond the body's length and 2 R, after a loss
    predicted_half_L: float = 0.8       # strip half-length about a predicted centre
    window_L: float = 0.15              # tail station within this of the prediction
    template_r_px: float = 1.5          # template points with a thinner radius are left out
    cylinder_frac: float = 0.97         # r above this share of R: the cylinder
    cylinder_weight: float = 0.2        # its template weight (the shaped ends carry the station)
    end_reach_px: float = 12.0          # shift of each shaped end tried in pass 2
    end_cover: float = 0.9              # share of its template in the strip and in view
    min_end_points: int = 4             # template points of a shaped end needed
    min_view_L: float = 0.1             # columns in view needed for a strip, share of L
    prior_margin: float = 1.3           # score ratio below which continuity picks the orientation
    unsure_margin: float = 1.05         # and below which, without a track, it stays unsure
    # 5. sub-pixel edges and width profile
    smooth_sigma: float = 1.0           # px, the lightly smoothed frame of pass 2
    refine_pad_px: float = 20.0         # strip beyond the ends and 2 R, first pass of pass 2
    iterate_pad_px: float = 6.0         # the same, sub-pixel passes
    refine_iter: int = 8                # sub-pixel passes (edge search window follows the fit)
    refit_iter: int = 3                 # passes of a refit at the known length
    edge_win_px: float = 2.5            # edge search window about the fitted silhouette
    view_margin_px: float = 2.0         # beyond the expected silhouette in view for a column
    end_view_margin_px: float = 0.5     # the same for an end to count as in view
    end_margin_px: float = 0.5          # beyond an end, along the axis, in view
    end_inward_px: float = 3.0          # and this far inward
    cylinder_cols_frac: float = 0.9     # columns of r > this share of R: the cylinder ...
    thin_r_px: float = 3.0              # ... or of r above this where too few are
    min_cyl_cols: int = 5
    edge_level: float = 0.3             # an edge counts above this share of the median edge
    min_axis_cols: int = 10             # edge midpoints needed for the axis
    width_r_px: float = 2.0             # half-widths from thinner columns are not used
    fit_max_iter: int = 8               # Gauss-Newton iterations of the width fit
    converged_px: float = 0.05          # passes stop when the fit moves less
    length_tol: float = 0.02            # |length / known - 1| above which it is refitted
    tail_slack_px: float = 1.5          # no stern face and the length off by more: nose + length
    face_slack_px: float = 1.0          # a face this much further than the fit: a bubble edge
    # 6. checks
    support_px: float = 1.0             # an edge within this of the fitted silhouette supports it
    support_r_px: float = 2.5           # columns of r above this count for the support
    min_support: float = 0.6            # share of supporting columns for a measurement
    min_contrast: float = 2.5           # supporting edges' median change over the mean one
    contrast_gap_px: float = 2.0        # about them: rows this far beyond the edge windows
    min_end_support: float = 0.5        # the same for the columns of one shaped end
    min_end_cols: int = 4               # columns of a shaped end needed to judge it
    face_length_px: float = 1.0         # a stern face this close to the known length from a seen
    #                                     nose confirms the tail without its cone's edges
    min_axis_fraction: float = 0.3      # visible share of the length needed for an axis
    view_slack: float = 0.1             # placed by the template with less than that minus this
    #                                     in view, an orientation is not refined
    whole: float = 0.999                # visible share: the whole body
    amp_range: tuple = (0.6, 1.6)       # sane amplitude of the width fit
    eroded_amp: float = 0.01            # without a stern face, widths this much narrower than the
    #                                     track's rows with one (edges inside the outline):
    #                                     the tail unconfirmed
    amp_ref_rows: int = 5               # ok rows with a stern face needed for that reference
    amp_spread: float = 2.0             # or this many of their robust spreads, the larger
    ok_length_px: float = 3.0           # an ok row's length within this of the known (and length_tol)
    refit_apart_px: float = 2.5         # two refits at the known length settled further apart ...
    refit_margin: float = 1.1           # ... with rms within this ratio: which end is right is unknown
    # 7-8. tracking in time
    plausible_L: float = 0.06           # both ends within this share of L of the prediction
    gate_slack_L: float = 0.1           # a search placement further off by more is not refined
    gate_view_slack: float = 0.1        # nor one this much short of whole in view (after a loss)
    extrapolate_max: float = 6.0        # sampling gaps (of the last one) a prediction reaches
    lost_after: int = 3                 # sampled frames without a measurement: track dropped
    motion_min_px: float = 1.0          # a track moving stern first by more is turned
    vel_frames: int = 8                 # twice this many detections with both ends nearest a
    #                                     frame in time: its mid-point velocity (motion rule)
    vel_min_points: int = 4             # fewer: the run's own frame-to-frame motion
    vel_min_span: int = 3               # frames the velocity's points must span
    settled_frames: int = 3             # measurements in a row moving nose first by more:
    #                                     the predicted orientation only is refined
    # 10. positions against the motion
    motion_window: int = 8              # sampling steps either side of a row: its neighbours
    motion_min_rows: int = 4            # measured neighbours needed to judge a row
    motion_side_rows: int = 1           # of them on either side in time at least
    motion_iter: int = 6                # reweighted passes of the quadratic in time
    motion_scale_floor_px: float = 0.3  # least robust scale of its residuals
    off_track_px: float = 2.0           # an ok row's mid-point further off the quadratic: off_track
    off_track_spread: float = 4.0       # and more than this many robust scales


#: the constants in use
PARAMS = UnderwaterParams()
