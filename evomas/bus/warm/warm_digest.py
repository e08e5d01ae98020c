"""What a warm parent was started from, as one digest: a parent serves only requests of the
same digest, so a changed source, plugin or interpreter setting is never run from stale code.

The digest covers the interpreter (its real path, its environment's prefix and its version),
the Linux namespaces, every ``.py`` file of the package ``evomas`` and of each installed
experiment plugin (path, size, modification time: reading their bytes would cost every command
its start), the entry points that name the plugins, and the environment variables that change
what an import does (``NUMBA_*``, ``PYTHON*`` but those that only change how output is written;
OpenBLAS's threads the parent pins itself). A compiled core's machine code follows from its
source, which numba keys its cache by, so a core that changes changes the digest through its file.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

PLUGIN_GROUP = "evomas.experiments"  # the entry-point group the plugins are named in
PACKAGE_ROOT = Path(__file__).resolve().parents[2]  # the folder of the package evomas
IMPORT_ENV = ("NUMBA_", "PYTHON")  # environment that changes what an import does (OpenBLAS: pinned)
OUTPUT_ENV = ("PYTHONUNBUFFERED", "PYTHONDONTWRITEBYTECODE", "PYTHONIOENCODING")  # only how it writes


def host_digest() -> str:
    """The digest of what a warm parent started now would run (64 hex digits)."""
    interpreter = f"{os.path.realpath(sys.executable)}\0{sys.prefix}\0{sys.version}"  # python, python3: one
    h = hashlib.sha256(f"{interpreter}\0{_namespaces()}\0".encode())
    for key in sorted(k for k in os.environ if k.startswith(IMPORT_ENV) and k not in OUTPUT_ENV):
        h.update(f"{key}={os.environ[key]}\0".encode())
    for ep in _plugins():
        h.update(f"{ep.name}={ep.value}\0".encode())
    for folder in covered_folders():
        _add_tree(h, folder)
    return h.hexdigest()


def _namespaces() -> str:
    """This process's Linux namespaces (a parent in others would fork children that see other
    mounts, networks or users: a caller in a container or an ``ip netns`` has a parent of its own)."""
    names = ("mnt", "net", "user", "pid", "ipc", "uts")
    try:
        return ",".join(os.readlink(f"/proc/self/ns/{n}") for n in names)
    except OSError:
        return ""


def covered_folders() -> tuple[Path, ...]:
    """The package evomas and every installed plugin's package (or single module): the code
    whose change the digest sees, and so the only code a warm parent may import itself."""
    folders = [PACKAGE_ROOT] + [f for ep in _plugins() for f in _plugin_folder(ep.value.partition(":")[0])]
    return tuple(dict.fromkeys(folders))


def _plugins() -> list:
    return sorted(entry_points(group=PLUGIN_GROUP), key=lambda e: e.name)


def _plugin_folder(module: str) -> list[Path]:
    """The folder of a plugin's top package (its file, for a single module), found without
    importing it; none if it cannot be found."""
    spec = importlib.util.find_spec(module.split(".")[0])
    if spec is None or spec.origin in (None, "built-in", "frozen"):
        return []
    origin = Path(spec.origin)
    return [origin.parent if origin.name == "__init__.py" else origin]


def _add_tree(h: Any, root: Path) -> None:
    paths = sorted(root.rglob("*.py")) if root.is_dir() else [root]
    for path in paths:
        st = path.stat()
        h.update(f"{path}\0{st.st_size}\0{st.st_mtime_ns}\0".encode())
