"""Timing helpers shared by the benchmarks: medians of repeated solves of a set-up NLP."""

from __future__ import annotations

import statistics
import time

import numpy as np

from hashi_plan.primitives.core.setup import SetUpNlp


def median_solve(
    nlp: SetUpNlp,
    x0: np.ndarray,
    p: np.ndarray,
    repeats: int,
    solver: str,
    plugin: dict,
    options: dict,
) -> tuple[float, float, str]:
    """Set up ``nlp``'s solver of one configuration (the SX expansion and its derivatives),
    then solve it ``repeats`` times from ``x0`` at the parameters ``p``.

    Returns:
        (setup [s], median solve [s], the last solve's return status and iteration count).
    """
    start = time.perf_counter()
    nlp.solver(solver, plugin, options)
    setup = time.perf_counter() - start
    results = [nlp.solve(solver, plugin, options, x0=x0, p=p) for _ in range(repeats)]
    status = f"{results[-1].status}, {results[-1].iterations} iterations"
    return setup, statistics.median(r.solve_time_s for r in results), status
