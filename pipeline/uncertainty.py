"""Validation uncertainty in the sense of ASME V&V 20-2009.

Pure numerics. For each validation quantity (a slope angle at a reference
time, a CG displacement, a peak load):

- comparison error ``E = S - D`` (simulation minus data);
- validation uncertainty ``u_val = sqrt(u_num^2 + u_input^2 + u_D^2)``
  (V&V 20, Eq. 5-1: the three sources taken as independent);
- the model error then lies in ``E +- k u_val`` (``k = 2`` for about 95 %
  coverage with a near-normal distribution); when ``|E| <= k u_val`` the
  model error is within the noise of the validation, otherwise ``E`` is an
  estimate of it.

Sources:

- ``u_input``: input (parameter) uncertainty propagated by Monte Carlo over
  the entry-state covariance (:func:`sample_entry_states`): the standard
  deviation of ``S`` over the samples (V&V 20, Section 4, sampling method);
- ``u_num``: numerical uncertainty from a run at twice the time step,
  Richardson's estimate for a method of order ``p``:
  ``|S_h - S_2h| / (2^p - 1)`` (p = 4 for classic RK4);
- ``u_D``: data uncertainty; for a sampled series where no instrument
  uncertainty is given, the scatter about a smooth fit
  (:func:`scatter_about_fit`).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

K_COVERAGE = 2.0  # expansion factor for ~95 % coverage


def validation_uncertainty(u_num, u_input, u_d):
    """``u_val = sqrt(u_num^2 + u_input^2 + u_D^2)`` (V&V 20, Eq. 5-1), elementwise."""
    u_num, u_input, u_d = (np.asarray(a, float) for a in (u_num, u_input, u_d))
    return np.sqrt(u_num**2 + u_input**2 + u_d**2)


def richardson_uncertainty(s_h, s_2h, order: int = 4):
    """Numerical uncertainty ``|S_h - S_2h| / (2^p - 1)`` (Richardson extrapolation)."""
    return np.abs(np.asarray(s_h, float) - np.asarray(s_2h, float)) / (2.0**order - 1.0)


def vv20(sim, data, u_num, u_input, u_d, k: float = K_COVERAGE) -> dict:
    """V&V 20 summary for one scalar quantity.

    Returns ``E``, the three uncertainties, ``u_val``, the interval
    ``[E - k u_val, E + k u_val]`` for the model error and whether ``|E|``
    lies within ``k u_val``.
    """
    e = float(sim) - float(data)
    u_val = float(validation_uncertainty(u_num, u_input, u_d))
    return {
        "S": float(sim), "D": float(data), "E": e,
        "u_num": float(u_num), "u_input": float(u_input), "u_D": float(u_d),
        "u_val": u_val, "k": k,
        "model_error_interval": [e - k * u_val, e + k * u_val],
        "within": bool(abs(e) <= k * u_val),
    }


def vv20_series(sim, data, u_num, u_input, u_d, k: float = K_COVERAGE) -> dict:
    """V&V 20 for a quantity sampled at several times (arrays of equal length).

    Returns per-sample ``E`` and ``u_val`` lists, their RMS, and the fraction
    of samples with ``|E| <= k u_val``.
    """
    s, d = np.asarray(sim, float), np.asarray(data, float)
    e = s - d
    u_val = np.broadcast_to(validation_uncertainty(u_num, u_input, u_d), e.shape)
    inside = np.abs(e) <= k * u_val
    return {
        "E": e.tolist(), "u_val": u_val.tolist(),
        "u_num": np.broadcast_to(np.asarray(u_num, float), e.shape).tolist(),
        "u_input": np.broadcast_to(np.asarray(u_input, float), e.shape).tolist(),
        "u_D": np.broadcast_to(np.asarray(u_d, float), e.shape).tolist(),
        "E_rms": float(np.sqrt(np.mean(e**2))) if e.size else float("nan"),
        "u_val_rms": float(np.sqrt(np.mean(u_val**2))) if e.size else float("nan"),
        "k": k,
        "fraction_within": float(np.mean(inside)) if e.size else float("nan"),
    }


def sample_entry_states(mean: Sequence[float], cov, n: int, seed: int = 0) -> np.ndarray:
    """Draw ``n`` entry states from a multivariate normal (mean, covariance).

    The covariance is symmetrised; a covariance that is not positive
    semi-definite (beyond rounding) is an error. Sampling goes through an
    eigen-decomposition so that a singular (e.g. zero-variance) component is
    allowed. Returns an array (n, k); row 0 is NOT the mean.
    """
    mu = np.asarray(mean, float)
    c = np.asarray(cov, float)
    if c.shape != (mu.size, mu.size):
        raise ValueError(f"covariance shape {c.shape} does not match mean of size {mu.size}")
    if not (np.all(np.isfinite(mu)) and np.all(np.isfinite(c))):
        raise ValueError("entry-state mean or covariance holds NaN or infinite values")
    if n < 1:
        raise ValueError(f"number of samples must be >= 1, got {n}")
    c = 0.5 * (c + c.T)
    w, v = np.linalg.eigh(c)
    scale = max(float(np.max(np.abs(w))), 1e-300)
    if np.min(w) < -1e-9 * scale:
        raise ValueError("entry-state covariance is not positive semi-definite")
    w = np.clip(w, 0.0, None)
    rng = np.random.default_rng(seed)
    z = rng.standard_normal((n, mu.size))
    return mu + (z * np.sqrt(w)) @ v.T


def band(samples, lower: float = 2.5, upper: float = 97.5, axis: int = 0) -> dict:
    """Percentile band and standard deviation of Monte Carlo samples along ``axis``."""
    a = np.asarray(samples, float)
    return {
        "lo": np.percentile(a, lower, axis=axis),
        "hi": np.percentile(a, upper, axis=axis),
        "std": np.std(a, axis=axis, ddof=1) if a.shape[axis] > 1 else np.zeros(
            np.delete(a.shape, axis)),
        "mean": np.mean(a, axis=axis),
        "levels": (lower, upper),
    }


def scatter_about_fit(t, y, degree: int = 3) -> float:
    """Standard deviation of a sampled series about a least-squares polynomial in t.

    An estimate of the data's own scatter where no instrument uncertainty is
    given: residual sum of squares over ``n - (degree + 1)`` degrees of
    freedom. NaN when there are too few samples.
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    ok = np.isfinite(t) & np.isfinite(y)
    t, y = t[ok], y[ok]
    dof = t.size - (degree + 1)
    if dof < 1:
        return float("nan")
    tc = (t - t.mean()) / (np.ptp(t) or 1.0)
    coef = np.polyfit(tc, y, degree)
    r = y - np.polyval(coef, tc)
    return float(math.sqrt(float(np.sum(r * r)) / dof))
