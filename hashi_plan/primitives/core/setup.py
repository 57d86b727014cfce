"""An ``Opti`` problem's NLP set up once per solver configuration and solved many times.

``Opti.solver`` followed by ``Opti.solve`` expands the problem to SX and generates its
derivatives (the setup) every time a solver is chosen: 0.6 s for a grasp of 45 knots, against
0.1 s for IPOPT's iterations. A :class:`SetUpNlp` takes the problem's expressions once
(``x``, ``p``, ``f``, ``g`` and the bounds, which may depend on the parameters only) and keeps
one CasADi ``nlpsol`` per solver configuration, built on first use; a solve is then one call
with the numbers of that call: initial guess, parameters, bounds, multipliers.
"""

from __future__ import annotations

import json
import time
import weakref
from dataclasses import dataclass

import casadi as ca
import numpy as np

from hashi_plan.primitives.core.interrupt import REQUESTED, StopOnInterrupt, interruptible

#: Most knots a roll stroke or a flip may have: the solver's memory and time grow with them (a
#: 2 s stroke at 0.1 s knots has 21, a flip about 60; a roll's --duration of 1e5 s asked for a
#: million knots, and took 2 GB within 20 s).
MAX_KNOTS = 600


@dataclass(frozen=True)
class NlpResult:
    """One solve of a :class:`SetUpNlp`.

    Attributes:
        x: the primal solution ``(nx,)``.
        lam_g: the constraint multipliers ``(ng,)``.
        objective: the objective's value.
        success: whether the solver reports success.
        status: the solver's return status.
        iterations: the solver's iteration count.
        solve_time_s: the call's wall time [s] (with any setup it triggered).
    """

    x: np.ndarray
    lam_g: np.ndarray
    objective: float
    success: bool
    status: str
    iterations: int
    solve_time_s: float


class SetUpNlp:
    """The NLP of an ``Opti`` problem, with its solvers set up once each; which rows are
    equalities it reads from ``opti`` (:func:`equality_flags`), as FATROP's structure
    detection needs them.

    Args:
        opti: the built problem; its constraint bounds may depend on its parameters, never on
            its variables. It is not modified; later ``subject_to`` calls are not seen.
    """

    def __init__(self, opti: ca.Opti) -> None:
        self.nx, self.ng = opti.nx, opti.ng
        self._equality = equality_flags(opti)
        if len(self._equality) != self.ng:  # a kind of constraint equality_flags misreads
            raise RuntimeError(f"{len(self._equality)} equality flags for {self.ng} rows")
        self._nlp = {"x": opti.x, "p": opti.p, "f": opti.f, "g": opti.g}
        self._bounds = ca.Function("bounds", [opti.p], [opti.lbg, opti.ubg])
        self._solvers: dict[str, ca.Function] = {}
        self._interrupt = StopOnInterrupt(self.nx, self.ng, opti.p.numel())

    def bounds(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The constraint bounds ``(lbg, ubg)`` at the parameters ``p``."""
        lower, upper = self._bounds(p)
        return np.asarray(lower).ravel(), np.asarray(upper).ravel()

    def solver(self, name: str, plugin: dict, options: dict) -> ca.Function:
        """The ``nlpsol`` of one configuration (as ``Opti.solver(name, plugin, options)``
        takes it), set up on first use and kept."""
        key = json.dumps([name, plugin, options], sort_keys=True, default=str)  # hashable
        if key not in self._solvers:
            merged = {
                **plugin,
                "equality": self._equality,
                name: {**plugin.get(name, {}), **options},
            }
            if name == "ipopt":  # Ctrl-C stops it at its next iteration (core/interrupt.py)
                merged["iteration_callback"] = self._interrupt
            self._solvers[key] = ca.nlpsol("nlp", name, self._nlp, merged)
        return self._solvers[key]

    def solve(
        self,
        name: str,
        plugin: dict,
        options: dict,
        *,
        x0: np.ndarray,
        p: np.ndarray,
        lam_g0: np.ndarray | None = None,
    ) -> NlpResult:
        """Solve once from ``x0`` (and ``lam_g0``, if given) at the parameters ``p``.

        Raises:
            KeyboardInterrupt: Ctrl-C during the setup or the solve: IPOPT stops at its next
                iteration (:class:`~hashi_plan.primitives.core.interrupt.StopOnInterrupt`);
                a stop is never returned as a failed solve.
        """
        start = time.perf_counter()
        with interruptible():  # raises KeyboardInterrupt as it ends, after a Ctrl-C
            solver = self.solver(name, plugin, options)
            lbg, ubg = self.bounds(p)
            arguments = {"x0": x0, "p": p, "lbg": lbg, "ubg": ubg}
            if lam_g0 is not None:
                arguments["lam_g0"] = lam_g0
            out = solver(**arguments)
            if REQUESTED.is_set():  # an inner block: the outermost raises; stop here
                raise KeyboardInterrupt
        stats = solver.stats()
        status = str(stats.get("return_status", "unknown"))
        if status == "User_Requested_Stop":
            raise KeyboardInterrupt
        return NlpResult(
            x=np.asarray(out["x"]).ravel(),
            lam_g=np.asarray(out["lam_g"]).ravel(),
            objective=float(out["f"]),
            success=bool(stats.get("success", False)),
            status=status,
            iterations=int(stats.get("iter_count", -1)),
            solve_time_s=time.perf_counter() - start,
        )


def locate(opti: ca.Opti, *expressions, nx: int | None = None) -> list[np.ndarray]:
    """Where the entries of each expression of ``opti``'s variables lie in ``opti.x``, as
    integer arrays of the expressions' shapes, found by evaluating them at ``opti.x = 0, 1,
    2, ...``. Call it once the problem is complete (``Opti`` counts a variable in ``x`` once
    a row or the objective involves it); ``nx``, ``opti.nx`` if known (``Opti`` bakes the
    problem to count it: 30 ms a call)."""
    where = ca.Function("where", [opti.x], list(expressions))
    values = where(np.arange(opti.nx if nx is None else nx, dtype=float))
    values = [values] if len(expressions) == 1 else values
    return [np.asarray(value, dtype=float).astype(int) for value in values]


def equality_flags(opti: ca.Opti) -> list[bool]:
    """Which rows of ``opti.g`` are equalities, in order, as ``Opti`` tells its own solvers
    (read from each declared constraint's kind; FATROP's structure detection needs them)."""
    flags: list[bool] = []
    kinds = (ca.OPTI_EQUALITY, ca.OPTI_GENERIC_EQUALITY)
    for constraint in opti.advanced.constraints():
        meta = opti.advanced.get_meta_con(constraint)
        flags += [meta.type in kinds] * meta.canon.numel()
    return flags


#: The built problems of each live robot object, by id (:func:`built_problems`).
_BUILT: dict[int, dict] = {}


def built_problems(robot: object) -> dict:
    """The problems built for ``robot`` so far, by structure: one dict per robot object, kept
    while the object lives, shared by every planner of it and by the module-level ``plan_*``
    functions. Like the solvers in it, not for two threads at once."""
    key = id(robot)
    if key not in _BUILT:
        _BUILT[key] = {}
        weakref.finalize(robot, _BUILT.pop, key, None)
    return _BUILT[key]
