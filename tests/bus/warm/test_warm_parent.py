"""The warm parent over real processes: a forked child is set up as a fresh interpreter would be,
its end is relayed as ``Popen`` gives it, a threaded import is served by a spare while the parent
keeps one thread, a parent of other code is refused and stops, and a run falls back to fresh
processes with one line when its warm parent dies."""

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from evomas.bus.warm import warm_spawn
from evomas.bus.warm.warm_frames import socket_path
from evomas.bus.warm.warm_spawn import STATUS_LOST, WarmSpawner

pytestmark = [pytest.mark.processes, pytest.mark.timeout(120)]

PROBE = """
import ctypes, json, os, sys, time
libc = ctypes.CDLL(None)
libc.getenv.restype = ctypes.c_char_p
print(json.dumps({"pid": os.getpid(), "sid": os.getsid(0), "pgid": os.getpgid(0), "cwd": os.getcwd(),
                  "argv": sys.argv, "path0": sys.path[0], "env": os.environ.get("PROBE"),
                  "c_env": (libc.getenv(b"PROBE") or b"").decode(), "threads": len(os.listdir("/proc/self/task")),
                  "cmdline": open("/proc/self/cmdline").read().split("\\0")[:4]}), flush=True)
print("to stderr", file=sys.stderr, flush=True)
if "--sleep" in sys.argv:
    time.sleep(30)
if "--interrupt" in sys.argv:
    raise KeyboardInterrupt
sys.exit(int(sys.argv[1]))
"""


@pytest.fixture
def probe(tmp_path) -> Path:
    path = tmp_path / "probe.py"
    path.write_text(PROBE)
    return path


def _start(spawner, probe: Path, tmp_path: Path, *args: str):
    out, err = open(tmp_path / "out.txt", "w"), open(tmp_path / "err.txt", "w")
    with out, err:
        return spawner.start([str(probe), *args], {**os.environ, "PROBE": "seen"}, out, err, "probe")


def test_a_forked_child_is_set_up_as_a_fresh_interpreter_and_its_exit_code_is_relayed(probe, tmp_path):
    spawner = WarmSpawner()
    child = _start(spawner, probe, tmp_path, "3")
    assert child.wait(30) == 3 and spawner.fresh is None
    seen = json.loads((tmp_path / "out.txt").read_text().splitlines()[0])
    assert seen["pid"] == child.pid == seen["sid"] == seen["pgid"]  # a session and group of its own
    assert seen["env"] == seen["c_env"] == "seen"  # the C environment too: what zenoh reads
    assert seen["cwd"] == os.getcwd() and seen["argv"] == [str(probe), "3"] and seen["path0"] == str(tmp_path)
    assert seen["cmdline"][:3] == [sys.executable, str(probe), "3"]  # what ps and pgrep -f show
    assert seen["threads"] == 1
    assert (tmp_path / "err.txt").read_text() == "to stderr\n"


def test_a_signal_and_an_interrupt_end_a_child_as_they_end_a_fresh_one(probe, tmp_path):
    spawner = WarmSpawner()
    child = _start(spawner, probe, tmp_path, "0", "--sleep")
    time.sleep(0.3)
    with pytest.raises(subprocess.TimeoutExpired):
        child.wait(0.1)
    child.send_signal(signal.SIGKILL)
    assert child.wait(10) == -signal.SIGKILL and child.poll() == -signal.SIGKILL
    child.send_signal(signal.SIGTERM)  # an ended child: nothing happens, as with Popen
    assert _start(spawner, probe, tmp_path, "0", "--interrupt").wait(10) == -signal.SIGINT
    fresh = subprocess.run([sys.executable, str(probe), "0", "--interrupt"], capture_output=True)
    assert fresh.returncode == -signal.SIGINT


def test_a_threaded_import_is_served_by_a_spare_and_the_parent_keeps_one_thread(tmp_path):
    """The world's module imports rerun (threads): the parent refuses it itself, a spare that
    imported it serves the request (its usage error is the fresh process's)."""
    spawner = WarmSpawner()
    with open(tmp_path / "err.txt", "w") as err:
        child = spawner.start(["-m", "evomas.world.swarm.swarm_actor", "--bogus"], dict(os.environ), err, err, "world")
    assert child.wait(60) == 2
    assert "the following arguments are required: --run" in (tmp_path / "err.txt").read_text()
    status = warm_spawn.ask(spawner.path, {"op": "status"})
    assert "evomas.world.swarm.swarm_actor" in status["threaded"]
    assert len(os.listdir(f"/proc/{status['pid']}/task")) == 1


def test_a_parent_of_other_code_refuses_requests_and_stops(probe, tmp_path):
    folder = Path(tempfile.mkdtemp(prefix="evomas-warm-stale-"))
    stale = "0" * 64
    warm_spawn.start_parent(folder, stale)
    path = socket_path(folder, stale)
    warm_spawn.wait_listening(path)
    pid = warm_spawn.ask(path, {"op": "status"})["pid"]
    spawner = WarmSpawner()
    spawner.path = path  # a request of today's code to the stale parent
    lines: list[str] = []
    spawner.say = lines.append
    assert _start(spawner, probe, tmp_path, "4").wait(30) == 4  # started fresh instead
    assert spawner.fresh is not None and len(lines) == 1 and "stale" in lines[0]
    end = time.monotonic() + 15
    while warm_spawn._alive(pid) and time.monotonic() < end:  # it sees its digest is not the disk's
        time.sleep(0.1)
    assert not warm_spawn._alive(pid) and not path.exists()
    assert "its code changed on disk" in path.with_suffix(".log").read_text()


def test_children_whose_parent_died_are_still_supervised_and_the_run_goes_on_fresh(probe, tmp_path):
    folder = Path(tempfile.mkdtemp(prefix="evomas-warm-dies-"))
    os.environ[warm_spawn.WARM_DIR_ENV], saved = str(folder), os.environ[warm_spawn.WARM_DIR_ENV]
    try:
        spawner = WarmSpawner()
        lines: list[str] = []
        spawner.say = lines.append
        child = _start(spawner, probe, tmp_path, "0", "--sleep")
        parent = warm_spawn.ask(spawner.path, {"op": "status"})["pid"]
        os.kill(parent, signal.SIGKILL)
        time.sleep(0.3)
        assert child.poll() is None  # the child lives on, watched through its pidfd
        child.kill()
        assert child.wait(10) == STATUS_LOST
        assert _start(spawner, probe, tmp_path, "5").wait(30) == 5 and spawner.fresh is not None
        assert len(lines) == 1 and "fresh" in lines[0]
    finally:
        os.environ[warm_spawn.WARM_DIR_ENV] = saved
