"""Under-water pass 2: the known silhouette fitted to sub-pixel edges along an axis.

Step 5 of :mod:`pipeline.vision.underwater` for one orientation (head toward
``+s``): each shaped end re-placed on the edges of the lightly smoothed
frame, sub-pixel edges near the template, axis from their midpoints, the
width profile fitted to the half-widths; the length and stern-face rules;
the support of the fit on the edges (step 6 uses it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.vision.body import BodyModel
from pipeline.vision.fitting import fit_profile
from pipeline.vision.fitting import line_fit as _line_fit
from pipeline.vision.strip import FACE_REACH
from pipeline.vision.strip import edges_sub as _edges_sub
from pipeline.vision.strip import face_station as _face_station
from pipeline.vision.underwater_params import PARAMS, UnderwaterParams
from pipeline.vision.underwater_search import end_offsets, ridge


@dataclass
class Silhouette:
    """One refined orientation: axis ``(c, e)``, tail station, length scale, fit, columns."""

    c: np.ndarray
    s_t: float
    scale: float
    e: np.ndarray
    fit: object
    s: np.ndarray
    colv_end: np.ndarray     # columns in view for an end (the smaller margin)


def seen(s, colv, s0, inward, p: UnderwaterParams = PARAMS) -> bool:
    """The columns about station ``s0`` (``inward`` = +1 tail, -1 head) are all in view."""
    x = inward * (s - s0)
    near = (x >= -p.end_margin_px) & (x <= p.end_inward_px)
    return bool(near.any() and colv[near].all()) and s[0] <= s0 <= s[-1]


def _ends_apart(cands: list, p: UnderwaterParams) -> float:
    """How far apart [px] two refits at the known length settle when neither fits
    clearly better (rms within ``refit_margin``), else 0.

    Started from either end of a fit off the known length, the two refits
    agree where the edges hold the silhouette in one place; apart, with fits
    as good, the edges cannot tell which end is right.
    """
    if len(cands) < 2:
        return 0.0
    r = sorted(cand["fit"].rms for cand in cands)
    if not r[1] < p.refit_margin * r[0]:
        return 0.0
    return float(abs(cands[0]["s_t"] - cands[1]["s_t"]))


class SilhouetteFit:
    """Pass 2 on one frame: strips of the smoothed image of an
    :class:`~pipeline.vision.underwater_frame.UnderwaterFrame`."""

    def __init__(self, body: BodyModel, p: UnderwaterParams = PARAMS, strict: bool = True):
        self.body = body
        self.p = p
        # ``strict``: edges only where the maximum lies inside its window
        # (``edges_sub``'s ``interior``); the tracker measures again without
        # where that fails (:meth:`UnderwaterTracker._from_prediction`)
        self.strict = strict

    def refine(self, frame, c, e, s_t) -> Silhouette | None:
        """Pass 2 for one orientation (head toward +s) from tail station ``s_t``."""
        p = self.p
        L = self.body.length_px
        s_t, scale = self._place_ends(frame, c, e, s_t)
        st = self.iterate(frame, c, e, s_t, scale, p.refine_iter, fix=False)
        if st is None:
            return None
        if st["full"] and abs(st["scale"] - 1.0) > p.length_tol:
            # both ends in view but the length far off the known one: one end
            # slid along the axis (onto a bubble trail that continues the
            # outline, say); refit at the known length from either end, each
            # on the edges sampled for its own extent (the columns of the
            # long fit would count the trail as body for both), and keep
            # the better fit
            cands = [self.iterate(frame, st["c"], st["e"], s0, 1.0, p.refit_iter, fix=True)
                     for s0 in (st["s_t"], st["s_t"] + (st["scale"] - 1.0) * L)]
            cands = [cand for cand in cands if cand is not None]
            if cands:
                st = min(cands, key=lambda cand: cand["fit"].rms)   # the first of equal fits
            ends_apart = _ends_apart(cands, p)
        else:
            ends_apart = 0.0
        st["fit"].ends_apart = ends_apart
        s_t, scale = self._stern_rules(frame, st)
        self._support(st, s_t, scale)
        return Silhouette(st["c"], s_t, scale, st["e"], st["fit"], st["s"], st["colv_end"])

    def _place_ends(self, frame, c, e, s_t) -> tuple[float, float]:
        """Each shaped end re-placed on the edges of the smoothed frame (tail station, scale).

        The median filter of pass 1 cuts off the thin nose tip.
        """
        p = self.p
        body = self.body
        L = body.length_px
        R = body.r_max_px
        scale = 1.0
        S, s, t = frame.strip("smooth", c, e,
                            (s_t - 2 * R - p.refine_pad_px, s_t + L + 2 * R + p.refine_pad_px),
                               p.strip_half_r * R + p.strip_pad_px)
        _, Gr = ridge(S, p)
        colv0 = np.isfinite(S).all(axis=0).astype(float)
        dt_, dn_ = end_offsets(body, Gr, t[0] + 0.5, s, colv0, s_t, scale, p)
        if dt_ is not None and dn_ is not None:
            s_t, scale = s_t + dt_, (scale * L + dn_ - dt_) / L
        elif dt_ is not None:
            s_t += dt_
        elif dn_ is not None:
            s_t += dn_
        return s_t, scale

    def _stern_rules(self, frame, st) -> tuple[float, float]:
        """The tail from the stern face where it is in view, else the length rule.

        Sets ``fit.face_off`` (the face's distance from the known length
        behind the nose [px], NaN without a face).
        """
        p = self.p
        body = self.body
        L = body.length_px
        c, e, s_t, scale, fit = st["c"], st["e"], st["s_t"], st["scale"], st["fit"]
        # the flat stern face is an edge across the axis: where it is in view
        # its steepest change along the axis places the tail directly
        frame.ensure_face(c, e, s_t, body.r_tail_px * scale)
        sf = _face_station(frame.smooth.buf, c, e, s_t, body.r_tail_px * scale)
        s_h = s_t + scale * L
        head_seen = seen(st["s"], st["colv_end"], s_h, -1.0, p)
        if sf is not None and head_seen \
                and abs(sf - (s_h - L)) > abs(s_t - (s_h - L)) + p.face_slack_px:
            # a steepest change further from the known length behind the
            # nose than the fitted stern: an edge in the bubbles, not the face
            sf = None
        fit.face_off = float("nan")
        if sf is not None and abs(sf - s_t) < FACE_REACH:
            fit.face_off = float(sf - (s_h - L)) if head_seen else 0.0
            if head_seen:
                scale = (s_h - sf) / L
            s_t = sf
        elif p.tail_slack_px < abs(scale - 1.0) * L <= p.length_tol * L and head_seen:
            # no stern face found (hidden by bubbles, or a crossing edge): the
            # stern rests on the narrowing profile alone, which bubbles along
            # the stern cone can drag; with the length that far off, the tail
            # follows from the nose and the known length
            s_t += (scale - 1.0) * L
            scale = 1.0
        return s_t, scale

    def _support(self, st, s_t, scale) -> None:
        """``fit.match``, ``fit.support``, ``fit.contrast``, ``fit.sup_tail``, ``fit.sup_head``
        of the final placement.

        match: the share of the shaped-end columns in view (ogive, stern
        cone) whose two edges lie on the fitted profile (orientation
        evidence); support: the share of the body columns in view whose edge
        lies on the fitted silhouette (the better side: one side may show no
        contrast); contrast: the supporting edges' median change over the
        strip's mean change beyond the edge windows (NaN without room to
        judge); each shaped end on its own (an end placed on the cylinder
        finds edges at the full radius, not on its narrowing profile).
        """
        p = self.p
        body = self.body
        R = body.r_max_px
        fit, s, colv = st["fit"], st["s"], st["colv"]
        lo, hi, ax_t = st["lo"], st["hi"], st["ax_t"]
        r_exp = 0.5 * scale * body.width((s - s_t) / scale)
        ends_c = colv & (r_exp > p.support_r_px) & (r_exp < p.cylinder_frac * R)
        fit.match = float((st["strong"] & ends_c).sum() / max(ends_c.sum(), 1))
        body_c = colv & (r_exp > p.support_r_px)
        nb = max(int(body_c.sum()), 1)
        on_lo = st["ok_lo"] & (np.abs((ax_t - lo) - r_exp) < p.support_px)
        on_hi = st["ok_hi"] & (np.abs((hi - ax_t) - r_exp) < p.support_px)
        fit.support = float(max((on_lo & body_c).sum(), (on_hi & body_c).sum()) / nb)
        # contrast: the supporting edges' median change over the strip's mean
        # change away from the silhouette (noise, texture, rays; the median of
        # a smooth 8-bit picture is 0)
        G = np.abs(np.diff(st["S"], axis=0))
        tg = st["t"][:-1] + 0.5
        far = (np.abs(tg)[:, None] > r_exp[None, :] + p.edge_win_px + p.contrast_gap_px) \
            & np.isfinite(G) & colv[None, :]
        ge = np.concatenate([st["glo"][on_lo & body_c], st["ghi"][on_hi & body_c]])
        if far.any() and ge.size:
            g_bg = float(G[far].mean())
            fit.contrast = float(np.median(ge) / g_bg) if g_bg > 0 else float("inf")
        else:
            fit.contrast = float("nan")   # no room about the outline to judge
        u_rel = (s - s_t) / (scale * body.length_px)
        on_any = on_lo | on_hi
        for name, part in (("sup_tail", u_rel < 0.5), ("sup_head", u_rel >= 0.5)):
            cols = ends_c & part
            setattr(fit, name, float((on_any & cols).sum() / cols.sum())
                    if cols.sum() >= p.min_end_cols else float("nan"))

    def iterate(self, frame, c, e, s_t, scale, n_iter, fix):
        """Sub-pixel passes from tail station ``s_t`` and ``scale``.

        Each pass samples the edges for the current extent, refits the axis
        and then the width profile (at the known length with ``fix`` or
        when an end is out of view). Returns the last pass's state (axis,
        stations, fit, edges) or None when too few edges were found.
        """
        p = self.p
        L = self.body.length_px
        fit = None
        for it in range(n_iter):
            ed = self._edges(frame, c, e, s_t, scale)
            if ed is None:
                return None
            axis = self._axis(ed, c, e)
            if axis is None:
                return None
            c, e, a = axis
            s, colv_end = ed["s"], ed["colv_end"]
            tail_seen = seen(s, colv_end, s_t, +1.0, p)
            head_seen = seen(s, colv_end, s_t + scale * L, -1.0, p)
            full = tail_seen and head_seen
            if (fix or not full) and scale != 1.0:
                # one end out of view: the length is the known one (the
                # shift of the unseen end found above means nothing)
                if head_seen:
                    s_t += (scale - 1.0) * L
                scale = 1.0
            f = self._width_fit(ed, s_t, scale, fix or not full)
            if f is None:
                return None
            fit = f
            moved = abs(f.s_tail - s_t) + abs(f.scale - scale) * L
            s_t, scale = f.s_tail, f.scale
            if moved < p.converged_px and abs(a) < p.converged_px and it >= 1:
                break
        if fit is None:
            return None
        return dict(ed, c=c, e=e, s_t=s_t, scale=scale, fit=fit, full=full)

    def _edges(self, frame, c, e, s_t, scale):
        """Sub-pixel edges of one pass in the strip of the current extent, or None."""
        p = self.p
        body = self.body
        L = body.length_px
        R = body.r_max_px
        S, s, t = frame.strip("smooth", c, e, (s_t - 2 * R - p.iterate_pad_px,
                                             s_t + scale * L + 2 * R + p.iterate_pad_px),
                               p.strip_half_r * R + p.strip_pad_px)
        r_exp = 0.5 * scale * body.width((s - s_t) / scale)
        fin = np.isfinite(S)
        centre = fin[np.argmin(np.abs(t))]
        need = np.abs(t)[:, None] <= r_exp[None, :] + p.view_margin_px
        colv = (fin | ~need).all(axis=0) & centre
        # an end counts as in view with less room around it than a column
        # needs for its edges (a body just under the surface)
        need_end = np.abs(t)[:, None] <= r_exp[None, :] + p.end_view_margin_px
        colv_end = (fin | ~need_end).all(axis=0) & centre
        (lo, glo, plo), (hi, ghi, phi) = _edges_sub(S, t, r_exp, p.edge_win_px,
                                                    interior=self.strict)
        cyl = colv & (r_exp > p.cylinder_cols_frac * R)
        if cyl.sum() < p.min_cyl_cols:
            cyl = colv & (r_exp > p.thin_r_px)
        if cyl.sum() < p.min_cyl_cols:
            return None
        # one threshold for both edges: an edge that is faint all along
        # (no contrast on that side) does not count anywhere
        thr = p.edge_level * max(float(np.median(plo[cyl])), float(np.median(phi[cyl])), 1e-6)
        ok_lo = colv & (plo > thr)
        ok_hi = colv & (phi > thr)
        return dict(s=s, r_exp=r_exp, colv=colv, colv_end=colv_end, lo=lo, hi=hi, glo=glo,
                    ghi=ghi, ok_lo=ok_lo, ok_hi=ok_hi, strong=ok_lo & ok_hi, scale_now=scale,
                    S=S, t=t)

    def _axis(self, ed, c, e):
        """The axis refitted through the edge midpoints: (c, e, offset a), or None.

        ``ed['ax_t']`` is set to the fitted axis offset per column.

        Edge midpoints where both edges show; on the cylinder (radius
        known) a single edge gives the axis too.
        """
        p = self.p
        R = self.body.r_max_px
        s, r_exp, strong = ed["s"], ed["r_exp"], ed["strong"]
        ok_lo, ok_hi, lo, hi = ed["ok_lo"], ed["ok_hi"], ed["lo"], ed["hi"]
        on_cyl = r_exp >= p.cylinder_frac * R * ed["scale_now"]
        one_lo = ok_lo & ~ok_hi & on_cyl
        one_hi = ok_hi & ~ok_lo & on_cyl
        sel = (strong & (r_exp > p.thin_r_px)) | one_lo | one_hi
        if sel.sum() < p.min_axis_cols:
            return None
        mid = np.where(strong, 0.5 * (lo + hi), np.where(one_lo, lo + r_exp, hi - r_exp))
        wgt = np.where(strong, np.minimum(ed["glo"], ed["ghi"]),
                       0.5 * np.maximum(ed["glo"] * one_lo, ed["ghi"] * one_hi))
        a, b = _line_fit(s[sel], mid[sel], wgt[sel])
        n = np.array([-e[1], e[0]])
        ang = np.arctan(b)
        ed["ax_t"] = a + b * s
        return c + a * n, np.cos(ang) * e + np.sin(ang) * n, a

    def _width_fit(self, ed, s_t, scale, fix_scale):
        """The known width profile fitted to the half-widths of both edges about the axis.

        Bubbles in front of one edge leave the other one usable; only
        columns with an edge count (a column beyond the fitted end that is
        still body would be held at zero width and pin the end).
        """
        p = self.p
        s, ax_t, r_exp = ed["s"], ed["ax_t"], ed["r_exp"]
        ok_lo, ok_hi = ed["ok_lo"], ed["ok_hi"]
        ss = np.concatenate([s, s])
        ww = np.concatenate([np.where(ok_lo, 2.0 * (ax_t - ed["lo"]), 0.0),
                             np.where(ok_hi, 2.0 * (ed["hi"] - ax_t), 0.0)])
        wv = np.concatenate([ok_lo & (r_exp > p.width_r_px), ok_hi & (r_exp > p.width_r_px)])
        return fit_profile(self.body, ss, ww, wv, reverse=False, fix_scale=fix_scale,
                           init=(s_t, scale, 1.0), max_iter=p.fit_max_iter)
