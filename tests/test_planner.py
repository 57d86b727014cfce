"""The persistent planner: a problem built once per structure gives what a fresh build gives.

The oracles are independent of the kept solvers: a problem built afresh for the item alone,
CasADi's own ``Opti`` route (``set_value``, ``set_initial``, ``solve``) on the same template,
and a planner rebuilt from its pickle.
"""

from __future__ import annotations

import pickle

import casadi as ca
import numpy as np
import pytest

import hashi_plan
from hashi_plan.errors import InputError
from hashi_plan.items import load_item
from hashi_plan.planner import Planner
from hashi_plan.primitives.core.diagnosis import binding_limit
from hashi_plan.primitives.core.parameters import ParameterLayout
from hashi_plan.primitives.core.rows import Rows
from hashi_plan.primitives.core.setup import built_problems
from hashi_plan.primitives.grasp.problem import GraspOptions, build_grasp, build_scene
from hashi_plan.primitives.grasp.solve import solve_grasp
from hashi_plan.primitives.grasp.solvers import cold_attempts
from hashi_plan.primitives.grasp.template import grasp_structure


def _lifted_forces(plan) -> np.ndarray:
    up = np.array([p in ("lift", "transport") for p in plan.phases])
    return np.stack([s.contact_force[up] for s in plan.sticks])


@pytest.fixture(scope="module")
def planner() -> Planner:
    """A planner of its own robot object, so that nothing built elsewhere is kept in it."""
    return Planner(hashi_plan.load_robot())


def test_parameter_layout_packs_and_unpacks_by_name():
    layout = ParameterLayout((("a", 1), ("m", 4), ("v", 3)))
    assert layout.size == 8
    m = np.array([[1.0, 2.0], [3.0, 4.0]])
    vector = layout.pack({"a": 7.0, "m": m, "v": [5.0, 6.0, 8.0]})
    # matrices flat, column-major, as CasADi reshapes them back
    sym = ca.SX.sym("p", layout.size)
    q = layout.symbols(sym)
    back = ca.Function("m", [sym], [ca.reshape(q["m"], 2, 2), q["a"]])(vector)
    np.testing.assert_array_equal(np.asarray(back[0]), m)
    assert float(back[1]) == 7.0
    assert vector[layout.slices["v"]].tolist() == [5.0, 6.0, 8.0]
    with pytest.raises(InputError, match=r"missing \['v'\]"):
        layout.pack({"a": 1.0, "m": m})
    with pytest.raises(InputError, match="'m' has 3 values, the layout 4"):
        layout.pack({"a": 1.0, "m": [1.0, 2.0, 3.0], "v": [0.0] * 3})
    with pytest.raises(InputError, match="'a' is not finite"):
        layout.pack({"a": np.nan, "m": m, "v": [0.0] * 3})
    with pytest.raises(ValueError, match="declared twice"):
        ParameterLayout((("a", 1), ("a", 2)))


def test_rows_take_bounds_that_are_expressions_of_parameters():
    p = ca.SX.sym("p")
    x = ca.SX.sym("x", 2)
    rows = Rows()
    rows.within(-p, x, p)
    rows.at_least(x[0] + x[1], 1.0)
    _, ineq, lower, upper = rows.stacked(ca.SX(0, 1))
    bounds = ca.Function("b", [p], [lower, upper])
    lo, hi = (np.asarray(b).ravel() for b in bounds(0.5))
    np.testing.assert_array_equal(lo, [-0.5, -0.5, 1.0])
    np.testing.assert_array_equal(hi, [0.5, 0.5, np.inf])
    assert ineq.shape == (3, 1)
    # numbers alone keep NumPy bounds (the roll's and the flip's rows)
    numeric = Rows()
    numeric.within(0.0, x, 1.0)
    assert isinstance(numeric.stacked(ca.SX(0, 1))[2], np.ndarray)


def test_the_template_lays_out_its_vectors_as_opti_does(paper_robot):
    """The parameter vector and the initial guess the kept solvers get are what Opti's own
    ``set_value`` and ``set_initial`` of each variable give."""
    problem = build_grasp(paper_robot, load_item("sushi_roll"))
    template = problem.template
    opti = problem.apply()
    np.testing.assert_array_equal(np.asarray(opti.debug.value(opti.p)).ravel(), problem.parameters)
    initial = opti.initial()
    for k, x in enumerate(template.x):
        np.testing.assert_array_equal(
            np.asarray(opti.debug.value(x, initial)).ravel(), problem.x0[template.x_index[k]]
        )


def test_the_kept_solver_and_optis_own_solve_agree(paper_robot):
    """The same grasp solved by the kept nlpsol and by ``Opti.solve`` on the template."""
    options = GraspOptions()
    problem = build_grasp(paper_robot, load_item("cooked_scallop"), options)
    plugin, solver = cold_attempts(options)[0][1]
    kept = problem.template.nlp.solve("ipopt", plugin, solver, x0=problem.x0, p=problem.parameters)
    opti = problem.apply()
    opti.solver("ipopt", plugin, solver)
    solution = opti.solve()
    assert kept.success
    assert kept.iterations == solution.stats()["iter_count"]
    np.testing.assert_allclose(kept.x, np.asarray(solution.value(opti.x)).ravel(), atol=1e-9)


@pytest.mark.slow
def test_a_kept_problem_plans_what_a_fresh_build_plans(planner):
    """Grasps of five items share one built problem; each plan equals the plan of a problem
    built for that item alone, to the solver's tolerance and in as many iterations."""
    robot = planner.robot
    names = ("grape", "sushi_roll", "salmon_sashimi", "shrimp_small", "broccoli")
    kept = {name: planner.grasp(name) for name in names}
    assert len(built_problems(robot)) == 1
    for name in names[1:]:
        fresh = solve_grasp(robot, build_grasp(robot, load_item(name)))
        assert kept[name].solver["iterations"] == fresh.solver["iterations"]
        np.testing.assert_allclose(_lifted_forces(kept[name]), _lifted_forces(fresh), atol=1e-7)
        np.testing.assert_allclose(kept[name].sticks[1].joints, fresh.sticks[1].joints, atol=1e-9)


def test_another_structure_builds_another_problem(planner):
    """A longer lift has more knots: a second problem, kept beside the first."""
    robot = planner.robot
    planner.grasp("grape")
    before = len(built_problems(robot))
    options = GraspOptions(lift_time=1.5)
    plan = planner.grasp("grape", options)
    assert len(built_problems(robot)) == before + 1
    structure = grasp_structure(
        build_scene(robot, load_item("grape"), options), elastic=False, end_load=False
    )
    assert structure in built_problems(robot)
    assert plan.knots == len(structure.kinds)


def test_a_planner_pickles_as_its_robot_and_plans_the_same(planner):
    plan = planner.grasp("grape")
    copy = pickle.loads(pickle.dumps(planner))
    assert copy.robot is not planner.robot
    assert copy.robot.profile == planner.robot.profile
    assert copy.built == 0
    again = copy.grasp("grape")
    np.testing.assert_allclose(_lifted_forces(again), _lifted_forces(plan), atol=1e-9)


def test_a_planner_refuses_what_is_not_an_item(planner):
    with pytest.raises(InputError, match="item must be an Item or an item's name, got int"):
        planner.grasp(3)


def test_the_binding_limit_is_the_largest_relative_slack():
    """Slacks in different units compare as shares of their limits; all below a millionth of
    their limits mean the limits allow a solution."""
    limits = {"sensor torque": 0.125, "damage force": 2.0}
    assert binding_limit({"sensor torque": 0.01, "damage force": 0.1}, limits) == "sensor torque"
    assert binding_limit({"sensor torque": 0.001, "damage force": 0.1}, limits) == "damage force"
    assert binding_limit({"sensor torque": 1e-9, "damage force": 1e-7}, limits) is None


def test_a_primitive_by_name_is_the_same_call(planner):
    """``planner.plan(kind, ...)`` dispatches on the registry: the same plan as the named
    method; an unknown kind or a missing request is refused, naming what is valid."""
    by_name = planner.plan("grasp", "grape", GraspOptions(lift=0.02))
    direct = planner.grasp("grape", GraspOptions(lift=0.02))
    np.testing.assert_allclose(_lifted_forces(by_name), _lifted_forces(direct), atol=1e-12)
    with pytest.raises(InputError, match="unknown primitive 'juggle'"):
        planner.plan("juggle", "grape")
    with pytest.raises(InputError, match=r"a roll needs \['axis'\]"):
        planner.plan("roll", "grape", angle=0.5)
