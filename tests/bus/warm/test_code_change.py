"""A source changed between two runs is what the second run runs: on a copy of the package, a
warm run, an edit of the arena's speed, and a second warm run, which equals a fresh run of the
edited code and differs from the first. The copy runs with numba's JIT off (compiled at a new
path, its cores would take minutes)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from evomas.bus.warm import warm_spawn

ROOT = Path(__file__).resolve().parents[3]
SPEED = ("evomas/world/swarm/arena.py", "    speed: float = 0.3 ", "    speed: float = 0.2 ")


def _run(src: Path, folder: Path, trace: str, *more: str) -> np.ndarray:
    env = {**os.environ, "PYTHONPATH": str(src), "NUMBA_DISABLE_JIT": "1"}
    words = ["swarm", "--robots", "2", "--ticks", "40", "--no-until-converged", "--no-progress", "--no-record",
             "--trace", trace, *more]
    done = subprocess.run([sys.executable, "-m", "evomas.experiments.main", *words], env=env, cwd=folder,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert f"({more[-1]} processes)" in done.stdout
    return np.load(folder / trace)["pos"]


@pytest.mark.processes
@pytest.mark.timeout(600)
def test_a_source_edited_between_two_warm_runs_is_run_by_the_second(tmp_path):
    src = tmp_path / "src"
    shutil.copytree(ROOT / "evomas", src / "evomas", ignore=shutil.ignore_patterns("__pycache__"))
    before = _run(src, tmp_path, "a.npz", "--spawn", "warm")
    served = {p["digest"] for p in warm_spawn.parents()}
    path = src / SPEED[0]
    text = path.read_text()
    assert text.count(SPEED[1]) == 1
    path.write_text(text.replace(SPEED[1], SPEED[2]))
    after = _run(src, tmp_path, "b.npz", "--spawn", "warm")
    fresh = _run(src, tmp_path, "c.npz", "--spawn", "fresh")
    assert not np.array_equal(before, after)  # the robots drive slower
    assert np.array_equal(after, fresh)
    assert {p["digest"] for p in warm_spawn.parents()} - served  # served by a parent of the new code
