"""The phases a plan file's knots may be in, and what each means for the rows that hold there.

Every primitive writes its knots' phases from these names, and the re-check, the schema and
the verifier ask this table what a phase implies instead of spelling phase names out; a new
primitive's phase is one new :class:`Phase` here.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from hashi_plan.errors import PlanFileError


@dataclass(frozen=True)
class Phase:
    r"""One phase of a plan.

    Attributes:
        name: as the plan file spells it.
        meaning: what happens in it.
        grasp_line: the grasp's shaft points keep clear of the item
            (``limits["grasp_shaft_heights"]``): a grasp and a grasp played backwards.
        held_up: a grasp holds the item off the support: each contact keeps at least
            ``limits["min_squeeze"]``.
        lifted: the support carries nothing.
        in_hand: the item moves against the gripper held by its contacts: the roll's and the
            flip's shaft points keep clear (``limits["shaft_heights"]``).
        base_at_rest: the gripper stands still while the item moves, so a file that records no
            base acceleration means zero, not the item's.
        rolling: a roll stroke: the base stays put and the rods' common spin is bounded.
        turning: a flip's turn on the support: the socks slide in torsion.
        sliding: the item slides on the support: its friction there is the sliding one,
            :math:`\mu_s` times the normal force against the item's motion.
    """

    name: str
    meaning: str
    grasp_line: bool = False
    held_up: bool = False
    lifted: bool = False
    in_hand: bool = False
    base_at_rest: bool = False
    rolling: bool = False
    turning: bool = False
    sliding: bool = False


#: Every phase a plan may hold, by name.
PHASES: dict[str, Phase] = {
    phase.name: phase
    for phase in (
        Phase("approach", "the tips move to just short of the contacts", grasp_line=True),
        Phase("close", "the tips close on the contacts", grasp_line=True),
        Phase(
            "squeeze", "the contacts load while the support still carries the item", grasp_line=True
        ),
        Phase(
            "lift",
            "the item is carried up off the support",
            grasp_line=True,
            held_up=True,
            lifted=True,
        ),
        Phase(
            "transport", "the arm carries the held item", grasp_line=True, held_up=True, lifted=True
        ),
        Phase("lower", "a lift played backwards: the item set down", grasp_line=True, held_up=True),
        Phase(
            "release", "the contacts unload, the item resting", grasp_line=True, base_at_rest=True
        ),
        Phase("open", "a close played backwards", grasp_line=True),
        Phase("retreat", "the tips back away from the item", grasp_line=True),
        Phase(
            "roll",
            "the item rolls between the socks",
            lifted=True,
            in_hand=True,
            base_at_rest=True,
            rolling=True,
        ),
        Phase(
            "flip",
            "the item turns over on the support about its grasp line",
            in_hand=True,
            base_at_rest=True,
            turning=True,
        ),
        Phase("pick", "a flipped item's weight taken off the support", base_at_rest=True),
        Phase("transit", "the sticks move touching nothing, the item resting"),
        Phase(
            "push",
            "a sock pushes the item across the support, on which it slides",
            grasp_line=True,
            sliding=True,
        ),
    )
}


def phase_mask(phases: Iterable[str], flag: str) -> np.ndarray:
    """Per knot, whether its phase has ``flag`` (a boolean :class:`Phase` field).

    Raises:
        PlanFileError: a phase :data:`PHASES` does not know.
    """
    phases = list(phases)
    unknown = unknown_phases(phases)
    if unknown:
        raise PlanFileError(f"unknown phases {unknown}; valid: {sorted(PHASES)}")
    return np.array([getattr(PHASES[p], flag) for p in phases], dtype=bool)


def unknown_phases(phases: Iterable[str]) -> list[str]:
    """The phase names in ``phases`` that :data:`PHASES` does not know, in order, once each."""
    return list(dict.fromkeys(p for p in phases if p not in PHASES))
