"""Execution figures: trajectory IK throughput, sim real-time factor, bus latency.

Run: ``python benchmarks/bench_execute.py [--repeats 5]``. Medians of repeats, this machine.

- IK: both methods on the tips of a 2 s plan resampled at 100 Hz (200 samples, two sticks).
- Sim: simulated seconds per wall-clock second of the sim backend on a grasp plan (target 10).
- Bus: wall-clock time of one group sync write (six servos, 12 bytes each) and of one group
  sync read (66 bytes each) through dynamixel_sdk to the emulator on a pseudo-terminal.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from scipy.spatial.transform import Rotation

import hashi_plan
from hashi_plan.execute import XC330Emulator, build_stream
from hashi_plan.ik import solve_mink_ik, trajectory_ik
from hashi_plan.items import load_item
from hashi_plan.primitives.grasp.solve import plan_grasp
from hashi_plan.sim.run import execute_stream_sim


def median(fn, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    robot = hashi_plan.load_robot()
    plan = plan_grasp(robot, load_item("grape"))
    t = np.arange(0.0, 2.0, 0.01)
    r_wg = Rotation.from_quat(plan.base_quaternion, scalar_first=True).as_matrix()
    tips_g = [np.einsum("kji,kj->ki", r_wg, s.tip - plan.base_position) for s in plan.sticks]
    tips = np.stack(
        [np.column_stack([np.interp(t, plan.t, tip[:, i]) for i in range(3)]) for tip in tips_g],
        axis=1,
    )
    n = len(t)
    closed = median(lambda: trajectory_ik(robot, tips), args.repeats)
    mink = median(lambda: solve_mink_ik(robot, tips), max(1, args.repeats // 2))
    start = trajectory_ik(robot, tips[:1])[0]
    tracking = median(
        lambda: solve_mink_ik(robot, tips, rate=100.0, initial_joints=start),
        max(1, args.repeats // 2),
    )
    print(f"trajectory IK, {n} samples x 2 sticks (2 s at 100 Hz), median [samples/s]")
    print(f"  closed form {n / closed:12.0f}   ({closed * 1e3:.2f} ms)")
    print(f"  mink (daqp) {n / mink:12.0f}   ({mink * 1e3:.1f} ms, converged per sample)")
    print(
        f"  mink tracking {n / tracking:10.0f}   ({tracking * 1e3:.1f} ms, 100 Hz, a step a sample)"
    )

    stream = build_stream(robot, plan)
    run = [None]

    def sim():
        run[0] = execute_stream_sim(robot, plan, stream)

    elapsed = median(sim, max(1, args.repeats // 2))
    simulated = run[0].times[-1] - run[0].times[0]
    print(
        f"sim backend: {simulated:.2f} s simulated in {elapsed:.2f} s: real-time factor "
        f"{simulated / elapsed:.1f} (target 10), step {run[0].timestep * 1e3:g} ms"
    )

    from dynamixel_sdk import GroupSyncRead, GroupSyncWrite, PacketHandler, PortHandler

    layout = {s.id: s.model for s in robot.servos.servos}
    with XC330Emulator(layout) as emulator:
        port, sdk = PortHandler(emulator.port), PacketHandler(2.0)
        port.openPort()
        port.setBaudRate(1_000_000)
        writer = GroupSyncWrite(port, sdk, 108, 12)
        reader = GroupSyncRead(port, sdk, 70, 66)
        for servo_id in layout:
            writer.addParam(servo_id, [0] * 8 + list((2048).to_bytes(4, "little")))
            reader.addParam(servo_id)
        write = median(writer.txPacket, 200)
        read = median(reader.txRxPacket, 200)
        port.closePort()
    print(
        f"bus (emulator on a pty): sync write {write * 1e3:.3f} ms, sync read {read * 1e3:.3f} ms "
        "per call (a real bus adds the wire time: about 0.6 ms for both at 1 Mbps)"
    )


if __name__ == "__main__":
    main()
