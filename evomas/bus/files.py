"""Files that readers may open at any moment: written whole or not at all; and the disk they
are written to."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

MIN_FREE_BYTES = 1 << 20  # below this a run's logs and recording parts would be cut short


def write_atomic(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file and a rename, so that a reader sees
    the old file or the new one, never half of it (nor the half-written temporary file)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def disk_full(folder: Path) -> str | None:
    """One line saying that the disk of ``folder`` (or of its nearest existing parent) has less
    than :data:`MIN_FREE_BYTES` free; None while it has enough."""
    folder = Path(folder).absolute()
    while not folder.exists():
        folder = folder.parent
    free = shutil.disk_usage(folder).free
    if free >= MIN_FREE_BYTES:
        return None
    return f"the disk of {folder} is full ({free >> 10} KiB free, a run needs {MIN_FREE_BYTES >> 10} KiB)"
