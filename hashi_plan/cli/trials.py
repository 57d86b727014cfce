"""``hashi-plan trials``: the paper's protocols in MuJoCo on items drawn around the belief."""

from __future__ import annotations

import argparse
import json
import sys

from hashi_plan.cli import EXIT, SIMULATION
from hashi_plan.cli.options import add_profile_option, robot_from


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    from hashi_plan.trials.run import CONTROLLERS
    from hashi_plan.trials.trial import PROTOCOLS

    trials = subparsers.add_parser(
        "trials",
        help="run a protocol in MuJoCo on items drawn around the planner's belief",
        description="Plan the protocol once from the item file (the belief), then run it in "
        "MuJoCo N times on items whose friction (x0.4-1.3), mass (x0.8-1.2) and contact "
        "stiffness (x0.5-1.5) are drawn around it, resting up to 3 mm and 10 degrees off; "
        "count what held, dropped (when, which phase), was damaged or overloaded a sensor. "
        "--controller closed puts the squeeze controller in the loop (the F/T sensors read "
        "at 1 kHz; more squeeze when the grasp slips, within the damage force and the "
        "sensors' range); --controller replan adds re-planning the rest of the motion when "
        "the loop's estimates of the item's mass or friction move the belief.",
    )
    trials.add_argument("--item", required=True, help="item name (scenarios/items/) or file")
    trials.add_argument("--protocol", choices=sorted(PROTOCOLS), default="lift")
    trials.add_argument("--controller", choices=CONTROLLERS, default="open")
    trials.add_argument("--n", type=int, default=20, help="number of trials (default 20)")
    trials.add_argument("--seed", type=int, default=0, help="seed of the draws (default 0)")
    trials.add_argument("--workers", type=int, default=1, help="processes (default 1)")
    trials.add_argument("--json", action="store_true", help="print one JSON object")
    trials.add_argument(
        "--strategy",
        choices=("pinch", "cradle", "orthogonal", "lift", "auto"),
        default="pinch",
        help="the grasp's strategy (cradle: the pinch below a round item's centre; "
        "orthogonal and lift need --rack; lift runs open-loop only)",
    )
    trials.add_argument(
        "--rack", metavar="SLOT,HEIGHT", help="the item rests on a rack [mm], as for plan grasp"
    )
    add_profile_option(trials)
    trials.set_defaults(func=_run, extensions=SIMULATION)  # it steps MuJoCo


def _run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from hashi_plan.cli.plan import parse_rack
    from hashi_plan.items import load_item
    from hashi_plan.planner import Planner
    from hashi_plan.trials.draws import draw_trials
    from hashi_plan.trials.run import run_trials

    draw_trials(args.n, args.seed)  # bad --n or --seed: one line, before anything is planned
    rack = None if args.rack is None else parse_rack(args.rack)
    item = load_item(args.item)
    planner = Planner(robot_from(args))
    with tqdm(total=args.n, unit="trial", disable=None, leave=False) as bar:
        try:
            summary = run_trials(
                planner,
                item,
                args.protocol,
                n=args.n,
                seed=args.seed,
                controller=args.controller,
                workers=args.workers,
                progress=bar.update,
                strategy=args.strategy,
                rack=rack,
            )
        except KeyboardInterrupt:
            print("hashi-plan trials: interrupted (Ctrl-C)", file=sys.stderr)
            return EXIT["interrupted"]
    record = summary.to_record()
    if args.json:
        print(json.dumps(record))
        return EXIT["ok"]
    print(
        f"{record['item']}, {record['protocol']}, {record['controller']} loop: "
        f"{record['n']} trials (seed {record['seed']})"
    )
    for key in ("held", "dropped", "damaged", "sensor_over"):
        print(f"  {key:<12} {record[key]:>4}")
    print(
        f"  holdable     {record['holdable']:>4}  (a squeeze within the range holds the true "
        f"item; {record['held_of_holdable']} of them held)"
    )
    if record["dropped_by_phase"]:
        phases = ", ".join(f"{phase} {n}" for phase, n in record["dropped_by_phase"].items())
        print(f"  dropped in: {phases}")
    print(
        f"  peak squeeze {record['peak_squeeze_mean']:.3f} N mean (the plan's "
        f"{record['plan_squeeze']:.3f} N)"
    )
    if record["replans"]:
        print(f"  re-plans     {record['replans']:>4}  ({record['replans_followed']} followed)")
    if record["loop_ms_p50"] is not None:
        print(
            f"  controller {record['loop_ms_p50']:.2f} ms a period p50, "
            f"{record['loop_ms_p99']:.2f} ms p99"
        )
    return EXIT["ok"]
