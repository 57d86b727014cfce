"""A picture of a playback page: headless Chromium renders an HTML file to PNG.

Debian's ``chromium`` package (``/usr/bin/chromium``) with software WebGL (SwiftShader); the
flags keep it off the network (no background services, no first-run tasks) and in a throwaway
profile.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

from hashi_plan.errors import BrowserError

FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)


def find_chromium() -> str | None:
    """Path of a Chromium executable, or ``None``."""
    return shutil.which("chromium") or shutil.which("chromium-browser")


def screenshot_html(
    html: str | Path, png: str | Path, *, size: tuple[int, int] = (1000, 700), wait: float = 1.5
) -> Path:
    """Render ``html`` to ``png`` after ``wait`` seconds of (virtual) page time.

    Raises:
        BrowserError: Chromium is missing or did not write the picture.
    """
    browser = find_chromium()
    if browser is None:
        raise BrowserError(
            "no chromium found: install Debian's chromium (apt-get install chromium)"
        )
    png = Path(png).resolve()
    with tempfile.TemporaryDirectory() as profile:
        partial = png.with_name(f".{png.name}.partial.png")
        result = subprocess.run(
            [
                browser,
                *FLAGS,
                f"--user-data-dir={profile}",
                f"--window-size={size[0]},{size[1]}",
                f"--virtual-time-budget={round(wait * 1000)}",
                f"--screenshot={partial}",
                Path(html).resolve().as_uri(),
            ],
            capture_output=True,
            timeout=120,
            check=False,
        )
        if result.returncode != 0 or not partial.exists():
            partial.unlink(missing_ok=True)
            tail = result.stderr.decode(errors="replace").strip().splitlines()[-3:]
            raise BrowserError(f"chromium could not render {html}: {' / '.join(tail)}")
        partial.replace(png)  # whole pictures only
    return png
