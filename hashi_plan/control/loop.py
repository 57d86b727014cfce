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

Each period is recorded (:class:`ControlTrace`) for the run's log and its plots, with the
loop's compute time: from the source's read to the command, on the calling thread.
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from hashi_plan.control.headroom import room, squeeze_per_newton
from hashi_plan.control.sensor import SensorModel
from hashi_plan.control.sources import ForceTorqueSource
from hashi_plan.control.squeeze import HEADROOM, SqueezeController
from hashi_plan.control.trace import ControlTrace
from hashi_plan.errors import InputError, LimitError
from hashi_plan.items import Item
from hashi_plan.plan.schema import Plan
from hashi_plan.primitives.core.scene import GRAVITY
from hashi_plan.primitives.grasp.budget import squeeze_budget
from hashi_plan.primitives.grasp.problem import GraspOptions, build_scene
from hashi_plan.robot.model import Robot

FloatArray = NDArray[np.float64]

#: How long after the plan's lift the item may still lag being carried as planned [s]: the
#: servos follow their goals a period or two late, and the squeeze takes as long again to
#: build (the simulated grape, nominal: 40-60 ms). Until then a grasp counts as slipping
#: only against what it has carried itself.
LIFT_OFF = 0.1
#: How far ahead the loop looks for the sensors' room to squeeze [s]: it lowers a press at
#: half its error a period, so 0.2 s is ample to have lowered it before the load comes.
LOOK_AHEAD = 0.2


def lift_squeeze(plan: Plan) -> float:
    """The plan's squeeze at the lift [N]: the mean of its two contacts' normal forces."""
    knot = plan.phases.index("lift")
    return float(np.mean([s.contact_force[knot] @ s.contact_normal[knot] for s in plan.sticks]))


def squeeze_ceiling(robot: Robot, item: Item, options: GraspOptions) -> float:
    """The most squeeze the loop may command for ``item`` grasped with ``options`` [N]: the
    least of its damage force and the squeeze the sensors' measuring range allows at the
    touch (the feasibility query's budget)."""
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
    ) -> None:
        if "lift" not in plan.phases:
            raise InputError(f"the closed loop needs a plan with a lift; phases {plan.phases}")
        if not (np.isfinite(ceiling) and ceiling > 0.0):
            raise InputError(f"the squeeze ceiling must be a positive force [N], got {ceiling!r}")
        self.robot, self.plan, self.source = robot, plan, source
        self.sensor = sensor or SensorModel()
        item = plan.item
        self.controller = SqueezeController(
            robot, lift_squeeze(plan), ceiling, contact_stiffness(plan), item["friction"],
            item["mass"], self.sensor,
        )  # fmt: skip
        self.lift = float(plan.t[plan.phases.index("lift")])
        base_in_world = Rotation.from_quat(plan.base_quaternion, scalar_first=True).as_matrix()
        world_normals = np.stack([s.contact_normal for s in plan.sticks], axis=1)  # (K, 2, 3)
        #: per knot, each contact normal and the apparent gravity in the gripper frame
        self.normals = np.einsum("kji,ksj->ksi", base_in_world, world_normals)
        apparent = GRAVITY - plan.base_accelerations  # world [m/s^2]
        self.gravity = np.einsum("kji,kj->ki", base_in_world, apparent)
        #: per knot, the mass the plan's own contact forces carry [kg]
        carried = -np.einsum("kj,kj->k", sum(s.contact_force for s in plan.sticks), apparent)
        self.planned = carried / np.einsum("kj,kj->k", apparent, apparent)
        #: the normals in each stick's pivot frame, where its IK works
        mount_from_gripper = [
            Rotation.from_euler("z", -robot.geometry.mounts[k].yaw).as_matrix() for k in (0, 1)
        ]
        self.normals_in_mount = np.stack(
            [self.normals[:, k] @ mount_from_gripper[k].T for k in (0, 1)], axis=1
        )
        #: per knot, the plan's readings and how a newton of added squeeze changes them
        self.planned_wrench = np.stack([s.sensor_wrench for s in plan.sticks], axis=1)
        self.slope = squeeze_per_newton(robot, plan, self.normals, self.gravity)
        self.since: float | None = None
        self.reading = np.zeros((2, 6))  # the last period's mean readings [N, N m]
        self._rows: list[tuple] = []

    def command(self, now: float, goal: FloatArray, measured: FloatArray) -> FloatArray:
        """This period's goal joints ``(2, 3)``.

        Args:
            now: the period's start, the stream's clock [s].
            goal: the stream's goal joints for it ``(2, 3)``.
            measured: the joints measured at its start ``(2, 3)``.

        Raises:
            SensorError: the source has fallen silent (stop the motion).
        """
        if now < self.lift - 1e-9 or self.since is None:  # (the knot times carry round-off)
            self.since = now
            return goal
        began = time.perf_counter()
        times, readings = self.source.samples(self.since, now)
        self.since = now
        knot = min(int(np.searchsorted(self.plan.t, now, side="right")) - 1, len(self.plan.t) - 1)
        controller = self.controller
        fresh = len(times) > 0  # else: no new sample in so short a window, the press stays
        if fresh:
            self.reading = readings.mean(axis=0)
        allowance = self._allowance(knot, now)
        if fresh:
            lifting = now < self.lift + LIFT_OFF
            controller.update(
                measured, self.reading, self.normals[knot], self.gravity[knot],
                # the plan's carried mass counts once the lift-off is under way; until then
                # the plan's own squeeze is still building behind the readings
                planned=0.0 if lifting else self.planned[knot],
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
        return pressed

    def _allowance(self, knot: int, now: float) -> float:
        """The squeeze that may be added to the present one with every reading within its
        headroom over the knots just ahead [N] (negative: to take off), each knot's readings
        predicted as the present ones changed as the plan's change
        (:mod:`~hashi_plan.control.headroom`)."""
        ahead = max(int(np.searchsorted(self.plan.t, now + LOOK_AHEAD, side="right")), knot + 1)
        window = slice(knot, ahead)
        predicted = self.reading + (self.planned_wrench[window] - self.planned_wrench[knot])
        limit = HEADROOM * self.sensor.ranges
        return float(np.min(room(predicted, self.slope[window], limit)))

    def _pressed(self, goal: FloatArray, knot: int, press: float) -> FloatArray:
        """``goal`` ``(2, 3)`` with each tip ``press`` [m] deeper along its contact normal,
        through the IK and rounded to ticks; a stick whose pressed tip is beyond a limit
        keeps the stream's goal."""
        pressed = np.array(goal, dtype=float)
        if press == 0.0:
            return pressed
        robot = self.robot
        for stick in (0, 1):
            kinematics = robot.sticks[stick]
            tip_in_mount = kinematics.fk(goal[stick]) + press * self.normals_in_mount[knot, stick]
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
        )
