"""The plugin tutorial (``docs/tutorial-plugin.md``) as written: its files make a plugin of under
60 lines that imports only ``evomas``, installed beside evomas; its commands run it recorded,
with a kill, and sweep it; and its rule with ``alone = 1`` is the chapter's, run for run."""

from __future__ import annotations

import importlib
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from evomas.experiments.swarm.swarm_kernel import KernelOptions, simulate
from evomas.world.swarm.swarm_world import SwarmSettings
from tests.examples.installed import installed

PAGE = Path(__file__).resolve().parents[2] / "docs" / "tutorial-plugin.md"


def files() -> dict[str, str]:
    """The page's files: each code block whose first line is ``# NAME``."""
    blocks = re.findall(r"```(?:python|toml)\n# (\S+)\n(.*?)```", PAGE.read_text(), flags=re.DOTALL)
    return dict(blocks)


def commands() -> list[str]:
    """The ``$ evomas`` lines of the page's console blocks (installing is done by :func:`installed`)."""
    blocks = re.findall(r"```console\n(.*?)```", PAGE.read_text(), flags=re.DOTALL)
    return [line[2:] for block in blocks for line in block.splitlines() if line.startswith("$ evomas ")]


def _written(tmp_path: Path) -> Path:
    folder = tmp_path / "company"
    folder.mkdir()
    for name, text in files().items():
        (folder / name).write_text(text)
    return folder


def test_the_tutorials_plugin_is_one_short_module_of_the_public_api():
    module = files()["company.py"]
    assert set(files()) == {"company.py", "pyproject.toml"} and len(module.splitlines()) < 40
    imports = re.findall(r"^(?:from|import) (\w+)", module, flags=re.MULTILINE)
    assert set(imports) == {"dataclasses", "numpy", "evomas"}, imports


def test_with_alone_1_the_tutorials_rule_is_the_chapters_run_for_run(tmp_path):
    sys.path.insert(0, str(_written(tmp_path)))
    try:
        company = importlib.import_module("company")
        seeds, settings = [3, 4], SwarmSettings()
        mine = simulate(settings, seeds, 3, 4000, KernelOptions(company.RULE, company.CompanyParams(alone=1.0)))
        chapters = simulate(settings, seeds, 3, 4000)
        np.testing.assert_array_equal(mine.chrom, chapters.chrom)
        assert (mine.crossovers == chapters.crossovers).all() and (mine.mutations == chapters.mutations).all()
        other = simulate(settings, seeds, 3, 4000, KernelOptions(company.RULE, company.CompanyParams(alone=0.25)))
        assert not np.array_equal(other.chrom, chapters.chrom)  # the fitness does change the run
    finally:
        sys.path.remove(str(tmp_path / "company"))
        sys.modules.pop("company", None)


@pytest.mark.processes
@pytest.mark.timeout(400)
def test_every_command_of_the_plugin_tutorial_runs_as_written(tmp_path):
    env = installed(_written(tmp_path), tmp_path / "site")
    work = tmp_path / "work"
    work.mkdir()
    for command in commands():
        words = [w for part in shlex.split(command)[1:]
                 for w in (sorted(str(p) for p in work.glob(part)) if "*" in part else [part])]
        done = subprocess.run([sys.executable, "-m", "evomas.experiments.cli", *words, *_quiet(words)], cwd=work,
                              env=env, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, f"{command!r}: {done.returncode}\n{done.stdout[-2000:]}{done.stderr[-2000:]}"
        if words[0] == "company":
            assert "robot/2 died at cycle 1500" in done.stdout, done.stdout
    assert (work / "results" / "company" / "figure4.png").is_file()
    assert (work / "results" / "company" / "figure4_runs.csv").read_text().count("\n") == 1 + 3 * 2


def _quiet(words: list[str]) -> list[str]:
    return ["--no-progress"] if words[0] in ("company", "sweep") else []
