"""``hashi-plan serve``: the planning service on localhost (JSON over HTTP)."""

from __future__ import annotations

import argparse
import sys

from hashi_plan.cli import EXIT, SIMULATION
from hashi_plan.cli.options import add_profile_option, robot_from
from hashi_plan.errors import InputError


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    serve = subparsers.add_parser(
        "serve",
        help="serve plans over HTTP on localhost (for C++ or ROS callers)",
        description="Serve the planner over HTTP: GET /health; POST /plan and POST /feasible "
        "with one request of the batch's form (JSON, schema hashi-request/1). One persistent "
        "planner answers the requests in the order they come. Ctrl-C stops it.",
    )
    serve.add_argument("--port", type=int, default=8765, help="TCP port (default 8765; 0: any)")
    serve.add_argument(
        "--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)"
    )
    add_profile_option(serve)
    serve.set_defaults(func=_run, extensions=SIMULATION)  # it steps MuJoCo


def _run(args: argparse.Namespace) -> int:
    from hashi_plan.planner import Planner
    from hashi_plan.service import PlanningService, make_server

    if not 0 <= args.port <= 65535:
        raise InputError(f"--port must be in [0, 65535], got {args.port}")
    service = PlanningService(Planner(robot_from(args)))
    server = make_server(service, args.host, args.port)
    host, port = server.server_address[:2]
    print(f"serving on http://{host}:{port} (POST /plan, POST /feasible, GET /health)", flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        print("hashi-plan serve: stopped (Ctrl-C)", file=sys.stderr)
        return EXIT["interrupted"]
    finally:
        server.server_close()
        service.close()
    return EXIT["ok"]
