"""Solving the in-hand problems (roll, flip) with IPOPT or FATROP, and reporting how it went."""

from __future__ import annotations

import time

import casadi as ca

from hashi_plan.errors import PlanningError

#: IPOPT's options in :func:`solve_ipopt` (the roll, and the elastic diagnoses).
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


def solve_ipopt(
    opti: ca.Opti,
    max_iterations: int,
    *,
    retry: bool = True,
    options: dict | None = None,
    reuse: bool = False,
) -> tuple[ca.OptiSol, dict]:
    """Solve ``opti`` with IPOPT (:data:`IPOPT_OPTIONS` and ``options`` over them); if that
    fails and ``retry``, once more without IPOPT's gradient-based scaling, from the same
    initial guess. With ``reuse``, the first attempt keeps the solver ``opti`` has, set up
    by an earlier call with the same options (a re-solve after ``set_value`` or
    ``set_initial``: the setup, the SX expansion and its derivatives, is most of a roll's
    solve). A retry sets up the unscaled solver, which a later ``reuse`` would then keep.

    Some rolls (a cylinder about its axis, a flat ellipsoid about y) stall under the default
    scaling with an error in the step computation or at the iteration limit, and solve
    unscaled; others need the scaling.

    Returns:
        The solution and the plan file's ``solver`` record (``name``, ``status``,
        ``iterations``, ``solve_time_s``).

    Raises:
        PlanningError: every attempt failed (with IPOPT's statuses).
    """
    base = {**IPOPT_OPTIONS, **(options or {}), "max_iter": max_iterations}
    start = time.perf_counter()
    statuses = []
    attempts = ({}, {"nlp_scaling_method": "none"}) if retry else ({},)
    for attempt, extra in enumerate(attempts):
        if not (reuse and attempt == 0):
            opti.solver("ipopt", {"expand": True, "print_time": False}, {**base, **extra})
        try:
            solution = opti.solve()
            break
        except RuntimeError:
            statuses.append(solver_status(opti))
    else:
        status = statuses[-1]
        unscaled = f", and {status!r} unscaled" if retry else ""
        raise PlanningError(f"ipopt status {statuses[0]!r}{unscaled}", status=status)
    return solution, _record("ipopt", solution, start)


#: FATROP's options in :func:`solve_nlp`, before a caller's own.
FATROP_OPTIONS = {"print_level": 0, "constr_viol_tol": 1e-10, "tol": 1e-8}


def solve_nlp(
    opti: ca.Opti,
    solver: str,
    max_iterations: int,
    *,
    fatrop: dict | None = None,
    reuse: bool = False,
) -> tuple[ca.OptiSol, dict]:
    """Solve ``opti`` with ``solver``: IPOPT as :func:`solve_ipopt` does, or FATROP
    (:data:`FATROP_OPTIONS` and ``fatrop`` over them), whose structure detection needs the
    problem laid out in stages, each stage's gap row first (the flip's and the staged roll's
    are). ``reuse`` keeps the solver an earlier call set up (see :func:`solve_ipopt`).

    Raises:
        PlanningError: the solver failed (with its status).
    """
    if solver == "ipopt":
        return solve_ipopt(opti, max_iterations, reuse=reuse)
    start = time.perf_counter()
    if not reuse:
        opti.solver(
            "fatrop",
            {
                "expand": True,
                "structure_detection": "auto",
                "print_time": False,
                "fatrop": {**FATROP_OPTIONS, **(fatrop or {}), "max_iter": max_iterations},
            },
        )
    try:
        solution = opti.solve()
    except RuntimeError as err:
        status = solver_status(opti)
        if status == "not started":  # the solver refused the problem before any iteration
            raise PlanningError(f"fatrop did not start: {last_line(err)}", status=status) from err
        raise PlanningError(f"fatrop status {status!r}", status=status) from err
    return solution, _record("fatrop", solution, start)


def solver_status(opti: ca.Opti) -> str:
    """The solver's return status after a failed solve, or ``"not started"`` when it failed
    while setting up (CasADi then has no statistics)."""
    try:
        return str(opti.stats().get("return_status", "unknown"))
    except RuntimeError:
        return "not started"


def last_line(err: Exception) -> str:
    """The innermost message of a CasADi error (its last non-empty line)."""
    lines = [line.strip() for line in str(err).splitlines() if line.strip()]
    return lines[-1] if lines else repr(err)


def _record(name: str, solution: ca.OptiSol, start: float) -> dict:
    """The plan file's ``solver`` record of a solve that began at ``start``."""
    stats = solution.stats()
    return {
        "name": name,
        "status": str(stats.get("return_status", "success")),
        "iterations": int(stats.get("iter_count", -1)),
        "solve_time_s": time.perf_counter() - start,
    }
