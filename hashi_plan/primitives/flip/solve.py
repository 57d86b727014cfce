"""``plan_flip``: turn an item resting on the support upside down, and leave it or hold it.

Strategies a flip can take, and which are planned (``FlipOptions.strategy``):

- **turn it on the support about one grasp line** (``"line"``;
  :mod:`hashi_plan.primitives.flip.problem`): pinch the item on a line along the gripper's x axis
  and turn it 180 degrees about that line while it rolls or pivots on the support
  (:mod:`hashi_plan.primitives.flip.tumble`); the arm carries the gripper along with the line, so
  the sticks only squeeze. A round profile (a cylinder pinched by its ends, a sphere) rolls, pinched
  on its axis. A cornered one (a slice, a box) pivots over one edge until it stands on its end, then
  over the next: pushed at its centre it would slide before it tipped, so the line is set off toward
  the end that rises, and lifts it. Contact modes: approach, close, squeeze (item resting); turn
  (socks sticking and spinning about their normals, the support sticking at a moving point or edge);
  then release and back off (place), or unload the support and lift with the arm (hold).
- **two quarter turns with a regrasp** (``"regrasp"``; :mod:`hashi_plan.primitives.flip.regrasp`):
  for a flat-faced item too thin to be pinched on one line over both of its faces (a slice of
  sashimi): a quarter turn about one line until it stands on its side, let go, the gripper
  moved across its thickness, and a quarter turn about a second line. Contact modes: those of
  a ``"line"`` stroke, twice, joined by a free move with the item standing.
- successive roll strokes about the gripper's y axis with regrasps in between: a y stroke
  leaves the contacts on a line tilted in the vertical plane, and the regrasp of a tilted line
  on the support runs the lower sock into the support for all but small strokes. Not planned.
- pivoting under gravity about a grasp line off the centre of mass, in the air: a pendulum
  braked only by the socks' torsional friction, which position-controlled sticks cannot meter
  open-loop (and which needs more squeeze than the damage limits allow). Not planned.
- pivoting about an edge on the support across the grasp line, one stick pressing near the
  pivot and the other lifting the far side by friction (the lever is the item's width, so the
  support's friction need not carry the turn). What a round-sided flat item (a scallop) needs:
  pinched on its round side, its contact normals lie along the line only through its axis,
  and pushed there a puck slides unless the support's friction exceeds its radius over the
  line's height (about 1.5 for the cooked scallop). By a quarter turn the pressing sock would
  be under the item, so this needs a contact switch in the middle of the turn. Not built.

How one is chosen: ``"auto"`` plans about one line, and if the item is too thin for that (the
socks would end on the support), by the regrasp; each refuses in closed form what it cannot
do (normals off the line, socks on the support, too little support friction, a held item
hanging off its line), and a failed solve is diagnosed by the elastic problem.
"""

from __future__ import annotations

from dataclasses import replace

from hashi_plan.errors import PlanningError
from hashi_plan.items import Item
from hashi_plan.plan.schema import Plan
from hashi_plan.primitives.core.interrupt import interruptible
from hashi_plan.primitives.core.recheck import recheck
from hashi_plan.primitives.core.sequence import concatenate
from hashi_plan.primitives.flip.problem import FlipOptions
from hashi_plan.primitives.flip.regrasp import regrasp_flip
from hashi_plan.primitives.flip.setup import check_options
from hashi_plan.primitives.flip.stroke import flip_stroke
from hashi_plan.robot.model import Robot


@interruptible()  # Ctrl-C anywhere in it stops it, even inside CasADi
def plan_flip(robot: Robot, item: Item, options: FlipOptions | None = None) -> Plan:
    """Grasp ``item`` where it rests, turn it over on the support (see the module docstring)
    and release it there or lift it, as ``options.end`` asks.

    Raises:
        InputError: a bad option (the message lists the valid choices).
        PlanningError: the item's axes or thickness do not suit the strategy, a stick cannot
            reach, or no flip satisfies the limits (the message names the binding limit and by
            how much).
    """

    options = options or FlipOptions()
    check_options(options)
    strategy = options.strategy
    if strategy == "regrasp":
        pieces, infos = regrasp_flip(robot, item, options)
    else:
        try:
            _, pieces, info = flip_stroke(robot, item, options)
            infos = [info]
            strategy = "line"
        except PlanningError as err:
            if strategy == "line" or err.limit != "support clearance":
                raise
            try:  # too thin to be pinched on one line on both faces
                pieces, infos = regrasp_flip(robot, item, options)
            except PlanningError as second:
                message = f"{err}; and by two quarter turns with a regrasp: {second}"
                raise second.reworded(message) from second
            strategy = "regrasp"
    strokes = [piece.options["flip"] for piece in pieces if piece.kind == "flip"]
    combined = {
        **infos[-1],
        "iterations": sum(int(i["iterations"]) for i in infos),
        "solve_time_s": sum(float(i["solve_time_s"]) for i in infos),
    }
    plan = concatenate(pieces, kind="flip")
    plan = replace(
        plan,
        solver={**combined, "flip": combined, "strokes": infos},
        options={
            **plan.options,
            "flip": {
                "end": options.end,
                "angle": float(options.angle),
                "duration": float(options.duration),
                "line_offset": strokes[0]["line_offset"],
                "strategy": strategy,
                "strokes": strokes,
            },
        },
    )
    return recheck(plan, infos[-1]["status"])
