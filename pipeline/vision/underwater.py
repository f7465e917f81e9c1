"""Under-water measurement: the body from its two silhouette edges, not its grey level.

Under water the body is seen against turbid water and a bright, speckled
bubble cloud that trails from it and overlaps it; the temporal background is
spoilt by the cloud and the body's grey level may lie between the water's and
the cloud's. What stays is the geometry of the silhouette:

1. **Coherent edges.** The frame is median filtered (5 x 5), which removes
   isolated bubble speckle but keeps a straight edge in place. Edges (Canny,
   thresholds from the frame's own gradient percentiles) are kept where the
   gradient direction is coherent over a window (structure tensor coherence):
   a silhouette edge is, speckle is not.
2. **Line pair.** Long straight segments (probabilistic Hough) are paired when
   they are parallel and ``2 R`` apart (the known diameter); the mid-line of
   the best pair is the axis estimate. Between frames the ends predicted from
   the last two measurements replace this search.
3. **Edge template along the axis.** In a strip aligned with the axis the
   ridge strength of the grey-level gradient across the axis (gradient minus
   its local mean across the axis, so uniform speckle texture scores zero) is
   summed at ``t = +-r(s - s_tail)`` of the known profile for every tail
   station ``s_tail`` and both orientations: the best station and orientation
   put the known silhouette on the edges (nose ogive, cylinder, truncated
   stern). Only columns in usable view count.
4. **Sub-pixel.** Per column the two edges are located to a fraction of a
   pixel near the template (steepest grey-level change); their midpoints give
   the axis (robust line fit), their distance the width ``w(s)``, which is
   fitted by the known width profile (:func:`pipeline.vision.detect.fit_profile`)
   with the length free (both ends in view) or fixed to the known length (one
   end out of view). Columns where an edge is hidden (bubbles in front of it)
   do not count. Where the flat stern face is in view, its steepest change
   along the axis places the tail; where it is not (hidden by bubbles, or an
   edge crossing it) and the fitted length is 1.5 px to 2 % off the known
   one, the tail follows from the nose and the known length, since bubbles
   along the stern cone drag the narrowing profile while the nose is in
   clear water. A steepest change further from that point than the fitted
   stern (by 1 px) is an edge in the bubbles, not the face.

5. **Checks and orientation.** A measurement counts only where most body
   columns in view have an edge on the fitted silhouette, standing out of
   the changes about it (``no_contrast`` otherwise), and an end only
   where its narrowing profile does. An end is *in view* where the fitted
   silhouette about it lies in the picture and under the surface; an end in
   view whose profile finds no edges (bubbles in front of it) is
   ``end_hidden``, not ``partly_visible``. Both orientations are measured; within
   a frame the profile and continuity choose, over the track the motion does
   (:func:`orient_by_motion`: the body moves nose first). Between frames
   the ends predicted from the last two measurements seed the measurement,
   kept only within ``plausible_L`` of the length of the prediction.
   Once the track is finished, an ok row whose mid-point lies off a robust
   quadratic in time through the rows about it is ``off_track``
   (:func:`~pipeline.vision.underwater_orient.confirm_motion`).

The pieces: :mod:`~pipeline.vision.underwater_frame` (the filtered frames,
filled by tiles where strips read them), :mod:`~pipeline.vision.underwater_search`
(steps 1-3 and the edge template; the whole-frame search on a reduced grid),
:mod:`~pipeline.vision.underwater_fit` (step 4),
:mod:`~pipeline.vision.underwater_measure` (one frame: both orientations, or
the predicted one once the motion has settled it; flags),
:mod:`~pipeline.vision.underwater_orient` (the motion rule), and
:class:`~pipeline.vision.underwater_params.UnderwaterParams` (every tuning
constant); this module tracks in time.

``cg_from`` of the result: ``ends`` (both ends measured),
``nose_and_length`` (the nose measured, the tail and CG from the known
length along the measured axis) or ``tail_and_length``.
"""

from __future__ import annotations

import numpy as np

from pipeline.vision.body import Detection, FrameContext
from pipeline.vision.underwater_measure import FrameMeasurer, quality
from pipeline.vision.underwater_orient import finish_track, orient_by_motion, swap
from pipeline.vision.underwater_params import PARAMS, UnderwaterParams
from pipeline.vision.underwater_frame import UnderwaterFrame, preprocess
from pipeline.vision.underwater_search import line_pair_axes

__all__ = ["UnderwaterTracker", "UnderwaterParams", "PARAMS", "orient_by_motion", "finish_track",
           "preprocess", "line_pair_axes"]


class UnderwaterTracker:
    """Frame-by-frame under-water measurement (module doc), with prediction in time."""

    def __init__(self, ctx: FrameContext, p: UnderwaterParams = PARAMS):
        self.ctx = ctx
        self.p = p
        self.measurer = FrameMeasurer(ctx, p)
        self.loose = FrameMeasurer(ctx, p, strict=False)   # edges on their window's border too
        # [(k, head_px, tail_px, other)] of the last trusted measurements;
        # ``other`` the (head, tail) of the other orientation's fit, or None
        self.last: list = []
        self.misses = 0        # sampled frames without a measurement since the last one
        self.lost: list = []   # the last measurements before the track was lost
        self.settled = 0       # consecutive measurements moving nose first (by motion_min_px)
        self.frame = UnderwaterFrame(ctx.image_shape, ctx.usable_rows, p)

    def measure(self, frame: UnderwaterFrame, center, direction, head_prior=None, window=False,
                single=False, gate=None) -> Detection:
        """One frame about an axis estimate (:meth:`FrameMeasurer.measure`)."""
        return self.measurer.measure(frame, center, direction, head_prior, window, single, gate)

    def predict(self, k: int):
        return self._predict_from(self.last, k)

    def _predict_from(self, last: list, k: int):
        """Head and tail in frame ``k`` at constant velocity from the last two measurements."""
        if not last:
            return None
        if len(last) == 1:
            return last[-1][1], last[-1][2]
        (k1, h1, t1, _), (k2, h2, t2, _) = last[-2], last[-1]
        if float((h1 - t1) @ (h2 - t2)) < 0:
            # measured the other way round (the motion settles it at the
            # end): the same end follows the same end
            h1, t1 = t1, h1
        a = (k - k2) / (k2 - k1)
        if a > self.p.extrapolate_max:
            return h2, t2
        return h2 + a * (h2 - h1), t2 + a * (t2 - t1)

    def step(self, k: int, gray: np.ndarray) -> Detection:
        """Measure frame ``k`` (grey uint8): prediction first, else the line-pair search."""
        frame = self.frame.load(gray)
        if self._moving_stern_first():
            self._turn_round()
            self.settled = 0
        pred = self.predict(k)
        if pred is not None:
            det = self._from_prediction(frame, pred)
            if det is not None:
                return self._accept(k, det, predicted=True)
        det = self._search(k, frame, pred)
        if det is not None:
            return self._accept(k, det)
        self.misses += 1
        if self.misses >= self.p.lost_after and self.last:
            # lost: a prediction from measurements this old holds the search
            # to the wrong place; start afresh from the line pairs
            self.lost, self.last = self.last, []
        return Detection(reason="not_found")

    def _from_prediction(self, frame, pred) -> Detection | None:
        """The measurement seeded by the predicted ends, None unless it lies near them.

        Where the edges inside their windows bear no measurement near the
        prediction, or a body wholly in view but not ok (a placement pulled
        off by a bubble trail, say, that only the maxima on the windows'
        borders draw back), the frame is measured again taking those too,
        and the better measurement kept.
        """
        det = self._predicted(frame, pred)
        if det is not None and (det.ok or det.cg_from and det.visible < self.p.whole):
            # ok, or a body partly in view measured as well as it can be
            return det
        det2 = self._predicted(frame, pred, self.loose)
        if det2 is not None and (det is None or quality(det2) > quality(det)):
            return det2
        return det

    def _predicted(self, frame, pred, measurer: FrameMeasurer | None = None) -> Detection | None:
        """One measurement from the prediction (:meth:`_from_prediction`), by
        ``measurer`` (default the tracker's own, with the strict edge rule)."""
        m = measurer or self.measurer
        h, t = pred
        if self.settled >= self.p.settled_frames:
            # the motion has settled the orientation: the predicted one only,
            # both again where it does not land near the prediction
            det = m.measure(frame, (h + t) / 2.0, h - t, head_prior=h, window=True, single=True)
            if det.head_px is not None and self._plausible(det, pred):
                return det
        det = m.measure(frame, (h + t) / 2.0, h - t, head_prior=h, window=True)
        return None if det.head_px is None else self._near(det, pred)

    def _search(self, k: int, frame, pred) -> Detection | None:
        """The best measurement on the line-pair axis estimates of the whole frame, or None."""
        best = None
        gate = self._search_gate(k, pred)
        for c, e, _ in line_pair_axes(frame.full_med(), self.ctx.body, p=self.p):
            det = self.measure(frame, c, e, head_prior=None if pred is None else pred[0],
                               window=False, gate=gate)
            if det.head_px is None:
                continue
            if pred is not None and len(self.last) >= 2:
                det = self._near(det, pred)
            elif pred is None and self.lost and not det.ok:
                # afresh after a loss: a body measured in part is kept only
                # near where the old track would be (one end of a body leaving
                # the picture is easily taken for the other)
                det = self._near(det, self._predict_from(self.lost, k))
            if det is None:
                continue
            key = (det.ok, det.cg_from != "", -det.fit_rms if np.isfinite(det.fit_rms) else -9)
            if best is None or key > best[0]:
                best = (key, det)
        return None if best is None else best[1]

    def _search_gate(self, k: int, pred):
        """The test of a template placement the search could keep (the rules of
        :meth:`_search`, with ``gate_slack_L`` of the length for what the
        refinement may still move), or None where any placement may be kept."""
        p = self.p
        L = self.ctx.body.length_px
        tol = (p.plausible_L + p.gate_slack_L) * L
        if pred is not None and len(self.last) >= 2:
            ref, whole = pred, None
        elif pred is None and self.lost:
            # a body that may be whole (ok) is kept anywhere
            ref, whole = self._predict_from(self.lost, k), p.whole - p.gate_view_slack
        else:
            return None

        def gate(head, tail, visible) -> bool:
            if whole is not None and visible >= whole:
                return True
            h, t = ref
            return bool(np.hypot(*(head - h)) < tol and np.hypot(*(tail - t)) < tol
                        or np.hypot(*(head - t)) < tol and np.hypot(*(tail - h)) < tol)
        return gate

    def _moving_stern_first(self) -> bool:
        """The last two measurements moved backwards along their axis (by ``motion_min_px``).

        A body under water moves nose first (:func:`orient_by_motion`); a
        track that moves stern first was measured the wrong way round, where
        the width profile could not tell the ends apart (bubbles, noise).
        """
        if len(self.last) < 2:
            return False
        (_, h1, t1, _), (_, h2, t2, _) = self.last[-2], self.last[-1]
        u = h2 - t2
        if float((h1 - t1) @ u) <= 0:
            return False
        u = u / np.hypot(*u)
        return float(((h2 + t2) - (h1 + t1)) @ u) / 2.0 < -self.p.motion_min_px

    def _turn_round(self) -> None:
        """The track's measurements in their other orientation (its fit where there is one)."""
        turned = []
        for k, h, t, other in self.last:
            if other is not None:
                turned.append((k, other[0], other[1], (h, t)))
            else:
                turned.append((k, t, h, None))
        self.last = turned

    def _near(self, det: Detection, ref) -> Detection | None:
        """``det`` where both its ends lie near ``ref`` (head, tail), its other
        orientation where that one's do, else None."""
        if self._plausible(det, ref):
            return det
        if det.alt is not None and self._plausible(det.alt, ref):
            return swap(det)
        return None

    def _plausible(self, det: Detection, pred) -> bool:
        h, t = pred
        tol = self.p.plausible_L * self.ctx.body.length_px
        return bool(np.hypot(*(det.head_px - h)) < tol and np.hypot(*(det.tail_px - t)) < tol)

    def _accept(self, k: int, det: Detection, predicted: bool = False) -> Detection:
        if det.ok or det.cg_from:
            other = None if det.alt is None or det.alt.head_px is None else (
                det.alt.head_px, det.alt.tail_px)
            self.settled = self.settled + 1 if predicted and self._nose_first(det) else 0
            self.last = self.last[-1:] + [(k, det.head_px, det.tail_px, other)]
            self.misses = 0
            self.lost = []
        else:
            self.settled = 0
        return det

    def _nose_first(self, det: Detection) -> bool:
        """``det`` moved nose first from the last measurement, by more than ``motion_min_px``
        along its axis, with the same end in view (the point of :func:`orient_by_motion`)."""
        if not self.last:
            return False
        _, h1, t1, _ = self.last[-1]
        u = det.head_px - det.tail_px
        if float((h1 - t1) @ u) <= 0:
            return False
        u = u / np.hypot(*u)
        if det.cg_from == "nose_and_length":
            move = det.head_px - h1
        elif det.cg_from == "tail_and_length":
            move = det.tail_px - t1
        else:
            move = 0.5 * ((det.head_px + det.tail_px) - (h1 + t1))
        return float(move @ u) > self.p.motion_min_px
