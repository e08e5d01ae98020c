"""The warm parent: one pre-imported, single-threaded process per host and digest that forks
the processes of runs on request (a zygote, as Android's; a forkserver, as multiprocessing's).

It imports the project and loads its compiled cores once, opens no Zenoh session and starts no
thread: a fork keeps only the forking thread, so a parent with threads could hand its children
a lock that no thread will release. Modules whose import starts threads (:data:`THREADED`:
rerun's tokio runtime, pyarrow's pools) are refused to the parent itself; a module that needs
them (a world, which records) is served by a *spare*, a child forked ahead of time that has
imported them itself and waits for its request, so a world starts as fast as a robot. After
every import the parent counts its threads and stops serving if it has more than one.

A request is one connection: a frame naming the target (``-m`` module or ``.py`` script), its
arguments, environment and folder, with the child's standard streams as file descriptors. The
parent answers the child's pid, and later its exit code as ``Popen.returncode`` gives it
(negative: the signal that ended it); if the caller goes away first, the child is asked to stop
(SIGTERM, then SIGKILL after :data:`STOP_GRACE_S`). A child is set up as a fresh interpreter
would be: a session of its own (``setsid``), its streams, folder and environment, default signal
handlers, ``sys.argv`` and ``sys.path[0]`` as ``python -m`` sets them; it then runs the module's
``main()`` (or the module as ``__main__`` if it has none) and ends with its exit code.

The parent ends after :data:`IDLE_S` without children or requests, on ``stop`` or SIGTERM (it
then waits for its children and relays their ends), or when the digest of the code it serves no
longer matches the disk (:mod:`evomas.bus.warm.warm_digest`). Run as ``python -m
evomas.bus.warm.warm_parent --folder DIR --digest HEX [--plan JSON] [--idle S]``.
"""

from __future__ import annotations

import argparse
import fcntl
import gc
import json
import os
import selectors
import signal
import socket
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from evomas.bus.warm import warm_child
from evomas.bus.warm.warm_digest import host_digest
from evomas.bus.warm.warm_frames import FrameError, recv_frame, send_frame, socket_path
from evomas.bus.warm.warm_imports import Plan, allow_threaded, refuse_threaded

IDLE_S = 1800.0  # without children or requests for this long, the parent ends
STOP_GRACE_S = 5.0  # a child whose caller went away is killed this long after its SIGTERM
SPARE_AFTER_S = 0.2  # a used spare is replaced this long after, once the parent is quiet
DIGEST_EVERY_S = 5.0  # how often an idle parent checks that its code is still current


@dataclass
class Child:
    """A forked child and the connection of the caller that asked for it (None for a spare)."""

    pid: int
    name: str
    conn: socket.socket | None
    killed_at: float = 0.0  # when its caller went away and it was sent SIGTERM
    answered: bool = False  # its pid was sent to its caller
    code: int | None = None  # its exit code, once it ended before its pid was sent


@dataclass
class Spare:
    """A child that imported the threaded modules itself and waits for a request on ``sock``;
    ``warmed``: forked after the plan's warmers ran (it has the compiled cores loaded)."""

    pid: int
    sock: socket.socket
    modules: tuple[str, ...]
    warmed: bool
    ready: bool = False  # it said it has imported them


@dataclass
class State:
    """What the parent holds besides its sockets."""

    digest: str
    plan: Plan  # what it imports and loads
    idle_s: float
    started: float = field(default_factory=time.time)
    children: dict[int, Child] = field(default_factory=dict)
    spare: Spare | None = None
    spare_due: float = 0.0  # when to fork the next spare (0: none is due)
    last_activity: float = field(default_factory=time.monotonic)
    last_digest_check: float = field(default_factory=time.monotonic)
    served: int = 0
    stopping: str = ""  # why the parent stops ("" while it serves)


class WarmParent:
    """The serving loop: accept requests, fork, reap, relay."""

    def __init__(self, folder: Path, state: State) -> None:
        self.folder, self.st = folder, state
        self.path = socket_path(folder, state.digest)
        self.info = self.path.with_suffix(".json")
        self.sel = selectors.DefaultSelector()
        self.wake_r, self.wake_w = os.pipe()
        os.set_blocking(self.wake_w, False)
        os.set_blocking(self.wake_r, False)
        self.listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)

    # ---- lifetime ---------------------------------------------------------------------------
    def serve(self) -> None:
        """Bind, serve until stopped, drain the children, clean up."""
        self._bind()
        self._signals()
        try:
            while not (self.st.stopping and not self._running()):
                self._turn()
        finally:
            self._close_listener()
            self.info.unlink(missing_ok=True)

    def _bind(self) -> None:
        self.path.unlink(missing_ok=True)
        self.listener.bind(str(self.path))
        self.listener.listen(64)
        self.sel.register(self.listener, selectors.EVENT_READ, "accept")
        self.sel.register(self.wake_r, selectors.EVENT_READ, "wake")
        tmp = self.info.with_suffix(".tmp")
        tmp.write_text(json.dumps({"pid": os.getpid(), "digest": self.st.digest, "started": self.st.started,
                                   "python": sys.executable, "socket": str(self.path)}))
        tmp.replace(self.info)

    def _signals(self) -> None:
        signal.set_wakeup_fd(self.wake_w)
        signal.signal(signal.SIGCHLD, lambda *_: None)  # a handler, so that the wakeup fd is written
        signal.signal(signal.SIGTERM, lambda *_: self._stop("SIGTERM"))
        signal.signal(signal.SIGINT, signal.SIG_IGN)

    def _stop(self, why: str) -> None:
        if not self.st.stopping:
            self.st.stopping = why
            print(f"warm parent {os.getpid()}: stopping ({why})", file=sys.stderr, flush=True)
            self._close_listener()
            if self.st.spare is not None:
                os.kill(self.st.spare.pid, signal.SIGKILL)

    def _close_listener(self) -> None:
        if self.listener.fileno() >= 0:
            self.sel.unregister(self.listener)
            self.listener.close()
            self.path.unlink(missing_ok=True)

    def _running(self) -> int:
        """Children of callers still running (the spare does not count)."""
        return sum(1 for c in self.st.children.values() if c.conn is not None)

    # ---- the loop -------------------------------------------------------------------------------
    def _turn(self) -> None:
        events = self.sel.select(self._timeout())
        for key, _ in events:
            try:
                self._event(key)
            except OSError as err:  # a caller that went away mid-frame: the parent serves on
                print(f"warm parent: {err!r} on {key.data}", file=sys.stderr, flush=True)
        self._reap()
        self._chores(bool(events))

    def _event(self, key: selectors.SelectorKey) -> None:
        if key.data == "accept":
            self._accept()
        elif key.data == "wake":
            self._drain_wake()
        elif key.data == "spare":
            self._spare_says()
        elif isinstance(key.data, tuple):
            self._started(key.fd, key.data[1])
        else:
            self._readable(key.fileobj)

    def _timeout(self) -> float:
        if self._work_left() and not self.st.stopping:
            return 0.0
        waits = [DIGEST_EVERY_S, self.st.idle_s]
        if self.st.spare_due:
            waits.append(max(0.0, self.st.spare_due - time.monotonic()))
        if any(c.killed_at for c in self.st.children.values()):
            waits.append(0.5)
        return min(waits)

    def _chores(self, busy: bool) -> None:
        """Between requests: the next preload, a due spare, late kills, idleness, staleness."""
        now = time.monotonic()
        if busy:
            self.st.last_activity = now
        self._kill_late(now)
        if self.st.stopping:
            return
        if not busy and self._work_left():
            self._next_work()
        elif self.st.spare_due and now >= self.st.spare_due and now - self.st.last_activity >= SPARE_AFTER_S:
            self._fork_spare()
        if not self._running() and now - self.st.last_activity > self.st.idle_s:
            self._stop(f"idle for {self.st.idle_s:.0f} s")
        elif now - self.st.last_digest_check > DIGEST_EVERY_S:
            self.st.last_digest_check = now
            if host_digest() != self.st.digest:
                self._stop("its code changed on disk")
            elif not self._running() and _alone_in_namespace({os.getpid(), *self.st.children}):
                self._stop("no other process is left in its mount namespace")

    def _work_left(self) -> bool:
        spare = self.st.spare
        return self.st.plan.pending() or (spare is not None and not spare.warmed)

    def _ready(self) -> bool:
        """Everything of the plan imported and loaded, and the spare (if one is needed) waiting."""
        spare_ok = not self.st.plan.threaded or (self.st.spare is not None and self.st.spare.ready)
        return not self._work_left() and spare_ok and not self.st.stopping

    def _next_work(self) -> None:
        """One step of getting ready (the plan's next import or warm-up), or the replacement of a
        spare forked before the cores were loaded."""
        if self.st.plan.pending():
            self._after(self.st.plan.step())
        elif self.st.spare is not None and not self.st.spare.warmed:
            os.kill(self.st.spare.pid, signal.SIGKILL)  # reaped as a spare; the next one has the cores
            self._forget_spare()
            self._fork_spare()

    def _after(self, did: str) -> None:
        """After an import or a warm-up: a spare if a module proved threaded, and the parent's
        own threads counted (more than one: it stops serving)."""
        if self.st.plan.threaded and self.st.spare is None and not self.st.spare_due:
            self._fork_spare()
        threads = _threads()
        if threads > 1:
            self._stop(f"{threads} threads after {did}: forking it is not safe")

    def _learn(self, module: str) -> bool:
        """Whether the parent has ``module`` (imported now if it may: else the child imports
        it, or a spare serves it)."""
        here = self.st.plan.learn(module)
        self._after(f"importing {module}")
        return here

    def _ready_for(self, request: dict[str, Any]) -> None:
        """Before a child that uses compiled cores: the warm-ups of its module."""
        if request.get("cores", True) is not False:
            self._after(self.st.plan.warm_for(str(request.get("target", ""))))

    def _drain_wake(self) -> None:
        try:
            while os.read(self.wake_r, 512):
                pass
        except BlockingIOError:
            pass

    def _accept(self) -> None:
        conn, _ = self.listener.accept()
        self.sel.register(conn, selectors.EVENT_READ, "conn")

    def _readable(self, conn: socket.socket) -> None:
        child = next((c for c in self.st.children.values() if c.conn is conn), None)
        if child is not None:  # a caller's connection only ever ends (it sends nothing more)
            self._caller_gone(child)
            return
        try:
            request, fds = recv_frame(conn, timeout=5.0)
        except (FrameError, OSError):
            self._drop(conn)
            return
        try:
            self._answer(conn, request, fds)
        finally:
            for fd in fds:
                os.close(fd)

    def _spare_says(self) -> None:
        """The spare is ready, or gone (it is then forgotten; the next one is due)."""
        spare = self.st.spare
        try:
            recv_frame(spare.sock, timeout=1.0)
            spare.ready = True
        except FrameError:
            self._forget_spare()
            self.st.spare_due = time.monotonic() + SPARE_AFTER_S

    def _forget_spare(self) -> None:
        self.sel.unregister(self.st.spare.sock)
        self.st.spare.sock.close()
        self.st.spare = None

    def _drop(self, conn: socket.socket) -> None:
        self.sel.unregister(conn)
        conn.close()

    def _answer(self, conn: socket.socket, request: dict[str, Any], fds: list[int]) -> None:
        try:
            if self._reply(conn, request, fds):
                return  # a spawn: the connection stays, its child's pid and end go on it
        except OSError:  # the caller went away before its answer
            pass
        self._drop(conn)

    def _reply(self, conn: socket.socket, request: dict[str, Any], fds: list[int]) -> bool:
        """Answer one request; True if it started a child (the connection is then the child's)."""
        op = request.get("op")
        if op == "status":
            send_frame(conn, self.status())
        elif op == "stop":
            self._stop("asked to")
            send_frame(conn, {"stopping": True, "children": self._running()})
        elif op == "spawn" and request.get("digest") != self.st.digest:
            send_frame(conn, {"error": "stale: this warm parent serves other code"})
        elif op == "spawn" and len(fds) == 3 and not self.st.stopping:
            self.st.plan.adopt(str(request.get("plan", "")))
            self._spawn(conn, request, fds)
            return True
        else:
            send_frame(conn, {"error": f"bad request {op!r}" if op != "spawn" else "not serving"})
        return False

    def status(self) -> dict[str, Any]:
        """What ``evomas warm status`` shows."""
        return {"pid": os.getpid(), "digest": self.st.digest, "started": self.st.started,
                "children": sorted(c.name for c in self.st.children.values() if c.conn is not None),
                "served": self.st.served, "spare": self.st.spare.pid if self.st.spare else None,
                "threaded": self.st.plan.threaded, "preloading": len(self.st.plan.preload),
                "idle_for_s": time.monotonic() - self.st.last_activity, "idle_s": self.st.idle_s,
                "modules": len(sys.modules), "stopping": self.st.stopping,
                "ready": self._ready()}

    # ---- forking -------------------------------------------------------------------------------
    def _spawn(self, conn: socket.socket, request: dict[str, Any], fds: list[int]) -> None:
        """Fork (or hand to the spare) the requested child; its pid is answered once the child
        has its session, streams and command line, as ``Popen`` returns once its child has
        exec'd."""
        target = str(request.get("target", ""))
        warm = target.endswith(".py") or self._learn(target)
        spare = self.st.spare if not warm and target in self.st.plan.threaded else None
        started_r, started_w = os.pipe()
        pid = self._hand_to_spare(spare, request, [*fds, started_w]) if spare else None
        if pid is None:
            self._ready_for(request)
            pid = self._fork(lambda: (os.close(started_r), warm_child.become(request, [*fds, started_w])))
        os.close(started_w)
        self.st.children[pid] = Child(pid, str(request.get("name", target)), conn)
        self.st.served += 1
        self.sel.unregister(conn)  # the caller's connection is watched again once the pid is sent
        self.sel.register(started_r, selectors.EVENT_READ, ("started", pid))

    def _started(self, started_r: int, pid: int) -> None:
        """The child ``pid`` has its identity (or ended): its caller gets its pid."""
        self.sel.unregister(started_r)
        os.close(started_r)
        child = self.st.children.get(pid)
        if child is None or child.conn is None:
            return
        child.answered = True
        try:
            send_frame(child.conn, {"pid": pid})
        except OSError:
            pass
        self.sel.register(child.conn, selectors.EVENT_READ, "conn")
        if child.code is not None:  # it ended already: its end follows its pid
            self._ended(pid, child.code)

    def _hand_to_spare(self, spare: Spare, request: dict[str, Any], fds: list[int]) -> int | None:
        """The spare's pid once it has the request; None if it is gone (it is then forgotten)."""
        self.sel.unregister(spare.sock)
        self.st.spare = None
        self.st.spare_due = time.monotonic() + SPARE_AFTER_S
        try:
            send_frame(spare.sock, request, fds)
        except OSError:
            return None
        finally:
            spare.sock.close()
        self.st.children[spare.pid] = Child(spare.pid, "spare", None)
        return spare.pid

    def _fork(self, then) -> int:
        """Fork; in the child, close the parent's sockets and call ``then`` (which never returns)."""
        sys.stdout.flush()
        sys.stderr.flush()
        gc.freeze()  # the objects imported so far stay shared: a child's collections do not touch them
        pid = os.fork()
        if pid == 0:
            self._forget_in_child()
            then()
        return pid

    def _forget_in_child(self) -> None:
        signal.set_wakeup_fd(-1)
        for sig in (signal.SIGCHLD, signal.SIGTERM):
            signal.signal(sig, signal.SIG_DFL)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        allow_threaded()
        owned = [self.listener, *(c.conn for c in self.st.children.values() if c.conn is not None)]
        owned += [k.fileobj for k in self.sel.get_map().values() if isinstance(k.fileobj, socket.socket)]
        for sock in owned:
            sock.close()
        for key in list(self.sel.get_map().values()):  # the wake pipe, other children's start pipes
            if isinstance(key.fileobj, int):
                os.close(key.fileobj)
        if self.st.spare is not None:
            self.st.spare.sock.close()
        self.sel.close()
        os.close(self.wake_w)

    def _fork_spare(self) -> None:
        self.st.spare_due = 0.0
        if not self.st.plan.threaded or self.st.spare is not None:
            return
        mine, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
        modules = tuple(self.st.plan.threaded)
        pid = self._fork(lambda: (mine.close(), warm_child.wait_as_spare(theirs, modules)))
        theirs.close()
        self.st.spare = Spare(pid, mine, modules, not self.st.plan.pending())
        self.sel.register(mine, selectors.EVENT_READ, "spare")
        self.st.children[pid] = Child(pid, "spare", None)

    # ---- children ----------------------------------------------------------------------------------
    def _reap(self) -> None:
        while True:
            try:
                pid, status = os.waitpid(-1, os.WNOHANG)
            except ChildProcessError:
                return
            if pid == 0:
                return
            self._ended(pid, os.waitstatus_to_exitcode(status))

    def _ended(self, pid: int, code: int) -> None:
        waiting = self.st.children.get(pid)
        if waiting is not None and waiting.conn is not None and not waiting.answered:
            waiting.code = code  # relayed once its pid is (:meth:`_started`)
            return
        child = self.st.children.pop(pid, None)
        if self.st.spare is not None and self.st.spare.pid == pid:  # a spare that failed to start
            self._forget_spare()
        if child is None or child.conn is None:
            return
        try:
            send_frame(child.conn, {"exit": code})
        except OSError:
            pass
        self._drop(child.conn)

    def _caller_gone(self, child: Child) -> None:
        """The caller closed its connection before its child ended: stop the child."""
        self.sel.unregister(child.conn)
        child.conn.close()
        child.conn = None
        child.killed_at = time.monotonic()
        _signal(child.pid, signal.SIGCONT)
        _signal(child.pid, signal.SIGTERM)

    def _kill_late(self, now: float) -> None:
        for child in self.st.children.values():
            if child.killed_at and now - child.killed_at > STOP_GRACE_S:
                child.killed_at = 0.0
                _signal(child.pid, signal.SIGKILL)


def _signal(pid: int, sig: int) -> None:
    try:
        os.kill(pid, sig)
    except ProcessLookupError:
        pass


def _alone_in_namespace(mine: set[int]) -> bool:
    """Whether no process but ``mine`` is in this process's mount namespace: a parent started
    inside a namespace of one command (``unshare``, ``ip netns exec``) serves nobody once that
    command has ended. A process whose namespace it may not read (another user's, or one outside
    a user namespace it runs in) is not counted: its own user's shell keeps it going."""
    own = os.readlink("/proc/self/ns/mnt")
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit() or int(entry.name) in mine:
            continue
        try:
            if os.readlink(f"/proc/{entry.name}/ns/mnt") == own:
                return False
        except OSError:  # it ended meanwhile, or it is not ours to read
            continue
    return True


def _threads() -> int:
    """This process's threads (Linux's task list)."""
    try:
        return len(os.listdir("/proc/self/task"))
    except FileNotFoundError:
        import threading

        return threading.active_count()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="evomas.bus.warm.warm_parent")
    parser.add_argument("--folder", type=Path, required=True)
    parser.add_argument("--digest", required=True)
    parser.add_argument("--plan", default="", help='JSON: {"modules": [...], "warmers": [[[modules], '
                        '"module:function"], ...]}, what to import and which functions load the compiled cores')
    parser.add_argument("--idle", type=float, default=IDLE_S, help="seconds without work before it ends")
    parser.add_argument("--room", default="", help="blank: room in this command line for the children's")
    parser.add_argument("--detach", action="store_true", help="fork and end at once: the parent is nobody's child")
    ns = parser.parse_args(argv)
    if ns.detach and os.fork():
        os._exit(0)
    lock = open(socket_path(ns.folder, ns.digest).with_suffix(".lock"), "a")  # held for the parent's life
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:  # another warm parent of this digest serves already
        return
    refuse_threaded()
    state = State(ns.digest, Plan(ns.plan), ns.idle)
    os.chdir(ns.folder)
    WarmParent(ns.folder, state).serve()


if __name__ == "__main__":
    main()
