"""Under-water measurement of one frame about an axis estimate (steps 3-6).

:class:`FrameMeasurer` samples a strip along the estimate, corrects the axis
from ridge pairs, places the edge template in both orientations, refines
both (:class:`~pipeline.vision.underwater_fit.SilhouetteFit`) and turns the
result into a :class:`~pipeline.vision.detect.Detection` with its flags,
visibility and ``cg_from``.
"""

from __future__ import annotations

import numpy as np

from pipeline.vision.body import Detection, FrameContext, visible_fraction
from pipeline.vision.underwater_fit import Silhouette, SilhouetteFit, seen
from pipeline.vision.underwater_params import PARAMS, UnderwaterParams
from pipeline.vision.underwater_search import pair_axes, ridge, template_search


def quality(det: Detection) -> tuple:
    """Order of two measurements of one frame: ok, then measured, then with a CG.

    Ties keep the first (the sum-scored axis): where both lines give an ok
    measurement the sum's was the more accurate one in the bubble scenes.
    """
    return (det.ok, det.head_px is not None, det.cg_from != "")


class FrameMeasurer:
    """Steps 3-6 of :mod:`pipeline.vision.underwater` on one frame at a time."""

    def __init__(self, ctx: FrameContext, p: UnderwaterParams = PARAMS, strict: bool = True):
        self.ctx = ctx
        self.p = p
        self.fitter = SilhouetteFit(ctx.body, p, strict)   # (strict: its edge rule)
        self._templates: dict = {}   # the edge template's transforms per strip geometry

    def measure(self, frame, center, direction, head_prior=None, window=False,
                single=False, gate=None) -> Detection:
        """Measure around an axis estimate; ``window``: the estimate is a prediction
        (center = mid-point of predicted head and tail, direction tail -> head).
        ``frame`` is the :class:`~pipeline.vision.underwater_frame.UnderwaterFrame`.

        ``single`` (with ``window``, a track whose motion has settled its
        orientation): only the predicted orientation is refined, unless the
        edge template prefers the other one; the detection has no ``alt``.
        ``gate(head, tail, visible)``: a placement the caller could keep;
        where neither orientation placed by the template passes it, nothing
        is refined (``not_found``).
        """
        p = self.p
        body = self.ctx.body
        L = body.length_px
        R = body.r_max_px
        e = np.asarray(direction, float)
        e = e / np.hypot(*e)
        c = np.asarray(center, float)
        s_half = p.predicted_half_L * L if window else L + 2 * R + p.search_pad_px
        t_half = p.strip_half_r * R + p.strip_pad_px
        # pass 1: template along the axis (both orientations)
        S, s, t = frame.strip("med", c, e, (-s_half, s_half), t_half)
        colv = np.isfinite(S).all(axis=0).astype(float)
        if colv.sum() < p.min_view_L * L:
            return Detection(reason="not_found")
        _, Gr = ridge(S, p)
        lines = pair_axes(Gr, t[0] + 0.5, s, colv, R, p)
        if not lines:
            return self._measure_on(frame, c, e, s, t, colv, Gr, head_prior, window,
                                    single, gate)
        dets = []
        for ab in lines:
            # re-sample on the corrected axis
            n = np.array([-e[1], e[0]])
            c2 = c + ab[0] * n
            ang = np.arctan(ab[1])
            e2 = np.cos(ang) * e + np.sin(ang) * n
            S, s, t = frame.strip("med", c2, e2, (-s_half, s_half), t_half)
            colv = np.isfinite(S).all(axis=0).astype(float)
            _, Gr = ridge(S, p)
            dets.append(self._measure_on(frame, c2, e2, s, t, colv, Gr, head_prior, window,
                                         single, gate))
        # two axis lines (module doc, step 3): the better measurement, the
        # first on a tie (max keeps the first of equal keys)
        return max(dets, key=quality)

    def _stations(self, s, t, colv, Gr, window):
        """Best tail station and its score per orientation ``{reverse: (s_tail, score)}``."""
        p = self.p
        L = self.ctx.body.length_px
        windows = {}
        for rv in (False, True):
            windows[rv] = None
            if window:
                # predicted tail at s = -L/2 (head toward +s)
                st_pred = -0.5 * L if not rv else 0.5 * L
                windows[rv] = (st_pred - p.window_L * L, st_pred + p.window_L * L)
        res = {}
        found = template_search(self.ctx.body, Gr, t[0] + 0.5, s, colv, windows, p,
                                self._templates)
        for rv, (st, sc) in found.items():
            if st.size == 0:
                continue
            i = int(np.argmax(sc))
            res[rv] = (float(st[i]), float(sc[i]))
        return res

    def _measure_on(self, frame, c, e, s, t, colv, Gr, head_prior, window,
                    single=False, gate=None) -> Detection:
        """Steps 4-6 on the strip sampled along axis (c, e)."""
        p = self.p
        L = self.ctx.body.length_px
        res = self._stations(s, t, colv, Gr, window)
        if not res:
            return Detection(reason="not_found")
        if gate is not None and not any(gate(*self._placed(c, e, r_, res[r_][0]))
                                        for r_ in res):
            return Detection(reason="not_found")
        order = sorted(res, key=lambda r_: -res[r_][1])
        rv = order[0]
        margin = (res[order[0]][1] / max(res[order[1]][1], 1e-9)) if len(order) == 2 else np.inf
        if head_prior is not None and len(order) == 2 and margin < p.prior_margin:
            hp = [np.hypot(*(c + (res[r_][0] + (-L if r_ else L)) * e - head_prior))
                  for r_ in order]
            if hp[1] < hp[0]:
                rv = order[1]
                margin = 1.0 / max(margin, 1e-9)
        # both orientations are measured: the motion along the track decides
        # in the end (orient_by_motion), the profile and continuity here. A
        # prediction (head toward +s) whose orientation the motion has
        # settled and the template agrees with: that orientation only (the
        # track keeps only a measurement near the predicted ends, which the
        # other orientation's is not)
        tried = (rv,) if single and window and rv is False else (rv, not rv)
        outs, short = [], 0
        for r_ in tried:
            e_r = -e if r_ else e
            st_r = -res[r_][0] if r_ else res[r_][0]
            tail = c + st_r * e_r
            if visible_fraction(self.ctx, tail, tail + L * e_r) < p.min_axis_fraction - p.view_slack:
                # far too little of the body in view to be measured: pass 2
                # (most of the time of a frame) moves the ends by pixels only
                short += 1
                continue
            o = self.fitter.refine(frame, c, e_r, st_r)
            if o is not None:
                outs.append(o)
        if not outs:
            return Detection(reason="too_little_visible" if short == len(tried) else "not_found")
        return self._pick(outs, margin, head_prior)

    def _placed(self, c, e, reverse: bool, s_tail: float):
        """Head, tail and visible fraction of the template's placement of one orientation."""
        L = self.ctx.body.length_px
        e_r = -e if reverse else e
        tail = c + (-s_tail if reverse else s_tail) * e_r
        head = tail + L * e_r
        return head, tail, visible_fraction(self.ctx, tail, head)

    def _pick(self, outs: list, margin: float, head_prior) -> Detection:
        """The detection of the better orientation, carrying the other as ``alt``."""
        p = self.p
        L = self.ctx.body.length_px
        if len(outs) == 2:
            # the shaped ends decide: the width profile of the wrong
            # orientation fits the measured edge widths much worse
            outs.sort(key=lambda o: -o.fit.match)
            margin = outs[0].fit.match / max(outs[1].fit.match, 1e-3)
            if head_prior is not None and margin < p.prior_margin:
                hp = [np.hypot(*(o.c + (o.s_t + o.scale * L) * o.e - head_prior)) for o in outs]
                if hp[1] < hp[0]:
                    outs.reverse()
                    margin = 1.0 / max(margin, 1e-9)
        dets = [self.detection(o, margin if i == 0 else 1.0 / max(margin, 1e-9), head_prior)
                for i, o in enumerate(outs)]
        if len(dets) == 2 and dets[0].head_px is None and dets[1].head_px is not None:
            # the orientation whose shaped ends matched better has no end on
            # the outline at all (bubbles next to an end can do that): the
            # other one stands, and nothing competes with it
            dets = [self.detection(outs[1], np.inf, head_prior), dets[0]]
        det = dets[0]
        if len(dets) == 2 and dets[1].head_px is not None:
            det.alt = dets[1]
        return det

    def detection(self, o: Silhouette, margin, head_prior) -> Detection:
        """Flags, visibility and ``cg_from`` of one refined orientation (step 6)."""
        p = self.p
        ctx = self.ctx
        L = ctx.body.length_px
        fit = o.fit
        tail = o.c + o.s_t * o.e
        head = o.c + (o.s_t + o.scale * L) * o.e
        det = Detection(orientation_margin=float(margin))
        det.visible = visible_fraction(ctx, tail, head)
        # in view: the fitted silhouette about the end lies in the picture and
        # under the surface; seen: its narrowing profile is on the edges too
        tail_in = seen(o.s, o.colv_end, o.s_t, +1.0, p)
        head_in = seen(o.s, o.colv_end, o.s_t + o.scale * L, -1.0, p)
        det.fit_rms = float(fit.rms / (2.0 * ctx.body.r_max_px))
        det.length_px = float(o.scale * L)
        det.stern_face = bool(np.isfinite(fit.face_off))
        det.width_amp = float(fit.amp)
        det.ends_apart = float(fit.ends_apart)
        det.support = fit.support
        # the stern face placed the tail and the nose lies the known length
        # from it: two cues agree, whatever bubbles hide of the stern cone
        face_confirms = (det.stern_face and head_in and fit.sup_head >= p.min_end_support
                         and abs(o.scale - 1.0) * L <= p.face_length_px)
        tail_seen = tail_in and (fit.sup_tail >= p.min_end_support or face_confirms)
        head_seen = head_in and fit.sup_head >= p.min_end_support
        # an end in view whose outline finds no edges (bubbles in front of
        # it) is hidden, not out of view
        hidden = (tail_in and not tail_seen) or (head_in and not head_seen)
        if not (tail_seen or head_seen):
            det.reason = "end_hidden" if hidden else "no_end_visible"
            return det
        if fit.support < p.min_support:
            det.reason = "no_support"
            return det
        if fit.contrast < p.min_contrast:
            # edges no stronger than the changes about them: texture, not a body
            det.reason = "no_contrast"
            return det
        if det.visible < p.min_axis_fraction:
            det.reason = "too_little_visible"
            return det
        det.head_px, det.tail_px = head, tail
        if det.visible >= p.whole and tail_seen and head_seen:
            det.cg_from = "ends"
            det.reason = self._whole_body_flaw(det, fit, o.scale, margin, head_prior)
            det.ok = det.reason == ""
            return det
        det.cg_from = "nose_and_length" if head_seen else "tail_and_length"
        det.reason = "end_hidden" if det.visible >= p.whole and hidden else "partly_visible"
        if det.fit_rms > ctx.min_fit_quality:
            det.reason = "poor_fit"
            det.cg_from = ""
        return det

    def _whole_body_flaw(self, det, fit, scale, margin, head_prior) -> str:
        """The reason a body with both ends seen is not ok, or '' when it is."""
        p = self.p
        if det.fit_rms > self.ctx.min_fit_quality or not p.amp_range[0] < fit.amp < p.amp_range[1]:
            return "poor_fit"
        if abs(scale - 1.0) * self.ctx.body.length_px > min(p.length_tol * self.ctx.body.length_px,
                                                            p.ok_length_px):
            # the ends disagree with the known length by more than an end
            # may be off in an ok row: one of them is, and which is not known
            return "length_mismatch"
        if margin < p.unsure_margin and head_prior is None and det.alt is None:
            return "orientation_unsure"
        return ""
