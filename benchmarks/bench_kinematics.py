"""Throughput of the vectorised closed-form IK and FK, one core.

Run: ``python benchmarks/bench_kinematics.py [--repeats 7]``. Prints the median over repeats of
points per second for N = 1e5 and 1e6 random reachable tips (and their joints), per stick
kinematics call. BLAS threads are pinned to one before numpy loads; the elementwise numpy
kernels used here are single-threaded anyway.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

import hashi_plan  # noqa: E402

TARGET = 2e6  # points per second, the target for each of IK and FK


def _median_rate(fn, arg, n: int, repeats: int) -> float:
    fn(arg)  # warm up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn(arg)
        times.append(time.perf_counter() - start)
    return n / statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    robot = hashi_plan.load_robot()
    kin = robot.sticks[0]
    lc = robot.geometry.stick_length
    rng = np.random.default_rng(0)
    print(f"closed-form kinematics throughput, profile {robot.profile!r}, median of {args.repeats}")
    print(f"{'N':>10} {'IK [pts/s]':>14} {'FK [pts/s]':>14} {'Jacobian [pts/s]':>18}")
    for n in (100_000, 1_000_000):
        tips = rng.uniform([-0.03, -0.03, lc + 0.01], [0.03, 0.03, lc + 0.02], size=(n, 3))
        joints = kin.ik(tips)
        ik = _median_rate(kin.ik, tips, n, args.repeats)
        fk = _median_rate(kin.fk, joints, n, args.repeats)
        jac = _median_rate(kin.jacobian, joints, n, args.repeats)
        flag = "" if min(ik, fk) >= TARGET else "   (below the 2e6 target)"
        print(f"{n:>10.0e} {ik:>14.3e} {fk:>14.3e} {jac:>18.3e}{flag}")


if __name__ == "__main__":
    main()
