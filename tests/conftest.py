"""Shared fixtures: a unique run id and a recordings folder per test, and one warm parent for
the whole session (in a folder of its own, stopped at the end)."""

from __future__ import annotations

import os
import shutil
import tempfile
import uuid
from pathlib import Path

import pytest

from evomas.bus.warm import warm_spawn
from evomas.experiments import cores


@pytest.fixture(scope="session", autouse=True)
def compiled_cores() -> None:
    """Compile (or load) the rule cores once, before any test spawns actor processes: a clean
    clone would otherwise compile them in every actor process at once."""
    cores.warm()


@pytest.fixture(scope="session", autouse=True)
def warm_parent():
    """The session's warm parents' folder: the first test that starts processes starts one there
    (processes are forked from it, the default spawn mode), and every one a test started there
    (a copy of the package has a digest, and so a parent, of its own) is stopped when the session
    ends."""
    folder = Path(tempfile.mkdtemp(prefix="evomas-warm-test-"))
    saved = {k: os.environ.get(k) for k in (warm_spawn.WARM_DIR_ENV, warm_spawn.IDLE_ENV)}
    os.environ[warm_spawn.WARM_DIR_ENV] = str(folder)
    os.environ[warm_spawn.IDLE_ENV] = "900"  # should a session die, its parents do not linger long
    yield folder
    warm_spawn.stop_all(folder)
    shutil.rmtree(folder, ignore_errors=True)
    for key, value in saved.items():
        os.environ.pop(key) if value is None else os.environ.__setitem__(key, value)


@pytest.fixture(scope="session")
def compiled_joints() -> None:
    """The joints' compiled waves (``--compiled-joints``), compiled or loaded once for the tests
    that use them: compiling them the first time takes longer than the suite's default timeout
    on a busy machine, so those tests allow 300 s."""
    cores.prepare_compiled_joints(progress=False)


@pytest.fixture
def run_id() -> str:
    return f"t-{uuid.uuid4().hex[:8]}"


@pytest.fixture
def recordings(tmp_path):
    path = tmp_path / "rec"
    path.mkdir()
    return path


def process_gone(pid: int) -> bool:
    """True if no process ``pid`` exists (reaped children count as gone)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    with open(f"/proc/{pid}/stat") as fh:  # a zombie is gone for our purposes
        return fh.read().split()[2] == "Z"


def group_alive(pgid: int) -> bool:
    """True while any process of the process group ``pgid`` exists."""
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True
