"""Plots of a plan against its limits, and of an execution log against its plan (matplotlib).

:func:`plot_plan` draws eight panels over time, each quantity beside the limit it must respect:

1. contact normal force per stick, and the item's damage force;
2. friction-cone use per stick, ``|f_t| / (mu f_n)``, and its ceiling ``1 / friction_margin``;
3. sensor force components against +-``sensor_force``;
4. sensor torque components against +-``sensor_torque``;
5. servo angles (pitch, yaw) against their ranges, and platform travel against its range;
6. servo speeds (the largest horn speed, the platform speed) against their limits;
7. the item's height above its start; 8. its rotation from its start orientation.

With a log, the executed values are overlaid dashed: joints from the read-back ticks, and from
the sim the F/T readings and the item's pose; with a closed-loop log, also the loop's
estimated normal forces and friction use (dash-dotted) and its squeeze target. Units at this
human-facing edge: mm, degrees, mN m. matplotlib is imported here only, with the Agg backend
unless one is already chosen.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from hashi_plan.plan.schema import Plan
from hashi_plan.robot.model import Robot

STICK_COLORS = ("tab:blue", "tab:orange")
LIMIT_STYLE = {"color": "tab:red", "linestyle": ":", "linewidth": 1.2}


def plot_plan(plan: Plan, log=None, robot: Robot | None = None):
    """The eight-panel figure of ``plan`` (and of ``log``, an ExecutionLog, overlaid).

    Args:
        plan: the plan.
        log: optional execution log of that plan.
        robot: needed with ``log`` to decode its ticks (default: the plan's profile).

    Returns:
        The matplotlib ``Figure``; each limit line is labelled, each axis titled.
    """
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 2, figsize=(12, 13), sharex=True, layout="constrained")
    names = ("normal", "cone", "force", "torque", "joints", "speed", "height", "rotation")
    ax = dict(zip(names, axes.ravel(), strict=True))
    t, limits, item = plan.t, plan.limits, plan.item
    mu = item["friction"]
    travel = ax["joints"].twinx()  # platform travel on its own scale
    for k, stick in enumerate(plan.sticks):
        color = STICK_COLORS[k]
        fn = np.einsum("ki,ki->k", stick.contact_force, stick.contact_normal)
        ft = np.linalg.norm(stick.contact_force - fn[:, None] * stick.contact_normal, axis=1)
        ax["normal"].plot(t, fn, color=color, label=f"stick {k} normal force")
        use = np.where(fn > 1e-9, ft / (mu * np.maximum(fn, 1e-12)), np.nan)
        ax["cone"].plot(t, use, color=color, label=f"stick {k}")
        wrench = stick.sensor_wrench
        for axis, style in zip(range(3), ("-", "--", "-."), strict=True):
            name = "xyz"[axis]
            ax["force"].plot(
                t, wrench[:, axis], color=color, linestyle=style, label=f"s{k} F{name}"
            )
            ax["torque"].plot(
                t, wrench[:, 3 + axis] * 1e3, color=color, linestyle=style, label=f"s{k} T{name}"
            )
        ax["joints"].plot(t, np.degrees(stick.joints[:, 1]), color=color, label=f"s{k} pitch")
        ax["joints"].plot(
            t, np.degrees(stick.joints[:, 2]), color=color, linestyle="--", label=f"s{k} yaw"
        )
        travel.plot(t, stick.joints[:, 0] * 1e3, color=color, alpha=0.4, label=f"s{k} travel")
        rates = np.abs(np.diff(stick.joints, axis=0) / np.diff(t)[:, None])
        middle = 0.5 * (t[1:] + t[:-1])
        ax["speed"].plot(
            middle, np.degrees(rates[:, 1:].max(axis=1)), color=color, label=f"s{k} horns"
        )
        ax["speed"].plot(
            middle, rates[:, 0] * 1e3, color=color, linestyle="--", label=f"s{k} platform [mm/s]"
        )
    ax["normal"].axhline(item["damage_force"], label="damage force", **LIMIT_STYLE)
    ax["cone"].axhline(1.0 / limits["friction_margin"], label="1 / friction margin", **LIMIT_STYLE)
    for sign in (1, -1):
        ax["force"].axhline(
            sign * limits["sensor_force"], label="sensor limit" if sign > 0 else None, **LIMIT_STYLE
        )
        ax["torque"].axhline(
            sign * limits["sensor_torque"] * 1e3,
            label="sensor limit" if sign > 0 else None,
            **LIMIT_STYLE,
        )
        # a plan past the measuring range (sensor_limit "proof"): where the readings saturate
        span = limits.get("sensor_torque_range", limits["sensor_torque"])
        if span < limits["sensor_torque"]:
            ax["torque"].axhline(
                sign * span * 1e3,
                label="measuring range" if sign > 0 else None,
                **{**LIMIT_STYLE, "linestyle": "-.", "color": "tab:gray"},
            )
    pitch_range = np.degrees(np.asarray(limits["pitch"][0]))
    for bound, label in zip(pitch_range, ("servo range", None), strict=True):
        ax["joints"].axhline(bound, label=label, **LIMIT_STYLE)
    ax["speed"].axhline(np.degrees(limits["horn_speed"]), label="horn speed limit", **LIMIT_STYLE)
    ax["speed"].axhline(
        limits["platform_speed"] * 1e3,
        label="platform speed limit [mm/s]",
        **{**LIMIT_STYLE, "linestyle": "-."},
    )
    travel.set_ylabel("platform travel [mm]")
    travel.set_ylim(-1.0, 1e3 * np.asarray(limits["travel"][0])[1] + 1.0)

    height = (plan.object_position[:, 2] - plan.object_position[0, 2]) * 1e3
    ax["height"].plot(t, height, color="tab:green", label="height")
    rotation = Rotation.from_quat(plan.object_quaternion, scalar_first=True)
    turned = np.degrees((rotation * rotation[0].inv()).magnitude())
    ax["rotation"].plot(t, turned, color="tab:purple", label="rotation")

    if log is not None:
        _overlay(ax, plan, log, robot)

    titles = {
        "normal": ("contact normal force", "[N]"),
        "cone": ("friction cone use |f_t| / (mu f_n)", "[-]"),
        "force": ("sensor force", "[N]"),
        "torque": ("sensor torque", "[mN m]"),
        "joints": ("servo angles (platform travel: right axis, faint)", "[deg]"),
        "speed": ("servo speeds", "[deg/s], [mm/s]"),
        "height": ("item height above its start", "[mm]"),
        "rotation": ("item rotation from its start orientation", "[deg]"),
    }
    for key, (title, unit) in titles.items():
        ax[key].set_title(title)
        ax[key].set_ylabel(unit)
        ax[key].legend(fontsize=7, loc="upper left", ncol=2)
        ax[key].grid(alpha=0.3)
    for bottom in axes[-1]:
        bottom.set_xlabel("t [s]")
    name = item.get("name", "item")
    fig.suptitle(
        f"{plan.kind} of {name}" + (f" ({log.backend} run overlaid, dashed)" if log else "")
    )
    return fig


def _overlay(ax, plan: Plan, log, robot: Robot | None) -> None:
    if robot is None:
        from hashi_plan.robot.model import load_robot

        robot = load_robot(plan.geometry.get("profile"))
    executed = log.executed_joints(robot)
    t = log.t[: len(executed)]
    for k in (0, 1):
        color = STICK_COLORS[k]
        ax["joints"].plot(
            t,
            np.degrees(executed[:, k, 1]),
            color=color,
            linestyle=(0, (1, 1)),
            label=f"s{k} pitch run",
        )
        if log.wrench is not None:
            ax["force"].plot(
                log.t, log.wrench[:, k, 2], color=color, linestyle=(0, (1, 1)), label=f"s{k} Fz run"
            )
            ax["torque"].plot(
                log.t,
                log.wrench[:, k, 3] * 1e3,
                color=color,
                linestyle=(0, (1, 1)),
                label=f"s{k} Tx run",
            )
    if log.control is not None:
        _overlay_control(ax, log.control)
    if log.item_position is not None:
        height = (log.item_position[:, 2] - plan.object_position[0, 2]) * 1e3
        ax["height"].plot(
            log.t, height, color="tab:green", linestyle=(0, (1, 1)), label="height run"
        )
        rotation = Rotation.from_quat(log.item_quaternion, scalar_first=True)
        start = Rotation.from_quat(plan.object_quaternion[0], scalar_first=True)
        ax["rotation"].plot(
            log.t,
            np.degrees((rotation * start.inv()).magnitude()),
            color="tab:purple",
            linestyle=(0, (1, 1)),
            label="rotation run",
        )


def _overlay_control(ax, trace) -> None:
    """A closed-loop run's trace: each contact's estimated normal force and the commanded
    squeeze target over the plan's normal forces, with a line at each re-plan; the estimated
    friction use over the plan's."""
    for k in (0, 1):
        color = STICK_COLORS[k]
        ax["normal"].plot(
            trace.t, trace.normal_force[:, k], color=color, linestyle=(0, (3, 1, 1, 1)),
            label=f"stick {k} estimated",
        )  # fmt: skip
        use = np.where(np.isfinite(trace.friction_use[:, k]), trace.friction_use[:, k], np.nan)
        ax["cone"].plot(
            trace.t, use, color=color, linestyle=(0, (3, 1, 1, 1)), label=f"stick {k} estimated"
        )
    ax["normal"].step(
        trace.t, trace.target, where="post", color="black", linewidth=1.0,
        label="squeeze target (closed loop)",
    )  # fmt: skip
    # each re-plan: where the loop followed it, or where it asked for one that was refused
    labelled = set()
    for replan in trace.replans:
        followed = replan.applied is not None
        label = "re-plan followed" if followed else "re-plan refused"
        ax["normal"].axvline(
            replan.applied if followed else replan.requested,
            color="tab:gray", linestyle="--" if followed else ":", linewidth=1.0,
            label=None if label in labelled else label,
        )  # fmt: skip
        labelled.add(label)


def save_figure(fig, path: str | Path) -> Path:
    """Write ``fig`` atomically (format from the suffix: .png, .svg, .pdf)."""
    import os
    import tempfile

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(
        dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix
    )
    os.close(handle)
    try:
        fig.savefig(temporary, dpi=120)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path
