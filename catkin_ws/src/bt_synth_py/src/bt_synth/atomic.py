"""Atomic file writes: a temporary file in the target's directory, then `os.replace`.

Everything the tools write for a person or another program (trees, reports,
campaign records, plots) goes through here, so a reader sees either the old
file or the new one, never a half-written one, and an interrupted or killed
writer leaves no partial file behind under the real name. The new file gets
the mode of the file it replaces, or the usual umask-derived mode.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def write_bytes_atomic(path: str | Path, data: bytes) -> None:
    """Write `data` to `path` atomically (see the module docstring)."""
    target = Path(path)
    directory = target.parent if str(target.parent) else Path(".")
    if target.exists():
        mode = target.stat().st_mode & 0o777
    else:
        umask = os.umask(0)
        os.umask(umask)
        mode = 0o666 & ~umask
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=directory)
    except OSError as err:
        raise OSError(err.errno, f"cannot write into {directory}: {err.strerror}", str(target)) from None
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp_name, mode)
        os.replace(tmp_name, target)
    except BaseException:
        if os.path.exists(tmp_name):
            os.unlink(tmp_name)
        raise


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write `text` as UTF-8 with "\\n" line ends to `path` atomically."""
    write_bytes_atomic(path, text.encode("utf-8"))
