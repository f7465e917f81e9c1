"""Two array back-ends for the same physics code.

The right-hand side of the dynamics is written once, against a small
namespace of operations, and runs either on numpy arrays of N cases at once
(:data:`NP`, the batch path) or on Python floats (:data:`PY`, the fast path of
a single case: numpy's per-call overhead dominates for N = 1). Tests check
that both give the same numbers.
"""

from __future__ import annotations

import math

import numpy as np


class _Numpy:
    name = "numpy"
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
    def integrals(tables, x):
        """Cumulative immersion integrals at x, indexable by quantity first."""
        x = np.asarray(x, float)
        if x.ndim == 1:
            return tables.eval_rows(x)
        return np.moveaxis(tables.eval(x), -1, 0)

    @staticmethod
    def integrals_r2(tables, x):
        """(integrals at x, R(x)^2) for a 1-D array x."""
        return tables.eval_rows(np.asarray(x, float), with_r2=True)

    @staticmethod
    def lookup(table, speed, alpha):
        return table.lookup(speed, alpha)

    @staticmethod
    def all_positive(x) -> bool:
        return bool(np.all(x > 0))


def _where(c, a, b):
    return a if c else b


def _clip(x, lo, hi):
    return lo if x < lo else (hi if x > hi else x)


def _sign(x):
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


class _Python:
    name = "python"
    sin = staticmethod(math.sin)
    cos = staticmethod(math.cos)
    sqrt = staticmethod(math.sqrt)
    atan2 = staticmethod(math.atan2)
    abs = staticmethod(abs)
    sign = staticmethod(_sign)
    where = staticmethod(_where)
    clip = staticmethod(_clip)
    minimum = staticmethod(min)
    maximum = staticmethod(max)

    @staticmethod
    def integrals(tables, x):
        return tables.eval_scalar(x)

    @staticmethod
    def integrals_r2(tables, x):
        return tables.eval_scalar(x), tables.section_r2_scalar(x)

    @staticmethod
    def lookup(table, speed, alpha):
        return table.lookup_scalar(speed, alpha)

    @staticmethod
    def all_positive(x) -> bool:
        return x > 0


NP = _Numpy()
PY = _Python()
