"""Weighted least-squares estimation of model coefficients over runs, and how sure it is.

Pure numerics (no file I/O, no CLI). The runs are reached through one
callable, so that the simulations can go anywhere (a Dask cluster, a test's
analytic model):

    evaluate(points, jac) -> [(r_i (K_i, m_i), J_i (K_i, m_i, p) or None) for run i]

``points[i]`` holds the K_i parameter vectors (K_i, p) run i is evaluated
at, ``r_i`` its weighted residuals there and ``J_i`` their Jacobian. The
parameters x are dimensionless (multipliers of the coefficients' defaults).

- :func:`fit`: ``scipy.optimize.least_squares`` (trust-region reflective,
  within bounds) of the sum of the runs' squared weighted residuals;
- :func:`uncertainty`: the covariance s^2 (J^T J)^-1 from the Jacobian at the
  optimum (s^2 = chi^2 / (m - p), the weights being estimated), standard
  errors, correlations, the 95 % interval (Student t), and identifiability
  from the singular values of J: a direction along which x is known to worse
  than ``UNIDENTIFIED_STD`` (a flat or degenerate direction) leaves each
  coefficient that takes part in it without a number;
- :func:`curvature_check`: the same for a direction along which the cost,
  two standard errors out, rises far less than the Jacobian predicts (a
  nonlinear or biased cost, where the local interval does not hold);
- :func:`conditional_check`: a coefficient correlated with one that has no
  number gets none either;
- :func:`bootstrap`: the fit repeated on runs drawn with replacement;
- :func:`leave_one_out`: the fit without each run in turn, and that run's
  error predicted by it.

The bootstrap and the leave-one-out refits run in lockstep
(:func:`lockstep_fits`): damped Gauss-Newton (Levenberg-Marquardt) steps of
all the refits at once, started from the full fit, so that each iteration is
one batch of simulations per run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

UNIDENTIFIED_STD = 0.1    # std of the multiplier along a direction above which it is not known
TAKES_PART = 0.2          # |component| of a coefficient in such a direction that makes it unknown
PROBE_STEPS = 2.0         # the curvature check steps this many standard errors either way
MIN_RISE = 0.25           # and wants at least this share of the rise the curvature predicts
LOCKSTEP_ITERATIONS = 8
STEP_TOL = 1e-5           # a refit whose next step moves no multiplier more than this has converged


@dataclass
class Fit:
    """The least-squares estimate: multipliers x, the stacked residuals and Jacobian
    at x, and what least_squares said."""

    x: np.ndarray
    r: np.ndarray
    jac: np.ndarray
    nfev: int
    status: int
    message: str
    run_slices: list = field(default_factory=list)


def _stack(evals):
    r = np.concatenate([e[0][0] for e in evals])
    j = np.concatenate([e[1][0] for e in evals]) if evals[0][1] is not None else None
    return r, j


def fit(evaluate, n_runs: int, x0, lower, upper) -> Fit:
    """Minimise sum_i |r_i(x)|^2 over x in [lower, upper] (``least_squares``, method
    "trf"), the residuals and the Jacobian of each trial point from one evaluation."""
    from scipy.optimize import least_squares

    cache: dict = {}

    def at(x):
        key = tuple(np.asarray(x, float))
        if key not in cache:
            evals = evaluate([np.asarray(x, float)[None, :]] * n_runs, True)
            cache.clear()
            cache[key] = (evals, *_stack(evals))
        return cache[key]

    x0 = np.clip(np.asarray(x0, float), lower, upper)
    res = least_squares(lambda x: at(x)[1], x0, jac=lambda x: at(x)[2], bounds=(lower, upper),
                        method="trf", x_scale=1.0, xtol=1e-8, ftol=1e-10, gtol=1e-10,
                        max_nfev=100)
    evals, r, j = at(res.x)
    sizes = [e[0].shape[1] for e in evals]
    edges = np.cumsum([0, *sizes])
    return Fit(np.asarray(res.x, float), r, j, int(res.nfev), int(res.status),
               str(res.message), [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])])


def uncertainty(jac: np.ndarray, r: np.ndarray, x: np.ndarray, names, lower=None,
                upper=None, nuisance: int = 0) -> dict:
    """Standard errors, correlations, 95 % intervals and identifiability at the optimum.

    jac (m, p), r (m,) : weighted residuals and their Jacobian; x (p,) the estimate;
    lower, upper : the bounds of the fit: an estimate on a bound is not identified
    (the data push it out of its range, and no interval from the Jacobian holds there).
    nuisance : parameters profiled out of the residuals before (offsets, say),
    taken from the degrees of freedom.
    Returns {"chi2", "dof", "s2", "cov" (p, p; inf where unknown), "std" (p,),
    "ci95" (p, 2), "corr", "singular_values", "condition", "identifiable" (p,),
    "reason" (p,)}.
    """
    from scipy.stats import t as student_t

    m, p = jac.shape
    chi2 = float(r @ r)
    dof = m - p - int(nuisance)
    s2 = chi2 / dof if dof > 0 else float("nan")
    u, sv, vt = np.linalg.svd(jac, full_matrices=False)
    tiny = sv <= sv.max(initial=0.0) * 1e-12 if sv.size else np.zeros(0, bool)
    with np.errstate(divide="ignore"):
        dir_std = np.where(tiny, np.inf, math.sqrt(s2 if math.isfinite(s2) else 1.0)
                           / np.where(tiny, 1.0, sv))
    cov = (vt.T * np.where(tiny, 0.0, 1.0 / np.where(tiny, 1.0, sv)) ** 2) @ vt
    cov = cov * (s2 if math.isfinite(s2) else np.nan)
    weak = dir_std > UNIDENTIFIED_STD
    identifiable, reason = [], []
    for k in range(p):
        part = [j for j in range(sv.size) if weak[j] and abs(vt[j, k]) > TAKES_PART]
        if not part:
            identifiable.append(True)
            reason.append("")
            continue
        identifiable.append(False)
        j = max(part, key=lambda q: abs(vt[q, k]))
        others = [names[q] for q in range(p) if q != k and abs(vt[j, q]) > TAKES_PART]
        if not others:
            reason.append(f"flat: the runs do not constrain it (std {_fmt(dir_std[j])} of "
                          f"the default along its direction)")
        else:
            reason.append(f"degenerate with {', '.join(others)} (std {_fmt(dir_std[j])} of the "
                          f"default along their combination)")
    for k in range(p):
        for bound, side in ((lower, "lower"), (upper, "upper")):
            if identifiable[k] and bound is not None and np.isclose(x[k], bound[k], rtol=1e-6,
                                                                     atol=1e-9):
                identifiable[k] = False
                reason[k] = (f"at the {side} bound of its range: the runs push it out of it "
                             f"(a degenerate or mis-specified direction)")
    var = np.diag(cov).copy()
    for k in range(p):
        if any(weak[j] and abs(vt[j, k]) > TAKES_PART and tiny[j] for j in range(sv.size)):
            var[k] = np.inf
    std = np.sqrt(var)
    tq = float(student_t.ppf(0.975, dof)) if dof > 0 else float("nan")
    ci = np.stack([x - tq * std, x + tq * std], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(std, std)
    cond = float(sv.max() / sv.min()) if sv.size and sv.min() > 0 else float("inf")
    return {"chi2": chi2, "dof": dof, "s2": s2, "cov": cov, "std": std, "ci95": ci,
            "corr": corr, "singular_values": sv, "condition": cond,
            "identifiable": identifiable, "reason": reason}


def curvature_check(evaluate, n_runs: int, x, jac, r, u: dict, names, lower, upper) -> dict:
    """Where the cost is flatter than the Jacobian says: ``u`` (of :func:`uncertainty`)
    with the coefficients of such directions made not identifiable, in place.

    Along each singular direction still counted as known, the residuals are
    evaluated ``PROBE_STEPS`` of its standard errors either side of the
    optimum (within the bounds). A quadratic cost rises there by what
    ``|J step|^2`` predicts; where either side rises by less than
    ``MIN_RISE`` of it, the local interval is too narrow (a nonlinear or
    biased cost: one short run's pile-up and added mass came out "known" to
    1 % and 30 standard errors from their truth), and every coefficient
    taking part in the direction gets no number. Returns ``u``.
    """
    _, sv, vt = np.linalg.svd(jac, full_matrices=False)
    s2 = u["s2"] if math.isfinite(u["s2"]) else 1.0
    chi0 = float(r @ r)
    probes, dirs = [], []
    for j in range(sv.size):
        if sv[j] <= 0:
            continue
        if math.sqrt(s2) / sv[j] > UNIDENTIFIED_STD:
            continue   # weak already: no number either way
        step = PROBE_STEPS * math.sqrt(s2) / sv[j] * vt[j]
        for sign in (1.0, -1.0):
            probes.append(np.clip(x + sign * step, lower, upper))
            dirs.append(j)
    if not probes:
        return u
    pts = np.stack(probes)
    evals = evaluate([pts] * n_runs, False)
    chi = np.sum([np.sum(e[0] ** 2, axis=1) for e in evals], axis=0)
    pred = np.sum((jac @ (pts - x).T) ** 2, axis=0)
    rise = np.where(pred > 0, (chi - chi0) / np.where(pred > 0, pred, 1.0), 1.0)
    for j in sorted(set(dirs)):
        worst = float(min(rise[i] for i, d in enumerate(dirs) if d == j))
        if worst >= MIN_RISE:
            continue
        part = [k for k in range(len(names)) if abs(vt[j, k]) > TAKES_PART]
        for k in part:
            if not u["identifiable"][k]:
                continue
            u["identifiable"][k] = False
            others = [names[q] for q in part if q != k]
            u["reason"][k] = ((f"degenerate with {', '.join(others)}: " if others else "flat: ")
                              + f"the cost rises {worst:.2f} of what its curvature predicts "
                              f"{PROBE_STEPS:g} standard errors away (the interval from the "
                              "Jacobian does not hold)")
    return u


def conditional_check(u: dict, names) -> dict:
    """A coefficient correlated with one that has no number has none either:
    ``u`` (of :func:`uncertainty`, after :func:`curvature_check`) changed in place.

    Where a coefficient is not identifiable (flat, degenerate, on a bound, or
    refused by the curvature check), the estimate of any other coefficient
    whose correlation with it exceeds ``TAKES_PART`` in size is only what it
    is for the place the fit happened to leave the unknown one (a bound, a
    point of a flat valley); its interval does not hold. Measured on the
    shipped campaign (six kinematic truths, reduced chi2 1044): with
    crossflow_cd and axial_cd on their upper bounds, added_mass_scale came
    out 1.61 +- 0.09, correlated -0.50 and -0.32 with them. Returns ``u``.
    """
    unknown = [k for k in range(len(names)) if not u["identifiable"][k]]
    if not unknown:
        return u
    corr = np.asarray(u["corr"], float)
    for k in range(len(names)):
        if not u["identifiable"][k]:
            continue
        tied = [q for q in unknown
                if not np.isfinite(corr[k, q]) or abs(corr[k, q]) > TAKES_PART]
        if tied:
            u["identifiable"][k] = False
            u["reason"][k] = ("conditional on " + ", ".join(names[q] for q in tied)
                              + " (correlated with what the runs do not pin down: "
                              + ", ".join(f"{corr[k, q]:+.2f}" for q in tied) + ")")
    return u


def _fmt(v: float) -> str:
    return "inf" if not math.isfinite(v) else f"{v:.3g}"


def lockstep_fits(evaluate, n_runs: int, weights: np.ndarray, x_start: np.ndarray,
                  lower, upper, start_evals=None, iterations: int = LOCKSTEP_ITERATIONS):
    """K weighted refits at once: minimise sum_i w_ki |r_i(x_k)|^2 for each row k of
    ``weights`` (K, n_runs), from ``x_start`` (p,), by damped Gauss-Newton steps
    within [lower, upper]; each iteration is one evaluation of every run at the
    refits still moving. ``start_evals`` (evaluate's answer at x_start, one point)
    saves the first evaluation. Returns (x (K, p), cost (K,), converged (K,))."""
    w = np.asarray(weights, float)
    k = w.shape[0]
    p = len(x_start)
    x = np.tile(np.asarray(x_start, float), (k, 1))
    if start_evals is None:
        start_evals = evaluate([x[:1]] * n_runs, True)
    evals = [(np.repeat(r, k, axis=0), np.repeat(j, k, axis=0)) for r, j in start_evals]
    best_x = x.copy()
    best_cost = np.full(k, np.inf)
    g_best = np.zeros((k, p))
    h_best = np.zeros((k, p, p))
    mu = np.full(k, 1e-4)
    converged = np.zeros(k, bool)
    active = np.arange(k)                       # the refits evaluated at this iteration
    lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    for it in range(iterations + 1):
        wa = w[active]
        cost = np.zeros(active.size)
        g = np.zeros((active.size, p))
        h = np.zeros((active.size, p, p))
        for i, (r, jac) in enumerate(evals):
            cost += wa[:, i] * np.einsum("km,km->k", r, r)
            g += wa[:, i, None] * np.einsum("kmp,km->kp", jac, r)
            h += wa[:, i, None, None] * np.einsum("kmp,kmq->kpq", jac, jac)
        better = cost < best_cost[active]
        idx = active[better]
        converged[active[better & (best_cost[active] - cost
                                   <= 1e-9 * np.maximum(cost, 1e-300))]] = True
        best_x[idx] = x[idx]
        best_cost[idx] = cost[better]
        g_best[idx] = g[better]
        h_best[idx] = h[better]
        mu[active] = np.where(better, mu[active] / 3.0, mu[active] * 4.0)
        if it == iterations:
            break
        step = np.zeros((k, p))
        for q in np.nonzero(~converged)[0]:
            # a multiplier on a bound that the descent pushes outwards stays there; the
            # step is solved for the others (a projected Gauss-Newton step)
            gq, bx = g_best[q], best_x[q]
            at_lo = bx <= lo + 1e-9 * (1.0 + np.abs(lo))
            at_hi = bx >= hi - 1e-9 * (1.0 + np.abs(hi))
            free = ~((at_lo & (gq > 0)) | (at_hi & (gq < 0)))
            target = bx.copy()
            for _ in range(p):        # a multiplier the step takes past a bound is set on it
                if not free.any():
                    break
                fixed = ~free
                hq = h_best[q]
                # the model's gradient at the fixed values: g + H (target - bx) on the free ones
                rhs = gq[free] + hq[np.ix_(free, fixed)] @ (target[fixed] - bx[fixed])
                hf = hq[np.ix_(free, free)]
                damp = mu[q] * np.diag(np.diag(hf) + 1e-12 * (np.trace(hf) / p + 1e-300))
                trial = target.copy()
                trial[free] = bx[free] - np.linalg.lstsq(hf + damp, rhs, rcond=None)[0]
                out = free & ((trial < lo) | (trial > hi))
                if not out.any():
                    target = trial
                    break
                target[out] = np.clip(trial[out], lo[out], hi[out])
                free &= ~out
            step[q] = target - bx
        x = np.clip(best_x + step, lo, hi)
        converged |= np.max(np.abs(x - best_x), axis=1) <= STEP_TOL   # nowhere left to go
        active = np.nonzero(~converged)[0]
        if active.size == 0:
            break
        evals = evaluate([x[active]] * n_runs, True)
    return best_x, best_cost, converged


def bootstrap(evaluate, n_runs: int, x_hat, lower, upper, n_boot: int, seed: int,
              start_evals=None) -> dict:
    """The fit on ``n_boot`` resamples of the runs (drawn with replacement, ``seed``):
    the estimates (n_boot, p), their std and 2.5-97.5 % percentiles."""
    rng = np.random.default_rng(seed)
    counts = np.stack([np.bincount(rng.integers(0, n_runs, n_runs), minlength=n_runs)
                       for _ in range(n_boot)]).astype(float)
    # a resample drawn twice is one refit (few runs give few distinct resamples)
    uniq, inverse = np.unique(counts, axis=0, return_inverse=True)
    xu, _, cu = lockstep_fits(evaluate, n_runs, uniq, x_hat, lower, upper, start_evals)
    inverse = np.asarray(inverse).reshape(-1)
    xs, conv = xu[inverse], cu[inverse]
    return {"x": xs, "std": np.std(xs, axis=0, ddof=1) if n_boot > 1 else np.zeros(len(x_hat)),
            "ci95": np.percentile(xs, [2.5, 97.5], axis=0).T, "converged": int(conv.sum()),
            "n": int(n_boot), "distinct": int(uniq.shape[0])}


def leave_one_out(evaluate, n_runs: int, x_hat, lower, upper, start_evals=None) -> dict:
    """The fit without each run in turn: the estimates (n_runs, p), and each left-out
    run's weighted residuals at the estimate made without it (one more evaluation)."""
    w = 1.0 - np.eye(n_runs)
    xs, _, conv = lockstep_fits(evaluate, n_runs, w, x_hat, lower, upper, start_evals)
    evals = evaluate([xs[i:i + 1] for i in range(n_runs)], False)
    return {"x": xs, "residuals": [e[0][0] for e in evals], "converged": conv.tolist()}
