"""A run on a disk that fills up ends with one line and leaves nothing behind: a real run in a
small tmpfs of its own (a user and mount namespace, ``unshare -rm``)."""

import shutil
import subprocess
import sys

import pytest

pytestmark = [pytest.mark.processes, pytest.mark.timeout(180)]


def _in_tmpfs(tmp_path, size: str, *args: str) -> tuple[subprocess.CompletedProcess, list[str]]:
    """``evomas ARGS`` with ``recordings/`` a tmpfs of ``size``; (the run, what it left there)."""
    (tmp_path / "recordings").mkdir()
    script = (f"mount -t tmpfs -o size={size} tmpfs recordings && {sys.executable} -m evomas.experiments.cli "
              f"{' '.join(args)} --recordings recordings; rc=$?; find recordings -mindepth 1; exit $rc")
    done = subprocess.run(["unshare", "-rm", "sh", "-c", script], cwd=tmp_path, capture_output=True, text=True,
                          timeout=150)
    return done, done.stdout.split("\n")[:-1]


@pytest.fixture(autouse=True)
def _namespaces():
    if shutil.which("unshare") is None or subprocess.run(["unshare", "-rm", "true"]).returncode:
        pytest.skip("no user and mount namespaces here")


def test_a_disk_without_room_starts_no_run(tmp_path):
    done, left = _in_tmpfs(tmp_path, "200k", "swarm", "--robots", "2", "--ticks", "300", "--no-progress")
    assert done.returncode == 1
    assert done.stderr.strip() == f"evomas: the disk of {tmp_path}/recordings is full (200 KiB free, a run needs " \
        "1024 KiB): no run was started"
    assert left == []


def test_a_disk_that_fills_during_the_run_stops_it_with_one_line_and_frees_it(tmp_path):
    done, left = _in_tmpfs(tmp_path, "1200k", "swarm", "--robots", "3", "--ticks", "20000", "--record",
                           "--no-progress")
    assert done.returncode == 1, done.stderr
    (line,) = done.stderr.strip().splitlines()
    assert line.startswith("evomas: run swarm-") and "is full" in line and "parts were removed" in line
    assert left == []
