"""Starting a run's processes: forked from the host's warm parent (:class:`WarmSpawner`) or as
fresh interpreters (:class:`FreshSpawner`, ``--spawn fresh``), behind one call.

Either gives a ``Popen``-like object (``pid``, ``returncode``, ``stdout``, ``poll``, ``wait``,
``send_signal``, ``terminate``, ``kill``), so the launcher supervises both alike. The warm
parent is found by the digest of the code it would run (:mod:`evomas.bus.warm.warm_digest`) in
the host's folder of warm parents (``EVOMAS_WARM_DIR``, else ``/tmp/evomas-warm-<uid>``) and
started there on first use; if it cannot be reached, or goes away, the run goes on starting
fresh processes, after one line that says so.
"""

from __future__ import annotations

import contextlib
import os
import select
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, Any, Protocol

from evomas.bus.warm.warm_digest import host_digest
from evomas.bus.warm.warm_frames import FrameError, recv_frame, send_frame, socket_path

WARM_DIR_ENV = "EVOMAS_WARM_DIR"  # the folder of this host's warm parents
SPAWN_ENV = "EVOMAS_SPAWN"  # "warm" (the default) or "fresh": how a run starts its processes
IDLE_ENV = "EVOMAS_WARM_IDLE_S"  # how long a warm parent started now stays without work
STATUS_LOST = 255  # the exit code given for a child whose warm parent ended before it
TITLE_ROOM = 4096  # bytes of the parent's command line kept for its children's (warm_child.retitle)
START_TIMEOUT_S = 30.0  # for a new warm parent to listen
REPLY_TIMEOUT_S = 10.0  # for a warm parent to answer a request with a pid


def warm_folder() -> Path:
    """This host's (and user's) folder of warm parents, created private if missing; OSError if
    it is not this user's alone (a parent there could run anything in this user's processes)."""
    folder = Path(os.environ.get(WARM_DIR_ENV) or f"/tmp/evomas-warm-{os.getuid()}")
    folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    st = folder.stat()
    if st.st_uid != os.getuid() or st.st_mode & 0o077:
        raise OSError(f"{folder} is not private to this user (owner {st.st_uid}, mode {st.st_mode & 0o777:o})")
    return folder


def spawn_mode() -> str:
    """The default way to start processes: ``EVOMAS_SPAWN`` or ``warm``."""
    mode = os.environ.get(SPAWN_ENV, "warm")
    if mode not in ("warm", "fresh"):
        raise ValueError(f"{SPAWN_ENV}={mode!r}: expected warm or fresh")
    return mode


class Process(Protocol):
    """What the launcher supervises: a ``subprocess.Popen`` or a :class:`WarmChild`."""

    pid: int
    returncode: int | None
    stdout: IO[str] | None

    def poll(self) -> int | None: ...
    def wait(self, timeout: float | None = None) -> int: ...
    def send_signal(self, sig: int) -> None: ...
    def terminate(self) -> None: ...
    def kill(self) -> None: ...


class WarmChild:
    """A child of the warm parent, supervised as a ``subprocess.Popen``: its end arrives on
    the connection that asked for it (and, should the warm parent end first, is seen through a
    pidfd, with :data:`STATUS_LOST` as its code)."""

    def __init__(self, conn: socket.socket, pid: int, args: Sequence[str], stdout: IO[str] | None = None) -> None:
        self.pid, self.args, self.stdout = pid, list(args), stdout
        self.returncode: int | None = None
        self._conn: socket.socket | None = conn
        self._pidfd: int | None = None
        with contextlib.suppress(OSError):
            self._pidfd = os.pidfd_open(pid)

    def poll(self) -> int | None:
        if self.returncode is None:
            self._check(0.0)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        end = None if timeout is None else time.monotonic() + timeout
        while self.returncode is None:
            left = None if end is None else end - time.monotonic()
            if left is not None and left <= 0:
                raise subprocess.TimeoutExpired(self.args, timeout)
            self._check(left)
        return self.returncode

    def _check(self, timeout: float | None) -> None:
        watched = [f for f in (self._conn, self._pidfd) if f is not None]
        if not watched:
            self.returncode = STATUS_LOST
            return
        ready = select.select(watched, [], [], timeout)[0]
        if self._conn is not None and self._conn in ready:
            self._read_end()
        elif self._conn is None and self._pidfd in ready:
            self.returncode = STATUS_LOST
            self._close()

    def _read_end(self) -> None:
        try:
            frame, _ = recv_frame(self._conn, timeout=1.0)
            self.returncode = int(frame["exit"])
        except (FrameError, KeyError, ValueError):  # the warm parent went: watch the pid alone
            self._conn.close()
            self._conn = None
            return
        self._close()

    def _close(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None
        if self._pidfd is not None:
            os.close(self._pidfd)
            self._pidfd = None

    def send_signal(self, sig: int) -> None:
        if self.poll() is not None:
            return
        with contextlib.suppress(ProcessLookupError):
            if self._pidfd is not None:
                signal.pidfd_send_signal(self._pidfd, sig)
            else:
                os.kill(self.pid, sig)

    def terminate(self) -> None:
        self.send_signal(signal.SIGTERM)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


class FreshSpawner:
    """Each process a fresh interpreter (``subprocess.Popen``), in a session of its own."""

    mode = "fresh"

    def start(self, target: Sequence[str], env: dict[str, str], stdout: Any, stderr: Any,
              name: str = "") -> subprocess.Popen:
        """Start ``python TARGET...`` (``target``: ``["-m", module, *args]`` or ``[script, *args]``)."""
        return subprocess.Popen([sys.executable, *target], stdout=stdout, stderr=stderr, stdin=subprocess.DEVNULL,
                                env=env, start_new_session=True, text=True)


class WarmSpawner:
    """Each process forked from this host's warm parent, started on first use; fresh (after one
    line on ``say``) once the warm parent cannot serve."""

    mode = "warm"

    def __init__(self, plan: str = "", say: Callable[[str], None] | None = None) -> None:
        self.plan = plan  # what a warm parent started here imports and loads (JSON, see warm_parent)
        self.say = say or (lambda line: print(line, file=sys.stderr, flush=True))
        self.digest = host_digest()
        self.fresh: FreshSpawner | None = None  # set once the warm parent failed
        try:
            self.path = socket_path(warm_folder(), self.digest)
        except OSError as err:
            self.path = Path("/nonexistent")
            self.fresh = FreshSpawner()
            self.say(f"evomas: no warm parent ({err}); starting this run's processes fresh")
        self.started_parent = False  # whether this spawner started the warm parent
        self.served = False  # whether a warm parent has forked a process of this spawner's

    def start(self, target: Sequence[str], env: dict[str, str], stdout: Any, stderr: Any,
              name: str = "") -> WarmChild | subprocess.Popen:
        if self.fresh is None:
            try:
                return self._fork(list(target), env, stdout, stderr, name)
            except (OSError, FrameError, WarmRefused) as err:
                self.fresh = FreshSpawner()
                self.say(f"evomas: the warm parent could not start {name or target[-1]} ({err}); "
                         "starting this run's processes fresh")
        return self.fresh.start(target, env, stdout, stderr, name)

    def _fork(self, target: list[str], env: dict[str, str], stdout: Any, stderr: Any, name: str) -> WarmChild:
        module, args = (target[1], target[2:]) if target[0] == "-m" else (target[0], target[1:])
        request = {"op": "spawn", "digest": self.digest, "target": module, "args": args, "env": env,
                   "python": sys.executable,
                   "cwd": os.getcwd(), "name": name, "cores": not name.startswith("router"), "plan": self.plan}
        piped = stdout is subprocess.PIPE
        read_end, out_fd = os.pipe() if piped else (None, _fd(stdout, 1))
        conn = self._connect()
        with open(os.devnull, "rb") as devnull:
            try:
                send_frame(conn, request, [devnull.fileno(), out_fd, _fd(stderr, 2)])
                reply, _ = recv_frame(conn, REPLY_TIMEOUT_S)
            except BaseException:
                conn.close()
                raise
            finally:
                if piped:
                    os.close(out_fd)
        if "pid" not in reply:
            conn.close()
            raise WarmRefused(reply.get("error", "no pid in its answer"))
        stream = os.fdopen(read_end, "r") if piped else None
        self.served = True
        return WarmChild(conn, int(reply["pid"]), [module, *args], stream)

    def _connect(self) -> socket.socket:
        try:
            return _connect(self.path)
        except OSError:
            if self.served:  # the warm parent of this run died: the rest of the run starts fresh
                raise OSError("the warm parent that served this run is gone") from None
        if self.path not in _LAUNCHED:
            start_parent(self.path.parent, self.digest, self.plan)
            self.started_parent = True
        wait_listening(self.path)
        return _connect(self.path)


class WarmRefused(RuntimeError):
    """The warm parent answered a request with an error."""


def _fd(stream: Any, default: int) -> int:
    """The file descriptor of a stream (an open file, an fd, or None: this process's own)."""
    if stream is None:
        return default
    return stream if isinstance(stream, int) else stream.fileno()


def _connect(path: Path) -> socket.socket:
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        sock.connect(str(path))
    except OSError:
        sock.close()
        raise
    return sock


_LAUNCHED: set[Path] = set()  # the sockets of warm parents this process started


def start_parent(folder: Path, digest: str, plan: str = "") -> Path:
    """Start the warm parent of ``digest`` in ``folder``, detached from this process (it is
    nobody's child); its socket's path. It may not listen yet (:func:`wait_listening`); if
    another is already there, the new one ends at once (it holds a lock for its lifetime)."""
    path = socket_path(folder, digest)
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"}
    idle = os.environ.get(IDLE_ENV)
    argv = [sys.executable, "-m", "evomas.bus.warm.warm_parent", "--folder", str(folder), "--digest", digest,
            "--plan", plan, "--detach", *(["--idle", idle] if idle else []), "--room", " " * TITLE_ROOM]
    with open(path.with_suffix(".log"), "ab") as log:
        first = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=log, stderr=log, env=env, cwd=folder,
                                 start_new_session=True)
    first.wait(START_TIMEOUT_S)  # it forks the warm parent and ends at once
    _LAUNCHED.add(path)
    return path


def start_early(plan: str = "") -> None:
    """Start this host's warm parent now if there is none, without waiting for it: a command
    calls this first, so that the parent imports while the command still parses and prepares."""
    with contextlib.suppress(OSError, ValueError):
        if spawn_mode() == "warm":
            ensure_started(plan)


def ensure_started(plan: str = "") -> Path:
    """The socket of this host's warm parent for this code, started (not waited for) if none
    listens there."""
    digest = host_digest()
    path = socket_path(warm_folder(), digest)
    try:
        _connect(path).close()
    except OSError:
        start_parent(path.parent, digest, plan)
    return path


def wait_listening(path: Path, timeout: float = START_TIMEOUT_S) -> None:
    """Until a warm parent listens at ``path``; OSError after ``timeout`` seconds."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        with contextlib.suppress(OSError):
            _connect(path).close()
            return
        time.sleep(0.005)
    raise OSError(f"no warm parent listened at {path} within {timeout:.0f} s (its log: {path.with_suffix('.log')})")


def parents(folder: Path | None = None) -> list[dict[str, Any]]:
    """Every warm parent of this host that answers, with its status (``evomas warm status``)."""
    found = []
    for path in sorted((folder or warm_folder()).glob("*.sock")):
        with contextlib.suppress(OSError, FrameError):
            found.append({**ask(path, {"op": "status"}), "socket": str(path)})
    return found


def ask(path: Path, request: dict[str, Any]) -> dict[str, Any]:
    """One request to the warm parent at ``path`` and its answer."""
    with contextlib.closing(_connect(path)) as conn:
        send_frame(conn, request)
        return recv_frame(conn, REPLY_TIMEOUT_S)[0]


def wait_ready(path: Path, timeout: float = 120.0) -> dict[str, Any]:
    """Until the warm parent at ``path`` listens and has imported and loaded all its plan names
    (``ready`` in its status); its status. OSError after ``timeout`` seconds."""
    wait_listening(path, timeout)
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        status = ask(path, {"op": "status"})
        if status.get("ready"):
            return status
        time.sleep(0.05)
    raise OSError(f"the warm parent at {path} was not ready within {timeout:.0f} s")


def stop_all(folder: Path | None = None) -> int:
    """Ask every warm parent in ``folder`` (default this host's) to stop, and wait until they
    have (at most 10 s); how many there were."""
    found = parents(folder)
    for parent in found:
        with contextlib.suppress(OSError, FrameError):
            ask(Path(parent["socket"]), {"op": "stop"})
    wait_gone([p["pid"] for p in found])
    return len(found)


def wait_gone(pids: Sequence[int], timeout: float = 10.0) -> None:
    """Until none of ``pids`` runs (warm parents asked to stop), or ``timeout`` seconds."""
    end = time.monotonic() + timeout
    while any(_alive(pid) for pid in pids) and time.monotonic() < end:
        time.sleep(0.02)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def status_line(status: dict[str, Any], current: str) -> str:
    """One warm parent, as ``evomas warm status`` prints it."""
    age = time.time() - status["started"]
    state = "stopping: " + status["stopping"] if status["stopping"] else \
        ("ready" if status["ready"] else "getting ready") + ("" if status["digest"] == current else " (stale code)")
    children = status["children"]
    named = ": " + ", ".join(children[:6]) + (" ..." if len(children) > 6 else "") if children else ""
    return (f"warm parent {status['pid']} ({state}), up {age:.0f} s, {status['served']} processes forked, "
            f"{len(children)} running{named}; spare {status['spare'] or 'none'}; "
            f"ends after {status['idle_s']:.0f} s idle; {status['socket']}")


def make_spawner(mode: str | None = None, plan: str = "") -> FreshSpawner | WarmSpawner:
    """The spawner of ``mode`` (default :func:`spawn_mode`); ``plan``: what a warm parent
    started by it imports and loads (JSON, see :mod:`evomas.bus.warm.warm_parent`)."""
    return WarmSpawner(plan) if (mode or spawn_mode()) == "warm" else FreshSpawner()
