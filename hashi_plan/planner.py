"""The persistent planner: problems built once per structure, solved many times.

A grasp's optimal control problem has the same variables and rows for every item, pose and
limit as long as its timeline is the same (which knots approach, touch, press, lift): only
numbers change. A :class:`Planner` keeps each problem it builds, keyed by that structure
(:class:`~hashi_plan.primitives.grasp.template.GraspStructure`), with the item's and the scene's
numbers as CasADi parameters and each solver configuration set up once, so that a second grasp of
the same structure costs its solve, not the build and the solver's setup (the SX expansion and
its derivatives, most of a first call). Roll strokes and flips are kept the same way
(:class:`~hashi_plan.primitives.roll.template.RollStructure`,
:class:`~hashi_plan.primitives.flip.template.FlipStructure`).

The built problems belong to the robot object
(:func:`~hashi_plan.primitives.core.setup.built_problems`): every planner of one robot, and the
module-level ``plan_grasp``, share them. They and their solvers are not safe to use from two threads
at once: give each thread its own robot (``load_robot()``) and planner. In a pool of processes give
each worker its own; a planner pickles as its robot's profile and folder, and unpickles with nothing
built (the first call of each structure then builds anew in that process).
"""

from __future__ import annotations

from numpy.typing import ArrayLike

from hashi_plan.errors import InputError
from hashi_plan.items import Item, load_item
from hashi_plan.plan.schema import Plan
from hashi_plan.primitives.core.scene import Scene
from hashi_plan.primitives.core.setup import built_problems
from hashi_plan.primitives.flip.problem import FlipOptions
from hashi_plan.primitives.grasp.feasibility import Feasibility, grasp_feasibility
from hashi_plan.primitives.grasp.feasibility_many import FeasibilityBatch, grasp_feasibility_many
from hashi_plan.primitives.grasp.options import GraspOptions
from hashi_plan.primitives.grasp.solve import plan_grasp
from hashi_plan.primitives.push.problem import PushOptions
from hashi_plan.primitives.registry import primitive
from hashi_plan.primitives.roll.problem import RollOptions
from hashi_plan.robot.calibration import Calibration
from hashi_plan.robot.model import Robot, load_robot


class Planner:
    """Plans for one robot, keeping what it builds.

    Args:
        robot: the robot to plan for; ``None`` loads the default profile.

    Attributes:
        robot: the robot.
    """

    def __init__(self, robot: Robot | None = None) -> None:
        self.robot = load_robot() if robot is None else robot

    def __reduce__(self):
        # the robot's models and the built problems hold CasADi and C++ objects that do not
        # pickle: a planner travels as what rebuilds its robot
        robot = self.robot
        folder = None if robot.robot_dir is None else str(robot.robot_dir)
        return (_rebuild, (robot.profile, folder, robot.calibration))

    @property
    def built(self) -> int:
        """How many problems are built and kept for this planner's robot (by it, by another
        planner of the same robot object, or by ``plan_grasp``)."""
        return len(built_problems(self.robot))

    def grasp(
        self,
        item: Item | str,
        options: GraspOptions | None = None,
        *,
        warm_start: Plan | None = None,
        scene: Scene | None = None,
        end_load: tuple[float, float] | None = None,
    ) -> Plan:
        """Plan a force-limited grasp, lift and (optionally) transport of ``item``.

        Args:
            item: the item, or the name of a shipped one (:func:`~hashi_plan.items.load_item`).
            options: the grasp's options
                (:class:`~hashi_plan.primitives.grasp.options.GraspOptions`).
            warm_start: a previous plan with the same knots to start from
                (:func:`~hashi_plan.primitives.grasp.solve.solve_grasp`).
            scene, end_load: a grasp in a given scene, ending on a given load
                (:func:`~hashi_plan.primitives.grasp.problem.build_grasp`).

        Raises:
            PlanningError: no grasp satisfies the limits (the message names the binding limit
                and by how much), or the solver failed (with its status).
        """
        return plan_grasp(
            self.robot,
            _item(item),
            options,
            warm_start=warm_start,
            scene=scene,
            end_load=end_load,
        )

    def feasible(self, item: Item | str, grasp: GraspOptions | None = None) -> Feasibility:
        """Whether a pinch of ``item`` (with ``grasp``'s item yaw, grasp line, support and
        protocol; ``None``: the planner's defaults) meets the grasp's necessary conditions,
        without a solve: the verdict, the binding limit and the least squeeze
        (:func:`~hashi_plan.primitives.grasp.feasibility.grasp_feasibility`). A refusal is
        one :meth:`grasp` would make too."""
        return grasp_feasibility(self.robot, _item(item), grasp)

    def feasible_many(
        self,
        item: Item | str,
        grasp: GraspOptions | None = None,
        *,
        item_yaws: ArrayLike | None = None,
        grasp_yaws: ArrayLike | None = None,
    ) -> FeasibilityBatch:
        """:meth:`feasible` of a pinch of ``item`` with ``grasp``'s protocol and limits at each
        pair of item yaw and grasp-line yaw [rad] (arrays that broadcast together; ``None``:
        ``grasp``'s own, or the item's default yaw), vectorised: the verdicts, binding limits
        and least squeezes as arrays
        (:func:`~hashi_plan.primitives.grasp.feasibility_many.grasp_feasibility_many`), each
        the one :meth:`feasible` gives that candidate."""
        return grasp_feasibility_many(
            self.robot, _item(item), grasp, item_yaws=item_yaws, grasp_yaws=grasp_yaws
        )

    def roll(
        self,
        item: Item | str,
        angle: float,
        axis: str,
        options: RollOptions | None = None,
        *,
        grasp: Plan | None = None,
    ) -> Plan:
        """Grasp, lift and roll ``item`` by ``angle`` [rad] about the gripper's ``axis``
        (``"y"`` or ``"z"``), or roll it from ``grasp``
        (:func:`~hashi_plan.primitives.roll.solve.plan_roll`). Its grasps and its strokes use this
        planner's built problems (one per structure: the axis, the item's shape, the knots)."""
        spec = primitive("roll")
        return spec.plan(self.robot, _item(item), options, angle=angle, axis=axis, grasp=grasp)

    def flip(self, item: Item | str, options: FlipOptions | None = None) -> Plan:
        """Grasp, turn over and release or lift ``item``
        (:func:`~hashi_plan.primitives.flip.solve.plan_flip`). Its grasps and flips use this
        planner's built problems (one per structure: each knot's contact modes, the item's
        shape)."""
        return primitive("flip").plan(self.robot, _item(item), options)

    def push(self, item: Item | str, distance: float, options: PushOptions | None = None) -> Plan:
        """Push ``item`` across the support by ``distance`` [m] along ``options.direction``
        (:func:`~hashi_plan.primitives.push.solve.plan_push`: statics and IK, no solve)."""
        return primitive("push").plan(self.robot, _item(item), options, distance=distance)

    def plan(self, kind: str, item: Item | str, options=None, **request) -> Plan:
        """Plan the primitive ``kind`` (:data:`~hashi_plan.primitives.registry.PRIMITIVES`)
        of ``item``: ``planner.plan("roll", "grape", angle=0.5, axis="z")`` is
        ``planner.roll("grape", 0.5, "z")``.

        Raises:
            InputError: an unknown primitive, or its request incomplete.
        """
        spec = primitive(kind)
        missing = [name for name, _ in spec.request if name not in request]
        if missing:
            raise InputError(f"a {kind} needs {missing} (units: {dict(spec.request)})")
        return spec.plan(self.robot, _item(item), options or spec.options(), **request)


def _rebuild(profile: str, folder: str | None, calibration: Calibration | None) -> Planner:
    return Planner(load_robot(profile, robot_dir=folder, calibration=calibration))


def _item(item: Item | str) -> Item:
    if isinstance(item, Item):
        return item
    if isinstance(item, str):
        return load_item(item)
    raise InputError(f"item must be an Item or an item's name, got {type(item).__name__}")


__all__ = ["Planner"]
