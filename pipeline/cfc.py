"""SAE J211 / ISO 6487 channel-frequency-class (CFC) filters.

The filter of crash and impact instrumentation: a 2-pole Butterworth low-pass
run forward and backward over the record (4 poles in effect, no phase
shift), in the channel classes of SAE J211/1. Pure numerics: no files.

References
----------
.. [1] SAE J211/1, Instrumentation for impact test, Part 1: electronic
   instrumentation, Appendix C (digital CFC filter).
.. [2] ISO 6487, Road vehicles - measurement techniques in impact tests.
"""

from __future__ import annotations

import math

import numpy as np

#: CFC class -> nominal -3 dB frequency of the forward-backward filter [Hz] (SAE J211)
CFC_CLASSES: dict[int, float] = {60: 100.0, 180: 300.0, 600: 1000.0, 1000: 1650.0}
#: the class of the project's accelerometer processing, unless a run or a command says another
DEFAULT_CFC = 60
MIN_RATE_PER_CFC = 10.0  # SAE J211: sample rate >= 10 x the CFC number

#: design frequency of each pass per CFC unit: SAE J211 (2.0775) and ISO 6487 (1.25 x 5/3)
DESIGN_FACTOR = {"SAE": 2.0775, "ISO": 1.25 * 5.0 / 3.0}


def check_cfc(cfc: int, fs_hz: float) -> None:
    """ValueError unless ``cfc`` is a J211 class the sample rate can carry (fs >= 10 x CFC)."""
    if cfc not in CFC_CLASSES:
        raise ValueError(f"CFC {cfc!r} is not a channel class; use one of "
                         f"{', '.join(str(c) for c in CFC_CLASSES)}")
    if not fs_hz >= MIN_RATE_PER_CFC * cfc:
        raise ValueError(f"sample rate {fs_hz:.6g} Hz cannot carry CFC {cfc}: SAE J211 asks "
                         f"for at least {MIN_RATE_PER_CFC:g} x {cfc} = "
                         f"{MIN_RATE_PER_CFC * cfc:.0f} Hz")


def cfc_coefficients(cfc: int, fs_hz: float,
                     standard: str = "SAE") -> tuple[np.ndarray, np.ndarray]:
    """2-pole Butterworth low-pass of one CFC pass, SAE J211/1 Appendix C form.

    Returns (b, a) for ``y[n] = a0 x[n] + a1 x[n-1] + a2 x[n-2] + b1 y[n-1] + b2 y[n-2]``
    written as scipy's ``a = [1, -b1, -b2]``.

    With T = 1/fs:  w_d = 2 pi CFC 2.0775 (J211; ISO 6487: 2 pi CFC 1.25 5/3),
    w_a = tan(w_d T / 2), a0 = w_a^2 / (1 + sqrt2 w_a + w_a^2), a1 = 2 a0, a2 = a0,
    b1 = -2 (w_a^2 - 1) / (1 + sqrt2 w_a + w_a^2),
    b2 = (-1 + sqrt2 w_a - w_a^2) / (1 + sqrt2 w_a + w_a^2).
    """
    wd = 2.0 * math.pi * cfc * DESIGN_FACTOR[standard]
    wa = math.tan(wd / fs_hz / 2.0)
    den = 1.0 + math.sqrt(2.0) * wa + wa * wa
    a0 = wa * wa / den
    b1 = -2.0 * (wa * wa - 1.0) / den
    b2 = (-1.0 + math.sqrt(2.0) * wa - wa * wa) / den
    return np.array([a0, 2.0 * a0, a0]), np.array([1.0, -b1, -b2])


def cfc_padlen(cfc: int, fs_hz: float, n: int) -> int:
    """Samples of odd extension at each end: three periods of the -3 dB frequency."""
    return int(min(n - 1, math.ceil(3.0 * fs_hz / CFC_CLASSES[cfc])))


def cfc_filter(x, fs_hz: float, cfc: int, standard: str = "SAE") -> np.ndarray:
    """SAE J211 / ISO 6487 channel-frequency-class filter (phaseless, 4 poles in effect).

    The 2-pole Butterworth of :func:`cfc_coefficients` (built as
    ``scipy.signal.butter(2, DESIGN_FACTOR * CFC, fs=fs)``, identical
    coefficients) is run forward and then backward over the record with
    ``scipy.signal.sosfiltfilt``. End handling: the record is extended at each
    end by its point reflection (odd extension, which keeps the end value and
    slope) over three periods of the -3 dB frequency, and each pass starts in
    the steady state of its first sample; the extension is cut off afterwards.
    The combined response is -3 dB at about 5/3 CFC (100, 300, 1000, 1650 Hz).

    Parameters
    ----------
    x : array (n,)     uniformly sampled signal (any unit)
    fs_hz : float      sample rate [Hz]
    cfc : int          60, 180, 600 or 1000

    Raises
    ------
    ValueError
        Unknown class, a sample rate below 10 x CFC, or fewer than 2 samples.
    """
    from scipy.signal import butter, sosfiltfilt

    check_cfc(cfc, fs_hz)
    x = np.asarray(x, dtype=float)
    if x.ndim != 1 or x.size < 2:
        raise ValueError("the CFC filter needs a 1-D record of at least 2 samples")
    sos = butter(2, DESIGN_FACTOR[standard] * cfc, btype="low", fs=fs_hz, output="sos")
    return sosfiltfilt(sos, x, padtype="odd", padlen=cfc_padlen(cfc, fs_hz, x.size))


def cfc_filter_difference_equation(x, fs_hz: float, cfc: int, standard: str = "SAE") -> np.ndarray:
    """The same filter as :func:`cfc_filter`, written out as the J211 difference equation.

    A plain loop over ``y[n] = a0 x[n] + a1 x[n-1] + a2 x[n-2] + b1 y[n-1] + b2 y[n-2]``,
    forward then backward, with the same odd extension and steady-state start
    as :func:`cfc_filter`. Slow; kept as the reference the tests compare with.
    """
    check_cfc(cfc, fs_hz)
    x = np.asarray(x, dtype=float)
    b, a = cfc_coefficients(cfc, fs_hz, standard)
    a0, a1, a2 = b
    b1, b2 = -a[1], -a[2]
    m = cfc_padlen(cfc, fs_hz, x.size)
    ext = np.concatenate([2 * x[0] - x[m:0:-1], x, 2 * x[-1] - x[-2:-m - 2:-1]])

    def one_pass(u):
        y = np.empty_like(u)
        # steady state of a constant input u[0]: y = u[0] (unit DC gain)
        x1 = x2 = y1 = y2 = u[0]
        for i, xi in enumerate(u):
            yi = a0 * xi + a1 * x1 + a2 * x2 + b1 * y1 + b2 * y2
            x2, x1, y2, y1 = x1, xi, y1, yi
            y[i] = yi
        return y

    y = one_pass(ext)
    y = one_pass(y[::-1])[::-1]
    return y[m:m + x.size]


def cfc_gain_db(f_hz, fs_hz: float, cfc: int, standard: str = "SAE") -> np.ndarray:
    """Gain of the forward-backward CFC filter at f [dB]: 20 log10 |H(e^jwT)|^2."""
    from scipy.signal import freqz

    b, a = cfc_coefficients(cfc, fs_hz, standard)
    _, h = freqz(b, a, worN=np.atleast_1d(np.asarray(f_hz, float)), fs=fs_hz)
    return 20.0 * np.log10(np.abs(h) ** 2)
