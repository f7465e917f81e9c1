"""Water-entry control: the optimal initial pitch rate of Eq. 26.

Eq. 26 of the paper poses the entry control problem as a one-dimensional
minimisation: find the initial pitch rate ``omega0`` [rad/s], bounded by
``|omega0| < pi / T``, that makes the angle of attack vanish once the body is
in the water,

    min_{omega0} U(omega0) = |alpha|,   subject to |omega0| < pi / T.      (Eq. 26)

This module holds the pure numerics of that problem:

- :func:`golden_section` -- the paper's golden-section search, Steps 1-5,
  with the Step-2 erratum fixed (compare ``U(lambda_k)`` with ``U(mu_k)``,
  not the first pair ``U(lambda_1)``, ``U(mu_1)``, which would never change);
- :func:`brent_bounded` -- the cross-check, ``scipy.optimize.minimize_scalar``
  with ``method="bounded"`` on the same interval;
- :func:`unimodality_check` -- the objective sampled on a grid: the golden
  section only finds the minimum of a unimodal function, so a grid with more
  than one local minimum is reported;
- :func:`lockstep` -- runs several scalar searches (one per entry case, and
  both algorithms) in threads whose objective calls are gathered into one
  vectorised call per round, so N searches cost about one batch simulation per
  iteration rather than N single runs;
- :func:`objective_values` -- the objective itself from simulated quantities:
  ``|alpha|`` at full immersion (the default, which reproduces Table 2 of the
  paper), or ``|alpha|`` at the time ``T``.

The objective (Eq. 26, as used here)
------------------------------------
``"immersion"``: ``U = |alpha(t_full)|`` [rad], with ``t_full`` the first time
the whole body is below the free surface. The paper asks for zero angle of
attack "after entering the water completely", and its T = 0.2 s is longer
than the time to full immersion at 20 m/s and 60 deg (about 0.10 s). If a
case never immerses fully before ``t_end``, its objective is ``|alpha|`` at
``t_end`` plus pi (a penalty above any attainable angle, so it can never be
chosen over a case that immerses).

``"T"``: ``U = |alpha(T)|`` [rad], the angle of attack at the end of the
horizon.

Nothing here simulates: the caller passes ``U`` as a function, so the search
is tested on analytic functions and wired to the dynamics model elsewhere
(:mod:`pipeline.studies`).

References
----------
The paper, section "Water-entry control", Eq. 26 and Steps 1-5; erratum 14
of the project's model notes (Step 2). Golden-section search: J. Kiefer,
"Sequential minimax search for a maximum", Proc. AMS 4 (1953) 502-506.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

#: The golden-section ratios. The paper prints them rounded (0.382, 0.618);
#: with the exact values the point kept from one iteration is exactly the
#: golden point of the next interval, as Steps 3-4 assume.
GOLDEN_LOW = (3.0 - math.sqrt(5.0)) / 2.0   # 0.381966...
GOLDEN_HIGH = (math.sqrt(5.0) - 1.0) / 2.0  # 0.618034...
PAPER_T_S = 0.2              # the paper's horizon T [s] (Step 1)
PAPER_TOL_RADS = 1e-4        # the paper's accuracy W [rad/s] (Step 1)

OBJECTIVES = ("immersion", "T")


@dataclass(frozen=True)
class SearchResult:
    """Outcome of a one-dimensional minimisation.

    x : float             the minimiser [unit of the argument]
    fun : float           U(x)
    nfev : int            number of objective evaluations
    nit : int             number of iterations
    bracket : (a, b)      final interval (golden section) or the bounds (Brent)
    history : tuple       every (x, U(x)) evaluated, in order
    method : str
    """

    x: float
    fun: float
    nfev: int
    nit: int
    bracket: tuple[float, float]
    history: tuple[tuple[float, float], ...] = field(repr=False, default=())
    method: str = "golden"


def bounds_for_horizon(T_s: float) -> tuple[float, float]:
    """Interval of Eq. 26's constraint, ``[-pi/T, pi/T]`` [rad/s], for T [s]."""
    if not (math.isfinite(T_s) and T_s > 0.0):
        raise ValueError(f"the horizon T must be a positive number of seconds, got {T_s!r}")
    return (-math.pi / T_s, math.pi / T_s)


def _recorded(U: Callable[[float], float], history: list) -> Callable[[float], float]:
    """U as a float function that refuses NaN and appends every (x, U(x)) to history."""
    def ev(x: float) -> float:
        y = float(U(float(x)))
        if math.isnan(y):
            raise ValueError(f"objective returned NaN at x = {x!r}")
        history.append((float(x), y))
        return y

    return ev


def golden_section(U: Callable[[float], float], a: float, b: float,
                   tol: float = PAPER_TOL_RADS, low: float = GOLDEN_LOW,
                   high: float = GOLDEN_HIGH, max_iter: int = 500) -> SearchResult:
    """Golden-section search for the minimum of a unimodal ``U`` on ``[a, b]``.

    The steps are the paper's (section "Water-entry control"):

    1. ``[a1, b1] = [a, b]``, ``k = 1``; ``lambda1 = a1 + 0.382 (b1 - a1)``,
       ``mu1 = a1 + 0.618 (b1 - a1)``; evaluate ``U(lambda1)``, ``U(mu1)``.
    2. If ``b_k - a_k < W`` stop. Else if ``U(lambda_k) > U(mu_k)`` go to 3,
       otherwise go to 4. (Erratum: the paper writes ``U(lambda_1)`` and
       ``U(mu_1)`` here; the comparison must use the current pair.)
    3. ``a_{k+1} = lambda_k``, ``b_{k+1} = b_k``, ``lambda_{k+1} = mu_k``,
       ``mu_{k+1} = a_{k+1} + 0.618 (b_{k+1} - a_{k+1})``; evaluate
       ``U(mu_{k+1})``; go to 5.
    4. ``a_{k+1} = a_k``, ``b_{k+1} = mu_k``, ``mu_{k+1} = lambda_k``,
       ``lambda_{k+1} = a_{k+1} + 0.382 (b_{k+1} - a_{k+1})``; evaluate
       ``U(lambda_{k+1})``; go to 5.
    5. ``k = k + 1``; go to 2.

    The paper does not say which point it reports; this returns the midpoint
    of the final interval, within ``tol / 2`` of the minimiser of a unimodal
    function.

    Parameters
    ----------
    U : callable float -> float
        The objective; ``NaN`` is an error.
    a, b : float
        The interval, ``a < b``.
    tol : float
        The accuracy ``W``: stop when ``b_k - a_k < tol``.
    low, high : float
        The section ratios; the exact golden values by default (the paper's
        0.382 and 0.618 are these rounded; pass them to follow it literally).

    Returns
    -------
    SearchResult with ``fun = U(x)`` evaluated at the returned midpoint.
    """
    a = float(a)
    b = float(b)
    if not (math.isfinite(a) and math.isfinite(b) and a < b):
        raise ValueError(f"golden section needs a finite interval a < b, got [{a}, {b}]")
    if not (tol > 0.0):
        raise ValueError(f"golden section tolerance must be > 0, got {tol}")
    history: list[tuple[float, float]] = []
    ev = _recorded(U, history)
    # Step 1
    lam = a + low * (b - a)
    mu = a + high * (b - a)
    u_lam = ev(lam)
    u_mu = ev(mu)
    k = 1
    while True:
        # Step 2 (erratum 14: the current pair U(lambda_k), U(mu_k))
        if b - a < tol:
            break
        if k > max_iter:
            raise RuntimeError(f"golden section did not converge in {max_iter} iterations")
        if u_lam > u_mu:
            # Step 3: the minimum is not in [a_k, lambda_k)
            a, b = lam, b
            lam, u_lam = mu, u_mu
            mu = a + high * (b - a)
            u_mu = ev(mu)
        else:
            # Step 4: the minimum is not in (mu_k, b_k]
            a, b = a, mu
            mu, u_mu = lam, u_lam
            lam = a + low * (b - a)
            u_lam = ev(lam)
        # Step 5
        k += 1
    x = 0.5 * (a + b)
    fx = ev(x)
    return SearchResult(x=x, fun=fx, nfev=len(history), nit=k - 1, bracket=(a, b),
                        history=tuple(history), method="golden")


def brent_bounded(U: Callable[[float], float], a: float, b: float,
                  xatol: float = 1e-5, maxiter: int = 500) -> SearchResult:
    """Cross-check: ``scipy.optimize.minimize_scalar(method="bounded")`` on ``[a, b]``.

    Brent's method (golden section with parabolic steps) as scipy implements
    it. ``xatol`` [unit of x] is scipy's absolute tolerance on the minimiser.
    """
    from scipy.optimize import minimize_scalar

    history: list[tuple[float, float]] = []
    ev = _recorded(U, history)
    res = minimize_scalar(ev, bounds=(float(a), float(b)), method="bounded",
                          options={"xatol": xatol, "maxiter": maxiter})
    if not res.success:
        raise RuntimeError(f"bounded Brent search failed: {res.message}")
    return SearchResult(x=float(res.x), fun=float(res.fun), nfev=len(history),
                        nit=int(res.nit), bracket=(float(a), float(b)),
                        history=tuple(history), method="brent")


@dataclass(frozen=True)
class UnimodalityCheck:
    """The objective sampled on a grid.

    x, U : ndarray       the grid and the objective there
    local_minima : ndarray   indices of the grid's local minima (plateaus count once)
    unimodal : bool      exactly one local minimum
    x_best : float       the grid point with the least U
    """

    x: np.ndarray
    U: np.ndarray
    local_minima: np.ndarray
    unimodal: bool
    x_best: float

    def bracket(self) -> tuple[float, float]:
        """Grid neighbours of the best grid point: the minimiser of a unimodal U lies here."""
        i = int(np.argmin(self.U))
        lo = self.x[max(i - 1, 0)]
        hi = self.x[min(i + 1, self.x.size - 1)]
        return float(lo), float(hi)


def local_minima(values: Sequence[float]) -> np.ndarray:
    """Indices of the local minima of a sampled sequence; a flat run counts once.

    A point (or a flat run of equal points) is a local minimum when both
    neighbours outside it are larger (an end of the sequence counts as larger).
    """
    y = np.asarray(values, dtype=float)
    n = y.size
    if n == 0:
        return np.zeros(0, dtype=int)
    # collapse equal neighbours into runs
    starts = np.flatnonzero(np.r_[True, y[1:] != y[:-1]])
    v = y[starts]
    m = v.size
    left_up = np.r_[True, v[:-1] > v[1:]] if m > 1 else np.array([True])
    right_up = np.r_[v[1:] > v[:-1], True] if m > 1 else np.array([True])
    return starts[left_up & right_up]


def unimodality_check(U_batch: Callable[[np.ndarray], np.ndarray], a: float, b: float,
                      n: int = 41) -> UnimodalityCheck:
    """Sample ``U`` on ``n`` evenly spaced points of ``[a, b]`` and count its local minima.

    ``U_batch`` maps an array of arguments to an array of objective values
    (one vectorised call). A grid cannot prove unimodality; it can disprove it.
    """
    if n < 3:
        raise ValueError(f"the unimodality grid needs at least 3 points, got {n}")
    x = np.linspace(float(a), float(b), int(n))
    u = np.asarray(U_batch(x), dtype=float)
    if u.shape != x.shape or np.any(np.isnan(u)):
        raise ValueError("objective on the unimodality grid returned NaN or a wrong shape")
    mins = local_minima(u)
    return UnimodalityCheck(x=x, U=u, local_minima=mins, unimodal=bool(mins.size == 1),
                            x_best=float(x[int(np.argmin(u))]))


# ---------------------------------------------------------------------------
# Several sequential searches driven by one vectorised objective


class _Lockstep:
    """Gathers the objective calls of several search threads into one batch call.

    Each lane (a thread) calls :meth:`call` with its own argument and blocks.
    When every lane still running has submitted, the last one to arrive runs
    ``U_batch`` on all pending arguments (ordered by lane index, so the batch
    is the same whatever the thread timing) and wakes the others.
    """

    def __init__(self, n: int, U_batch: Callable[[np.ndarray, np.ndarray], np.ndarray]):
        self.U_batch = U_batch
        self.active = n
        self.pending: dict[int, float] = {}
        self.results: dict[int, float] = {}
        self.error: BaseException | None = None
        self.rounds = 0
        self.cond = threading.Condition()

    def _flush_locked(self) -> None:
        lanes = np.array(sorted(self.pending), dtype=int)
        xs = np.array([self.pending[i] for i in lanes], dtype=float)
        self.pending.clear()
        try:
            ys = np.asarray(self.U_batch(lanes, xs), dtype=float)
            if ys.shape != xs.shape:
                raise ValueError(f"batched objective returned shape {ys.shape}, expected {xs.shape}")
            for i, y in zip(lanes.tolist(), ys.tolist()):
                self.results[i] = y
        except BaseException as exc:  # re-raised in every waiting lane
            self.error = exc
        self.rounds += 1
        self.cond.notify_all()

    def call(self, lane: int, x: float) -> float:
        with self.cond:
            if self.error is not None:
                raise RuntimeError("another lane of the batched search failed") from self.error
            self.pending[lane] = float(x)
            if len(self.pending) == self.active:
                self._flush_locked()
            while lane not in self.results and self.error is None:
                self.cond.wait()
            if self.error is not None:
                raise RuntimeError("batched objective failed") from self.error
            return self.results.pop(lane)

    def finish(self) -> None:
        with self.cond:
            self.active -= 1
            if self.pending and len(self.pending) == self.active:
                self._flush_locked()


def lockstep(searches: Sequence[Callable[[Callable[[float], float]], object]],
             U_batch: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> tuple[list, int]:
    """Run several scalar searches whose objective evaluations are batched.

    Parameters
    ----------
    searches : sequence of callables
        ``search_i(U_i) -> result``: a search that calls its scalar objective
        ``U_i(x)`` one point at a time (e.g. ``lambda U: golden_section(U, a, b)``).
    U_batch : callable (lanes, xs) -> values
        Evaluates the objective of lane ``lanes[j]`` at ``xs[j]`` for all ``j``
        in one call (e.g. one batch simulation).

    Returns
    -------
    (results in lane order, number of batched calls).

    The result of each lane does not depend on the others: a lane's objective
    value is a function of its own argument only.
    """
    n = len(searches)
    hub = _Lockstep(n, U_batch)
    results: list = [None] * n
    errors: list = [None] * n

    def worker(i: int) -> None:
        try:
            results[i] = searches[i](lambda x, i=i: hub.call(i, x))
        except BaseException as exc:
            errors[i] = exc
            with hub.cond:
                if hub.error is None:
                    hub.error = exc
                hub.cond.notify_all()
        finally:
            hub.finish()

    threads = [threading.Thread(target=worker, args=(i,), daemon=True) for i in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    first = next((e for e in errors if e is not None), None)
    if first is not None:
        root = first
        while isinstance(root, RuntimeError) and root.__cause__ is not None:
            root = root.__cause__
        raise root
    return results, hub.rounds


def objective_values(alpha_full_rad: np.ndarray, full_immersed: np.ndarray,
                     alpha_end_rad: np.ndarray, alpha_T_rad: np.ndarray | None = None,
                     objective: str = "immersion") -> np.ndarray:
    """The objective of Eq. 26 [rad] for a batch of simulated cases.

    Parameters
    ----------
    alpha_full_rad : ndarray
        Angle of attack at full immersion [rad] (any value where not immersed).
    full_immersed : ndarray of bool
        Whether the case immersed fully before the end of the run.
    alpha_end_rad : ndarray
        Angle of attack at the end of the run [rad].
    alpha_T_rad : ndarray, optional
        Angle of attack at the horizon T [rad] (objective ``"T"``); defaults to
        ``alpha_end_rad`` (a run that ends at T).
    objective : {"immersion", "T"}
        ``"immersion"``: ``|alpha(t_full)|``, or ``|alpha(t_end)| + pi`` for a
        case that never immerses fully. ``"T"``: ``|alpha(T)|``.
    """
    if objective not in OBJECTIVES:
        raise ValueError(f"unknown objective {objective!r}; expected one of {OBJECTIVES}")
    alpha_full_rad = np.asarray(alpha_full_rad, float)
    alpha_end_rad = np.asarray(alpha_end_rad, float)
    if objective == "T":
        a_T = alpha_end_rad if alpha_T_rad is None else np.asarray(alpha_T_rad, float)
        return np.abs(a_T)
    full = np.asarray(full_immersed, bool)
    return np.where(full, np.abs(alpha_full_rad), np.abs(alpha_end_rad) + math.pi)
