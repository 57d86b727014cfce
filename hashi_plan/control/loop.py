"""The closed loop's bus period, the same on every backend.

Each period, from the lift on, :class:`SqueezeLoop`:

1. reads the period's F/T samples from its :class:`~hashi_plan.control.sources.
   ForceTorqueSource` and averages them (the 1 kHz samples filtered to the bus rate);
2. hands them, the measured joints and the plan's contact normals and apparent gravity at
   this knot (both in the gripper frame, worked out once per knot) to the
   :class:`~hashi_plan.control.squeeze.SqueezeController`, which returns a press depth;
3. presses each of the stream's tips that deep along its contact normal and takes the joints
   from the closed-form IK, rounded to the servos' ticks.

Before the lift it passes the stream's goals through. The simulation
(:func:`~hashi_plan.trials.closed.closed_loop_run`) and the Dynamixel backend
(:func:`~hashi_plan.execute.dynamixel.execute_stream`) call the same :meth:`SqueezeLoop.
command`; only the source of the joints and the readings differs. The clock is the stream's:
seconds since its first sample.

With a :class:`~hashi_plan.control.replan.Replanner` it also asks for a re-plan of the rest
of the motion when the controller's estimates of the item's mass or friction have moved the
belief, and follows the new plan once it is ready (its goals instead of the stream's).

Each period is recorded (:class:`ControlTrace`) for the run's log and its plots, with the
loop's compute time: from the period's start to its command, on the calling thread (a
re-plan's solve runs after it, on the replanner's executor).
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import NDArray

from hashi_plan.control.headroom import room
from hashi_plan.control.knots import knot_tables
from hashi_plan.control.replan import Replanner
from hashi_plan.control.sensor import SensorModel
from hashi_plan.control.sources import ForceTorqueSource
from hashi_plan.control.squeeze import HEADROOM, SqueezeController
from hashi_plan.control.trace import ControlTrace
from hashi_plan.errors import InputError, LimitError
from hashi_plan.execute.stream import ServoStream
from hashi_plan.items import Item
from hashi_plan.plan.schema import Plan
from hashi_plan.primitives.grasp.budget import squeeze_budget
from hashi_plan.primitives.grasp.cradle import cradle_options
from hashi_plan.primitives.grasp.problem import GraspOptions, build_scene
from hashi_plan.robot.model import Robot

FloatArray = NDArray[np.float64]

#: How long after the plan's lift the item may still lag being carried as planned [s]: the
#: servos follow their goals a period or two late, and the squeeze takes as long again to
#: build (the simulated grape, nominal: 40-60 ms). Until then a grasp counts as slipping
#: only against what it has carried itself.
LIFT_OFF = 0.1
#: How far ahead the loop looks for the sensors' room to squeeze [s]: the press is bounded by
#: that room at once (not through its gain), and the servos and the readings follow two
#: periods late, so 0.2 s has it lowered before the load comes.
LOOK_AHEAD = 0.2


def squeeze_ceiling(robot: Robot, item: Item, options: GraspOptions) -> float:
    """The most squeeze the loop may command for ``item`` grasped with ``options`` [N]: the
    least of its damage force and the squeeze the sensors' measuring range allows at the
    touch (the feasibility query's budget; a cradle's at its own line)."""
    options = cradle_options(robot, item, options)
    budget = squeeze_budget(robot, build_scene(robot, item, options), options)
    return float(budget.binding[1])


def contact_stiffness(plan: Plan) -> float:
    """The series stiffness of a contact [N/m]: the item's dent and the rod's bending, as
    the planner models them."""
    return 1.0 / (1.0 / plan.item["contact_stiffness"] + 1.0 / plan.geometry["tip_stiffness"])


class SqueezeLoop:
    """The squeeze controller of ``plan``'s grasp in the loop.

    Args:
        robot: the robot.
        plan: the plan the stream was built from (its lift, normals, accelerations, belief).
        source: the F/T sensors.
        ceiling: the most squeeze allowed [N] (:class:`SqueezeController`'s).
        sensor: the sensors' measuring chain (their range and counts).
        replanner: re-plans the rest of the motion when the estimates move the belief
            (:mod:`~hashi_plan.control.replan`); ``None``: the plan stays.

    Raises:
        InputError: a plan without a lift, or a ceiling that is not a positive force.
    """

    def __init__(
        self,
        robot: Robot,
        plan: Plan,
        source: ForceTorqueSource,
        *,
        ceiling: float,
        sensor: SensorModel | None = None,
        replanner: Replanner | None = None,
    ) -> None:
        if "lift" not in plan.phases:
            raise InputError(f"the closed loop needs a plan with a lift; phases {plan.phases}")
        if not (np.isfinite(ceiling) and ceiling > 0.0):
            raise InputError(f"the squeeze ceiling must be a positive force [N], got {ceiling!r}")
        self.robot, self.plan, self.source = robot, plan, source
        self.sensor = sensor or SensorModel()
        self.replanner = replanner
        self.tables = knot_tables(robot, plan)
        item = plan.item
        self.controller = SqueezeController(
            robot, self.tables.squeeze, ceiling, contact_stiffness(plan), item["friction"],
            item["mass"], self.sensor,
        )  # fmt: skip
        self.lift = self.tables.lift
        self._stream: ServoStream | None = None  # a re-plan's goals, once followed
        self.since: float | None = None
        self.reading = np.zeros((2, 6))  # the last period's mean readings [N, N m]
        self._rows: list[tuple] = []

    def command(self, now: float, goal: FloatArray, measured: FloatArray) -> FloatArray:
        """This period's goal joints ``(2, 3)``.

        Args:
            now: the period's start, the stream's clock [s].
            goal: the stream's goal joints for it ``(2, 3)`` (a followed re-plan's instead).
            measured: the joints measured at its start ``(2, 3)``.

        Raises:
            SensorError: the source has fallen silent (stop the motion).
        """
        if now < self.lift - 1e-9 or self.since is None:  # (the knot times carry round-off)
            self.since = now
            return goal
        began = time.perf_counter()
        self._follow(now)
        if self._stream is not None:
            goal = self._replanned_goal(now)
        times, readings = self.source.samples(self.since, now)
        self.since = now
        tables, controller = self.tables, self.controller
        knot = tables.knot(now)
        fresh = len(times) > 0  # else: no new sample in so short a window, the press stays
        if fresh:
            self.reading = readings.mean(axis=0)
        allowance = self._allowance(knot, now)
        if fresh:
            lifting = now < self.lift + LIFT_OFF
            controller.update(
                measured, self.reading, tables.normals[knot], tables.gravity[knot],
                # the plan's carried mass counts once the lift-off is under way; until then
                # the plan's own squeeze is still building behind the readings
                planned=0.0 if lifting else tables.planned[knot],
                allowance=allowance,
                building=controller.squeeze if lifting else 0.0,
            )  # fmt: skip
        pressed = self._pressed(goal, knot, controller.press)
        self._rows.append(
            (
                now,
                controller.normal_forces,
                controller.uses,
                controller.deficit,
                controller.target,
                controller.press,
                allowance,
                1e3 * (time.perf_counter() - began),
                self.reading,
            )
        )
        self._consider(now)  # after the period's time: a re-plan's solve is off the period
        return pressed

    def _consider(self, now: float) -> None:
        """Ask for a re-plan when the controller's estimates have moved the belief
        (:mod:`~hashi_plan.control.replan`)."""
        if self.replanner is None:
            return
        controller = self.controller
        friction = controller.slip_friction()
        mass = None if controller.slipping else controller.carried_mass()
        wanted = self.replanner.wanted(mass, friction)
        if wanted is not None:
            self.replanner.request(now, *wanted)

    def _follow(self, now: float) -> None:
        """Follow a re-plan that is ready: its goals, its knots' tables, its belief."""
        if self.replanner is None:
            return
        adopted = self.replanner.poll(now)
        if adopted is None:
            return
        self.tables, self._stream = adopted.tables, adopted.stream
        item = adopted.plan.item
        self.controller.replanned(adopted.tables.squeeze, item["friction"], item["mass"])

    def _replanned_goal(self, now: float) -> FloatArray:
        """The followed re-plan's goal joints at ``now`` ``(2, 3)``: its stream's sample."""
        stream = self._stream
        row = min(int(np.searchsorted(stream.t, now + 1e-9, side="right")) - 1, len(stream.t) - 1)
        ticks = stream.goal[row]
        return np.array([self.robot.ticks_to_joints(k, ticks[3 * k : 3 * k + 3]) for k in (0, 1)])

    def _allowance(self, knot: int, now: float) -> float:
        """The squeeze that may be added to the present one with every reading within its
        headroom over the knots just ahead [N] (negative: to take off), each knot's readings
        predicted as the present ones changed as the plan's change
        (:mod:`~hashi_plan.control.headroom`)."""
        tables = self.tables
        ahead = max(int(np.searchsorted(tables.t, now + LOOK_AHEAD, side="right")), knot + 1)
        window = slice(knot, ahead)
        predicted = self.reading + (tables.planned_wrench[window] - tables.planned_wrench[knot])
        limit = HEADROOM * self.sensor.ranges
        return float(np.min(room(predicted, tables.slope[window], limit)))

    def _pressed(self, goal: FloatArray, knot: int, press: float) -> FloatArray:
        """``goal`` ``(2, 3)`` with each tip ``press`` [m] deeper along its contact normal,
        through the IK and rounded to ticks; a stick whose pressed tip is beyond a limit
        keeps the stream's goal."""
        pressed = np.array(goal, dtype=float)
        if press == 0.0:
            return pressed
        robot, normals = self.robot, self.tables.normals_in_mount
        for stick in (0, 1):
            kinematics = robot.sticks[stick]
            tip_in_mount = kinematics.fk(goal[stick]) + press * normals[knot, stick]
            try:
                joints = kinematics.ik(tip_in_mount)
                ticks = robot.joints_to_ticks(stick, joints)
            except LimitError:
                continue
            pressed[stick] = robot.ticks_to_joints(stick, ticks)
        return pressed

    def trace(self) -> ControlTrace:
        """The periods controlled so far."""
        rows = self._rows
        columns = list(zip(*rows, strict=True)) if rows else [()] * 9
        return ControlTrace(
            t=np.array(columns[0], dtype=float),
            normal_force=np.array(columns[1], dtype=float).reshape(-1, 2),
            friction_use=np.array(columns[2], dtype=float).reshape(-1, 2),
            deficit=np.array(columns[3], dtype=float),
            target=np.array(columns[4], dtype=float),
            press=np.array(columns[5], dtype=float),
            allowance=np.array(columns[6], dtype=float),
            loop_ms=np.array(columns[7], dtype=float),
            wrench=np.array(columns[8], dtype=float).reshape(-1, 2, 6),
            replans=() if self.replanner is None else tuple(self.replanner.records),
        )
