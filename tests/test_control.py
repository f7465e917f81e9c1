"""Eq. 26 search numerics on analytic functions (oracle: the known minimiser).

Tolerances: the paper's accuracy W = 1e-4 rad/s (Step 1) bounds the final
interval, so the returned midpoint is within W/2 of the minimiser of a
unimodal function; the golden-vs-Brent agreement target 2e-4 rad/s is the
issue's.
"""

import math

import numpy as np
import pytest

from pipeline.model import control

A, B = control.bounds_for_horizon(control.PAPER_T_S)
W = control.PAPER_TOL_RADS


def test_bounds_are_pi_over_T():
    # Eq. 26 constraint |omega| < pi/T with T = 0.2 s
    assert (A, B) == pytest.approx((-math.pi / 0.2, math.pi / 0.2), rel=1e-15)
    with pytest.raises(ValueError, match="positive"):
        control.bounds_for_horizon(0.0)


@pytest.mark.parametrize("x0", [-12.3, -2.3144, 0.0, 0.2468, 3.1377, 15.0])
def test_golden_finds_vertex_of_abs(x0):
    # |x - x0| is unimodal with the minimiser x0; W/2 bound from Step 2's stop rule
    res = control.golden_section(lambda x: abs(x - x0), A, B)
    assert abs(res.x - x0) <= W / 2
    assert res.bracket[1] - res.bracket[0] < W
    assert res.bracket[0] <= x0 <= res.bracket[1]


def test_golden_matches_brent_on_smooth_and_kinked_functions():
    funcs = [
        (lambda x: (x - 1.234) ** 2 + 0.5, 1.234),
        (lambda x: abs(math.sin(0.1 * (x + 4.0))), -4.0),
        (lambda x: math.cosh(0.3 * (x - 7.0)), 7.0),
        (lambda x: abs(x + 2.0) ** 0.5, -2.0),
    ]
    for f, x0 in funcs:
        g = control.golden_section(f, A, B)
        br = control.brent_bounded(f, A, B)
        assert abs(g.x - x0) <= W / 2
        assert abs(g.x - br.x) <= 2e-4


def test_golden_step_count_is_the_golden_shrink():
    # each iteration keeps 0.618 of the interval: k iterations until width < W
    res = control.golden_section(lambda x: (x - 0.3) ** 2, A, B)
    expected = math.ceil(math.log(W / (B - A)) / math.log(control.GOLDEN_HIGH))
    assert res.nit == expected
    # Step 1 evaluates two points, each later iteration one, plus the returned midpoint
    assert res.nfev == 2 + res.nit + 1


def test_golden_reuses_the_kept_point():
    # with the exact ratio, the point kept in Step 3/4 is the golden point of the new interval
    res = control.golden_section(lambda x: (x - 0.3) ** 2, 0.0, 1.0, tol=1e-3)
    xs = [h[0] for h in res.history[:-1]]
    assert len(set(xs)) == len(xs)  # no point evaluated twice


def test_step2_erratum_matters():
    # The printed Step 2 compares U(lambda_1) with U(mu_1) forever: the search then
    # always moves the same way and ends at a bound. The fixed rule finds the minimum.
    f = lambda x: abs(x - 2.0)  # noqa: E731
    a, b = A, B
    lam, mu = a + 0.382 * (b - a), a + 0.618 * (b - a)
    go_right = f(lam) > f(mu)
    while b - a >= W:  # the literal (wrong) reading
        if go_right:
            a, lam = lam, mu
            mu = a + 0.618 * (b - a)
        else:
            b, mu = mu, lam
            lam = a + 0.382 * (b - a)
    literal = 0.5 * (a + b)
    fixed = control.golden_section(f, A, B).x
    assert abs(literal - 2.0) > 1.0
    assert abs(fixed - 2.0) <= W / 2


def test_paper_rounded_ratios_still_converge():
    res = control.golden_section(lambda x: abs(x + 1.0845), A, B, low=0.382, high=0.618)
    assert abs(res.x + 1.0845) <= W


def test_golden_rejects_nan_and_bad_interval():
    with pytest.raises(ValueError, match="NaN"):
        control.golden_section(lambda x: float("nan"), A, B)
    with pytest.raises(ValueError, match="interval"):
        control.golden_section(lambda x: x, 1.0, -1.0)


def test_local_minima_and_unimodality():
    assert control.local_minima([3, 2, 1, 2, 3]).tolist() == [2]
    assert control.local_minima([3, 1, 1, 1, 3]).tolist() == [1]  # plateau counts once
    assert control.local_minima([1, 2, 3]).tolist() == [0]        # minimum at the bound
    assert control.local_minima([2, 1, 2, 1, 2]).tolist() == [1, 3]
    one = control.unimodality_check(lambda x: np.abs(x - 1.0), A, B, n=41)
    assert one.unimodal and one.bracket()[0] <= 1.0 <= one.bracket()[1]
    two = control.unimodality_check(lambda x: np.abs(np.abs(x) - 8.0), A, B, n=41)
    assert not two.unimodal and two.local_minima.size == 2


def test_lockstep_batches_golden_and_brent_lanes():
    # lane i minimises |x - c_i|; every round evaluates all running lanes in one call
    centres = np.array([2.3144, 1.0845, -0.2468, -1.6628, -3.1377])
    calls = []

    def U_batch(lanes, xs):
        calls.append(len(lanes))
        return np.abs(xs - centres[lanes % centres.size])

    searches = [lambda U: control.golden_section(U, A, B)] * 5 + \
               [lambda U: control.brent_bounded(U, A, B)] * 5
    results, rounds = control.lockstep(searches, U_batch)
    for i in range(5):
        assert abs(results[i].x - centres[i]) <= W / 2
        assert abs(results[i].x - results[i + 5].x) <= 2e-4
    assert rounds == len(calls)
    # a lane-by-lane run would need sum(nfev) calls; batching needs about max(nfev)
    assert rounds <= max(r.nfev for r in results) + 1
    assert sum(calls) == sum(r.nfev for r in results)


def test_lockstep_propagates_errors():
    def U_batch(lanes, xs):
        raise ValueError("model blew up")

    with pytest.raises(ValueError, match="model blew up"):
        control.lockstep([lambda U: control.golden_section(U, A, B)] * 3, U_batch)


def test_objective_values():
    full = np.array([True, False])
    af = np.array([-0.01, 0.5])
    ae = np.array([0.2, -0.3])
    u = control.objective_values(af, full, ae, objective="immersion")
    assert u[0] == pytest.approx(0.01) and u[1] == pytest.approx(0.3 + math.pi)
    assert control.objective_values(af, full, ae, objective="T").tolist() == pytest.approx([0.2, 0.3])
    with pytest.raises(ValueError, match="unknown objective"):
        control.objective_values(af, full, ae, objective="nope")
