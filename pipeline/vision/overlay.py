"""Draw a detection on a frame, for a person to check the tracker."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.errors import InputError
from pipeline.ioutil import atomic_path

HEAD_BGR = (0, 0, 255)     # red: nose tip
TAIL_BGR = (255, 128, 0)   # blue: stern-face centre
CG_BGR = (0, 220, 255)     # yellow: CG
AXIS_OK_BGR = (0, 200, 0)  # green axis: whole body measured (ok = 1)
AXIS_PART_BGR = (0, 140, 255)  # orange axis: measured, but ok = 0


def draw_detection(frame: np.ndarray, head_px, tail_px, ok: bool = True,
                   cg_fraction: float | None = None, label: str = "",
                   scale: int = 1) -> np.ndarray:
    """Return a BGR copy of ``frame`` with the axis, head, tail and CG drawn.

    Parameters
    ----------
    frame : ndarray
        Grey (2-D) or BGR image, uint8.
    head_px, tail_px : (u, v) or None
        Nose tip and stern-face centre [px, sub-pixel]; None draws only the label.
    ok : bool
        Green axis when the whole body was measured, orange otherwise.
    cg_fraction : float, optional
        ``cg_from_tail_m / length_m``: draws the CG on the axis (Eq. 21).
    label : str
        Text drawn in the top-left corner.
    """
    import cv2

    img = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR) if frame.ndim == 2 else frame.copy()
    sh = 4  # fixed-point bits: sub-pixel drawing
    k = float(1 << sh)
    thick = max(1, int(round(min(img.shape[:2]) / 500)))

    def p(pt):
        return (int(round(pt[0] * k)), int(round(pt[1] * k)))

    if head_px is not None and tail_px is not None and np.all(np.isfinite(head_px)) \
            and np.all(np.isfinite(tail_px)):
        col = AXIS_OK_BGR if ok else AXIS_PART_BGR
        cv2.line(img, p(tail_px), p(head_px), col, thick, cv2.LINE_AA, sh)
        r = int(6 * thick * k)
        cv2.circle(img, p(head_px), r, HEAD_BGR, thick, cv2.LINE_AA, sh)
        cv2.drawMarker(img, (int(round(head_px[0])), int(round(head_px[1]))), HEAD_BGR,
                       cv2.MARKER_CROSS, 8 * thick, thick)
        cv2.circle(img, p(tail_px), r, TAIL_BGR, thick, cv2.LINE_AA, sh)
        cv2.drawMarker(img, (int(round(tail_px[0])), int(round(tail_px[1]))), TAIL_BGR,
                       cv2.MARKER_CROSS, 8 * thick, thick)
        if cg_fraction is not None:
            cg = np.asarray(tail_px, float) + cg_fraction * (np.asarray(head_px, float)
                                                             - np.asarray(tail_px, float))
            cv2.circle(img, p(cg), int(4 * thick * k), CG_BGR, -1, cv2.LINE_AA, sh)
    if label:
        cv2.putText(img, label, (10, 10 + 14 * thick), cv2.FONT_HERSHEY_SIMPLEX,
                    0.5 * thick, (255, 255, 255), thick, cv2.LINE_AA)
    return img


def draw_track_row(frame: np.ndarray, row, cg_fraction: float | None = None) -> np.ndarray:
    """Draw one row of a track table (columns ``head_u_px``... of ``track.csv``)."""
    head = (row["head_u_px"], row["head_v_px"])
    tail = (row["tail_u_px"], row["tail_v_px"])
    ok = bool(row["ok"])
    reason = row.get("reason", "") if hasattr(row, "get") else ""
    label = f"t = {row['t_s']:.4f} s  frame {int(row['frame'])}"
    if isinstance(reason, str) and reason:
        label += f"  ({reason})"
    if not (np.isfinite(head[0]) and np.isfinite(tail[0])):
        return draw_detection(frame, None, None, label=label)
    return draw_detection(frame, head, tail, ok=ok, cg_fraction=cg_fraction, label=label)


class OverlaySink:
    """Collect overlay frames into a video or a folder of PNG files (atomically)."""

    def __init__(self, target, cg_fraction: float | None = None):
        self.target = Path(target)
        self.cg_fraction = cg_fraction
        self.is_video = self.target.suffix.lower() in (".mp4", ".avi", ".mkv", ".mov")
        self.writer = None
        self._tmp = None
        self._files: list[tuple[Path, Path]] = []
        self._ctx = None
        if not self.is_video:
            self.target.mkdir(parents=True, exist_ok=True)

    def add(self, k: int, gray: np.ndarray, det) -> None:
        """Draw ``det`` (a :class:`pipeline.vision.body.Detection`) on frame ``k``."""
        import cv2

        img = draw_detection(gray, det.head_px, det.tail_px, ok=det.ok,
                             cg_fraction=self.cg_fraction,
                             label=f"frame {k} {det.reason}")
        if self.is_video:
            if self.writer is None:
                self._ctx = atomic_path(self.target)
                self._tmp = self._ctx.__enter__()
                fourcc = cv2.VideoWriter_fourcc(*("mp4v" if self.target.suffix.lower() != ".avi"
                                                  else "MJPG"))
                self.writer = cv2.VideoWriter(str(self._tmp), fourcc, 25.0,
                                              (img.shape[1], img.shape[0]))
                if not self.writer.isOpened():
                    raise InputError(f"{self.target}: cannot write the overlay video")
            self.writer.write(img)
        else:
            path = self.target / f"frame_{k:06d}.png"
            with atomic_path(path) as tmp:
                if not cv2.imwrite(str(tmp), img):
                    raise InputError(f"{path}: cannot write the overlay image")

    def close(self) -> None:
        if self.writer is not None:
            self.writer.release()
            self._ctx.__exit__(None, None, None)
            self.writer = None

    def abort(self) -> None:
        if self.writer is not None:
            self.writer.release()
            self.writer = None
            try:
                self._ctx.__exit__(RuntimeError, RuntimeError("aborted"), None)
            except RuntimeError:
                pass
