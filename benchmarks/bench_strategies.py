"""Each grasp strategy's plan time on the persistent planner, against the open-air pinch's.

Run: ``python benchmarks/bench_strategies.py [--repeats 5]``.

Per item and strategy: the median, least and most wall time of ``Planner.grasp`` end to end
(the scene, the refusals, the kept problem's numbers reset, the solve, the plan's assembly and
its re-check), after one call that builds the strategy's problem; and the solver's iterations.
The strategies:

- ``pinch``: the item on the open support;
- ``cradle``: the pinch below a round item's centre (:mod:`hashi_plan.primitives.grasp.
  cradle`: the bisection for its line, then the pinch's solve), ellipsoids only;
- ``container``: the item in a box the sticks must keep clear of, reached from above
  (:mod:`hashi_plan.container`), its inner size the item's footprint across the grasp plus
  room to open, the walls as high as the item;
- ``orthogonal``: the gripper turned a quarter turn, one stick under the item, which rests on
  a rack of two rails 20 mm apart and 25 mm high (:mod:`hashi_plan.rack`);
- ``lift``: the same quarter turn off the same rack, the item resting on the lower stick's
  shaft (the large-object lift); the tuna nigiri, which only it takes, is listed too;
- ``angled``: off the same rack, the pinch at the wrist tilt the planner chooses
  (:mod:`hashi_plan.primitives.grasp.angled`: some twenty plans; its iterations are the
  chosen tilt's).

A strategy the limits refuse prints the binding limit instead. Last, the push
(``Planner.push``, closed form: statics and IK, no solve) of the salmon slice by 30 mm, and
the same turning it 20 degrees on both socks, for
comparison with the grasps' solves.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from hashi_plan.container import Container
from hashi_plan.errors import PlanningError
from hashi_plan.planner import Planner
from hashi_plan.primitives.grasp.options import GraspOptions
from hashi_plan.primitives.push.problem import PushOptions
from hashi_plan.rack import Rack

#: Each item and the box it is taken from in the ``container`` strategy: inner width (across
#: the grasp), depth and wall height [m].
BOXES = {
    "raw_scallop": (0.072, 0.072, 0.020),
    "grape": (0.040, 0.040, 0.030),
    "sushi_roll": (0.056, 0.060, 0.025),
    "cooked_scallop": (0.062, 0.062, 0.020),
    "edamame": (0.034, 0.034, 0.015),
    "broccoli": (0.076, 0.076, 0.030),
    "tuna_nigiri": (0.057, 0.112, 0.040),
}


def _times(call, repeats: int) -> tuple[float, float, float, int]:
    """Median, least and most wall time of ``call`` [ms] and its plan's iterations, after a
    first call that builds the problem."""
    call()
    times, iterations = [], 0
    for _ in range(repeats):
        start = time.perf_counter()
        plan = call()
        times.append(1e3 * (time.perf_counter() - start))
        iterations = plan.solver["iterations"]
    return statistics.median(times), min(times), max(times), iterations


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    planner = Planner()
    rack = Rack(slot=0.020, height=0.025)
    print(f"{'item':<16} {'strategy':<11} {'median':>9} {'range':>16} {'iterations':>11}")
    for item, (width, depth, height) in BOXES.items():
        box = Container(inner=(width, depth), height=height)
        for name, options in (
            ("pinch", GraspOptions()),
            ("cradle", GraspOptions(strategy="cradle")),
            ("container", GraspOptions(container=box)),
            ("orthogonal", GraspOptions(wrist_tilt=0.5 * np.pi, rack=rack)),
            ("lift", GraspOptions(strategy="lift", rack=rack)),
            ("angled", GraspOptions(strategy="angled", rack=rack)),
        ):
            try:
                median, low, high, its = _times(
                    lambda i=item, o=options: planner.grasp(i, o), args.repeats
                )
            except PlanningError as err:
                print(f"{item:<16} {name:<11} refused: the {err.limit} limit")
                continue
            spread = f"{low:.0f}-{high:.0f} ms"
            print(f"{item:<16} {name:<11} {median:>6.0f} ms {spread:>16} {its:>11}")
    turning = PushOptions(turn=np.radians(20.0))
    for name, options in (("push 30 mm", None), ("turn 20 deg", turning)):
        median, low, high, _ = _times(
            lambda o=options: planner.push("salmon_sashimi", 0.030, o), args.repeats
        )
        spread = f"{low:.0f}-{high:.0f} ms"
        print(f"{'salmon_sashimi':<16} {name:<11} {median:>6.0f} ms {spread:>16} {0:>11}")


if __name__ == "__main__":
    main()
