"""Writing files atomically: a temporary file in the target's folder, then a rename, so a
reader never sees a half-written URDF, plan, stream or log. The file gets the permissions any
new file of the user's gets (``0666`` less the umask, typically ``0644``), not the temporary
file's private ``0600``. A path that is not a regular file (``/dev/null``, a named pipe, a
terminal) is written in place: renamed over, it would be replaced by a file."""

from __future__ import annotations

import os
import stat
import tempfile
from pathlib import Path


def _umask() -> int:
    """The process's umask (reading it means setting it: set back at once)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` (UTF-8) atomically; returns the path."""
    target = Path(path)
    if target.exists() and not stat.S_ISREG(target.stat().st_mode):  # a device or a pipe
        with open(target, "w", encoding="utf-8", newline="") as stream:
            stream.write(text)
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as stream:
            stream.write(text)
            os.fchmod(stream.fileno(), 0o666 & ~_umask())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target
