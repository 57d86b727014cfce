"""When the slip signals the issue names would fire, against when the closed loop's own
(the carried load's deficit) does and when the item is lost.

Run: ``python benchmarks/slip_signals.py --item NAME [--n N] [--seed S]``.

It runs the paper's transport closed-loop on ``n`` drawn worlds (``hashi-plan trials``'
draws) and, per period from :data:`SETTLED` after the lift (the lift-off's transients ring
every draw's readings), finds the first period where each signal passes its threshold:

- **deficit**: the controller's carried-load deficit past :data:`SLIP_DEFICIT` (what the
  loop acts on);
- **high frequency**: the root mean square of the 1 kHz readings' second difference over
  the period, the torque channels of both sensors, in counts: white noise of the sensors'
  half count and the rounding reads :math:`\\sqrt 6 \\sqrt{0.5^2 + 1/12}` = 1.41 counts;
  the threshold is :data:`HF_FLOORS` times that. (The readings are drawn through the
  sensors' chain here with a seed of their own: the same statistics as the loop's.)
- **trend**: the friction use's least-squares slope over the last :data:`TREND_PERIODS`
  periods past :data:`TREND_SLOPE` per second.

It prints each draw's fate and each signal's first time from the drop [ms] (negative: before
it), and how many held draws each signal fired on (false alarms). A measurement tool for
the design record (``docs/control.md``), not a test.
"""

from __future__ import annotations

import argparse

import numpy as np

from hashi_plan.control.loop import squeeze_ceiling
from hashi_plan.control.sensor import SensorModel
from hashi_plan.control.squeeze import SLIP_DEFICIT
from hashi_plan.execute.stream import build_stream
from hashi_plan.items import load_item
from hashi_plan.planner import Planner
from hashi_plan.trials.closed import closed_loop_run
from hashi_plan.trials.draws import draw_trials
from hashi_plan.trials.run import PROTOCOLS
from hashi_plan.trials.trial import judge

#: From how long after the lift the signals are watched [s].
SETTLED = 0.2
#: The high-frequency threshold, in multiples of white noise's [1].
HF_FLOORS = 3.0
#: The trend's window [periods] and threshold [1/s].
TREND_PERIODS, TREND_SLOPE = 10, 1.0
#: White noise's root mean square second difference, in counts.
HF_FLOOR = np.sqrt(6.0) * np.hypot(0.5, np.sqrt(1.0 / 12.0))


def high_frequency(sensor: SensorModel, times, wrenches, seed: int) -> np.ndarray:
    """Per 10 ms period, the larger sensor's RMS second difference of its torque counts."""
    per_stick = []
    for stick in (0, 1):
        _, readings = sensor.read(times, wrenches[:, stick, :], seed=(seed, stick))
        counts = readings / sensor.resolution
        periods = len(counts) // 10
        blocks = counts[: 10 * periods].reshape(periods, 10, 6)[:, :, 3:]
        rms = np.sqrt(np.mean(np.diff(blocks, 2, axis=1) ** 2, axis=1))
        per_stick.append(rms.max(axis=1))
    return np.maximum(*per_stick)


def trend(t: np.ndarray, use: np.ndarray) -> np.ndarray:
    """The friction use's least-squares slope over the last periods [1/s]."""
    slope = np.zeros_like(use)
    for k in range(TREND_PERIODS, len(use)):
        window = use[k - TREND_PERIODS : k]
        if np.all(np.isfinite(window)):
            slope[k] = np.polyfit(t[k - TREND_PERIODS : k], window, 1)[0]
    return slope


def first(times: np.ndarray, fired: np.ndarray, since: float) -> float | None:
    """The first time at or past ``since`` where ``fired`` [s], or ``None``."""
    hits = np.flatnonzero(fired & (times >= since))
    return float(times[hits[0]]) if len(hits) else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--item", required=True)
    parser.add_argument("--n", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    planner, item = Planner(), load_item(args.item)
    options = PROTOCOLS["transport"]
    plan = planner.grasp(item, options)
    stream = build_stream(planner.robot, plan, 100.0)
    ceiling = squeeze_ceiling(planner.robot, item, options)
    sensor = SensorModel()
    alarms = {"deficit": 0, "high frequency": 0, "trend": 0}
    for index, draw in enumerate(draw_trials(args.n, args.seed)):
        run = closed_loop_run(planner.robot, plan, stream, draw, ceiling=ceiling, sensor=sensor)
        sim, trace = run.sim, run.trace
        result = judge(plan, draw, sim.times, sim.item_positions, sim.squeeze, sim.wrenches,
                       sensor, run.loop_ms)  # fmt: skip
        since = trace.t[0] + SETTLED
        hf = high_frequency(sensor, sim.times, sim.wrenches, draw.seed)
        hf_t = np.arange(len(hf)) * 0.01
        use = trace.friction_use.max(axis=1)
        fired = {
            "deficit": first(trace.t, trace.deficit > SLIP_DEFICIT, since),
            "high frequency": first(hf_t, hf > HF_FLOORS * HF_FLOOR, since),
            "trend": first(trace.t, trend(trace.t, use) > TREND_SLOPE, since),
        }
        if result.held:
            for name, at in fired.items():
                alarms[name] += at is not None
            print(f"{index:3d} held", flush=True)
            continue
        lead = "  ".join(
            f"{name} {'never' if at is None else f'{1e3 * (at - result.dropped_at):+.0f} ms'}"
            for name, at in fired.items()
        )
        print(f"{index:3d} dropped at {result.dropped_at:.2f} s ({result.dropped_phase}): {lead}")
    print("false alarms on held draws: " + ", ".join(f"{k} {v}" for k, v in alarms.items()))


if __name__ == "__main__":
    main()
