"""Regenerate the README's pictures: a playback frame and the plot of a simulated run.

    python notebooks/readme_figures.py [OUTPUT_FOLDER]   # default: notebooks/figures

Runs the main demo (grape_lift on the sim backend) through the command line, then draws its
log: ``hashi-plan play --png`` (headless Chromium) and ``hashi-plan plot``. Exits non-zero if
any step fails.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from hashi_plan.cli import main


def make_figures(folder: Path) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as scratch:
        log = Path(scratch) / "grape_lift.json"
        steps = [
            ["run", "grape_lift", "--log", str(log)],
            ["play", str(log), "--png", str(folder / "playback.png"), "--at", "2.0"],
            ["plot", str(log), "-o", str(folder / "plot.png")],
        ]
        for step in steps:
            if main(step) != 0:
                raise SystemExit(f"hashi-plan {' '.join(step)} failed")
    return [folder / "playback.png", folder / "plot.png"]


if __name__ == "__main__":
    default = Path(__file__).resolve().parent / "figures"
    for path in make_figures(Path(sys.argv[1]) if len(sys.argv) > 1 else default):
        print(path)
