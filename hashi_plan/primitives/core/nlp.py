"""Solving the in-hand problems (roll, flip, and the elastic diagnoses) with IPOPT or FATROP,
and reporting how it went: one driver over the set-up NLPs of
:mod:`hashi_plan.primitives.core.setup`."""

from __future__ import annotations

import time

import numpy as np

from hashi_plan.errors import PlanningError
from hashi_plan.primitives.core.setup import NlpResult, SetUpNlp

#: IPOPT's options in :func:`solve_set_up`, before a caller's own.
IPOPT_OPTIONS = {
    "print_level": 0,
    "sb": "yes",
    "constr_viol_tol": 1e-10,
    "tol": 1e-8,
    # MUMPS's maximum-transversal permutation and scaling (ICNTL(6)) delays so many pivots
    # on a roll near the edge of its stroke, where the multipliers grow large on the way,
    # that a factorisation took 100-250 ms instead of 5: the cooked scallop's 90 degree roll,
    # when a false shaft limit held its stroke to 101 degrees, took 17 s, and 1.3 s without
    # it; well-posed rolls are unchanged
    "mumps_permuting_scaling": 0,
}


#: FATROP's options in :func:`solve_set_up`, before a caller's own.
FATROP_OPTIONS = {"print_level": 0, "constr_viol_tol": 1e-10, "tol": 1e-8}


def solve_set_up(
    nlp: SetUpNlp,
    solver: str,
    iterations: int,
    *,
    x0: np.ndarray,
    p: np.ndarray,
    retry: bool = True,
    ipopt: dict | None = None,
    fatrop: dict | None = None,
) -> tuple[NlpResult, dict]:
    """Solve a set-up NLP (each solver configuration set up once and kept) from ``x0`` at
    the parameters ``p``: with IPOPT (:data:`IPOPT_OPTIONS`, ``ipopt`` over them) and, if that
    fails and ``retry``, once more without IPOPT's gradient-based scaling from the same guess
    (some strokes, a cylinder rolled about its axis or a flat ellipsoid about y, stall under
    the default scaling and solve unscaled; others need it); or with FATROP
    (:data:`FATROP_OPTIONS`, ``fatrop`` over them), whose structure detection needs the
    problem laid out in stages, each stage's gap row first.

    Returns:
        The solution and the plan file's ``solver`` record (``name``, ``status``,
        ``iterations``, ``solve_time_s``).

    Raises:
        PlanningError: every attempt failed (with the solver's statuses), or FATROP refused
            the problem before any iteration.
    """
    start = time.perf_counter()
    if solver == "ipopt":
        plugin = {"expand": True, "print_time": False}
        first = {**IPOPT_OPTIONS, **(ipopt or {}), "max_iter": iterations}
        attempts = [first, {**first, "nlp_scaling_method": "none"}] if retry else [first]
        statuses = []
        for options in attempts:
            result = nlp.solve("ipopt", plugin, options, x0=x0, p=p)
            if result.success:
                break
            statuses.append(result.status)
        else:
            unscaled = f", and {statuses[-1]!r} unscaled" if retry else ""
            reached = iteration_limit(result.iterations, iterations)
            raise PlanningError(
                f"ipopt status {statuses[0]!r}{unscaled}{reached}", status=statuses[-1]
            )
    else:
        plugin = {"expand": True, "structure_detection": "auto", "print_time": False}
        options = {**FATROP_OPTIONS, **(fatrop or {}), "max_iter": iterations}
        try:
            result = nlp.solve("fatrop", plugin, options, x0=x0, p=p)
        except RuntimeError as err:  # the solver refused the problem before any iteration
            raise PlanningError(
                f"fatrop did not start: {last_line(err)}", status="not started"
            ) from err
        if not result.success:
            reached = iteration_limit(result.iterations, iterations)
            raise PlanningError(f"fatrop status {result.status!r}{reached}", status=result.status)
    record = {
        "name": solver,
        "status": result.status,
        "iterations": result.iterations,
        "solve_time_s": time.perf_counter() - start,
    }
    return result, record


def iteration_limit(iterations: int, limit: int) -> str:
    """What a failed solve's iteration count says: ``" after N iterations, its limit"`` when
    it stopped there (FATROP's statuses are bare numbers), else nothing."""
    return f" after {iterations} iterations, its limit" if iterations >= limit else ""


def last_line(err: Exception) -> str:
    """The innermost message of a CasADi error (its last non-empty line)."""
    lines = [line.strip() for line in str(err).splitlines() if line.strip()]
    return lines[-1] if lines else repr(err)
