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
  item's extent along the grasp axis over its height, less the dent the sock makes.

Objective: :math:`\sum_k \Delta t_k\,[ w_n (n_0^2 + n_1^2) + w_t \lVert t\rVert^2 + w_\tau
\tau_n^2 + w_v \lVert v\rVert^2 ]` with the weights of :class:`GraspOptions`: the least
squeeze that holds the item, smoothly.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from hashi_plan.errors import LimitError, PlanningError
from hashi_plan.items import Item
from hashi_plan.ocp.motion import Segment, protocol_segments
from hashi_plan.ocp.scene import GRAVITY, Scene, default_item_yaw, make_scene
from hashi_plan.ocp.stick_model import stick_function, tree_coordinates
from hashi_plan.robot.geometry import tip_bending_stiffness
from hashi_plan.robot.model import Robot

SOLVERS = ("ipopt", "fatrop")
PYRAMID_FACES = 8
#: Limit families that the elastic (diagnostic) problem may relax, and the cost of relaxing
#: each by one unit of its quantity (N or N m).
SLACK_FAMILIES = (
    "sensor force",
    "sensor torque",
    "damage force",
    "servo torque",
    "shaft clearance",
)
ELASTIC_WEIGHT = {
    "sensor force": 1e3,
    "sensor torque": 1e5,
    "damage force": 1e3,
    "servo torque": 1e4,
    "shaft clearance": 1e6,
}
SENSOR_FORCE_LIMIT = 25.0  # [N] per axis (paper)
SENSOR_TORQUE_LIMIT = 0.125  # [N m] per axis (paper)
#: How far inside a sensor limit the planner keeps, relative to the larger of 1 and the limit:
#: IPOPT relaxes every bound by 1e-8 of that (``bound_relax_factor``), and the plan's re-check
#: (:func:`hashi_plan.plan.check.check_plan`) allows 1e-9 beyond a sensor limit. The medium
#: shrimp's 90 degree roll ended 2.6e-9 N m over the torque limit without it, and was refused.
LIMIT_MARGIN = 2e-8
#: The sensor bounds every planner (grasp, roll, flip) enforces: :data:`LIMIT_MARGIN` inside.
SENSOR_FORCE_BOUND = SENSOR_FORCE_LIMIT - LIMIT_MARGIN * max(1.0, SENSOR_FORCE_LIMIT)
SENSOR_TORQUE_BOUND = SENSOR_TORQUE_LIMIT - LIMIT_MARGIN * max(1.0, SENSOR_TORQUE_LIMIT)


@dataclass(frozen=True)
class GraspOptions:
    """Options of the grasp problem (SI units).

    Attributes:
        item_yaw: item yaw on the support [rad]; ``None`` puts its narrow side across the grasp.
        grasp_yaw: yaw of the grasp line in the world [rad] (0: along the gripper's x axis,
            between the pivots); a regrasp after a roll uses the line the roll ended on.
        support_height: world z of the support [m].
        lift: lift height without transport [m].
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
        solver: ``"ipopt"`` or ``"fatrop"``.
        max_iterations: solver iteration limit.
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
    solver: str = "ipopt"
    max_iterations: int = 500


#: Layout of the state at a knot: both sticks' (d, alpha, beta), each contact's force in its
#: frame (t1, t2, n), each torsional moment, and the support force (world x, y, z). The controls
#: are the rates of the same quantities. Forces are states so that every equality constraint
#: of a stage involves states only: FATROP's structure detection reads an equality row that
#: involves a control as the start of the next stage.
STICK = (slice(0, 3), slice(3, 6))
FORCE = (slice(6, 9), slice(9, 12))
TORSION = (12, 13)
SUPPORT = slice(14, 17)
NX = 17


@dataclass
class GraspProblem:
    """The built (unsolved) grasp NLP: a CasADi ``Opti`` and handles to its variables.

    Attributes:
        opti: the problem; inspect ``opti.debug`` or call ``opti.solve()``.
        scene: the fixed geometry and timeline.
        options: the options it was built with.
        x: the state at each knot, ``(NX,)`` MX (layout: :data:`STICK`, :data:`FORCE`, ...).
        u: the state rates on each interval, ``(NX,)`` MX.
        x_guess: initial guess of the stick states, ``(K, 6)``.
        slack: the elastic problem's slack variable per limit family (empty otherwise).
        end_load: the last knot's pinned load of contact 0, if any (:func:`build_grasp`).
    """

    opti: ca.Opti
    scene: Scene
    options: GraspOptions
    x: list
    u: list
    x_guess: np.ndarray
    slack: dict = field(default_factory=dict)
    end_load: tuple[float, float] | None = None


def usable_limits(robot: Robot, options: GraspOptions) -> dict[str, float]:
    """The servo and leadscrew limits the planner enforces: the ratings times the margins."""
    g = robot.geometry
    return {
        "horn_speed": options.servo_speed_margin * g.horn_servo_speed,
        "horn_torque": options.servo_torque_margin * g.horn_servo_torque,
        "platform_speed": options.platform_margin * g.platform_speed,
        "platform_force": options.platform_margin * g.platform_force,
    }


#: How far inside each servo and travel range the planner keeps [rad, m]: IPOPT relaxes
#: constraint bounds by 1e-8 (``bound_relax_factor``), and the kinematics refuse joints a hair
#: beyond a range.
RANGE_MARGIN = 1e-7


def joint_ranges(kin) -> dict[str, tuple[float, float]]:
    """A stick's platform travel [m] and pitch and yaw servo ranges [rad] as the planner
    enforces them, :data:`RANGE_MARGIN` inside the hardware's."""
    inside = lambda lo, hi: (lo + RANGE_MARGIN, hi - RANGE_MARGIN)  # noqa: E731
    return {
        "travel": inside(*kin.travel_limits),
        "pitch": inside(*kin.pitch.limits),
        "yaw": inside(*kin.yaw.limits),
    }


def grasp_centre_in_gripper(robot: Robot) -> np.ndarray:
    """Where the grasp centre sits in the gripper frame [m]: between the tips of upright
    sticks at 12 mm of platform travel (a third of it, room to squeeze and to lift)."""
    g = robot.geometry
    return np.array([0.0, 0.0, g.pivot_height + 0.012 + g.stick_length])


def check_grasp_options(options: GraspOptions) -> None:
    """Refuse a solver or friction margin the grasp problem cannot take.

    Raises:
        PlanningError: naming the value and the valid choices or bound.
    """
    if options.solver not in SOLVERS:
        raise PlanningError(f"unknown solver {options.solver!r}; valid solvers: {SOLVERS}")
    if options.friction_margin < 1.0:
        raise PlanningError(f"friction_margin must be >= 1, got {options.friction_margin}")


def build_scene(robot: Robot, item: Item, options: GraspOptions) -> Scene:
    """The grasp scene for ``item`` under ``options``."""
    tcp = grasp_centre_in_gripper(robot)
    if options.transport:
        segments = protocol_segments(
            0.25,
            translate=0.20,
            speed=0.2,
            cycles=3,
            rotate=options.rotate,
            pivot=tuple(tcp),
            lift_time=2.0,
        )
    else:
        segments = (Segment("translate", options.lift_time, displacement=(0.0, 0.0, options.lift)),)
    yaw = options.item_yaw
    if yaw is None:
        yaw = default_item_yaw(item)
    return make_scene(
        item,
        **scene_keywords(robot, options),
        item_yaw=yaw,
        grasp_yaw=options.grasp_yaw,
        dt=options.dt,
        motion_dt=options.motion_dt if not options.transport else max(options.motion_dt, 0.1),
        segments=segments,
    )


def scene_keywords(robot: Robot, options: GraspOptions) -> dict:
    """What :func:`~hashi_plan.ocp.scene.make_scene` takes from the robot and the grasp's
    options alike for every problem that starts with a grasp (the grasp, the flip): the sock,
    the grasp centre, the support and the approach."""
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
            the item (:mod:`hashi_plan.ocp.strokes`).
        end_load: contact 0's normal force [N] and torsion [N m] at the last knot, where
            another plan takes over (the item held still: Newton-Euler then fixes every other
            force, so these two rows and no more make the end that plan's state).

    Raises:
        PlanningError: the grasp poses are out of reach, or the options are invalid.
    """
    options = options or GraspOptions()
    check_grasp_options(options)
    if scene is None:
        scene = build_scene(robot, item, options)
    guess = initial_guess(robot, scene)
    g = robot.geometry
    fns = [stick_function(robot, 0), stick_function(robot, 1)]
    limits = [robot.sticks[k] for k in (0, 1)]
    s = options.friction_margin
    mu, mu_t, mu_s = item.friction / s, item.torsional_friction / s, item.support_friction / s
    inertia_g = (
        scene.item_rotation_in_gripper @ np.diag(item.inertia) @ scene.item_rotation_in_gripper.T
    )
    w = options.weights
    usable = usable_limits(robot, options)
    horn_speed, horn_torque = usable["horn_speed"], usable["horn_torque"]
    platform_speed, platform_force = usable["platform_speed"], usable["platform_force"]
    # Series compliance of a contact [m/N]: the item's dent and the rod bending at the tip.
    k_rod = tip_bending_stiffness(g)
    rod = g.stick_length + g.ft_sensor_offset  # cantilever length, sensor to tip
    compliance = 1.0 / item.contact_stiffness + 1.0 / k_rod
    lowest_tip = scene.support_height + g.sock_radius + options.support_clearance
    times = scene.times
    # Quadrature weight of each knot's running cost: half of each adjacent interval.
    weight_dt = 0.5 * (np.diff(times, prepend=times[0]) + np.diff(times, append=times[-1]))
    k_touch = scene.index("squeeze")
    k_lift = scene.index("lift")
    k_pre = scene.index("close")
    line = _grasp_line(scene)  # unit, gripper frame: from stick 0's contact to stick 1's
    half_width = _extent_along_line(scene, line)
    top = _item_top_above_contacts(scene)

    opti = ca.Opti()
    xs, us = [], []
    cost = 0
    # Polyhedral friction cones: the regular 8-sided pyramid inscribed in the circular cone,
    # |t . d_j| <= mu cos(pi/8) n. Linear, so it has no degenerate apex at n = 0 (unlike the
    # squared second-order cone), and conservative by at most 1 - cos(pi/8) = 7.6 %.
    angles = np.arange(PYRAMID_FACES) * 2 * np.pi / PYRAMID_FACES
    pyramid = ca.DM(
        np.column_stack([np.cos(angles), np.sin(angles)]) / np.cos(np.pi / PYRAMID_FACES)
    )
    # Elastic mode (diagnosis): one non-negative slack per limit family, penalised heavily; the
    # families whose slack stays positive are the limits that make the grasp impossible. Each
    # knot has its own copy, equal to the previous knot's: one variable shared by every knot
    # would be a dense column of the constraint Jacobian, and on a put-down scene IPOPT then
    # took 230 iterations of 190 ms (43 s); the copies keep the problem banded.
    slack = {name: 0.0 for name in SLACK_FAMILIES}
    relax, copies = dict(slack), []
    n_knots = len(scene.times)
    # At the start nothing touches the item: the support carries its weight.
    resting = -item.mass * GRAVITY
    start = np.concatenate([guess[0], np.zeros(NX - 9), resting])
    x_next = opti.variable(NX)
    for k in range(n_knots):
        x = x_next
        xs.append(x)
        last = k == n_knots - 1
        if elastic:
            copies.append(opti.variable(len(SLACK_FAMILIES)))
            relax = dict(zip(SLACK_FAMILIES, ca.vertsplit(copies[-1]), strict=True))
            if k == 0:
                opti.subject_to(copies[0] >= 0)
                slack = relax
                cost += sum(ELASTIC_WEIGHT[name] * value for name, value in slack.items())
            else:
                opti.subject_to(copies[-1] == copies[-2])
        u = None
        if not last:
            # FATROP's structure detection wants each stage's gap-closing rows first, then the
            # stage's path constraints (which may involve x_k and u_k).
            dt = scene.times[k + 1] - scene.times[k]
            u = opti.variable(NX)
            x_next = opti.variable(NX)
            opti.subject_to(x_next == x + dt * u)
            us.append(u)
            cost += dt * (w["rate"] * ca.sumsqr(u[:6]) + w["force_rate"] * ca.sumsqr(u[6:]))
        if k == 0:
            opti.subject_to(x == start)
        base = scene.base(scene.times[k])
        r_wg = base.rotation
        g_eff = r_wg.T @ (GRAVITY - base.point_acceleration(scene.com_in_gripper))
        total_force, total_moment, tips = 0, 0, []
        for stick in (0, 1):
            xi = x[STICK[stick]]
            f_local, tn = x[FORCE[stick]], x[TORSION[stick]]
            contact = scene.contacts[stick]
            kin = limits[stick]
            f_g = contact.force(f_local)
            rates = ca.DM.zeros(3) if last else u[STICK[stick]]
            tip, _, _, wrench, theta, margins, rate, torque, pforce, axis, *_ = fns[stick](
                xi, rates, f_g, tn, contact.normal, g_eff
            )
            tips.append(tip)
            ranges = joint_ranges(kin)
            opti.subject_to(opti.bounded(ranges["travel"][0], xi[0], ranges["travel"][1]))
            opti.subject_to(opti.bounded(ranges["pitch"][0], theta[0], ranges["pitch"][1]))
            opti.subject_to(opti.bounded(ranges["yaw"][0], theta[1], ranges["yaw"][1]))
            opti.subject_to(margins >= 1e-8)
            tip_z_world = base.position[2] + ca.DM(r_wg[2]).T @ tip
            opti.subject_to(tip_z_world >= lowest_tip)
            # The shaft above the sock stays outside the item's extent along the grasp axis,
            # over the item's height; the item is dented by the sock's penetration n / k_item
            # there, and the real rod is bent back from the commanded one by the cantilever
            # profile of its tip deflection n / k_rod.
            side = -1.0 if stick == 0 else 1.0
            dent = f_local[2] / item.contact_stiffness
            bend = f_local[2] / k_rod
            for dist in np.linspace(g.sock_radius, top + g.sock_radius, 3):
                shaft = tip - dist * axis - ca.DM(scene.com_in_gripper)
                reach = side * ca.dot(ca.DM(line), shaft)
                needed = half_width[stick] + g.stick_radius - dent - bend * _bend_profile(dist, rod)
                opti.subject_to(reach >= needed - relax["shaft clearance"])
            if k == k_pre:
                opti.subject_to(tip == ca.DM(contact.pre))
            fn = f_local[2]
            if k == k_touch:
                # Touching with no force yet; the cones below degenerate at f = 0, so the
                # squeeze only starts at the next knot.
                opti.subject_to(tip == ca.DM(contact.touch))
                opti.subject_to(ca.vertcat(f_local, tn) == 0)
            elif k > k_touch:
                # The rigid-kinematics tip goes in by the item's dent plus the rod's bending.
                pushed = ca.DM(contact.touch) + fn * compliance * ca.DM(contact.normal)
                opti.subject_to(tip == pushed)
                opti.subject_to(fn >= (options.min_squeeze if k >= k_lift else 0.0))
                opti.subject_to(pyramid @ f_local[:2] <= mu * fn)
                opti.subject_to(opti.bounded(-mu_t * fn, tn, mu_t * fn))
                opti.subject_to(fn <= item.damage_force + relax["damage force"])
            elif k > 0:  # knot 0 is fixed whole by the start constraint
                opti.subject_to(ca.vertcat(f_local, tn) == 0)
            if k > k_touch:
                # Load limits. Untouched, the stick carries only its rod's weight (70 mN,
                # 0.2 mN m at the sensor) and nothing loads the servos: these rows could not
                # bind there, so they are left out.
                force_limit = SENSOR_FORCE_BOUND + relax["sensor force"]
                torque_limit = SENSOR_TORQUE_BOUND + relax["sensor torque"]
                servo_limit = horn_torque + relax["servo torque"]
                opti.subject_to(opti.bounded(-force_limit, wrench[:3], force_limit))
                opti.subject_to(opti.bounded(-torque_limit, wrench[3:], torque_limit))
                opti.subject_to(opti.bounded(-servo_limit, torque, servo_limit))
                opti.subject_to(opti.bounded(-platform_force, pforce, platform_force))
            if not last:
                opti.subject_to(opti.bounded(-horn_speed, rate, horn_speed))
                opti.subject_to(opti.bounded(-platform_speed, rates[0], platform_speed))
            total_force = total_force + f_g
            # The force acts on the item where its surface is dented to: point + (n / k) normal.
            lever = ca.DM(contact.point - scene.com_in_gripper) + dent * ca.DM(contact.normal)
            total_moment = total_moment + ca.cross(lever, f_g) + tn * ca.DM(contact.normal)
            tangential = f_local[0] ** 2 + f_local[1] ** 2
            cost += weight_dt[k] * (
                w["squeeze"] * fn**2 + w["torsion"] * tn**2 + w["tangential"] * tangential
            )
        opti.subject_to(ca.dot(ca.DM(line), tips[1] - tips[0]) >= 2 * g.sock_radius)
        # ---- support and item Newton-Euler
        fs = x[SUPPORT]
        if k <= k_touch:
            # Untouched, the item rests: the support carries its weight. (Newton-Euler would say
            # the same with a moment row that reads 0 = 0, which solvers that need full-rank
            # equality Jacobians, like FATROP, do not accept.)
            if k > 0:
                opti.subject_to(fs == resting)
            continue
        if k >= k_lift:
            opti.subject_to(fs == 0)
        else:
            opti.subject_to(fs[2] >= 0)
            opti.subject_to(pyramid @ fs[:2] <= mu_s * fs[2])
        fs_g = ca.DM(r_wg.T) @ fs
        below = r_wg.T @ np.array([0.0, 0.0, -0.5 * item.dimensions[2]])  # support point - COM
        total_force = total_force + fs_g
        total_moment = total_moment + ca.cross(ca.DM(below), fs_g)
        opti.subject_to(total_force == ca.DM(-item.mass * g_eff))
        omega, alpha = base.omega, base.alpha
        euler = inertia_g @ alpha + np.cross(omega, inertia_g @ omega)
        opti.subject_to(total_moment == ca.DM(euler))
        if last and end_load is not None:
            opti.subject_to(ca.vertcat(x[FORCE[0]][2], x[TORSION[0]]) == ca.DM(end_load))

    opti.minimize(cost)
    for k in range(n_knots):
        opti.set_initial(xs[k][:6], guess[k])
        opti.set_initial(xs[k][FORCE[0]][2], 0.1 if k > k_touch else 0.0)
        opti.set_initial(xs[k][FORCE[1]][2], 0.1 if k > k_touch else 0.0)
        opti.set_initial(xs[k][SUPPORT], resting if k < k_lift else np.zeros(3))
    return GraspProblem(opti, scene, options, xs, us, guess, slack if elastic else {}, end_load)


def _bend_profile(distance_from_tip: float, length: float) -> float:
    """Cantilever deflection at ``distance_from_tip`` as a fraction of the tip's:
    ``y(x) / y(L) = x^2 (3L - x) / (2 L^3)`` with ``x = L - distance`` from the clamp."""
    x = length - distance_from_tip
    return x * x * (3.0 * length - x) / (2.0 * length**3)


def _grasp_line(scene: Scene) -> np.ndarray:
    """Unit direction from stick 0's contact to stick 1's, horizontal, gripper frame."""
    line = scene.contacts[1].point - scene.contacts[0].point
    line[2] = 0.0
    return line / np.linalg.norm(line)


def _extent_along_line(scene: Scene, line: np.ndarray) -> tuple[float, float]:
    """How far the item reaches from its centre toward stick 0 (``-line``) and stick 1
    (``+line``) [m]."""
    r_ig = scene.item_rotation_in_gripper.T
    return (scene.item.support(r_ig @ -line), scene.item.support(r_ig @ line))


def _item_top_above_contacts(scene: Scene) -> float:
    """Height of the item's top above the grasp line [m] (G's z points down)."""
    contact_above_com = scene.com_in_gripper[2] - scene.contacts[0].point[2]
    return float(0.5 * scene.item.dimensions[2] - contact_above_com)
