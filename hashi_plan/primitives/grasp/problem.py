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

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from hashi_plan.container import Container
from hashi_plan.errors import InputError, LimitError, PlanningError
from hashi_plan.items import Item
from hashi_plan.primitives.core.motion import Segment, protocol_segments
from hashi_plan.primitives.core.scene import (
    GRAVITY,
    Scene,
    Shelf,
    default_item_yaw,
    make_scene,
    shelf_compliance,
)
from hashi_plan.primitives.core.stick_model import tree_coordinates
from hashi_plan.primitives.grasp.fixtures import (
    container_parameters,
    floor_height,
    rack_parameters,
)
from hashi_plan.primitives.grasp.knot import (
    FORCE,
    NX,
    PARAMETERS,
    SHAFT_POINTS,
    SUPPORT,
    WEIGHTS,
    knot_data,
)
from hashi_plan.primitives.grasp.template import (
    GraspTemplate,
    build_grasp_template,
    grasp_structure,
)
from hashi_plan.rack import Rack
from hashi_plan.robot.geometry import (
    rod_bend_profile,
    rod_length,
    tip_bending_stiffness,
)
from hashi_plan.robot.limits import SENSOR_LIMITS, sensor_bounds, usable_limits
from hashi_plan.robot.model import Robot

SOLVERS = ("ipopt", "fatrop")
#: The paper's protocol lifts the item 0.25 m before its transport [m].
PROTOCOL_LIFT = 0.25


@dataclass(frozen=True)
class GraspOptions:
    """Options of the grasp problem (SI units).

    Attributes:
        item_yaw: item yaw on the support [rad]; ``None`` puts its narrow side across the grasp.
        grasp_yaw: yaw of the grasp line in the world [rad] (0: along the gripper's x axis,
            between the pivots); a regrasp after a roll uses the line the roll ended on.
        support_height: world z of the support [m].
        lift: lift height without transport [m]; in a container, how far the item's bottom
            rises over the rim.
        lift_time: duration of the lift [s].
        transport: follow the paper's protocol after the lift (lift 0.25 m, three 0.20 m
            cycles at 0.2 m/s); ``rotate`` adds the 90 degree turns about Y and Z.
        rotate: add the rotation trials to the transport.
        durations: approach, close and squeeze durations [s].
        dt: knot spacing of the grasp phases [s]; motion_dt: while the base moves [s].
        friction_margin: safety factor s on every friction coefficient (>= 1). The default 2
            is what the MuJoCo verification needs for round items under the transport protocol:
            with compliant contacts the axial inertial load shifts the item toward one stick,
            and the other contact's friction drops below what a margin of 1.5 allows for.
        min_squeeze: least normal force at each contact once the item is off the support
            [N]. With the grasp line vertical (the rotation trials) the least-squeeze optimum
            would unload the upper sock and balance the item on the lower one, an unstable
            equilibrium that a round item rolls off; the squeeze from above keeps it. The
            default, 0.15 N, is the least of those tried in MuJoCo that keeps the grape and
            the sushi roll through the turn (0.05 N does not); the model has no rolling
            stability term to derive it from.
        open_distance: start this far back from the touching tip, along the normal [m].
        pre_gap: gap at the end of the approach [m].
        support_clearance: least gap between tip spheres and the support [m].
        servo_speed_margin, servo_torque_margin, platform_margin: usable fraction of the
            servo no-load speed, stall torque, and leadscrew force and speed.
        weights: ``squeeze`` and ``tangential`` [1/(N^2 s)], ``torsion`` [1/((N m)^2 s)],
            ``rate`` [s] on the stick-coordinate rates squared, ``force_rate`` [s/N^2] on
            the force rates squared (smooth force profiles).
        sensor_limit: how the plan treats the F/T sensors' torque range
            (:data:`~hashi_plan.robot.limits.SENSOR_LIMITS`). ``"range"`` (the default) keeps
            every reading within the +-125 mN m measuring range, so that the sensors can
            see the whole plan (what a plan that feeds them back, and a check of the plan on
            the hardware, need). ``"proof"`` lets the torque pass the range, the readings
            saturating, up to half the load the paper's hardness test put on the sensors: the
            raw scallop and the tuna nigiri grasp and hold in MuJoCo so. The roll and the
            flip that start from this grasp take the same; a flip so planned has dropped the
            salmon slice in MuJoCo, so beyond the range only grasps are verified.
        solver: ``"ipopt"`` or ``"fatrop"``.
        max_iterations: solver iteration limit.
        container: the container the item sits in, its floor the support; ``None``: the
            item rests on the open support. The approach then comes from above, through the
            opening.
        wrist_tilt: the arm's turn of the gripper about the horizontal axis across the grasp
            line [rad], within +-pi/2: the sticks and the grasp line tilt alike. A quarter turn
            is the orthogonal grasp: the line vertical, stick 0 under the item, which rests on
            ``rack`` so that there is room beneath it; the lower contact's normal then carries
            the weight, and friction almost nothing.
        rack: the rack the item rests on, its rails' tops the support: the lower stick slides
            in along the slot between them, under the item.
        strategy: how the gripper takes the item
            (:mod:`~hashi_plan.primitives.grasp.strategy`): ``"pinch"`` (the default, tilted
            by ``wrist_tilt``), ``"orthogonal"`` (a quarter turn, off a rack), ``"lift"``
            (the quarter turn with the item on the lower rod) or ``"auto"`` (the first of
            them that plans). A plan records the one that made it.
        shelf: the lower stick carries the item on its shaft, past the item's far side
            (:class:`~hashi_plan.primitives.core.scene.Shelf`), not on its sock: the lever
            on its sensor is shorter by the contact's distance up the rod. The ``"lift"``
            strategy sets it; it needs the quarter turn and a rack.
    """

    item_yaw: float | None = None
    grasp_yaw: float = 0.0
    support_height: float = 0.0
    lift: float = 0.03
    lift_time: float = 1.0
    transport: bool = False
    rotate: bool = False
    durations: dict[str, float] = field(
        default_factory=lambda: {"approach": 0.5, "close": 0.3, "squeeze": 0.4}
    )
    dt: float = 0.05
    motion_dt: float = 0.05
    friction_margin: float = 2.0
    min_squeeze: float = 0.15
    open_distance: float = 0.012
    pre_gap: float = 0.002
    support_clearance: float = 0.001
    servo_speed_margin: float = 0.8
    servo_torque_margin: float = 0.5
    platform_margin: float = 0.8
    weights: dict[str, float] = field(
        default_factory=lambda: {
            "squeeze": 1.0,
            "tangential": 0.1,
            "torsion": 1e3,
            "rate": 1e-2,
            "force_rate": 1e-3,
        }
    )
    sensor_limit: str = "range"
    solver: str = "ipopt"
    max_iterations: int = 500
    container: Container | None = None
    wrist_tilt: float = 0.0
    rack: Rack | None = None
    strategy: str = "pinch"
    shelf: bool = False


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


def check_grasp_options(options: GraspOptions) -> None:
    """Refuse options the grasp problem cannot take, before anything is built.

    Raises:
        InputError: a number not finite or out of its range (naming the option, its value and
            unit, and the range).
        PlanningError: an unknown solver or sensor limit, or a friction margin below 1
            (naming the value and the valid choices or bound).
    """
    _check_grasp_numbers(options)
    if options.solver not in SOLVERS:
        raise PlanningError(f"unknown solver {options.solver!r}; valid solvers: {SOLVERS}")
    if options.friction_margin < 1.0:
        raise PlanningError(f"friction_margin must be >= 1, got {options.friction_margin}")
    if not (np.isfinite(options.wrist_tilt) and abs(options.wrist_tilt) <= 0.5 * np.pi):
        raise InputError(
            f"wrist_tilt must lie within +-90 deg, got {np.degrees(options.wrist_tilt):g} deg"
        )
    if options.rack is not None and not isinstance(options.rack, Rack):
        raise InputError(f"grasp option rack must be a Rack, got {options.rack!r}")
    if options.rack is not None and options.grasp_yaw != 0.0:
        raise InputError("a rack's slot runs along world x: a grasp on it takes grasp_yaw 0")
    if options.container is not None and not isinstance(options.container, Container):
        raise InputError(f"grasp option container must be a Container, got {options.container!r}")
    if options.transport and options.container is not None:
        clear = options.container.height + options.container.margin
        if clear >= PROTOCOL_LIFT:
            raise PlanningError(
                f"the protocol's {PROTOCOL_LIFT * 1e3:.0f} mm lift leaves the item in the "
                f"container: its walls and margin stand {clear * 1e3:.1f} mm",
                limit="container wall",
            )
    if options.sensor_limit not in SENSOR_LIMITS:
        raise PlanningError(
            f"unknown sensor_limit {options.sensor_limit!r}; valid choices: {SENSOR_LIMITS}"
        )


#: The grasp's options that are lengths or times: finite and positive [m, s].
_POSITIVE = ("lift", "lift_time", "dt", "motion_dt", "open_distance")
#: Its shares of a rating: within (0, 1].
_SHARES = ("servo_speed_margin", "servo_torque_margin", "platform_margin")


def _check_grasp_numbers(options: GraspOptions) -> None:
    """The grasp's numeric options finite and in range (:func:`check_grasp_options`)."""
    units = {"lift": "m", "lift_time": "s", "dt": "s", "motion_dt": "s", "open_distance": "m"}
    for name in _POSITIVE:
        value = getattr(options, name)
        if not (np.isfinite(value) and value > 0):
            raise InputError(f"grasp option {name} must be positive, got {value!r} {units[name]}")
    for name in _SHARES:
        value = getattr(options, name)
        if not (np.isfinite(value) and 0 < value <= 1):
            raise InputError(f"grasp option {name} must lie in (0, 1], got {value!r}")
    if not np.isfinite(options.friction_margin):
        raise InputError(
            f"friction_margin must be a finite number >= 1, got {options.friction_margin!r}"
        )
    for name in ("min_squeeze", "pre_gap", "support_clearance"):
        value = getattr(options, name)
        if not (np.isfinite(value) and value >= 0):
            raise InputError(f"grasp option {name} must be finite and >= 0, got {value!r}")
    for name in ("support_height", "grasp_yaw"):
        if not np.isfinite(getattr(options, name)):
            raise InputError(f"grasp option {name} must be finite, got {getattr(options, name)!r}")
    if options.item_yaw is not None and not np.isfinite(options.item_yaw):
        raise InputError(f"item_yaw must be finite or None, got {options.item_yaw!r} rad")
    for phase, value in options.durations.items():
        if not (np.isfinite(value) and value > 0):
            raise InputError(f"grasp duration {phase!r} must be positive, got {value!r} s")
    if isinstance(options.max_iterations, bool) or not (
        isinstance(options.max_iterations, int) and options.max_iterations > 0
    ):
        raise InputError(
            f"max_iterations must be a whole number > 0, got {options.max_iterations!r}"
        )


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


def grasp_parameters(
    robot: Robot,
    scene: Scene,
    options: GraspOptions,
    guess: np.ndarray,
    end_load: tuple[float, float] | None,
) -> dict:
    """The values of :data:`~hashi_plan.primitives.grasp.knot.PARAMETERS` for a grasp in
    ``scene``."""
    item, g = scene.item, robot.geometry
    s = options.friction_margin
    usable = usable_limits(robot, options)
    k_rod = tip_bending_stiffness(g)
    rod = rod_length(g)
    shaft_heights = grasp_shaft_heights(robot, scene)
    # At the start nothing touches the item: the support carries its weight.
    resting = -item.mass * GRAVITY
    line = grasp_line(scene)  # unit, gripper frame: from stick 0's contact to stick 1's
    force_bound, torque_bound = sensor_bounds(robot, options.sensor_limit)
    values = {
        "start": np.concatenate([guess[0], np.zeros(NX - 9), resting]),
        "resting": resting,
        "end_load": (0.0, 0.0) if end_load is None else end_load,
        "line": line,
        "half_width": extent_along_line(scene, line),
        "com": scene.com_in_gripper,
        "shaft_distance": shaft_heights,
        "shaft_profile": [rod_bend_profile(d, rod) for d in shaft_heights],
        "mu": item.friction / s,
        "mu_t": item.torsional_friction / s,
        "mu_s": item.support_friction / s,
        # series compliance of a contact [m/N]: the item's dent and the rod bending at the tip
        "compliance": 1.0 / item.contact_stiffness + 1.0 / k_rod,
        "contact_stiffness": item.contact_stiffness,
        "rod_stiffness": k_rod,
        "lowest_tip": floor_height(scene) + g.sock_radius + options.support_clearance,
        "min_squeeze": options.min_squeeze,
        "damage_force": item.damage_force,
        "sensor_force_bound": force_bound,
        "sensor_torque_bound": torque_bound,
        "sock_radius": g.sock_radius,
        "stick_radius": g.stick_radius,
        "item_height": float(item.dimensions[2]),
        "mass": item.mass,
        **container_parameters(scene, g.stick_length),
        **rack_parameters(scene),
        **shelf_parameters(robot, scene),
        **usable,
        **{f"w_{name}": options.weights[name] for name in WEIGHTS},
    }
    for stick, contact in enumerate(scene.contacts):
        values[f"point{stick}"] = contact.point
        values[f"basis{stick}"] = np.column_stack([*contact.tangents, contact.normal])
        values[f"touch{stick}"] = contact.touch
        values[f"pre{stick}"] = contact.pre
    return values


def shelf_parameters(robot: Robot, scene: Scene) -> dict:
    """A shelf's parameters (:func:`~hashi_plan.primitives.grasp.knot.shelf_rows`; unused,
    and zero or the sock's, without one): the contact's distance up the rod [m], its series
    compliance (the item's dent and the rod's bending there) [m/N], the item's extent from
    its centre toward the tips and the tip's distance up the rod to the item's near side [m].
    """
    along = scene.contacts[0].along
    r_ig = scene.item_rotation_in_gripper.T
    up_the_sticks = np.array([0.0, 0.0, 1.0])  # G's z: pivot to tip
    reach = scene.item.support(r_ig @ up_the_sticks)
    back = scene.item.support(r_ig @ -up_the_sticks)
    return {
        "shelf_along": along,
        "shelf_compliance": shelf_compliance(robot.geometry, scene.item, along),
        "shelf_reach": reach,
        "shelf_near": along + back if along > 0.0 else 0.0,
        "shelf_base_z": scene.base(scene.take_up_start or 0.0).position[2],
    }


def grasp_knot_data(scene: Scene) -> np.ndarray:
    """Each knot's motion and interval ``(N_DATA, K)`` (:func:`knot_data`)."""
    inertia_g = (
        scene.item_rotation_in_gripper
        @ np.diag(scene.item.inertia)
        @ scene.item_rotation_in_gripper.T
    )
    times = scene.times
    # Quadrature weight of each knot's running cost: half of each adjacent interval.
    weight_dt = 0.5 * (np.diff(times, prepend=times[0]) + np.diff(times, append=times[-1]))
    intervals = np.append(np.diff(times), 0.0)
    columns = []
    k_lift = scene.index("lift")
    for k, base in enumerate(scene.knot_bases):
        g_eff = base.rotation.T @ (GRAVITY - base.point_acceleration(scene.com_in_gripper))
        euler = inertia_g @ base.alpha + np.cross(base.omega, inertia_g @ base.omega)
        # until the lift the item rests, whatever the arm does (a shelf's take-up raises it)
        item_g = base.rotation.T @ GRAVITY if k < k_lift else g_eff
        columns.append(
            knot_data(
                base.rotation, g_eff, euler, base.position[2], weight_dt[k], intervals[k], item_g
            )
        )
    return np.column_stack(columns)


def grasp_line(scene: Scene) -> np.ndarray:
    """Unit direction from stick 0's contact to stick 1's, horizontal, gripper frame."""
    line = scene.contacts[1].point - scene.contacts[0].point
    line[2] = 0.0
    return line / np.linalg.norm(line)


def extent_along_line(scene: Scene, line: np.ndarray) -> tuple[float, float]:
    """How far the item reaches from its centre toward stick 0 (``-line``) and stick 1
    (``+line``) [m]."""
    r_ig = scene.item_rotation_in_gripper.T
    return (scene.item.support(r_ig @ -line), scene.item.support(r_ig @ line))


def grasp_shaft_heights(robot: Robot, scene: Scene) -> tuple[float, ...]:
    """Where the grasp keeps the shafts outside the item [m above the tip centre, on the rod's
    axis]: three points from the sock's top to the item's top (above the grasp line) plus a
    sock radius."""
    r = robot.geometry.sock_radius
    top = _item_top_above_contacts(scene)
    return tuple(float(d) for d in np.linspace(r, top + r, SHAFT_POINTS))


def _item_top_above_contacts(scene: Scene) -> float:
    """How far the item reaches up the sticks past the grasp line [m] (G's z points down, along
    the sticks): the top of an upright item under level sticks, the far side of one held
    across tilted sticks."""
    contact_above_com = scene.com_in_gripper[2] - scene.contacts[0].point[2]
    up_the_sticks = scene.item_rotation_in_gripper.T @ np.array([0.0, 0.0, -1.0])
    return float(scene.item.support(up_the_sticks) - contact_above_com)
