"""The grasp problem built for one structure, every number a parameter.

A grasp's rows are fixed by its timeline: which knot ends the approach, touches, presses,
lifts (:class:`GraspStructure`). :func:`build_grasp_template` builds the ``Opti`` problem of
one structure once, the item's, the scene's and the limits' numbers left as the parameters
:data:`~hashi_plan.primitives.grasp.knot.PARAMETERS` and each knot's motion; every grasp of
that structure is then solved in it (:func:`~hashi_plan.primitives.grasp.problem.build_grasp`
fills the numbers in).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from hashi_plan.primitives.core.interrupt import interruptible
from hashi_plan.primitives.core.scene import Scene
from hashi_plan.primitives.core.setup import SetUpNlp, locate
from hashi_plan.primitives.core.stick_model import shaft_stick_function, stick_function
from hashi_plan.primitives.grasp.knot import (
    DATA_DT,
    N_DATA,
    NX,
    PARAMETERS,
    KnotKind,
    KnotRows,
    build_knot_rows,
)
from hashi_plan.robot.limits import joint_ranges
from hashi_plan.robot.model import Robot

#: Limit families that the elastic (diagnostic) problem may relax, and the cost of relaxing
#: each by one unit of its quantity (N or N m).
SLACK_FAMILIES = (
    "sensor force",
    "sensor torque",
    "damage force",
    "servo torque",
    "shaft clearance",
    "container clearance",
    "rack clearance",
)
ELASTIC_WEIGHT = {
    "sensor force": 1e3,
    "sensor torque": 1e5,
    "damage force": 1e3,
    "servo torque": 1e4,
    "shaft clearance": 1e6,
    "container clearance": 1e6,
    "rack clearance": 1e6,
}


@dataclass(frozen=True)
class GraspStructure:
    """What fixes a grasp problem's expressions: which rows each knot has, and whether the
    problem is the elastic diagnosis. Two grasps of one structure differ in parameters only
    (:data:`~hashi_plan.primitives.grasp.knot.PARAMETERS`, and each knot's motion and interval), so
    one built problem serves both.

    Attributes:
        kinds: each knot's :class:`~hashi_plan.primitives.grasp.knot.KnotKind`.
        elastic: one slack per limit family (:data:`SLACK_FAMILIES`).
    """

    kinds: tuple[KnotKind, ...]
    elastic: bool


@dataclass
class GraspTemplate:
    """A grasp problem built for one :class:`GraspStructure`, every number a parameter.

    Attributes:
        structure: what it was built for.
        opti: the problem: variables, constraints and objective, the numbers as the
            parameters ``p`` (:data:`~hashi_plan.primitives.grasp.knot.PARAMETERS`) and ``data``
            (``(N_DATA, K)``: each knot's motion and interval, :func:`knot_data`).
        p, data: the two parameters, MX.
        x: the state at each knot, ``(NX,)`` MX; u: the rates on each interval.
        slack: the elastic problem's slack variable per limit family (empty otherwise).
        x_index: where each knot's state lies in ``opti.x``, ``(K, NX)``.
        slack_index: where knot 0's slacks lie in ``opti.x`` (empty unless elastic).
        nlp: the problem's NLP with its solvers, each set up once (:class:`SetUpNlp`).
    """

    structure: GraspStructure
    opti: ca.Opti
    p: ca.MX
    data: ca.MX
    x: list
    u: list
    slack: dict
    x_index: np.ndarray
    slack_index: np.ndarray
    nlp: SetUpNlp

    def parameter_vector(self, p: np.ndarray, data: np.ndarray) -> np.ndarray:
        """``opti.p``'s values for the parameter values ``p`` and the knot data ``data``."""
        return np.concatenate([p, np.asarray(data, dtype=float).ravel(order="F")])


def grasp_structure(scene: Scene, *, elastic: bool, end_load: bool) -> GraspStructure:
    """The structure of a grasp in ``scene``: each knot's kind of rows."""
    n_knots = len(scene.times)
    k_pre, k_touch, k_lift = scene.index("close"), scene.index("squeeze"), scene.index("lift")
    # a container's and a rack's rows hold until the transport: the arm only moves into the
    # grasp and lifts straight up over them
    before_transport = [p != "transport" for p in scene.phases]
    over_container = [scene.container is not None and b for b in before_transport]
    over_rack = [scene.rack is not None and b for b in before_transport]
    shelf = scene.contacts[0].along > 0.0
    start = np.inf if scene.take_up_start is None else scene.take_up_start
    taking_up = [start < t and k < k_lift for k, t in enumerate(scene.times)]
    kinds = tuple(
        KnotKind(
            first=k == 0,
            last=k == n_knots - 1,
            pre=k == k_pre,
            touch=k == k_touch,
            pressing=k > k_touch,
            lifted=k >= k_lift,
            end_load=k == n_knots - 1 and end_load,
            contained=over_container[k],
            racked=over_rack[k],
            shelf=shelf,
            below=shelf and k <= k_pre,
            taking_up=taking_up[k],
        )
        for k in range(n_knots)
    )
    return GraspStructure(kinds, elastic)


@interruptible()  # Ctrl-C while CasADi builds stops as the build ends
def build_grasp_template(robot: Robot, structure: GraspStructure) -> GraspTemplate:
    """Build the grasp problem of one structure for ``robot``, its numbers parameters."""
    elastic = structure.elastic
    shelf = any(kind.shelf for kind in structure.kinds)  # stick 0 touches on its shaft
    lower = shaft_stick_function(robot, 0) if shelf else stick_function(robot, 0)
    stick_functions = (lower, stick_function(robot, 1))
    ranges = (joint_ranges(robot.sticks[0]), joint_ranges(robot.sticks[1]))
    n_knots = len(structure.kinds)
    opti = ca.Opti()
    p = opti.parameter(PARAMETERS.size)
    data = opti.parameter(N_DATA, n_knots)
    xs, us = [], []
    cost = 0
    # Elastic mode (diagnosis): one non-negative slack per limit family, penalised heavily; the
    # families whose slack stays positive are the limits that make the grasp impossible. Each
    # knot has its own copy, equal to the previous knot's: one variable shared by every knot
    # would be a dense column of the constraint Jacobian, and on a put-down scene IPOPT then
    # took 230 iterations of 190 ms (43 s); the copies keep the problem banded.
    slack, copies = {}, []
    relax = ca.DM.zeros(len(SLACK_FAMILIES))
    kinds: dict[KnotKind, KnotRows] = {}  # each kind of knot's rows, built once
    x_next = opti.variable(NX)
    for k, kind in enumerate(structure.kinds):
        x = x_next
        xs.append(x)
        if elastic:
            copies.append(opti.variable(len(SLACK_FAMILIES)))
            relax = copies[-1]
            if k == 0:
                opti.subject_to(copies[0] >= 0)
                slack = dict(zip(SLACK_FAMILIES, ca.vertsplit(relax), strict=True))
                cost += ca.dot(ca.DM([ELASTIC_WEIGHT[name] for name in SLACK_FAMILIES]), relax)
            else:
                opti.subject_to(copies[-1] == copies[-2])
        u = ca.DM.zeros(NX)
        if not kind.last:
            # FATROP's structure detection wants each stage's gap-closing rows first, then the
            # stage's path constraints (which may involve x_k and u_k).
            u = opti.variable(NX)
            x_next = opti.variable(NX)
            opti.subject_to(x_next == x + data[DATA_DT, k] * u)
            us.append(u)
        if kind not in kinds:
            kinds[kind] = build_knot_rows(
                stick_functions, ranges, kind, SLACK_FAMILIES, elastic=elastic
            )
        rows = kinds[kind]
        eq, ineq, knot_cost = rows.function(x, u, relax, data[:, k], p)
        lower, upper = rows.bounds(p)
        if eq.shape[0]:
            opti.subject_to(eq == 0)
        opti.subject_to(opti.bounded(lower, ineq, upper))
        cost += knot_cost
    opti.minimize(cost)
    x_index, slack_index = locate(opti, ca.horzcat(*xs), copies[0] if elastic else ca.MX())
    return GraspTemplate(
        structure=structure,
        opti=opti,
        p=p,
        data=data,
        x=xs,
        u=us,
        slack=slack,
        x_index=x_index.T,
        slack_index=slack_index.ravel(),
        nlp=SetUpNlp(opti),
    )
