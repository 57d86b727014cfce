"""Timing helpers shared by the benchmarks: medians of repeated solves of a built problem."""

from __future__ import annotations

import statistics
import time

import casadi as ca
import numpy as np

IPOPT = {"print_level": 0, "sb": "yes", "tol": 1e-8, "constr_viol_tol": 1e-10, "max_iter": 1000}


def median_solve(opti: ca.Opti, repeats: int, solver: str = "ipopt", plugin=None, options=None):
    """Set up ``opti``'s solver once (the SX expansion and its derivatives), then solve it
    ``repeats`` times from its initial guess.

    Returns:
        (setup [s], median solve [s], the last solve's return status and iteration count).
    """
    plugin = {"expand": True, "print_time": False} if plugin is None else plugin
    opti.solver(solver, plugin, IPOPT if options is None else options)
    start = time.perf_counter()
    solve = opti.to_function("solve", [opti.x], [opti.x])
    setup = time.perf_counter() - start
    x0 = np.asarray(opti.debug.value(opti.x, opti.initial())).ravel()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        solve(x0)
        times.append(time.perf_counter() - start)
    stats = solve.stats()
    return (
        setup,
        statistics.median(times),
        f"{stats['return_status']}, {stats['iter_count']} iterations",
    )
