r"""A container the item sits in, and how far the sticks keep from its walls.

The container is an open box standing on the support, its walls along the world axes: inner
size :math:`W \times D`, walls :math:`H` high and :math:`t` thick, centred at
:math:`(c_x, c_y)`. Its floor is the support. A grasp in it comes from above (the arm lowers the
open sticks through the opening) and leaves upward (the lift carries the item's bottom over the
rim).

What the sticks must keep clear of, with a margin :math:`m`:

- **the walls**, below the rim. A stick below the rim is its sock (a sphere of radius
  :math:`r_s` about the tip centre :math:`p`) and its rod (a cylinder of radius :math:`r_r`
  about the axis from the tip up to the pivot). The region inside the walls below the rim is a
  box, convex: the part of the rod's axis below the rim runs from the tip to the point where
  the axis crosses the rim's plane,

  .. math:: c = p - s\,u, \qquad s = \max\!\Big(0, \frac{p_z - z_{rim}}{u_z}\Big),

  (:math:`u` the unit direction from the pivot to the tip, pointing down), so it stays inside
  if both ends do. A horizontal plane cuts the rod in an ellipse reaching
  :math:`r_r / |u_z|` from the axis at most. The rows are then, per horizontal axis
  :math:`i` with inner half size :math:`a_i`,

  .. math:: |p_i - c_i| \le a_i - m - r_s, \qquad
            |c_{rim,i} - c_i| \le a_i - m - r_r / |u_z| .

  With the tip above the rim, :math:`s = 0` and the second row holds the tip itself, already
  held tighter by the first (:math:`r_s \ge r_r / |u_z|` for the sticks' tilts).
- **the rim**, with everything above the pivots: the platforms, servos, horns and sensors. The
  pivot centre, :math:`p - l_c u`, stays :math:`m` above the rim. The hardware is taken as
  none of it below the pivot's horizontal plane (the servo axes lie in it; their housings'
  extent below it is not published).

The rows hold from the first knot to the end of the lift, while the arm moves only vertically
over the container. NumPy here (:func:`wall_margins`), CasADi in the grasp's knot rows
(:mod:`hashi_plan.primitives.grasp.knot`), the plan's re-check reads the NumPy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hashi_plan.errors import InputError, PlanningError
from hashi_plan.items import Item

#: The clearance every part of a stick keeps from a wall and the rim by default [m].
DEFAULT_MARGIN = 0.002
#: The wall thickness assumed when none is given [m] (a thin plastic tray).
DEFAULT_WALL = 0.002


@dataclass(frozen=True)
class Container:
    """An open box on the support, its walls along the world axes.

    Attributes:
        inner: inner width (world x) and depth (world y) [m].
        height: wall height above the support (the floor) [m].
        wall: wall thickness [m].
        centre: where its centre stands, world x and y [m].
        margin: the least gap a stick keeps from a wall and from the rim [m].
    """

    inner: tuple[float, float]
    height: float
    wall: float = DEFAULT_WALL
    centre: tuple[float, float] = (0.0, 0.0)
    margin: float = DEFAULT_MARGIN

    def __post_init__(self) -> None:
        # a container arrives from a task file, the command line or a caller: refuse nonsense
        # here, with the value and the bound, before anything is built
        for name, value in (
            ("inner width", self.inner[0]),
            ("inner depth", self.inner[1]),
            ("height", self.height),
            ("wall", self.wall),
        ):
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"container {name} must be positive, got {value * 1e3!r} mm")
        if not (np.isfinite(self.margin) and self.margin >= 0):
            raise InputError(f"container margin must be >= 0, got {self.margin * 1e3!r} mm")
        if len(self.centre) != 2 or not np.all(np.isfinite(self.centre)):
            raise InputError(f"container centre must be two finite numbers, got {self.centre!r}")

    @property
    def half(self) -> NDArray[np.float64]:
        """Inner half width and depth [m]."""
        return 0.5 * np.asarray(self.inner, dtype=float)

    def rim(self, support_height: float) -> float:
        """World height of the rim [m]."""
        return support_height + self.height

    def walls(self, support_height: float) -> tuple[tuple[NDArray, NDArray], ...]:
        """The four walls as boxes ``(centre, half size)``, world [m]: the two across x, then
        the two across y, which reach over the corners."""
        half, t, h = self.half, self.wall, self.height
        cx, cy = self.centre
        z = support_height + 0.5 * h
        return tuple(
            (np.array(centre), np.array(size))
            for centre, size in (
                ((cx - half[0] - 0.5 * t, cy, z), (0.5 * t, half[1] + t, 0.5 * h)),
                ((cx + half[0] + 0.5 * t, cy, z), (0.5 * t, half[1] + t, 0.5 * h)),
                ((cx, cy - half[1] - 0.5 * t, z), (half[0], 0.5 * t, 0.5 * h)),
                ((cx, cy + half[1] + 0.5 * t, z), (half[0], 0.5 * t, 0.5 * h)),
            )
        )

    def record(self) -> dict:
        """The plan file's ``limits.container``: every number in SI units."""
        return {
            "inner": [float(v) for v in self.inner],
            "height": float(self.height),
            "wall": float(self.wall),
            "centre": [float(v) for v in self.centre],
            "margin": float(self.margin),
        }

    @classmethod
    def from_record(cls, record: dict) -> Container:
        """The container a plan file's ``limits.container`` describes."""
        return cls(
            inner=(float(record["inner"][0]), float(record["inner"][1])),
            height=float(record["height"]),
            wall=float(record["wall"]),
            centre=(float(record["centre"][0]), float(record["centre"][1])),
            margin=float(record["margin"]),
        )


def rim_crossing(tip: NDArray, axis: NDArray, rim: float) -> NDArray[np.float64]:
    """Where a rod's axis crosses the rim's plane, or the tip if it is above it [m], world.

    Args:
        tip: tip centres ``(..., 3)`` [m].
        axis: unit directions from the pivot to the tip ``(..., 3)`` (pointing down).
        rim: the rim's world height [m].
    """
    tip, axis = np.asarray(tip, dtype=float), np.asarray(axis, dtype=float)
    s = np.maximum(0.0, (tip[..., 2] - rim) / axis[..., 2])
    return tip - s[..., None] * axis


def wall_margins(
    container: Container,
    tip: NDArray,
    axis: NDArray,
    *,
    rim: float,
    sock_radius: float,
    stick_radius: float,
    stick_length: float,
) -> dict[str, NDArray[np.float64]]:
    """How far each part of a stick is inside its allowed region [m]; negative: too close.

    Args:
        container: the container.
        tip: tip centres ``(K, 3)``, world [m].
        axis: unit pivot-to-tip directions ``(K, 3)``, world.
        rim: the rim's world height [m].
        sock_radius, stick_radius: [m]; stick_length: pivot centre to tip [m].

    Returns:
        ``"sock"`` and ``"rod"``: per knot and horizontal axis ``(K, 2)``, the room left to the
        nearer wall by the sock and by the rod where it crosses the rim; ``"pivot"``
        ``(K,)``: the pivot's height above the rim plus the margin.
    """
    tip, axis = np.atleast_2d(tip), np.atleast_2d(axis)
    room = container.half - container.margin
    centre = np.asarray(container.centre, dtype=float)
    sock = room - sock_radius - np.abs(tip[:, :2] - centre)
    crossing = rim_crossing(tip, axis, rim)
    rod = room - stick_radius / np.abs(axis[:, 2:3]) - np.abs(crossing[:, :2] - centre)
    pivot = tip[:, 2] - stick_length * axis[:, 2] - rim - container.margin
    return {"sock": sock, "rod": rod, "pivot": pivot}


def check_item_fits(
    box: Container, item: Item, rot_item: NDArray[np.float64], com_world: NDArray[np.float64]
) -> None:
    """Refuse an item that does not stand inside the container's walls.

    Raises:
        PlanningError: naming the side, the item's extent and the room.
    """
    for axis, name in ((0, "width"), (1, "depth")):
        for sign in (-1.0, 1.0):
            direction = np.zeros(3)
            direction[axis] = sign
            reach = com_world[axis] + sign * item.support(rot_item.T @ direction)
            room = box.centre[axis] + sign * box.half[axis]
            if sign * (reach - room) > 0.0:
                raise PlanningError(
                    f"the {item.name} reaches {abs(reach - box.centre[axis]) * 1e3:.1f} mm from "
                    f"the container's centre along world {'xy'[axis]}; its inner {name} of "
                    f"{box.inner[axis] * 1e3:.1f} mm leaves {box.half[axis] * 1e3:.1f} mm",
                    limit="container wall",
                    needed=float(abs(reach - box.centre[axis])),
                    allowed=float(box.half[axis]),
                )


def opening_along(
    box: Container,
    touch_world: NDArray[np.float64],
    normal_world: NDArray[np.float64],
    *,
    sock_radius: float,
    pre_gap: float,
    wanted: float,
) -> float:
    """How far back from the touch along the normal the tip may open inside the walls [m]:
    ``wanted``, or less where a wall comes nearer (the sock and the margin kept from it).

    Raises:
        PlanningError: the walls leave less than the pre-grasp gap.
    """
    back = -normal_world[:2]
    room = box.half - box.margin - sock_radius
    offset = touch_world[:2] - np.asarray(box.centre)
    if np.any(np.abs(offset) > room):
        axis = int(np.argmax(np.abs(offset) - room))
        raise PlanningError(
            f"a sock touching the item stands {(abs(offset[axis]) + sock_radius) * 1e3:.2f} mm "
            f"from the container's centre along world {'xy'[axis]}; its walls, less the "
            f"{box.margin * 1e3:.1f} mm margin, leave {(room[axis] + sock_radius) * 1e3:.2f} mm",
            limit="container wall",
            needed=float(abs(offset[axis]) + sock_radius),
            allowed=float(room[axis] + sock_radius),
        )
    most = wanted
    for axis in (0, 1):
        if abs(back[axis]) > 1e-12:
            limit = room[axis] - np.sign(back[axis]) * offset[axis]
            most = min(most, limit / abs(back[axis]))
    if most < pre_gap:
        raise PlanningError(
            f"the container's walls leave a stick {max(most, 0.0) * 1e3:.2f} mm to open beside "
            f"the item; the approach needs at least its {pre_gap * 1e3:.2f} mm pre-grasp gap "
            f"(sock {sock_radius * 1e3:.1f} mm and margin {box.margin * 1e3:.1f} mm kept "
            "from the wall)",
            limit="container wall",
            needed=pre_gap,
            allowed=float(max(most, 0.0)),
        )
    return float(most)
