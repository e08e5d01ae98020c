"""Shared fixtures: a unique run id and a recordings folder per test."""

from __future__ import annotations

import os
import uuid

import pytest

from evomas.experiments import cores


@pytest.fixture(scope="session", autouse=True)
def compiled_cores() -> None:
    """Compile (or load) the rule cores once, before any test spawns actor processes: a clean
    clone would otherwise compile them in every actor process at once."""
    cores.warm()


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
