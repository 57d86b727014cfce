"""Constraint rows collected, then declared in blocks: equalities ``e = 0`` and inequalities
``lo <= e <= hi``, the bounds constant or functions of a problem's parameters only.

``Opti.subject_to`` costs 250-750 us a call from Python, whatever the size of the row, and a
roll stroke made some 950 calls (0.8 s of a 2.4 s build). The builders collect a stage's rows
here and declare them in two calls (:meth:`Rows.declare`), or make them the outputs of one
SX function per kind of knot (:mod:`hashi_plan.primitives.grasp.knot`). The rows are the same; only
their order inside a stage changes (equalities first), which FATROP's structure detection
allows: it needs each stage's gap rows declared before the stage's other rows.
"""

from __future__ import annotations

import casadi as ca
import numpy as np


class Rows:
    """Rows of one stage (or one kind of knot), SX or MX alike."""

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        """Forget the rows collected so far."""
        self.eq: list = []
        self.ineq: list = []
        self.lower: list = []
        self.upper: list = []

    def equal(self, expression, value=0.0) -> None:
        """``expression == value`` (``value`` constant or symbolic, the expression's shape)."""
        self.eq.append(ca.vec(expression - value))

    def within(self, lower, expression, upper) -> None:
        """``lower <= expression <= upper``, each bound a scalar or of the expression's shape:
        a number, or a CasADi expression of parameters only (never of decision variables)."""
        e = ca.vec(expression)
        self.ineq.append(e)
        n = e.shape[0]
        self.lower.append(_bound(lower, n))
        self.upper.append(_bound(upper, n))

    def at_least(self, expression, lower) -> None:
        """``expression >= lower``."""
        self.within(lower, expression, np.inf)

    def at_most(self, expression, upper) -> None:
        """``expression <= upper``."""
        self.within(-np.inf, expression, upper)

    def stacked(self, zero) -> tuple:
        """(equalities, inequalities, lower bounds, upper bounds) stacked; ``zero`` the empty
        column of the expressions' type (``ca.SX(0, 1)`` or ``ca.MX(0, 1)``). The bounds are
        NumPy arrays while every bound is a number, else column expressions of that type."""
        eq = ca.vertcat(*self.eq) if self.eq else zero
        ineq = ca.vertcat(*self.ineq) if self.ineq else zero
        if all(isinstance(b, np.ndarray) for b in self.lower + self.upper):
            lower = np.concatenate(self.lower) if self.lower else np.zeros(0)
            upper = np.concatenate(self.upper) if self.upper else np.zeros(0)
        else:
            lower = ca.vertcat(zero, *self.lower)
            upper = ca.vertcat(zero, *self.upper)
        return eq, ineq, lower, upper

    def declare(self, opti: ca.Opti) -> None:
        """Declare the rows collected so far to ``opti`` (two calls at most), and forget them."""
        eq, ineq, lower, upper = self.stacked(ca.MX(0, 1))
        if eq.shape[0]:
            opti.subject_to(eq == 0)
        if ineq.shape[0]:
            opti.subject_to(opti.bounded(lower, ineq, upper))
        self.clear()


def _bound(value, n: int):
    """A bound of ``n`` rows: a NumPy array for a number, else a CasADi column."""
    if isinstance(value, ca.SX | ca.MX):
        return value if value.shape[0] == n else ca.repmat(value, n, 1)
    return np.broadcast_to(np.asarray(value, dtype=float).ravel(), (n,)).copy()
