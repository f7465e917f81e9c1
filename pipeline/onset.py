"""The water-entry moment found in the accelerometer signal alone.

Used where the log's clock is not tied to the cameras' (no ``waterentry``
metadata, no trigger line): the entry is the start of the impact, the first
large *sustained* change of the specific force. Pure numerics: no files.

Method (:func:`detect_impact_onset`):

1. Axial and radial are CFC-filtered (class 600 by default: it takes 3-5 kHz
   structural ringing down by more than 30 dB and spreads a sharp edge
   backwards by only about 0.5 ms).
2. **The impact event.** At every sample the median of the next ``window_s``
   is compared with the median of the ``window_s`` before it (a guard of
   ``guard_s`` between them). Where that change exceeds ``event_fraction`` of
   its largest value (and ``min_step_g``), the record is in an event; events
   closer than ``merge_s`` are one (a slam, then the radial load). The
   impact is the event that departs furthest from the level before it.
   Medians over 10 ms ignore short events (a launch shock, a spike of a few
   ms), and a gravity step at launch (1 g) is far smaller than a water entry
   (tens of g); a sustained launch boost is an event of its own, and the
   runner-up figure says how close it comes.
3. **The pre-entry noise.** Level (median) and noise (1.4826 MAD) of each
   filtered channel over ``noise_s`` before the step: the threshold of the
   departure is ``k_sigma`` times that noise, never less than ``k_sigma``
   times ``noise_floor`` of the step (a noise-free log).
4. **The onset.** From the end of that window forward, the first sample
   whose departure from the level exceeds the threshold and stays above it
   for ``hold_s`` (80 % of its samples), walked back to the last sample within
   ``k_back`` noise. Where that lies inside the noise window, the window moves
   back and the search repeats.
5. **Confidence.** The impact's size over the noise (``snr``), the largest
   other event in the record (``runner_up_g``), how much earlier the start may lie
   (``k_back`` noise over the rate of rise, at least one sample) and the room left
   before the onset. :attr:`Onset.ambiguous` says why an onset cannot be
   trusted: a step of fewer than ``min_snr`` noise, a second change more than
   ``max_runner_up`` of the impact's size, less than ``min_record_s`` of
   record before the onset or after it, or no persistent departure at all.
   The first and last samples are never returned.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.ndimage import median_filter

from pipeline.cfc import cfc_filter


@dataclass(frozen=True)
class OnsetParams:
    """Tuning of :func:`detect_impact_onset` (times in s, levels in g)."""

    cfc: int = 600               # filter class of the detection
    window_s: float = 0.010      # medians before/after a candidate step
    guard_s: float = 0.0005      # gap between the two medians
    noise_s: float = 0.020       # pre-entry window of the level and the noise
    min_noise_s: float = 0.005   # shortest usable pre-entry window
    k_sigma: float = 5.0         # departure threshold [noise]
    k_back: float = 3.0          # the onset is walked back to within this [noise]
    hold_s: float = 0.0005       # a departure must persist this long (80 % of its samples)
    noise_floor: float = 1e-3    # noise never below this fraction of the step
    min_step_g: float = 2.0      # an impact is a sustained change of at least this
    event_fraction: float = 0.2  # changes above this x the largest belong to events
    merge_s: float = 0.020       # changes closer than this belong to one event
    min_snr: float = 10.0        # below: ambiguous
    max_runner_up: float = 0.5   # a second change this large (x the step): ambiguous
    min_record_s: float = 0.005  # record needed before and after the onset


@dataclass(frozen=True)
class Onset:
    """The impact onset and how far it can be trusted (times on the input clock)."""

    t_s: float                 # onset time [s]
    index: int                 # its sample
    step_g: float              # largest departure of the impact event from the pre-entry level [g]
    noise_g: tuple             # pre-entry noise of filtered axial, radial [g]
    threshold_g: tuple         # departure thresholds of axial, radial [g]
    snr: float                 # step over the pre-entry noise (magnitude)
    uncertainty_s: float       # how much earlier the start may lie [s], >= 1 sample
    runner_up_g: float         # the same for the largest other event in the record [g]
    runner_up_t_s: float       # its time [s] (nan when there is none)
    ambiguous: str             # why the onset cannot be trusted; "" when it can

    def summary(self) -> dict:
        """The figures as plain JSON values (``onset_`` keys of the accel summary)."""
        d = asdict(self)
        d.pop("index")
        d["noise_g"] = [float(v) for v in self.noise_g]
        d["threshold_g"] = [float(v) for v in self.threshold_g]
        if not np.isfinite(self.runner_up_t_s):
            d["runner_up_t_s"] = None
        return {f"onset_{k}": v for k, v in d.items()}


def _step_profile(f: np.ndarray, w: int, g: int) -> tuple[np.ndarray, int, int]:
    """|median of the next w samples - median of the w before (guard g)| over both
    channels, for every sample i in [lo, hi]; (profile over that range, lo, hi)."""
    med = median_filter(f, size=(1, w), mode="nearest")  # centred, w odd
    n = f.shape[1]
    lo, hi = g + w, n - w
    i = np.arange(lo, hi + 1)
    after = med[:, i + w // 2]
    before = med[:, i - g - w // 2 - 1]
    return np.hypot(*(after - before)), lo, hi


def _level_and_noise(f: np.ndarray, a: int, b: int) -> tuple[np.ndarray, np.ndarray]:
    seg = f[:, a:b]
    level = np.median(seg, axis=1)
    noise = 1.4826 * np.median(np.abs(seg - level[:, None]), axis=1)
    return level, noise


def _persistent_start(z: np.ndarray, start: int, stop: int, k: float, hold: int) -> int | None:
    """First i in [start, stop] with z[i] > k and z > k on >= 80 % of [i, i + hold)."""
    out = (z > k).astype(float)
    frac = np.convolve(out, np.ones(hold) / hold, mode="full")[hold - 1:]  # mean of out[i:i+hold]
    idx = np.nonzero(out[start:stop + 1].astype(bool) & (frac[start:stop + 1] >= 0.8))[0]
    return start + int(idx[0]) if idx.size else None


def _events(prof: np.ndarray, thr: float, merge: int) -> list[tuple[int, int]]:
    """Runs of ``prof > thr`` ([start, stop) in profile samples), merged across gaps
    shorter than ``merge`` samples."""
    above = np.concatenate([[False], prof > thr, [False]])
    edges = np.nonzero(np.diff(above.astype(int)))[0]
    runs = list(zip(edges[::2].tolist(), edges[1::2].tolist()))
    merged: list[list[int]] = []
    for a, b in runs:
        if merged and a - merged[-1][1] < merge:
            merged[-1][1] = b
        else:
            merged.append([a, b])
    return [(a, b) for a, b in merged]


@dataclass(frozen=True)
class _Windows:
    w: int        # median window [samples], odd
    g: int        # guard
    wn: int       # noise window
    wn_min: int   # shortest noise window
    hold: int     # persistence

    @classmethod
    def of(cls, p: OnsetParams, fs_hz: float) -> "_Windows":
        wn_min = max(int(round(p.min_noise_s * fs_hz)), 8)
        return cls(w=max(int(round(p.window_s * fs_hz)) | 1, 3),
                   g=max(int(round(p.guard_s * fs_hz)), 1),
                   wn=max(int(round(p.noise_s * fs_hz)), wn_min), wn_min=wn_min,
                   hold=max(int(round(p.hold_s * fs_hz)), 1))


def _impact_events(f: np.ndarray, win: _Windows, p: OnsetParams, fs_hz: float):
    """Events of sustained change, largest first: [(size [g], first sample), ...]."""
    prof, lo, _ = _step_profile(f, win.w, win.g)
    if not prof.max() >= p.min_step_g:
        raise ValueError(f"no impact found: the filtered acceleration never changes by more "
                         f"than {p.min_step_g:g} g (largest sustained change "
                         f"{prof.max():.3g} g)")
    thr = max(p.min_step_g, p.event_fraction * float(prof.max()))
    out = []
    for a, b in _events(prof, thr, int(round(p.merge_s * fs_hz))):
        s0 = lo + a
        level, _ = _level_and_noise(f, max(0, s0 - win.g - win.wn), max(s0 - win.g, 1))
        seg = f[:, s0:min(lo + b + win.w, f.shape[1])]
        out.append((float(np.max(np.hypot(*(seg - level[:, None])))), s0))
    return sorted(out, key=lambda e: (-e[0], e[1]))


def _refine_onset(f: np.ndarray, i_step: int, step: float, win: _Windows, p: OnsetParams):
    """(onset sample or None, level, noise): the first persistent departure from
    the pre-entry level near ``i_step``, walked back to within ``k_back`` noise."""
    n = f.shape[1]
    end = i_step - win.g            # the noise window ends here (exclusive)
    level = noise = None
    for _ in range(50):
        a = max(0, end - win.wn)
        if end - a < win.wn_min:
            break
        level, noise = _level_and_noise(f, a, end)
        noise = np.maximum(noise, p.noise_floor * step)
        z = np.max(np.abs(f - level[:, None]) / noise[:, None], axis=0)
        i1 = _persistent_start(z, end, min(i_step + win.w, n - 1), p.k_sigma, win.hold)
        if i1 is None:
            break
        quiet = np.nonzero(z[:i1] <= p.k_back)[0]
        j = int(quiet[-1]) + 1 if quiet.size else 0
        if j >= end:
            return j, level, noise
        end = j - win.g             # the departure began inside the window: move it back
    if level is None:
        a = max(0, end - win.wn)
        level, noise = _level_and_noise(f, a, max(end, a + 2))
        noise = np.maximum(noise, p.noise_floor * step)
    return None, level, noise


def _timing_resolution(f, onset, level, sig, hold, fs_hz, k_back) -> float:
    """How much earlier the start may lie: the onset is the last sample within
    ``k_back`` noise, so ``k_back`` noise over the rate of rise of the departure
    just after it (at least one sample)."""
    seg = slice(onset, min(onset + 4 * hold, f.shape[1]))
    dev = np.hypot(*(f[:, seg] - level[:, None]))
    rise = float(np.max(dev) - dev[0]) / max((seg.stop - seg.start - 1) / fs_hz, 1.0 / fs_hz)
    return max(1.0 / fs_hz, k_back * sig / rise if rise > 0 else np.inf)


def detect_impact_onset(t_s, axial_g, radial_g, fs_hz: float,
                        params: OnsetParams = OnsetParams()) -> Onset:
    """Start of the water-entry impact in an accelerometer record (module docstring).

    Parameters
    ----------
    t_s : array (n,)                  sample times [s] (any origin)
    axial_g, radial_g : array (n,)    specific force along and across the body [g]
    fs_hz : float                     sample rate [Hz]

    Raises
    ------
    ValueError
        A record too short for the windows, or no sustained change of
        ``min_step_g`` anywhere in it (no impact).
    """
    p = params
    t = np.asarray(t_s, dtype=float)
    f = np.vstack([cfc_filter(np.asarray(x, float), fs_hz, p.cfc) for x in (axial_g, radial_g)])
    n = f.shape[1]
    win = _Windows.of(p, fs_hz)
    need = 2 * win.w + win.g + win.wn_min + 2
    if n < need:
        raise ValueError(f"record of {n} samples ({n / fs_hz * 1e3:.3g} ms) is too short to "
                         f"find an impact onset (needs about {need / fs_hz * 1e3:.3g} ms)")
    events = _impact_events(f, win, p, fs_hz)
    step, i_step = events[0]
    runner, runner_t = (events[1][0], float(t[events[1][1]])) if len(events) > 1 else (0.0, np.nan)
    onset, level, noise = _refine_onset(f, i_step, step, win, p)
    reasons = []
    if onset is None:
        onset = i_step
        reasons.append("no clear start: the change builds up without a persistent departure "
                       "from the pre-entry noise, or too little record before it")
    onset = int(np.clip(onset, 1, n - 2))
    sig = float(np.hypot(*noise))
    snr = step / sig if sig > 0 else np.inf
    if snr < p.min_snr:
        reasons.append(f"the impact ({step:.3g} g) is only {snr:.3g} x the pre-entry noise "
                       f"({sig:.3g} g)")
    if runner > p.max_runner_up * step:
        reasons.append(f"a second event of {runner:.3g} g at t = {runner_t:.6g} s is "
                       f"{runner / step:.0%} of the impact's {step:.3g} g")
    room = int(round(p.min_record_s * fs_hz))
    if onset < room or onset > n - 1 - room:
        reasons.append(f"the onset lies within {p.min_record_s * 1e3:g} ms of an end of the record")
    return Onset(t_s=float(t[onset]), index=onset, step_g=step,
                 noise_g=tuple(float(v) for v in noise),
                 threshold_g=tuple(float(p.k_sigma * v) for v in noise),
                 snr=float(snr),
                 uncertainty_s=float(_timing_resolution(f, onset, level, sig, win.hold, fs_hz,
                                                           p.k_back)),
                 runner_up_g=runner, runner_up_t_s=runner_t, ambiguous="; ".join(reasons))
