"""The last step of every primitive: its plan re-checked from the plan alone, by the checker
that shares no code with the optimiser (:func:`hashi_plan.plan.check.check_plan`). A plan
that violates a limit is never returned."""

from __future__ import annotations

from hashi_plan.errors import PlanningError
from hashi_plan.plan.check import check_plan
from hashi_plan.plan.schema import Plan


def recheck(plan: Plan, status: str) -> Plan:
    """Return ``plan`` if every constraint holds in it, re-checked from the file's contents.

    Args:
        plan: a primitive's assembled plan.
        status: the solver's status, for the error.

    Raises:
        PlanningError: naming the first five violations.
    """
    violations = check_plan(plan)
    if violations:
        raise PlanningError(
            f"the solver returned a {plan.kind} plan that violates limits: "
            + "; ".join(str(finding) for finding in violations[:5]),
            status=status,
        )
    return plan
