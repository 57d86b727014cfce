"""The grasp problem's solver settings: cold starts, their fallback, and warm starts.

:func:`~hashi_plan.primitives.grasp.solve.solve_grasp` tries :func:`cold_attempts` in order from the
planner's own guess, and :func:`warm_solver_options` first when a previous plan's primal and
dual values seed it. Each returns CasADi plugin options and solver options, as
``Opti.solver`` takes them.
"""

from __future__ import annotations

from hashi_plan.primitives.grasp.options import GraspOptions


def solver_options(options: GraspOptions) -> tuple[dict, dict]:
    """CasADi plugin options and solver options for ``options.solver``."""
    if options.solver == "fatrop":
        return (
            {
                "expand": True,
                "structure_detection": "auto",
                "print_time": False,
                "fatrop": {
                    "print_level": 0,
                    "max_iter": options.max_iterations,
                    "constr_viol_tol": 1e-10,
                    "tol": 1e-8,
                },
            },
            {},
        )
    return (
        # simple bounds on variables go to IPOPT as bounds, not constraint rows
        {"expand": True, "print_time": False, "detect_simple_bounds": True},
        {
            "print_level": 0,
            "sb": "yes",
            "max_iter": options.max_iterations,
            "constr_viol_tol": 1e-10,
            "tol": 1e-8,
            # IPOPT's adaptive barrier update (its quality-function oracle) with bound
            # multipliers started at mu: 15-19 iterations cold on the grape, sushi roll,
            # cooked scallop, salmon sashimi, small shrimp, potsticker and a silicone block,
            # where the monotone update takes 21-23, to objectives lower by 2e-7
            "mu_strategy": "adaptive",
            "bound_mult_init_method": "mu-based",
        },
    )


#: The label of the solve :func:`cold_attempts` falls back on.
SAFEGUARDED = "cold (line search)"
#: Iterations the predictor-corrector attempt may take before the fallback gets its turn:
#: it converges in 10-14 on every item, and one that has not by 100 is lost.
PREDICTOR_CORRECTOR_ITERATIONS = 100


def cold_attempts(options: GraspOptions) -> list[tuple[str, tuple[dict, dict]]]:
    """The solves to try, in order, from a start with no duals: ``(label, (plugin, solver))``.

    For IPOPT, first Mehrotra's predictor-corrector method on :func:`solver_options` (one
    factorisation per iteration serves a predictor and a corrector step, with no line
    search), then, should that fail, :func:`solver_options` themselves, whose line search and
    barrier safeguards converge from further away. The predictor-corrector reaches the same
    optima (objectives equal to 1e-7) in fewer iterations on every item the planner grasps:
    11-13 instead of 13-31 for the grasp and lift, 10-14 instead of 13-19 with transport.
    Without a line search it has no global convergence guarantee on a nonconvex problem,
    hence the fallback. FATROP has one attempt, :func:`solver_options`.
    """
    plugin, solver = solver_options(options)
    if options.solver == "fatrop":
        return [("cold", (plugin, solver))]
    return [
        (
            "cold",
            (
                plugin,
                {
                    **solver,
                    "mehrotra_algorithm": "yes",
                    "max_iter": min(options.max_iterations, PREDICTOR_CORRECTOR_ITERATIONS),
                },
            ),
        ),
        (SAFEGUARDED, (plugin, solver)),
    ]


#: Where a start from a previous solution puts the barrier parameter, and how far it lets
#: the seed sit from its bounds, per solver. The seed is (near) optimal: a barrier of 1e-6 and
#: IPOPT's default slack pushes (1e-3) move it back into the interior and re-trace the path.
#: IPOPT's seeds come from the predictor-corrector (:func:`cold_attempts`): from its
#: solution IPOPT takes 1-2 iterations at 1e-10 to re-solve the same grasp and 2 for the item
#: 10 % heavier, on the grape, sushi roll, cooked scallop, salmon sashimi, small shrimp,
#: broccoli, potsticker and a silicone block (the edamame's heavier twin takes 4), and 1-2
#: and 2 with transport. At 1e-9 those take up to 6, at 1e-11 up to 5 for the heavier item.
#: FATROP, which has no warm-start switch, takes 38 from the grape's own solution with its
#: defaults (as many as cold), 2 at 1e-9, and 6 for the heavier grape.
WARM_BARRIER = {"ipopt": 1e-10, "fatrop": 1e-9}


def warm_solver_options(options: GraspOptions) -> tuple[dict, dict]:
    """:func:`solver_options` for a start from a previous solution's primal and dual values.

    IPOPT uses supplied duals only with ``warm_start_init_point``; both solvers start at their
    barrier parameter in :data:`WARM_BARRIER` and keep the seed where it is (bound pushes and
    fractions of the same size). A seed far from the new optimum may fail this way:
    :func:`~hashi_plan.primitives.grasp.solve.solve_grasp` then solves cold.
    """
    plugin, solver = solver_options(options)
    if options.solver == "fatrop":
        barrier = WARM_BARRIER["fatrop"]
        fatrop = {**plugin["fatrop"], "mu_init": barrier, "bound_push": barrier}
        return {**plugin, "fatrop": fatrop}, solver
    barrier = WARM_BARRIER["ipopt"]
    tight = {
        f"warm_start_{name}": barrier
        for name in (
            "bound_push",
            "bound_frac",
            "slack_bound_push",
            "slack_bound_frac",
            "mult_bound_push",
        )
    }
    # MUMPS's analysis (its fill-reducing ordering) runs once per solve: in a solve of one or
    # two iterations it dominates, and AMD computes its ordering fastest. The transport's warm
    # solve took 205 ms with MUMPS's own choice of ordering and takes 86 ms with AMD; over a
    # cold solve's twenty factorisations AMD's larger fill costs more than its analysis saves
    # (1.23 s against 1.43 s), so cold solves keep MUMPS's choice.
    return plugin, {
        **solver,
        "warm_start_init_point": "yes",
        # at the seed's barrier: an adaptive update would first raise it (2 iterations, not 1)
        "mu_strategy": "monotone",
        "mu_init": barrier,
        **tight,
        "mumps_pivot_order": 0,
    }
