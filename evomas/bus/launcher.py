"""The launcher and supervisor of a run.

It creates the run folder ``recordings/<run>/`` (credentials, router file, router socket,
process logs, recording parts), generates the passwords and the access-control list from the
topology, starts the router, then the world and the actors, each forked from the host's warm
parent or started as a fresh interpreter (:mod:`evomas.bus.warm.warm_spawn`; never a fork of
this process, whose zenoh session is open: it would hang), in a session of its own, so a
Ctrl-C reaches only the launcher, which then stops everything in order. It watches liveliness tokens (a SIGKILLed
actor is reported dead within milliseconds) and heartbeats (a frozen or hung loop is reported
after ``HUNG_AFTER_S``), can signal any actor by name, restarts ended actors as their spec's
:class:`evomas.bus.supervision.RestartPolicy` says (in wall time),
and on exit (normal, exception or Ctrl-C) stops every process it started, merges the
recording parts into ``recordings/<run>.rrd``, verifies it and removes the run folder.
Every child also watches its parent, so even a SIGKILLed launcher leaves no orphan for long.
"""

from __future__ import annotations

import contextlib
import json
import os
import queue
import shutil
import signal
import subprocess
import tempfile
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import zenoh

from evomas.bus import (
    interrupts,
    messages,
    recorder,
)
from evomas.bus.codec import Decoder, encode
from evomas.bus.files import write_atomic
from evomas.bus.keys import Keys, user_of
from evomas.bus.routing.acl import access_control, generate_passwords, write_credentials
from evomas.bus.routing.config import RUNTIME_ENV, Endpoint
from evomas.bus.routing.router import write_router_file
from evomas.bus.routing.tls import run_certificates
from evomas.bus.session import PASSWORD_ENV, ProcessContext
from evomas.bus.settings import round_trip, to_params
from evomas.bus.supervision import RestartPolicy, within_intensity
from evomas.bus.warm.warm_spawn import FreshSpawner, Process, WarmSpawner, make_spawner

NEVER = RestartPolicy()
SOCKET_PATH_MAX = 100  # sun_path is 108 bytes on Linux
STOP_GRACE_S = 5.0
HUNG_AFTER_S = 1.0  # an actor without a heartbeat for this long is reported hung


@dataclass(frozen=True)
class ActorSpec:
    """One process to start: actor ``name`` running ``python -m module`` (or a ``.py`` script)
    with ``settings``, the frozen settings dataclass of its kind (None: it has none). The
    settings are sent and rebuilt here first, so a bad one fails before anything starts."""

    name: str
    module: str
    settings: Any = None
    restart: RestartPolicy = NEVER

    def __post_init__(self) -> None:
        if self.settings is not None:
            round_trip(self.settings)

    @property
    def params(self) -> dict[str, Any]:
        """The settings' wire form."""
        return {} if self.settings is None else to_params(self.settings)


@dataclass(frozen=True)
class Event:
    """Something the supervisor saw: kind is alive, dead, hung, exited, restarted or
    ``gave up`` (an ended actor that its restart intensity keeps dead)."""

    time: float
    name: str
    kind: str


class Launcher:
    """Start, supervise and clean up one run. Use as a context manager."""

    def __init__(self, run: str, topology: dict[str, list[str]], recordings: Path = Path("recordings"),
                 record: bool = True, listen: Endpoint | None = None,
                 viewer: str | None = None, routers: int = 1,
                 spawner: FreshSpawner | WarmSpawner | None = None):
        self.keys = Keys(run)
        self.run = run
        self.topology = topology
        self.recordings = Path(recordings).resolve()
        self.run_dir = self.recordings / run
        self.record = record
        self.viewer = viewer  # recording processes also stream to this rerun gRPC url
        self.listen = listen
        self.hung_after_s = HUNG_AFTER_S
        if routers < 1 or (routers > 1 and listen is not None):
            raise ValueError(f"{routers} routers: a run has one or more, and more than one only on this "
                             "machine's Unix sockets (no --listen)")
        self.n_routers = routers
        self.spawner = spawner or make_spawner()
        self.routers: list[Process] = []
        self.procs: dict[str, Process] = {}
        self._retired: list[Process] = []  # the ended processes of restarted actors, reaped at close
        self.starts: dict[str, list[float]] = {}  # per actor, the monotonic times it was started
        self.specs: dict[str, ActorSpec] = {}
        self.alive: dict[str, bool] = {}
        self.events: list[Event] = []
        self._beats: dict[str, float] = {}
        self._hung: set[str] = set()
        self._exited: set[str] = set()
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._session: zenoh.Session | None = None
        self._declared: list[Any] = []
        self._sock_dir: str | None = None
        self.merged: Path | None = None
        self.tick, self.max_ticks, self.held = 0, 0, False
        self._decode = Decoder(run, owner="launcher")

    # ---- start ------------------------------------------------------------------------
    def __enter__(self) -> Launcher:
        try:
            self.start()
        except BaseException:
            self.close(merge=False)
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _endpoint(self) -> Endpoint:
        if self.listen is not None:
            return self.listen
        names = ["router.sock"] + [f"router{i}.sock" for i in range(1, self.n_routers)]
        folder = self.run_dir
        if len(str(folder / names[-1])) > SOCKET_PATH_MAX:  # too long for a Unix socket: use a short temp dir
            self._sock_dir = tempfile.mkdtemp(prefix="evomas-")
            folder = Path(self._sock_dir)
        first, *more = (Endpoint.unix(str(folder / n)).locator for n in names)
        return Endpoint(first, "", tuple(more))

    def start(self) -> None:
        """Run folder, credentials, ACL, routers, and the launcher's own session."""
        self.run_dir.mkdir(parents=True, exist_ok=False)
        (self.run_dir / "logs").mkdir()
        self.passwords = generate_passwords(list(self.topology))
        mesh = self.n_routers > 1
        creds = write_credentials(self.run_dir / "credentials", self.passwords, mesh)
        self.endpoint, tls = self._endpoint(), None
        if self.endpoint.tls:  # a CA of the run's own; clients verify the router against it
            files = run_certificates(self.run_dir / "tls", self.endpoint.host)
            self.endpoint = Endpoint(self.endpoint.locator, str(files.ca))
            tls = (str(files.key), str(files.certificate))
        acl = access_control(self.keys, self.topology, mesh)
        for i, locator in enumerate(self.endpoint.locators):  # router i > 0 joins router 0's mesh
            spec = write_router_file(self.run_dir / f"router{i}.json", Endpoint(locator, self.endpoint.ca), creds,
                                     self.passwords["router"], acl, tls, tuple(self.endpoint.locators[:1] if i else ()))
            command = ["-m", "evomas.bus.routing.router", str(spec), str(os.getpid())]
            self.routers.append(self._popen(command, "router" if not i else f"router{i}", {}))
            self._wait_router_ready(self.routers[-1])
        try:
            self._session = self._context("launcher", {}).open_session()
        except zenoh.ZError as err:  # the router went while the run started
            raise RouterEnded(f"the launcher could not reach the run's router: {str(err).splitlines()[0]}") from None
        self._declared.append(self._session.liveliness().declare_subscriber(
            self.keys.all_alive(), self._on_token, history=True))
        self._declared.append(self._session.declare_subscriber(
            self.keys.all_heartbeats(), self._on_beat))
        self._declared.append(self._session.declare_subscriber(
            self.keys.progress(), self._on_progress))

    def _wait_router_ready(self, router: Process, timeout: float = 10.0) -> None:
        """Until the router says it is ready; :class:`RouterEnded` in one line if it ended (or
        never said so) first: a signal may come to it at any moment of its start."""
        line = _readline(router, timeout)
        if line.strip() == "router ready":
            return
        with contextlib.suppress(subprocess.TimeoutExpired):
            router.wait(1.0)
        how = "did not say it was ready" if router.poll() is None else f"ended ({ended(router.returncode)})"
        tail = self.log_tail("router").strip().splitlines()
        raise RouterEnded(f"the run's router {how} while it started" + (f": {tail[-1]}" if tail else ""))

    @property
    def _router(self) -> Process | None:
        """The first router, the one every client tries first."""
        return self.routers[0] if self.routers else None

    def _popen(self, target: list[str], name: str, env_extra: dict[str, str]) -> Process:
        """Start ``python TARGET...`` (``-m module args`` or ``script args``) as process ``name``."""
        interrupts.check()  # nothing new starts once the command was asked to stop
        log = open(self.run_dir / "logs" / f"{user_of(name)}.log", "ab")
        env = {**os.environ, **env_extra, "PYTHONUNBUFFERED": "1"}
        if name.startswith("router"):
            # zenoh's default threads (evomas/bus/routing/config.py): this process's own session may have put the
            # actors' one-thread runtime into its environment, and a router on one thread stalled
            # when a far link died, long enough for the world's own link to expire with it
            env.pop(RUNTIME_ENV, None)
        try:
            return self.spawner.start(target, env, subprocess.PIPE if name.startswith("router") else log, log, name)
        finally:
            log.close()

    def _context(self, name: str, params: dict[str, Any], incarnation: int = 0) -> ProcessContext:
        recordings = self.recordings if self.record else None
        return ProcessContext(self.run, name, self.endpoint, self.passwords[user_of(name)],
                              os.getpid(), recordings, params, self.viewer if self.record else None, incarnation)

    def spawn(self, spec: ActorSpec) -> Process:
        """Start one actor process (its name must be in the topology or be the world); a name
        started before is a restart: its process is told its incarnation (earlier starts)."""
        starts = self.starts.setdefault(spec.name, [])
        ctx = self._context(spec.name, spec.params, len(starts))
        starts.append(time.monotonic())
        if spec.name in self.procs:
            self._retired.append(self.procs[spec.name])
            self._exited.discard(spec.name)
        # A module name, or a script path (the benchmarks' actors live in bench/).
        target = [spec.module] if spec.module.endswith(".py") else ["-m", spec.module]
        proc = self._popen([*target, *ctx.argv()], spec.name, {PASSWORD_ENV: ctx.password})
        self.procs[spec.name] = proc
        self.specs[spec.name] = spec
        self.alive.setdefault(spec.name, False)
        self._beats[spec.name] = time.monotonic()
        self._hung.discard(spec.name)
        self._write_pids()
        return proc

    def _write_pids(self) -> None:
        # For ``evomas kill NAME`` from another terminal.
        write_atomic(self.run_dir / "pids.json", json.dumps({name: proc.pid for name, proc in self.procs.items()}))

    # ---- zenoh threads: only enqueue ----------------------------------------------------
    def _on_token(self, sample: zenoh.Sample) -> None:
        kind = "alive" if sample.kind == zenoh.SampleKind.PUT else "dead"
        self._queue.put(Event(time.monotonic(), self.keys.name_of(str(sample.key_expr)), kind))

    def _on_progress(self, sample: zenoh.Sample) -> None:
        msg = self._decode(sample.payload.to_bytes(), str(sample.key_expr))
        if msg is not None:
            self.tick, self.max_ticks, self.held = msg.tick, msg.body.max_ticks, msg.body.held

    def _on_beat(self, sample: zenoh.Sample) -> None:
        self._queue.put(Event(time.monotonic(), self.keys.name_of(str(sample.key_expr)), "beat"))

    # ---- supervision --------------------------------------------------------------------
    def poll(self) -> list[Event]:
        """Take what the watchers saw, check heartbeats and exits, restart; new events."""
        interrupts.check()
        new: list[Event] = []
        while True:
            try:
                ev = self._queue.get_nowait()
            except queue.Empty:
                break
            if ev.kind == "beat":
                self._beats[ev.name] = ev.time
                self._hung.discard(ev.name)
                continue
            self.alive[ev.name] = ev.kind == "alive"
            new.append(ev)
        new += self._check_hung() + self._check_exits()
        self.events += new
        return new

    def _check_hung(self) -> list[Event]:
        now, out = time.monotonic(), []
        for name, proc in self.procs.items():
            late = now - self._beats.get(name, now) > self.hung_after_s
            if late and proc.poll() is None and name not in self._hung:
                self._hung.add(name)
                out.append(Event(now, name, "hung"))
        return out

    def _check_exits(self) -> list[Event]:
        out = []
        for name, proc in list(self.procs.items()):
            if proc.poll() is None or name in self._exited:
                continue
            self._exited.add(name)
            now = time.monotonic()
            out.append(Event(now, name, "exited"))
            policy = self.specs[name].restart
            if not policy.wants(proc.returncode):
                continue
            if within_intensity(policy, tuple(self.starts[name][1:]), now):
                self.spawn(self.specs[name])
                out.append(Event(now, name, "restarted"))
            else:
                out.append(Event(now, name, "gave up"))
        return out

    def wait_for(self, predicate, timeout: float, step: float = 0.005) -> bool:
        """Poll until ``predicate()`` holds; False after ``timeout`` seconds."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.poll()
            if predicate():
                return True
            time.sleep(step)
        self.poll()
        return bool(predicate())

    def wait_alive(self, names: Iterable[str], timeout: float = 20.0) -> None:
        """Block until every named actor's liveliness token is seen; TimeoutError otherwise,
        :class:`RouterEnded` as soon as every router has ended."""
        names = list(names)
        alive = self.wait_for(lambda: all(self.alive.get(n) for n in names) or self.router_code() is not None,
                              timeout)
        if self.router_code() is not None:
            raise RouterEnded(f"the router ended ({ended(self.router_code())}) while the run started")
        if not alive:
            missing = [n for n in names if not self.alive.get(n)]
            raise TimeoutError(f"not alive after {timeout:.0f} s: {', '.join(missing)}"
                               f"\n{self.log_tail(missing[0])}")

    def wait_exit(self, name: str, timeout: float | None = None) -> int:
        """Wait for one process to exit and return its exit code."""
        proc = self.procs[name]
        end = None if timeout is None else time.monotonic() + timeout
        while proc.poll() is None:
            if end is not None and time.monotonic() > end:
                raise TimeoutError(f"{name} still running after {timeout} s")
            self.poll()
            time.sleep(0.01)
        self.poll()
        return proc.returncode

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        """Send ``sig`` to one actor while the run goes on."""
        proc = self.procs.get(name)
        if proc is None:
            raise KeyError(f"no actor named {name!r}")
        if proc.poll() is None:
            proc.send_signal(sig)

    def resume_world(self) -> None:
        """Let a world held for an exact fault injection run on (see :mod:`evomas.world.clock`)."""
        self._session.put(self.keys.control("world"), encode(self.run, self.tick, messages.CONTROL(command="resume")))

    def router_code(self) -> int | None:
        """The exit code of the last router to end once every router has ended, else None
        (with several routers, the run goes on while one is left)."""
        codes = [r.poll() for r in self.routers]
        return None if not codes or None in codes else codes[-1]

    def routers_lost(self) -> list[int]:
        """The indices of the routers that have ended."""
        return [i for i, r in enumerate(self.routers) if r.poll() is not None]

    def kill_router(self, index: int = 0, sig: int = signal.SIGKILL) -> None:
        """Signal router ``index`` (0: the one every client tries first), to test failover."""
        if self.routers[index].poll() is None:
            self.routers[index].send_signal(sig)

    def pid(self, name: str) -> int:
        """The process id of actor ``name``, or of the router for ``"router"``."""
        return self._router.pid if name == "router" else self.procs[name].pid

    def log_tail(self, name: str, lines: int = 15) -> str:
        path = self.run_dir / "logs" / f"{user_of(name)}.log"
        text = path.read_text(errors="replace") if path.exists() else ""
        return "\n".join(text.splitlines()[-lines:])

    # ---- stop -----------------------------------------------------------------------------
    def _stop_all(self, procs: list[Process]) -> None:
        for proc in procs:
            if proc.poll() is None:
                proc.send_signal(signal.SIGCONT)  # a stopped process cannot act on SIGTERM
                proc.terminate()
        end = time.monotonic() + STOP_GRACE_S
        for proc in procs:
            try:
                proc.wait(max(0.0, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()

    def close(self, merge: bool = True) -> Path | None:
        """Stop every process (actors first, router last), merge the recording, clean up; an
        interrupt does not cut it short, and one that came meanwhile is raised once it is done
        (``KeyboardInterrupt``): a Ctrl-C while the recording merges still ends the command as
        interrupted, with everything stopped and the recording whole."""
        with interrupts.held():
            merged = self._close(merge)
        interrupts.check()
        return merged

    def _close(self, merge: bool) -> Path | None:
        self._stop_all([*self._retired, *self.procs.values()])
        for entity in reversed(self._declared):
            entity.undeclare()
        self._declared.clear()
        if self._session is not None:
            self._session.close()
            self._session = None
        if self.routers:
            self._stop_all(self.routers)
            for router in self.routers:
                router.stdout.close()
            self.routers = []
        if merge and self.record and self.run_dir.exists():
            self.merged = self._merge()
        self._cleanup()
        return self.merged

    def _merge(self) -> Path | None:
        parts = sorted(self.run_dir.glob("*.rrd"))
        if not parts:
            return None
        out = self.recordings / f"{self.run}.rrd"
        recorder.merge(parts, out)
        recorder.verify(out)
        return out

    def _cleanup(self) -> None:
        if self.run_dir.exists():
            shutil.rmtree(self.run_dir)
        if self._sock_dir is not None:
            shutil.rmtree(self._sock_dir, ignore_errors=True)


class RouterEnded(RuntimeError):
    """Every router of the run ended: the bus is gone."""


def ended(code: int) -> str:
    """How a process ended, from its return code: ``signal 9`` or ``exit code 1``."""
    return f"signal {-code}" if code < 0 else f"exit code {code}"


def _readline(proc: Process, timeout: float) -> str:
    """One line of ``proc``'s stdout, or '' if it exits or ``timeout`` passes."""
    import selectors

    with selectors.DefaultSelector() as sel:
        sel.register(proc.stdout, selectors.EVENT_READ)
        if not sel.select(timeout):
            return ""
    return proc.stdout.readline()
