"""Two array back-ends for the same physics code.

The right-hand side of the dynamics, the loads and the integrator are written
once, against the small namespace of operations below, and run either on
numpy arrays of N cases at once (:data:`NP`, the batch) or on Python floats
(:data:`PY`, one case: numpy's per-call overhead would dominate for N = 1).
Both evaluate the same expressions in the same order, so one case gives the
same numbers either way (tested bit for bit).

"Cases" are the elements of the arrays (NP) or the one case (PY): a
*selection* of cases is a boolean mask (NP) or ``True`` (PY, the case
itself); :meth:`sub` takes the selected cases of a value, :meth:`put` writes
values back into them.
"""

from __future__ import annotations

import math

import numpy as np

_CASE0 = np.zeros(1, np.intp)             # the index of the one case of the PY back-end


class _Numpy:
    name = "numpy"
    batch = True
    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    sqrt = staticmethod(np.sqrt)
    atan2 = staticmethod(np.arctan2)
    abs = staticmethod(np.abs)
    sign = staticmethod(np.sign)
    where = staticmethod(np.where)
    minimum = staticmethod(np.minimum)
    maximum = staticmethod(np.maximum)

    @staticmethod
    def clip(x, lo, hi):
        return np.minimum(np.maximum(x, lo), hi)

    @staticmethod
    def inside(x, lo, hi):
        """lo < x < hi, elementwise."""
        return (x > lo) & (x < hi)

    @staticmethod
    def choose(c, a, b):
        """``where(c, a, b)`` for a tuple of values a and b, but a (or b) itself
        when c holds for every case (or none): a value shared by all cases
        stays a number, and the operations that use it stay cheap (the same
        values either way)."""
        if c.all():
            return a
        if not c.any():
            return b
        return tuple(np.where(c, x, y) for x, y in zip(a, b))

    @staticmethod
    def away_from_zero(x, tiny):
        """x, with values within tiny of 0 moved to +-tiny (a safe divisor)."""
        if float(np.abs(x).min()) > tiny:
            return x
        return np.where(np.abs(x) > tiny, x, np.where(x < 0, -tiny, tiny))

    @staticmethod
    def integrals(tables, x):
        """Cumulative immersion integrals at x, indexable by quantity first."""
        x = np.asarray(x, float)
        if x.ndim == 1:
            return tables.eval_rows(x)
        return np.moveaxis(tables.eval(x), -1, 0)

    @staticmethod
    def integrals_r2(tables, x):
        """(integrals at x, R(x)^2) for a 1-D array x, or a number shared by all cases."""
        if not isinstance(x, np.ndarray) or x.ndim == 0:
            return tables.eval_scalar_r2(float(x))
        return tables.eval_rows(np.asarray(x, float), with_r2=True)

    @staticmethod
    def integrals_r1(tables, x):
        """The rows int R x^k (Q_R1_0..Q_R1_3) of :meth:`integrals` at a 1-D
        array x (the other rows are left undefined); all rows for other shapes."""
        x = np.asarray(x, float)
        if x.ndim != 1:
            return _Numpy.integrals(tables, x)
        return tables.eval_rows(x, r1_only=True)

    @staticmethod
    def lookup(table, speed, alpha):
        return table.lookup(speed, alpha)

    @staticmethod
    def all_positive(x) -> bool:
        return bool(np.all(x > 0))

    @staticmethod
    def first_bad(x) -> int:
        """Index of the first NaN of x, else of its smallest value (the case
        that made a check fail)."""
        nan = np.isnan(x)
        return int(np.argmax(nan)) if nan.any() else int(np.argmin(x))

    @staticmethod
    def first_non_finite(rows):
        """Index of the first case with a NaN or inf in any row, or None."""
        if math.isfinite(float(np.sum(rows))):
            return None
        return int(np.argmin(np.isfinite(np.asarray(rows)).all(axis=0)))

    # selections of cases
    @staticmethod
    def cases_where(lo, x, hi):
        """The cases with lo < x < hi, or None when there are none."""
        m = x > lo
        m &= x < hi
        return m if m.any() else None

    @staticmethod
    def sub(x, sel):
        """The selected cases of x (x itself when it is shared by all cases)."""
        if sel.ndim == 0 or not isinstance(x, np.ndarray) or x.ndim == 0:
            return x
        return x[sel]

    @staticmethod
    def sub_rows(f, sel):
        """The selected cases of integrals f (rows of arrays, or of numbers
        shared by all cases)."""
        return f if sel.ndim == 0 or isinstance(f, list) else f[:, sel]

    @staticmethod
    def put(x, sel, v):
        if sel.ndim == 0:                     # one case given as 0-d arrays
            return v
        x[sel] = v
        return x

    @staticmethod
    def crossed(prev, cur, pending):
        """Indices of the pending cases whose event function crossed 0 upwards
        (prev < 0 <= cur), or None."""
        m = cur >= 0
        m &= pending
        if not m.any():
            return None
        m &= prev < 0
        idx = np.flatnonzero(m)
        return idx if idx.size else None

    @staticmethod
    def take(x, idx):
        return x[idx] if isinstance(x, np.ndarray) and x.ndim else x


def _where(c, a, b):
    return a if c else b


def _clip(x, lo, hi):
    return lo if x < lo else (hi if x > hi else x)


def _sign(x):
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


def _identity(x, sel):
    return x


class _Python:
    name = "python"
    batch = False
    sin = staticmethod(math.sin)
    cos = staticmethod(math.cos)
    sqrt = staticmethod(math.sqrt)
    atan2 = staticmethod(math.atan2)
    abs = staticmethod(abs)
    sign = staticmethod(_sign)
    where = staticmethod(_where)
    choose = staticmethod(_where)
    clip = staticmethod(_clip)
    minimum = staticmethod(min)
    maximum = staticmethod(max)
    sub = staticmethod(_identity)
    sub_rows = staticmethod(_identity)
    take = staticmethod(_identity)

    @staticmethod
    def inside(x, lo, hi):
        return lo < x < hi

    @staticmethod
    def away_from_zero(x, tiny):
        if abs(x) > tiny:
            return x
        return -tiny if x < 0 else tiny

    @staticmethod
    def integrals(tables, x):
        return tables.eval_scalar(x)

    integrals_r1 = integrals

    @staticmethod
    def integrals_r2(tables, x):
        return tables.eval_scalar_r2(x)

    @staticmethod
    def lookup(table, speed, alpha):
        return table.lookup_scalar(speed, alpha)

    @staticmethod
    def all_positive(x) -> bool:
        return x > 0

    @staticmethod
    def first_bad(x) -> int:
        return 0

    @staticmethod
    def first_non_finite(rows):
        return None if math.isfinite(sum(rows)) else 0

    @staticmethod
    def cases_where(lo, x, hi):
        return True if lo < x < hi else None

    @staticmethod
    def put(x, sel, v):
        return v

    @staticmethod
    def crossed(prev, cur, pending):
        return _CASE0 if cur >= 0 > prev and pending[0] else None


NP = _Numpy()
PY = _Python()
