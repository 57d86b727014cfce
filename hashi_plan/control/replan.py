r"""Re-planning the rest of the motion when what the loop measured of the item has moved the
belief enough to matter.

From the lift-off on the squeeze controller (:mod:`~hashi_plan.control.squeeze`) estimates two
of the belief's numbers:

- **The mass**, :math:`\hat m`: the mean carried mass over 0.5 s, all of it after the
  lift-off (once the squeeze has built and the item is carried), while the grasp does not
  slip and the mean is steady
  (:meth:`~hashi_plan.control.squeeze.SqueezeController.carried_mass`). It moves the belief
  when :math:`\hat m / m - 1 >` :data:`MASS_MOVED`: heavier only (:meth:`Replanner.wanted`).
- **The friction**, :math:`\hat\mu = u\,\mu`: while the grasp slips, each contact's
  tangential load is on its cone's edge, so the friction use :math:`u = |f_t| / (\mu f_n)`
  counted against the belief's :math:`\mu` measures the true coefficient. It moves the belief
  when :math:`\hat\mu <` :data:`FRICTION_MOVED` :math:`\mu`; measured, not guessed, it is
  planned with :data:`MEASURED_MARGIN` instead of the options' margin.

The re-plan is the persistent planner's grasp of the item with those numbers, the same options
and so the same knots (the protocol fixes the gripper's path), warm-started from the plan in
force: the same problem structure, solved again (:class:`~hashi_plan.planner.Planner`). Its
knots up to now are solved again too and not used; from :data:`LATENCY` after the request the
loop follows the new plan's goals, squeeze and readings. A refusal (no squeeze within the
limits holds the item as measured, or the new plan's readings would come nearer the sensors'
range than the loop's headroom and the plan in force) leaves the plan in force, and says why.

The solve runs on an executor: on hardware a process of its own
(:class:`~hashi_plan.control.replan_process.ReplanProcess`), so the bus period never waits on
it nor shares the interpreter with it (or a thread: the period waits for the interpreter
then); in the simulation, where the clock is the simulation's, inline, taking effect at the
same :data:`LATENCY` so that a trial stays reproducible. Every job submitted is a function of
the planner first (:func:`solve_replan`, :func:`warm_up`), so that a process's worker runs it
on its own.
"""

from __future__ import annotations

import dataclasses
import time
from concurrent.futures import Executor, Future, wait
from dataclasses import dataclass

import numpy as np

from hashi_plan.control.knots import KnotTables, knot_tables
from hashi_plan.control.sensor import SensorModel
from hashi_plan.control.squeeze import HEADROOM
from hashi_plan.control.trace import Replan
from hashi_plan.errors import HashiPlanError, ReplanError
from hashi_plan.execute.stream import ServoStream, build_stream
from hashi_plan.items import Item
from hashi_plan.plan.schema import Plan
from hashi_plan.planner import Planner
from hashi_plan.primitives.core.interrupt import REQUESTED
from hashi_plan.primitives.grasp.options import GraspOptions

#: How much heavier than the belief's the estimated mass must be to re-plan [1].
MASS_MOVED = 0.15
#: The share of the belief's friction below which a measured one re-plans [1].
FRICTION_MOVED = 0.8
#: The friction margin a re-plan on a measured friction uses [1] (the issue's 1.3).
MEASURED_MARGIN = 1.3
#: How long after its request a re-plan takes effect [s]: above the warm-started transport
#: solve's time (0.2-0.4 s alone; 0.65 s median beside the loop under a load average of 5,
#: ``benchmarks/bench_loop.py --beside-replans``). Where it takes longer the loop follows
#: it once done.
LATENCY = 0.5
#: The most re-plans in one run.
MOST_REPLANS = 3


@dataclass(frozen=True)
class Adopted:
    """A re-planned plan, ready for the loop: its per-knot tables and its stream's goals."""

    plan: Plan
    tables: KnotTables
    stream: ServoStream


class InlineExecutor(Executor):
    """Runs each job at submission, on the calling thread (the simulation's re-plans).
    Hand-written: the standard library has no synchronous executor."""

    def submit(self, fn, /, *args, **kwargs) -> Future:
        future: Future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as error:  # the future carries it, as a pool's would
            future.set_exception(error)
        return future


class Replanner:
    """Re-plans ``plan`` of ``item`` with ``options`` on ``planner`` when asked.

    Args:
        planner: the persistent planner (its problems built; used from the executor's thread,
            and by nothing else meanwhile; a :class:`~hashi_plan.control.replan_process.
            ReplanProcess` runs the solves on its worker's own instead).
        item: the belief's item.
        options: the plan's options.
        plan: the plan in force.
        executor: where the solves run (``None``: inline; a thread pool; a
            :class:`~hashi_plan.control.replan_process.ReplanProcess`).
        rate: the stream's bus rate [Hz].
        sensor: the sensors (their range: a re-plan must leave the loop its headroom).
    """

    def __init__(
        self,
        planner: Planner,
        item: Item,
        options: GraspOptions,
        plan: Plan,
        *,
        executor: Executor | None = None,
        rate: float = 100.0,
        sensor: SensorModel | None = None,
    ) -> None:
        self.planner, self.item, self.options, self.plan = planner, item, options, plan
        self.rate, self.sensor = rate, sensor or SensorModel()
        self.executor = executor or InlineExecutor()
        self.mass, self.friction = float(item.mass), float(item.friction)
        self.margin = float(options.friction_margin)  # MEASURED_MARGIN once friction is
        self.records: list[Replan] = []
        self._pending: tuple[float, float, float, float, Future] | None = None

    @property
    def in_flight(self) -> Future | None:
        """The re-plan asked for and not yet followed or recorded, if any."""
        return None if self._pending is None else self._pending[-1]

    def prepare(self) -> None:
        """Build, on the executor, what a warm-started solve of this plan needs (a robot's
        first solve of a structure builds its problem, its first warm start the warm-started
        solver: seconds), so that a re-plan in the motion costs its solve. Blocks until
        done.

        Raises:
            PlanningError: the belief's own plan does not solve again.
        """
        future = self.executor.submit(warm_up, self.planner, self.item, self.options, self.plan)
        try:
            future.result()
        except KeyboardInterrupt:  # Ctrl-C while waiting: stop the solve too
            self._stop(future)
            raise

    def wanted(self, mass: float | None, friction: float | None) -> tuple[float, float] | None:
        """The belief to re-plan with, from a mass estimate [kg] and a friction estimate
        [1] (``None``: not estimated), or ``None`` when it has not moved enough, a re-plan is
        in flight, or the run has had its :data:`MOST_REPLANS`. A lighter item than believed
        is not re-planned: its squeeze would fall with its mass while its friction is still
        the guess, and the plan's margin against that guess is what holds it (a sushi roll
        at x0.85 mass and x0.43 friction, re-planned at its measured 21.2 g, slipped once the
        lower squeeze was followed, and dropped before the re-plan at its measured friction
        took effect; not re-planned, it held)."""
        if self._pending is not None or len(self.records) >= MOST_REPLANS:
            return None
        new_mass, new_friction = self.mass, self.friction
        if mass is not None and mass > (1.0 + MASS_MOVED) * self.mass:  # heavier only
            new_mass = mass
        if friction is not None and friction < FRICTION_MOVED * self.friction:
            new_friction = friction
        if (new_mass, new_friction) == (self.mass, self.friction):
            return None
        return new_mass, new_friction

    def request(self, now: float, mass: float, friction: float) -> None:
        """Start the re-plan with ``mass`` [kg] and ``friction`` [1] at ``now`` [s]."""
        margin = self.margin
        if friction != self.friction:  # measured, not guessed
            margin = min(margin, MEASURED_MARGIN)
        item = dataclasses.replace(self.item, mass=mass, friction=friction)
        options = dataclasses.replace(self.options, friction_margin=margin)
        future = self.executor.submit(
            solve_replan, self.planner, item, options, self.plan, now, self.rate, self.sensor
        )
        self._pending = (float(now), float(mass), float(friction), margin, future)

    def poll(self, now: float) -> Adopted | None:
        """The re-planned plan to follow from ``now`` [s], once its :data:`LATENCY` has
        passed and its solve is done; ``None`` otherwise (a refusal is recorded)."""
        if self._pending is None:
            return None
        requested, mass, friction, margin, future = self._pending
        if now < requested + LATENCY or not future.done():
            return None
        self._pending = None
        adopted, solve_s, reason = future.result()  # (a bug in the solve raises here)
        if adopted is None:
            self.records.append(
                Replan(requested, None, mass, friction, margin, None, solve_s, reason)
            )
            return None
        self.plan, self.mass, self.friction, self.margin = adopted.plan, mass, friction, margin
        self.records.append(
            Replan(requested, float(now), mass, friction, margin, adopted.tables.squeeze, solve_s)
        )
        return adopted

    def cancel(self) -> None:
        """Stop a re-plan in flight (the run has ended): its solver stops at its next
        iteration (:data:`~hashi_plan.primitives.core.interrupt.REQUESTED`, which every
        solver's iteration callback reads, or the executor's ``stop_flag`` that a process's
        worker relays to it), and this waits for it. Nothing is recorded."""
        if self._pending is None:
            return
        future, self._pending = self._pending[-1], None
        self._stop(future)

    def _stop(self, future: Future) -> None:
        """Stop the solve behind ``future`` at its solver's next iteration and wait for it."""
        if future.done():
            return
        flag = getattr(self.executor, "stop_flag", REQUESTED)
        flag.set()
        try:
            wait([future])
        finally:
            flag.clear()


def warm_up(planner: Planner, item: Item, options: GraspOptions, plan: Plan) -> None:
    """Solve ``plan`` again warm-started on ``planner``, building what a re-plan needs."""
    planner.grasp(item, options, warm_start=plan)


def solve_replan(
    planner: Planner,
    item: Item,
    options: GraspOptions,
    warm: Plan,
    now: float,
    rate: float,
    sensor: SensorModel,
) -> tuple[Adopted | None, float, str]:
    """The re-plan of ``item`` with ``options`` on ``planner``, warm-started from ``warm``,
    ready for the loop at ``rate`` [Hz]; its time [s]; and why it was refused (``None`` and
    the reason: no squeeze holds it, another structure, or less headroom on the sensors)."""
    began = time.perf_counter()
    try:
        plan = planner.grasp(item, options, warm_start=warm)
        if len(plan.t) != len(warm.t) or plan.phases != warm.phases:
            raise ReplanError(f"the re-plan has {len(plan.t)} knots, the plan {len(warm.t)}")
        check_headroom(plan, warm, now, sensor)
        robot = planner.robot
        stream = build_stream(robot, plan, rate)
        adopted = Adopted(plan, knot_tables(robot, plan), stream)
    except HashiPlanError as error:  # a refusal: the plan in force stays
        return None, time.perf_counter() - began, str(error)
    return adopted, time.perf_counter() - began, ""


def check_headroom(plan: Plan, warm: Plan, now: float, sensor: SensorModel) -> None:
    """Refuse a re-plan whose readings from ``now`` [s] on come nearer the sensors'
    range than :data:`~hashi_plan.control.squeeze.HEADROOM` of it and nearer than the
    plan in force's. The planner keeps a plan's readings within the range, but the real
    item reads more than the plan has it, and the loop keeps that headroom for it: a
    heavier sushi roll re-planned in the rotation trials read up to the range, and three
    of its trials passed it.

    Raises:
        ReplanError: the re-plan leaves the sensors less headroom.
    """
    ranges = sensor.ranges
    ahead = np.asarray(plan.t) >= now - 1e-9

    def nearest(p: Plan) -> float:
        readings = np.stack([s.sensor_wrench[ahead] for s in p.sticks], axis=1)
        return float(np.max(np.abs(readings) / ranges)) if readings.size else 0.0

    new, old = nearest(plan), nearest(warm)
    if new > max(HEADROOM, old):
        raise ReplanError(
            f"the re-plan reads {new:.0%} of a sensor's range, the plan in force "
            f"{old:.0%}: the loop keeps {HEADROOM:.0%} for the real item's readings"
        )
