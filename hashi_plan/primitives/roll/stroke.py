"""One roll stroke: its problem solved and read out, and the plan it makes after its grasp.

:func:`~hashi_plan.primitives.roll.solve.plan_roll` solves one stroke here, and
:mod:`~hashi_plan.primitives.roll.strokes` each of several.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.spatial.transform import Rotation

from hashi_plan.plan.schema import Plan
from hashi_plan.primitives.core.motion import min_jerk
from hashi_plan.primitives.core.nlp import solve_set_up
from hashi_plan.primitives.core.plan_rows import extend, stick_trajectory
from hashi_plan.primitives.core.setup import NlpResult
from hashi_plan.primitives.roll.problem import RollOptions, RollProblem
from hashi_plan.robot.model import Robot

#: FATROP's options for the roll over :data:`~hashi_plan.primitives.core.nlp.FATROP_OPTIONS`. Near
#: the optimum FATROP regularises the roll's Hessian heavily (its bilinear rolling and moment rows
#: make it indefinite, and FATROP corrects inertia stage by stage): the dual infeasibility
#: stalls at 1e-7 to 1e-6 (and, on the strokes that once had to end on a regrasp's state, the
#: primal one at 4e-8, metres of slip per knot and newtons) while the barrier parameter waits
#: for it. The grape's 30 degree roll about y took 17 iterations to these tolerances and
#: failed after 71 at IPOPT's (1e-8, and 1e-10 on the rows), with the same objective to seven
#: digits. FATROP's barrier is monotone; started at mu = 1e-3, not 0.1 (the planner's initial
#: guess is the grasp, well inside the rows), a stroke takes 1-5 fewer iterations: the
#: broccoli's 90 degrees about z 7, not 11, the cooked scallop's 8, not 11, the grape's and
#: broccoli's 30 degrees about y 14 and 16, not 16 and 21, with the same reach (the grape's 57
#: degrees about z and 62 about y with FATROP).
ROLL_FATROP = {"tol": 1e-6, "constr_viol_tol": 1e-7, "mu_init": 1e-3}
#: IPOPT's options for the roll over :data:`~hashi_plan.primitives.core.nlp.IPOPT_OPTIONS`. The
#: adaptive barrier update (its quality-function oracle) takes the strokes near their reach in half
#: the iterations of the monotone one, which spends tens of iterations at mu = 0.1 with the
#: multipliers of the tip and rolling rows growing to 1e14 (the grape's 70 degrees about z:
#: 145 iterations, not 374; the cooked scallop's 90 degrees when its stroke reached 101: 56,
#: not 106); 30 degree strokes take 8-13, as before.
ROLL_IPOPT = {"mu_strategy": "adaptive"}


def solve_roll_problem(
    problem: RollProblem, options: RollOptions, iterations: int, *, retry: bool
) -> tuple[NlpResult, dict]:
    """One solve of ``problem`` with ``options.solver`` and the roll's options
    (:func:`~hashi_plan.primitives.core.nlp.solve_set_up`; ``retry``: IPOPT's unscaled retry)."""
    return solve_set_up(
        problem.template.nlp,
        options.solver,
        iterations,
        x0=problem.x0,
        p=problem.parameters,
        retry=retry,
        ipopt=ROLL_IPOPT,
        fatrop=ROLL_FATROP,
    )


def solve_stroke(problem: RollProblem, options: RollOptions) -> tuple[dict, dict]:
    """Solve (:func:`solve_roll_problem`, with the unscaled retry) and read the variables out:
    per knot the stick states ``x`` (K, 6), the prescribed ``theta`` [rad] and the item's
    ``centre`` [m]; per contact its ``coords``, ``force`` [N] and ``torsion`` [N m]."""
    result, info = solve_roll_problem(problem, options, options.max_iterations, retry=True)
    where, x = problem.template.variables.where, result.x
    patch = problem.item.torsional_friction  # the torsions are tau / mu_t
    values = {
        "x": x[where["x"]],
        "theta": problem.theta,
        "centre": x[where["centre"]],
        "coords": [x[where["coords"][i]] for i in (0, 1)],
        "force": [x[where["force"][i]] for i in (0, 1)],
        "torsion": [patch * x[where["torsion"][i]] for i in (0, 1)],
    }
    return values, info


def assemble_roll(
    robot: Robot,
    grasp: Plan,
    problem: RollProblem,
    values: dict,
    info: dict,
    options: RollOptions,
) -> Plan:
    """The grasp plan followed by the roll, every quantity in the world frame; its limits
    gain the stroke's ``max_drill_rate`` [rad/s] and ``min_normal_force`` [N]
    (:class:`~hashi_plan.primitives.roll.problem.RollOptions`)."""
    start, a, surface = problem.start, problem.axis, problem.surface
    r_wg, b = start["r_wg"], start["base"]
    item = grasp.item
    times = problem.times
    dt = times[1] - times[0]
    theta, centre = values["theta"], values["centre"]
    rotations = Rotation.from_rotvec(np.outer(theta, a)).as_matrix() @ start["r_gi"]

    def central(q):  # at rest at both ends, as in the problem
        padded = np.concatenate([q[:1], q, q[-1:]])
        return (padded[2:] - padded[:-2]) / (2 * dt), (
            padded[2:] - 2 * padded[1:-1] + padded[:-2]
        ) / dt**2

    velocity, acceleration = central(centre)
    _, ramp_rate, ramp_spin = min_jerk(times / times[-1], times[-1])
    rate, spin = theta[-1] * ramp_rate, theta[-1] * ramp_spin
    count = len(times)
    sticks = []
    for i in (0, 1):
        u, n_out = surface.points(values["coords"][i])
        surface_g = centre + np.einsum("kij,kj->ki", rotations, u)
        normal_g = -np.einsum("kij,kj->ki", rotations, n_out)
        new = stick_trajectory(
            robot,
            i,
            x=values["x"][:, 3 * i : 3 * i + 3],
            force=values["force"][i],
            torsion=values["torsion"][i],
            normal=normal_g,
            surface=surface_g,
            gravity=np.tile(start["gravity"], (count, 1)),
            base_position=np.tile(b, (count, 1)),
            base_rotation=np.tile(r_wg, (count, 1, 1)),
            contact_stiffness=item["contact_stiffness"],
            active=np.ones(count, bool),
        )
        sticks.append(extend(grasp.sticks[i], new))
    n = len(times) - 1
    world = lambda vectors: np.asarray(vectors)[1:] @ r_wg.T  # noqa: E731
    quats = Rotation.from_matrix(r_wg @ rotations[1:]).as_quat(scalar_first=True)
    return replace(
        grasp,
        kind="roll",
        t=np.concatenate([grasp.t, grasp.t[-1] + times[1:]]),
        phases=(*grasp.phases, *(["roll"] * n)),
        base_position=np.concatenate([grasp.base_position, np.tile(b, (n, 1))]),
        base_quaternion=np.concatenate(
            [grasp.base_quaternion, np.tile(grasp.base_quaternion[-1], (n, 1))]
        ),
        object_position=np.concatenate([grasp.object_position, b + world(centre)]),
        object_quaternion=np.concatenate([grasp.object_quaternion, quats]),
        object_velocity=np.concatenate([grasp.object_velocity, world(velocity)]),
        object_acceleration=np.concatenate([grasp.object_acceleration, world(acceleration)]),
        object_angular_velocity=np.concatenate(
            [grasp.object_angular_velocity, world(np.outer(rate, a))]
        ),
        object_angular_acceleration=np.concatenate(
            [grasp.object_angular_acceleration, world(np.outer(spin, a))]
        ),
        support_force=np.concatenate([grasp.support_force, np.zeros((n, 3))]),
        support_point=None,  # the default: the grasp's, and none carried while rolling
        base_acceleration=None,
        sticks=(sticks[0], sticks[1]),
        limits={
            **grasp.limits,
            "max_drill_rate": options.max_drill_rate,
            "min_normal_force": options.min_normal_force,
        },
        # the stroke's record, as a flip's is its own; the grasp's under "grasp"
        solver={
            **info,
            "roll": info,
            "grasp": {k: v for k, v in grasp.solver.items() if not k.startswith("nlp_")},
        },
        options={
            **grasp.options,
            "roll": {"angle": float(theta[-1]), "axis": [float(c) for c in a]},
        },
    )
