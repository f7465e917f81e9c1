"""Fit numerics on analytic residual problems (no simulation): the estimate, its
standard errors against the closed form, identifiability, bootstrap, leave-one-out."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from pipeline.calibration import estimate as E

SIGMA = 0.05


def _linear_runs(seed=0, n_runs=4, truth=(1.3, 0.7)):
    """Run i: y = a t + b t^2 on its own times, noise SIGMA: a linear least-squares problem."""
    rng = np.random.default_rng(seed)
    runs = []
    for i in range(n_runs):
        t = np.linspace(0.1, 1.0 + 0.3 * i, 12)
        a = np.stack([t, t * t], axis=1)
        runs.append((a, a @ np.array(truth) + rng.normal(0, SIGMA, t.size)))
    return runs


def _evaluator(runs, model):
    def evaluate(points, jac):
        out = []
        for (t_or_a, y), xs in zip(runs, points):
            r, j = model(t_or_a, y, np.atleast_2d(xs))
            out.append((r, j if jac else None))
        return out
    return evaluate


def _linear(a, y, xs):
    r = (xs @ a.T - y[None, :]) / SIGMA
    return r, np.repeat((a / SIGMA)[None], xs.shape[0], axis=0)


def test_linear_fit_and_its_errors_are_the_closed_form():
    runs = _linear_runs()
    ev = _evaluator(runs, _linear)
    f = E.fit(ev, len(runs), [1.0, 1.0], [0.0, 0.0], [5.0, 5.0])
    a = np.concatenate([r[0] for r in runs])
    y = np.concatenate([r[1] for r in runs])
    beta, *_ = np.linalg.lstsq(a, y, rcond=None)            # oracle: ordinary least squares
    assert f.x == pytest.approx(beta, abs=1e-8)
    u = E.uncertainty(f.jac, f.r, f.x, ["a", "b"])
    res = y - a @ beta
    s2 = res @ res / (y.size - 2)
    cov = s2 * np.linalg.inv(a.T @ a)                       # oracle: s^2 (A^T A)^-1
    assert u["std"] == pytest.approx(np.sqrt(np.diag(cov)), rel=1e-6)
    assert u["corr"][0, 1] == pytest.approx(cov[0, 1] / np.sqrt(cov[0, 0] * cov[1, 1]), rel=1e-6)
    assert all(u["identifiable"])
    assert np.all(u["ci95"][:, 0] < beta) and np.all(beta < u["ci95"][:, 1])
    assert u["s2"] == pytest.approx(s2 / SIGMA**2, rel=1e-9)   # in units of the weights


def test_nonlinear_fit_recovers_its_truth():
    # y = a exp(-b t): the Gauss-Newton problem least_squares solves, within its intervals
    rng = np.random.default_rng(3)
    truth = np.array([2.0, 3.0])
    runs = []
    for i in range(3):
        t = np.linspace(0.0, 1.0 + 0.5 * i, 20)
        runs.append((t, truth[0] * np.exp(-truth[1] * t) + rng.normal(0, SIGMA, t.size)))

    def model(t, y, xs):
        e = np.exp(-xs[:, 1:2] * t[None, :])
        r = (xs[:, 0:1] * e - y[None, :]) / SIGMA
        j = np.stack([e, -xs[:, 0:1] * t[None, :] * e], axis=2) / SIGMA
        return r, j

    ev = _evaluator(runs, model)
    f = E.fit(ev, 3, [1.0, 1.0], [0.01, 0.01], [10.0, 10.0])
    u = E.uncertainty(f.jac, f.r, f.x, ["a", "b"])
    assert np.all(np.abs(f.x - truth) < 3 * u["std"])
    assert np.all(u["ci95"][:, 0] < truth) and np.all(truth < u["ci95"][:, 1])


def test_a_degenerate_pair_and_a_flat_coefficient_get_no_number():
    # y = (a b) t: only the product is known; c does not enter at all
    rng = np.random.default_rng(1)
    t = np.linspace(0.1, 1.0, 15)
    runs = [(t, 1.2 * t + rng.normal(0, SIGMA, t.size))]

    def model(t, y, xs):
        a, b, c = xs[:, 0:1], xs[:, 1:2], xs[:, 2:3]
        r = (a * b * t[None, :] - y[None, :]) / SIGMA + 0.0 * c
        j = np.stack([b * t[None, :], a * t[None, :], 0.0 * t[None, :] + 0.0 * c], axis=2) / SIGMA
        return r, j

    f = E.fit(_evaluator(runs, model), 1, [1.0, 1.0, 1.0], [0.1] * 3, [5.0] * 3)
    u = E.uncertainty(f.jac, f.r, f.x, ["a", "b", "c"])
    assert u["identifiable"] == [False, False, False]
    assert "degenerate with b" in u["reason"][0] and "degenerate with a" in u["reason"][1]
    assert u["reason"][2].startswith("flat")
    assert f.x[0] * f.x[1] == pytest.approx(1.2, rel=0.05)   # the product is still fitted


def test_leave_one_out_is_the_refit_without_the_run():
    runs = _linear_runs(seed=5, n_runs=4)
    ev = _evaluator(runs, _linear)
    f = E.fit(ev, 4, [1.0, 1.0], [0.0, 0.0], [5.0, 5.0])
    loo = E.leave_one_out(ev, 4, f.x, [0.0, 0.0], [5.0, 5.0])
    for i in range(4):
        a = np.concatenate([r[0] for k, r in enumerate(runs) if k != i])
        y = np.concatenate([r[1] for k, r in enumerate(runs) if k != i])
        beta = np.linalg.lstsq(a, y, rcond=None)[0]          # oracle: the refit without run i
        # within the refits' convergence tolerance (their last step moved less than it)
        assert loo["x"][i] == pytest.approx(beta, abs=E.STEP_TOL)
        pred = (runs[i][0] @ loo["x"][i] - runs[i][1]) / SIGMA
        assert loo["residuals"][i] == pytest.approx(pred, abs=1e-9)


def test_bootstrap_spread_matches_the_jacobian_errors():
    # many runs of a linear problem: the bootstrap std over runs is near the closed form
    runs = _linear_runs(seed=2, n_runs=30)
    ev = _evaluator(runs, _linear)
    f = E.fit(ev, 30, [1.0, 1.0], [0.0, 0.0], [5.0, 5.0])
    u = E.uncertainty(f.jac, f.r, f.x, ["a", "b"])
    b = E.bootstrap(ev, 30, f.x, [0.0, 0.0], [5.0, 5.0], n_boot=300, seed=0)
    assert b["converged"] == 300
    assert b["std"] == pytest.approx(u["std"], rel=0.3)
    assert np.all(b["ci95"][:, 0] < f.x) and np.all(f.x < b["ci95"][:, 1])


def test_a_coefficient_tied_to_one_without_a_number_has_none():
    # oracle: a Jacobian built for the correlations corr(a, c) = 0.5 and
    # corr(b, a) = corr(b, c) = 0; c sits on its upper bound (no number):
    # a, tied to it, is conditional and gets none; b keeps its number; with
    # c off the bound all three keep theirs
    rng = np.random.default_rng(1)
    C = 1e-4 * np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.0], [0.5, 0.0, 1.0]])
    R = np.linalg.cholesky(np.linalg.inv(C)).T
    Q, _ = np.linalg.qr(rng.normal(size=(50, 3)))
    J = Q @ R
    r = rng.normal(size=50)
    r -= Q @ (Q.T @ r)                                   # residuals at an optimum: J^T r = 0
    names = ["a", "b", "c"]
    for x, known in ((np.array([1.0, 1.0, 2.0]), [False, True, False]),
                     (np.array([1.0, 1.0, 1.5]), [True, True, True])):
        u = E.uncertainty(J, r, x, names, lower=np.zeros(3), upper=np.array([5.0, 5.0, 2.0]))
        assert u["corr"][0, 2] == pytest.approx(0.5, abs=1e-9)
        u = E.conditional_check(u, names)
        assert u["identifiable"] == known
    assert u["reason"] == ["", "", ""]
    u = E.conditional_check(E.uncertainty(J, r, np.array([1.0, 1.0, 2.0]), names,
                                          lower=np.zeros(3), upper=np.array([5.0, 5.0, 2.0])),
                            names)
    assert u["reason"][0].startswith("conditional on c") and "+0.50" in u["reason"][0]


def test_leave_one_out_moves_along_a_bound():
    # the full fit sits on the upper bound of b; the refits without one run move along it
    # or off it (oracle: scipy's bounded linear least squares, lsq_linear)
    runs = _linear_runs(seed=4, n_runs=3, truth=(1.3, 0.9))
    ev = _evaluator(runs, _linear)
    lo, hi = [0.0, 0.0], [5.0, 0.5]
    f = E.fit(ev, 3, [1.0, 0.2], lo, hi)
    assert f.x[1] == pytest.approx(0.5)
    loo = E.leave_one_out(ev, 3, f.x, lo, hi)
    for i in range(3):
        a = np.concatenate([r[0] for k, r in enumerate(runs) if k != i])
        y = np.concatenate([r[1] for k, r in enumerate(runs) if k != i])
        oracle = lsq_linear(a, y, bounds=(lo, hi), tol=1e-12).x
        assert loo["x"][i] == pytest.approx(oracle, abs=E.STEP_TOL)
        assert abs(loo["x"][i][0] - f.x[0]) > 1e-3        # it did move


def test_the_curvature_check_keeps_a_quadratic_cost_and_drops_a_flatter_one():
    # oracle: for a linear model the cost two standard errors away rises by
    # exactly what the Jacobian predicts (ratio 1: kept); for residuals that
    # saturate (tanh of a steep argument: the optimum sits where the cost
    # turns flat) it rises by far less, and the interval from the Jacobian
    # is refused
    runs = _linear_runs()
    ev = _evaluator(runs, _linear)
    f = E.fit(ev, len(runs), [1.0, 1.0], [0.0, 0.0], [5.0, 5.0])
    u = E.curvature_check(ev, len(runs), f.x, f.jac, f.r,
                          E.uncertainty(f.jac, f.r, f.x, ["a", "b"]), ["a", "b"],
                          [0.0, 0.0], [5.0, 5.0])
    assert all(u["identifiable"])

    # residuals A tanh(B (x - 1)) plus noise as large as the signal: at the
    # optimum the slope is AB, but two standard errors away the tanh has
    # saturated and the cost has all but stopped rising
    rng = np.random.default_rng(5)
    noise = rng.normal(0.0, 3.0, 30)
    flat = [(noise, noise)]

    def model(n, _, xs):
        g = np.tanh(20.0 * (xs[:, 0:1] - 1.0))
        r = g * np.ones((1, n.size)) + n[None, :]
        j = (20.0 * (1.0 - g ** 2) * np.ones((1, n.size)))[:, :, None]
        return r, j

    evf = _evaluator(flat, model)
    ff = E.fit(evf, 1, [1.0], [0.0], [3.0])
    uf = E.uncertainty(ff.jac, ff.r, ff.x, ["k"])
    assert uf["identifiable"] == [True]       # the local test alone calls it known
    uf = E.curvature_check(evf, 1, ff.x, ff.jac, ff.r, uf, ["k"], [0.0], [3.0])
    assert uf["identifiable"] == [False]
    assert uf["reason"][0].startswith("flat: the cost rises ")


def test_a_constant_offset_of_the_displacements_leaves_no_residual():
    # oracle: the module docstring of pipeline.calibration.problem: data equal
    # to the simulation plus a constant shift of each displacement (the first
    # sample's tracking error) give zero displacement residuals; a shift of
    # the slope is not taken out, and a displacement error that varies in
    # time stays (its mean taken out)
    from pipeline.calibration import problem as P

    n = 9
    sim = {"slope_deg": np.linspace(50, 60, n)[None, :], "dx_mm": np.linspace(0, 80, n)[None, :],
           "dy_mm": np.linspace(0, -40, n)[None, :]}

    class Run:
        sigma = {"slope_deg": 0.1, "dx_mm": 2.0, "dy_mm": 2.0}
        slope_deg = sim["slope_deg"][0] + 0.3
        dx_mm = sim["dx_mm"][0] + 7.0
        dy_mm = sim["dy_mm"][0] - 5.0 + np.linspace(-1, 1, n)

    r = P.weighted_residuals(Run, sim)[0]
    np.testing.assert_allclose(r[:n], -3.0)                      # slope: -0.3 / 0.1
    np.testing.assert_allclose(r[n:2 * n], 0.0, atol=1e-12)       # dx: the offset gone
    np.testing.assert_allclose(r[2 * n:], -np.linspace(-1, 1, n) / 2.0, atol=1e-12)
