"""The old home of the planners, before they became :mod:`hashi_plan.primitives`.

The import paths the previous release documented keep working for now, each with a
``DeprecationWarning`` naming the new one: ``hashi_plan.ocp.grasp`` (``GraspOptions``,
``build_grasp``), ``hashi_plan.ocp.solve`` (``plan_grasp``, ``solve_grasp``),
``hashi_plan.ocp.roll`` (``RollOptions``), ``hashi_plan.ocp.roll_solve`` (``plan_roll``),
``hashi_plan.ocp.flip`` (``FlipOptions``), ``hashi_plan.ocp.flip_solve`` (``plan_flip``).
Use ``hashi_plan.Planner`` or the new modules.
"""

from __future__ import annotations

import warnings


def moved(old: str, new: str) -> None:
    """Warn that module ``old`` is now ``new``."""
    warnings.warn(f"{old} moved to {new}; import it from there", DeprecationWarning, stacklevel=3)
