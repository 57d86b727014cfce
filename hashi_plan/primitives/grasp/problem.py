r"""The grasp problem: approach, close, squeeze, lift off the support, optionally transport.

Decision variables at knot k (gripper frame G): the stick states
:math:`x_k = (d, \alpha, \beta)_{0,1}` (platform travel and pivot angles, the URDF tree's
coordinates), their rates :math:`v_k`, each contact's force in its frame
:math:`(t_1, t_2, n)` and torsional moment :math:`\tau_n`, and the support force
:math:`(t_1, t_2, n)` in the world frame. Dynamics :math:`x_{k+1} = x_k + \Delta t_k v_k`.

Constraints at every knot (all of them the plan file lets a reader re-check):

- item Newton-Euler in G: the item moves with the gripper (at rest until the lift), so
  :math:`\sum f = m R^T(a - g)` and :math:`\sum (p - c)\times f + \tau_n n = I\alpha +
  \omega\times I\omega`;
- friction cones with margin :math:`s`: the tangential force within the 8-sided pyramid
  inscribed in :math:`\lVert t\rVert \le (\mu/s)\, n` (polyhedral, conservative by at most
  7.6 %), :math:`|\tau_n| \le (\mu_t/s)\, n`, :math:`n \ge 0` (at least ``min_squeeze`` once
  lifted); the same for the support with its own friction; the support force is zero from
  the lift on;
- squeeze :math:`n \le` the item's damage force; sensor force and torque per axis within
  :math:`\pm 25` N and :math:`\pm 125` mN m; servo angles, rates and torques, platform travel,
  speed and force within their limits;
- contact: from the close on, the commanded (rigid-kinematics) tip is the touching tip pushed
  in by :math:`n\,(1/k_{item} + 1/k_{rod})`: position-controlled servos squeeze through the
  item's dent and the rod's bending (a cantilever from the sensor, ``tip_bending_stiffness``);
  the force acts on the item at its surface point dented by :math:`n / k_{item}`; the sensor
  model takes the rod's lever arms undeflected (the bending is below a millimetre); zero force
  before the touch;
- clearance: tip spheres above the support, tips apart, shafts (above the sock) outside the
  item's extent along the grasp axis over its height, less the dent the sock makes; in a
  container, until the transport, the socks and rods inside its walls and the pivots over its
  rim, by its margin (:mod:`hashi_plan.container`).

Objective: :math:`\sum_k \Delta t_k\,[ w_n (n_0^2 + n_1^2) + w_t \lVert t\rVert^2 + w_\tau
\tau_n^2 + w_v \lVert v\rVert^2 ]` with the weights of :class:`GraspOptions`: the least
squeeze that holds the item, smoothly.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from hashi_plan.errors import LimitError, PlanningError
from hashi_plan.items import Item
from hashi_plan.primitives.core.motion import Segment, protocol_segments
from hashi_plan.primitives.core.scene import GRAVITY, Scene, default_item_yaw, make_scene
from hashi_plan.primitives.core.shelf import Shelf
from hashi_plan.primitives.core.stick_model import tree_coordinates
from hashi_plan.primitives.grasp.knot import FORCE, NX, PARAMETERS, SUPPORT
from hashi_plan.primitives.grasp.options import PROTOCOL_LIFT, GraspOptions, check_grasp_options
from hashi_plan.primitives.grasp.parameters import grasp_knot_data, grasp_parameters
from hashi_plan.primitives.grasp.template import (
    GraspTemplate,
    build_grasp_template,
    grasp_structure,
)
from hashi_plan.robot.model import Robot


@dataclass
class GraspProblem:
    """One grasp to solve: a built :class:`GraspTemplate` and the numbers of this grasp.

    Attributes:
        template: the problem of this grasp's structure (shared by every grasp of it).
        scene: the fixed geometry and timeline.
        options: the options it was built with.
        parameters: ``opti.p``'s values (:meth:`GraspTemplate.parameter_vector`).
        x0: the planner's initial guess of ``opti.x``.
        x_guess: initial guess of the stick states, ``(K, 6)``.
        end_load: the last knot's pinned load of contact 0, if any (:func:`build_grasp`).
    """

    template: GraspTemplate
    scene: Scene
    options: GraspOptions
    parameters: np.ndarray
    x0: np.ndarray
    x_guess: np.ndarray
    end_load: tuple[float, float] | None = None

    @property
    def opti(self) -> ca.Opti:
        """The template's ``Opti`` (its parameter values set by :meth:`apply`)."""
        return self.template.opti

    @property
    def x(self) -> list:
        """The state at each knot, ``(NX,)`` MX."""
        return self.template.x

    @property
    def slack(self) -> dict:
        """The elastic problem's slack variable per limit family (empty otherwise)."""
        return self.template.slack

    def apply(self) -> ca.Opti:
        """Set this grasp's parameter values and initial guess on the template's ``Opti``,
        for solving or inspecting it through ``Opti`` itself; returns it."""
        opti = self.opti
        opti.set_value(opti.p, self.parameters)
        opti.set_initial(opti.x, self.x0)
        return opti

    def states(self, x: np.ndarray) -> np.ndarray:
        """Each knot's state ``(K, NX)`` in an ``opti.x`` vector."""
        return np.asarray(x)[self.template.x_index]


def grasp_centre_in_gripper(robot: Robot, travel: float = 0.012) -> np.ndarray:
    """Where the grasp centre sits in the gripper frame [m]: between the tips of upright
    sticks at ``travel`` of the platforms [m] (by default 12 mm, a third of it: room to
    squeeze and to lift)."""
    g = robot.geometry
    return np.array([0.0, 0.0, g.pivot_height + travel + g.stick_length])


def shelf_of(robot: Robot, item: Item, options: GraspOptions) -> Shelf | None:
    """The lift's shelf under ``options`` (``None`` unless ``options.shelf``): stick 0's rod
    under the item, its sock the rack's margin past the item, taking up the item's weight and
    the least squeeze before the lift."""
    if not options.shelf:
        return None
    margin = options.rack.margin if options.rack is not None else 0.0
    pivot_x = float(robot.pivot_in_gripper(0)[0, 3])
    load = item.mass * float(np.linalg.norm(GRAVITY)) + options.min_squeeze
    return Shelf(pivot_x, robot.geometry, margin, load)


def build_scene(robot: Robot, item: Item, options: GraspOptions) -> Scene:
    """The grasp scene for ``item`` under ``options``."""
    tcp = grasp_centre_in_gripper(robot)
    walls = 0.0 if options.container is None else options.container.height
    if options.transport:
        segments = protocol_segments(
            PROTOCOL_LIFT,
            translate=0.20,
            speed=0.2,
            cycles=3,
            rotate=options.rotate,
            pivot=tuple(tcp),
            lift_time=2.0,
        )
    else:
        rise = options.lift + walls  # in a container: the item's bottom `lift` over the rim
        segments = (Segment("translate", options.lift_time, displacement=(0.0, 0.0, rise)),)
    yaw = options.item_yaw
    if yaw is None:
        yaw = default_item_yaw(item)
    keywords = scene_keywords(robot, options)
    if options.shelf:  # the two tips a shelf's distance apart along the sticks: mid travel
        keywords["tcp_in_gripper"] = grasp_centre_in_gripper(
            robot, 0.5 * robot.geometry.platform_travel
        )
    return make_scene(
        item,
        **keywords,
        item_yaw=yaw,
        grasp_yaw=options.grasp_yaw,
        dt=options.dt,
        motion_dt=options.motion_dt if not options.transport else max(options.motion_dt, 0.1),
        segments=segments,
        container=options.container,
        wrist_tilt=options.wrist_tilt,
        rack=options.rack,
        shelf=shelf_of(robot, item, options),
        line_height=options.line_height,
        approach_along_line=options.line_height is not None,
    )


def scene_keywords(robot: Robot, options: GraspOptions) -> dict:
    """What :func:`~hashi_plan.primitives.core.scene.make_scene` takes from the robot and the
    grasp's options alike for every problem that starts with a grasp (the grasp, the flip): the
    sock, the grasp centre, the support and the approach."""
    return {
        "sock_radius": robot.geometry.sock_radius,
        "tcp_in_gripper": grasp_centre_in_gripper(robot),
        "support_height": options.support_height,
        "support_clearance": options.support_clearance,
        "open_distance": options.open_distance,
        "pre_gap": options.pre_gap,
        "durations": options.durations,
    }


def initial_guess(robot: Robot, scene: Scene) -> np.ndarray:
    """Stick states ``(K, 6)`` along straight tip paths: open -> pre -> touch, then held.

    Raises:
        PlanningError: a waypoint is out of reach (names the stick, the pose and the limit).
    """
    times = scene.times
    t_close, t_touch = times[scene.index("close")], times[scene.index("squeeze")]
    states = []
    for stick, contact in enumerate(scene.contacts):
        tips = []
        for t in times:
            if t <= t_close:
                w = t / t_close
                tips.append((1 - w) * contact.open + w * contact.pre)
            elif t <= t_touch:
                w = (t - t_close) / (t_touch - t_close)
                tips.append((1 - w) * contact.pre + w * contact.touch)
            else:
                tips.append(contact.touch)
        try:
            joints = robot.sticks[stick].ik(robot.tip_in_mount(stick, np.array(tips)))
        except LimitError as err:
            raise PlanningError(
                f"stick {stick} cannot reach the {scene.item.name} grasp: {err}",
                limit=err.limit,
            ) from err
        states.append(tree_coordinates(robot, stick, joints))
    return np.concatenate(states, axis=1)


def build_grasp(
    robot: Robot,
    item: Item,
    options: GraspOptions | None = None,
    *,
    elastic: bool = False,
    scene: Scene | None = None,
    end_load: tuple[float, float] | None = None,
    templates: dict | None = None,
) -> GraspProblem:
    """Build the grasp NLP (see the module docstring); nothing is solved.

    Args:
        robot: the robot.
        item: the item to grasp.
        options: problem options.
        elastic: add one slack per limit family (:data:`SLACK_FAMILIES`) so the problem is
            always feasible; what the slacks take is by how much each limit would have to give.
            The slacks are copied knot to knot (banded), but elastic problems are for IPOPT.
        scene: the scene to grasp in (item pose, contacts, arm motion), instead of the one
            ``options`` describe; a put-down after a roll stroke grasps where the stroke left
            the item (:mod:`hashi_plan.primitives.roll.strokes`).
        end_load: contact 0's normal force [N] and torsion [N m] at the last knot, where
            another plan takes over (the item held still: Newton-Euler then fixes every other
            force, so these two rows and no more make the end that plan's state).
        templates: built problems of this robot by :class:`GraspStructure`, to take this
            grasp's from and to keep a newly built one in (a :class:`~hashi_plan.planner.
            Planner`'s); ``None`` builds a fresh one.

    Raises:
        PlanningError: the grasp poses are out of reach, or the options are invalid.
    """
    options = options or GraspOptions()
    check_grasp_options(options)
    if scene is None:
        scene = build_scene(robot, item, options)
    guess = initial_guess(robot, scene)
    structure = grasp_structure(scene, elastic=elastic, end_load=end_load is not None)
    template = None if templates is None else templates.get(structure)
    if template is None:
        template = build_grasp_template(robot, structure)
        if templates is not None:
            templates[structure] = template
    p = PARAMETERS.pack(grasp_parameters(robot, scene, options, guess, end_load))
    parameters = template.parameter_vector(p, grasp_knot_data(scene))
    x0 = np.zeros(template.nlp.nx)
    k_touch, k_lift = scene.index("squeeze"), scene.index("lift")
    states = np.zeros((len(scene.times), NX))
    states[:, :6] = guess
    after_touch = np.arange(len(scene.times)) > k_touch
    states[after_touch, FORCE[0].stop - 1] = 0.1
    states[after_touch, FORCE[1].stop - 1] = 0.1
    states[:k_lift, SUPPORT] = -item.mass * GRAVITY
    x0[template.x_index] = states
    return GraspProblem(template, scene, options, parameters, x0, guess, end_load)
