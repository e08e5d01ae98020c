"""A package installed as pip leaves an editable install, without pip: its folder on the path,
and its distribution's metadata with the entry points of its own ``pyproject.toml``."""

from __future__ import annotations

import os
import sys
import tomllib
from pathlib import Path


def installed(package: Path, site: Path) -> dict[str, str]:
    """An environment (``os.environ`` with ``PYTHONPATH``) in which the project in folder
    ``package`` is installed, its metadata written into the folder ``site``."""
    project = tomllib.loads((package / "pyproject.toml").read_text())["project"]
    info = site / f"{project['name'].replace('-', '_')}-{project['version']}.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {project['name']}\nVersion: {project['version']}\n")
    groups = project.get("entry-points", {})
    (info / "entry_points.txt").write_text("".join(
        f"[{group}]\n" + "".join(f"{k} = {v}\n" for k, v in points.items()) for group, points in groups.items()))
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(package), *sys.path[1:]])}
