r"""A rack the item rests on: two rails with a slot between them, for the sticks to pass under.

An orthogonal grasp (the arm turns the gripper a quarter turn, so that the grasp line is
vertical, one stick under the item and one over it) needs room beneath the item for the lower
stick. A rack gives it: two rails along world x, their tops the support the item rests on, a
slot of width :math:`w` between them centred at :math:`y = c_y`, and a floor :math:`h` below
their tops. The lower stick slides along the slot, under the item, from its end.

What the sticks keep clear of, by a margin :math:`m`, at every knot until the transport (by
then the lift has carried them straight up, clear):

- **the rails**: each stick's sock and rod inside the slot's band, :math:`|y - c_y| \le
  w/2 - m - r` (:math:`r` the sock's radius at the tip centre, the rod's at the pivot). The
  band is a slab, convex, so the rod between the two stays inside it if both ends do. The band
  is taken as reaching along the whole stick and above the rails' tops: conservative where the
  rails end or a stick is over them, exact where it matters, beside the item.
- **the floor**: the tip centre :math:`r_s` and the pivot :math:`r_r` over it, by the margin.

The arm does not move across the slot until the transport (its insertion runs along the
sticks, the lift straight up), so the band's centre is one number from the gripper's origin
at every knot the rows hold at. NumPy here (:func:`rack_margins`), CasADi in the grasp's knot rows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize_scalar

from hashi_plan.errors import InputError, PlanningError
from hashi_plan.items import Item

#: The clearance the sticks keep from the rails and the floor by default [m].
DEFAULT_MARGIN = 0.002


@dataclass(frozen=True)
class Rack:
    """Two rails along world x with a slot between them; their tops are the support.

    Attributes:
        slot: the gap between the rails [m].
        height: the rails' height over the floor beneath them [m].
        rail_width: each rail's width [m] (drawn and simulated; the rows need only the slot).
        length: the rails' length along world x [m] (likewise).
        centre: where the slot's middle lies under the item, world x and y [m].
        margin: the least gap a stick keeps from a rail and the floor [m].
    """

    slot: float
    height: float
    rail_width: float = 0.010
    length: float = 0.080
    centre: tuple[float, float] = (0.0, 0.0)
    margin: float = DEFAULT_MARGIN

    def __post_init__(self) -> None:
        for name in ("slot", "height", "rail_width", "length"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"rack {name} must be positive, got {value * 1e3!r} mm")
        if not (np.isfinite(self.margin) and self.margin >= 0):
            raise InputError(f"rack margin must be >= 0, got {self.margin * 1e3!r} mm")
        if len(self.centre) != 2 or not np.all(np.isfinite(self.centre)):
            raise InputError(f"rack centre must be two finite numbers, got {self.centre!r}")

    def floor(self, support_height: float) -> float:
        """World height of the floor under the rails [m]."""
        return support_height - self.height

    def rails(self, support_height: float) -> tuple[tuple[NDArray, NDArray], ...]:
        """The two rails as boxes ``(centre, half size)``, world [m]."""
        cx, cy = self.centre
        offset = 0.5 * (self.slot + self.rail_width)
        z = support_height - 0.5 * self.height
        half = np.array([0.5 * self.length, 0.5 * self.rail_width, 0.5 * self.height])
        return tuple((np.array([cx, cy + side * offset, z]), half) for side in (-1.0, 1.0))

    def record(self) -> dict:
        """The plan file's ``limits.rack``: every number in SI units."""
        return {
            "slot": float(self.slot),
            "height": float(self.height),
            "rail_width": float(self.rail_width),
            "length": float(self.length),
            "centre": [float(v) for v in self.centre],
            "margin": float(self.margin),
        }

    @classmethod
    def from_record(cls, record: dict) -> Rack:
        """The rack a plan file's ``limits.rack`` describes."""
        return cls(
            slot=float(record["slot"]),
            height=float(record["height"]),
            rail_width=float(record["rail_width"]),
            length=float(record["length"]),
            centre=(float(record["centre"][0]), float(record["centre"][1])),
            margin=float(record["margin"]),
        )


def rack_margins(
    rack: Rack,
    tip: NDArray,
    pivot: NDArray,
    *,
    support_height: float,
    sock_radius: float,
    stick_radius: float,
) -> dict[str, NDArray[np.float64]]:
    """How far each part of a stick keeps inside its allowed region [m]; negative: too close.

    Args:
        rack: the rack.
        tip, pivot: tip and pivot centres ``(K, 3)``, world [m].
        support_height: the rails' tops [m].
        sock_radius, stick_radius: [m].

    Returns:
        ``"sock"``, ``"rod"``: the room the sock (at the tip) and the rod (at the pivot) keep to
        the nearer rail ``(K,)``; ``"floor"`` ``(K, 2)``: the tip's and the pivot's over the
        floor.
    """
    tip, pivot = np.atleast_2d(tip), np.atleast_2d(pivot)
    band = 0.5 * rack.slot - rack.margin
    sock = band - sock_radius - np.abs(tip[:, 1] - rack.centre[1])
    rod = band - stick_radius - np.abs(pivot[:, 1] - rack.centre[1])
    floor = rack.floor(support_height) + rack.margin
    over = np.column_stack([tip[:, 2] - sock_radius - floor, pivot[:, 2] - stick_radius - floor])
    return {"sock": sock, "rod": rod, "floor": over}


def check_item_rests(
    rack: Rack, item: Item, rot_item: NDArray[np.float64], com_world: NDArray[np.float64]
) -> None:
    """Refuse an item that would not rest on both rails: it must reach over the slot onto each
    rail, and its centre of mass lie over the rails' length.

    Raises:
        PlanningError: ``limit="rack"``, naming the item's reach and the slot.
    """
    for sign in (-1.0, 1.0):
        reach = item.support(rot_item.T @ np.array([0.0, sign, 0.0]))
        edge = 0.5 * rack.slot - sign * (com_world[1] - rack.centre[1])
        if reach <= edge:
            raise PlanningError(
                f"the {item.name} reaches {reach * 1e3:.1f} mm across from its centre, not over "
                f"the slot's edge {edge * 1e3:.1f} mm away: it would fall into the "
                f"{rack.slot * 1e3:.1f} mm slot",
                limit="rack",
                needed=float(edge),
                allowed=float(reach),
            )
    if abs(com_world[0] - rack.centre[0]) > 0.5 * rack.length:
        raise PlanningError(
            f"the {item.name}'s centre lies off the rails' {rack.length * 1e3:.0f} mm length",
            limit="rack",
        )


#: Directions of the rest height's first search, across the half turn below the item [1].
_REST_DIRECTIONS = 181


def rest_height(
    rack: Rack, item: Item, rot_item: NDArray[np.float64], com_world: NDArray[np.float64]
) -> float:
    r"""How high the item's centre of mass rests over the rails' tops [m].

    An item flat underneath and wider than the slot rests on its lowest point,
    ``item.support(down)`` above the tops; a curved one (an ellipsoid, a cylinder lying along
    the slot) sinks into the slot until its surface meets the rails' inner edges. In the
    world's y-z plane the item's shadow is convex, its support function
    :math:`h(\varphi)` in the direction :math:`(\sin\varphi, -\cos\varphi)`; the lowest
    point of the shadow at the offset :math:`y_0` across from the centre is

    .. math:: z(y_0) = \max_{|\varphi| < \pi/2} \frac{y_0 \sin\varphi - h(\varphi)}{\cos\varphi},

    each direction's supporting line crossing the vertical at :math:`y_0`. A rail covers the
    offsets beyond its edge, :math:`\pm y_0 \ge e_\pm`; the item rests at the higher of the
    two rails' demands, :math:`\max_\pm -z(\pm e_\pm)`, unless its lowest point lies over a
    rail (then on it). The maximum is a grid over the directions, refined by scipy's bounded
    scalar minimiser; hand-written, as no library gives a convex shadow's boundary from its
    support function. Whether the item would turn about the vertical on the edges, and sink
    further, is not asked (a long round item across the slot does, in MuJoCo).

    Raises:
        PlanningError: ``limit="rack"``, the item falling into the slot
            (:func:`check_item_rests`).
    """
    check_item_rests(rack, item, rot_item, com_world)

    def reach(phi: float) -> float:  # h(phi), the shadow's support function
        return item.support(rot_item.T @ np.array([0.0, np.sin(phi), -np.cos(phi)]))

    lowest_at = 0.5 * (reach(1e-6) - reach(-1e-6)) / 1e-6  # dh/dphi at 0: the lowest point's y
    demands = []
    for sign in (-1.0, 1.0):
        edge = 0.5 * rack.slot - sign * (com_world[1] - rack.centre[1])
        if sign * lowest_at >= edge:  # the lowest point lies over this rail
            demands.append(reach(0.0))
        else:
            demands.append(-_shadow_bottom(reach, sign * edge))
    # within a nanometre of its lowest point (a flat bottom: the refinement's round-off), on it
    lowest = reach(0.0)
    return float(lowest if lowest - max(demands) < 1e-9 else max(demands))


def _shadow_bottom(reach, offset: float) -> float:
    """:func:`rest_height`'s :math:`z(y_0)` at ``offset`` [m] from the support function
    ``reach``."""

    def below(phi: float) -> float:
        return (offset * np.sin(phi) - reach(phi)) / np.cos(phi)

    edge = 0.5 * np.pi * (1.0 - 1e-6)
    grid = np.linspace(-edge, edge, _REST_DIRECTIONS)
    values = [below(phi) for phi in grid]
    best = int(np.argmax(values))
    low, high = grid[max(best - 1, 0)], grid[min(best + 1, len(grid) - 1)]
    found = minimize_scalar(
        lambda phi: -below(phi), bounds=(low, high), method="bounded", options={"xatol": 1e-10}
    )
    return max(values[best], -float(found.fun))
