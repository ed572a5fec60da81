"""Files written in one step: a reader sees the old file or the whole new one."""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path


def save_atomically(path: Path, write: Callable[[Path], object]) -> Path:
    """``write`` a file (or a folder) at a temp path beside ``path``, then move it there in
    one step: a reader sees the old ``path`` or the whole new one, never part of it (a
    folder already at ``path`` is moved aside first, so for that moment there is none). The
    temp path is removed if ``write`` fails."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    target = tmp / path.name
    try:
        write(target)
        if target.is_file():
            with target.open("rb") as f:
                os.fsync(f.fileno())  # on disk before the rename makes it the checkpoint
        elif path.is_dir():
            os.replace(path, tmp / ".replaced")  # a rename cannot replace a full folder
        os.replace(target, path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    with contextlib.suppress(OSError):  # the rename itself on disk (POSIX)
        directory = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(directory)
        finally:
            os.close(directory)
    return path
