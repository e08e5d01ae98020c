"""Run one multi-process experiment: launcher, world, actors, kill schedule, progress bar.

The world process is the clock; the run ends when it exits. Its summary travels through a
private temporary file that is removed afterwards, so a run leaves only its merged
recording ``recordings/<run>.rrd`` behind.
"""

from __future__ import annotations

import json
import os
import secrets
import signal
import statistics
import tempfile
import time
from contextvars import ContextVar
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from evomas.bus.files import disk_full, write_atomic
from evomas.bus.keys import check_actor_name
from evomas.bus.launcher import ActorSpec, Launcher, RouterEnded, ended
from evomas.bus.routing.config import Endpoint
from evomas.bus.warm.warm_spawn import STATUS_LOST, make_spawner
from evomas.experiments import cores, plugins, registry

SIGNALS = {"kill": signal.SIGKILL, "term": signal.SIGTERM, "stop": signal.SIGSTOP}
ROUTER = "router"


def new_run_id(experiment: str) -> str:
    """``<experiment>-<UTC date-time>-<4 hex>``: sortable, unique, short enough for sockets."""
    return f"{experiment}-{time.strftime('%Y%m%d-%H%M%S', time.gmtime())}-{secrets.token_hex(2)}"


@dataclass(frozen=True)
class Kill:
    """A scheduled signal: ``robot/3@5000`` kills robot 3 once the world reaches tick 5000;
    a ``stop`` (SIGSTOP) is followed by SIGCONT ``for_s`` seconds later."""

    name: str
    tick: int
    signal: str = "kill"
    for_s: float = 0.0

    @classmethod
    def parse(cls, text: str) -> Kill:
        """``NAME@TICK``; NAME ``router`` is the router every client tries first (failover)."""
        name, sep, tick = text.partition("@")
        if not sep or not tick.isdigit():
            raise ValueError(f"bad kill {text!r}: expected NAME@TICK, e.g. robot/3@5000")
        return cls(name if name == ROUTER else check_actor_name(name), int(tick))


@dataclass
class RunResult:
    """What a run gave: the world's summary, the merged recording, the supervisor's events."""

    run: str
    summary: dict[str, Any]
    recording: Path | None
    events: list[Any] = field(default_factory=list)
    wall_s: float = 0.0
    exits: dict[str, str] = field(default_factory=dict)
    launch_s: float = 0.0  # from the command's start (else the call's) to the world's first tick (CLOCK_MONOTONIC
    # is shared by processes)
    spawn: str = ""  # how its processes started: warm or fresh
    faults: Any = None  # the experiment's evomas.experiments.faults.FaultPlan, when it set one
    routers_lost: dict[int, int] = field(default_factory=dict)  # router index -> the cycle it ended at

    def exit_lines(self) -> list[str]:
        """One line per actor that ended during the run without a scheduled kill, with the
        last line of its log (what a user needs to tell a crash from a kill by hand)."""
        return [f"  {name} ended during the run ({why})" for name, why in sorted(self.exits.items())]

    def footer(self) -> list[str]:
        """The end of every run's printed summary: dropped messages, actors that ended during
        the run, and the recording with the command that replays it."""
        lines = [f"  dropped messages: {self.summary['dropped']}"] if self.summary["dropped"] else []
        lines += [f"  router {i} ended at cycle {tick}; the run went on through the others (longest tick "
                  f"{self.summary.get('longest_tick_s', 0):.3f} s, at cycle {self.summary.get('longest_tick')})"
                  for i, tick in sorted(self.routers_lost.items())]
        lines += self.exit_lines()
        if self.launch_s:
            lines.append(f"  first cycle {self.launch_s:.2f} s after the command started ({self.spawn} processes)")
        if holds := self.summary.get("restart_holds_s"):
            lines.append(f"  each restart held the world {1e3 * statistics.median(holds):.0f} ms "
                         f"(median of {len(holds)}, max {1e3 * max(holds):.0f} ms)")
        if self.recording:
            lines += [f"recording: {self.recording}", f"  replay: evomas replay {self.recording}"]
            if self.recording.with_suffix(".toml").is_file():
                lines.append(f"  repeat: evomas run {self.recording.with_suffix('.toml')}")
        return lines


def _bar(enabled: bool) -> Progress:
    return Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                    TimeElapsedColumn(), disable=not enabled, transient=False)


@dataclass(frozen=True)
class Spawn:
    """A scheduled start: actor ``spec`` joins once the world reaches ``tick`` (lockstep: the
    world holds before ``tick`` until it is up, so it takes part from ``tick`` exactly)."""

    spec: ActorSpec
    tick: int

    @property
    def name(self) -> str:
        return self.spec.name


@dataclass(frozen=True)
class Restart:
    """A scheduled restart (lockstep): actor ``name``, dead, is started again before ``tick``."""

    name: str
    tick: int


Item = Kill | Spawn | Restart


def _held_for(item: Item) -> bool:
    """Items the lockstep world holds for: kills (not stops: they delay, they change nothing),
    restarts and late starts (a process takes seconds to start on a busy machine: unheld, where
    a joiner came in would depend on it)."""
    return isinstance(item, Restart | Spawn) or (isinstance(item, Kill) and item.signal != "stop"
                                                  and item.name != ROUTER)


def _fire(launcher: Launcher, item: Item, conts: list[tuple[float, str]]) -> None:
    if isinstance(item, Kill) and item.name == ROUTER:
        launcher.kill_router(0, SIGNALS[item.signal])
    elif isinstance(item, Kill):
        launcher.kill(item.name, SIGNALS[item.signal])
        if item.signal == "stop":
            conts.append((time.monotonic() + item.for_s, item.name))
    elif isinstance(item, Restart):
        launcher.spawn(launcher.specs[item.name])
    else:
        launcher.spawn(item.spec)


def _due(todo: list[Item], launcher: Launcher, exact: bool) -> list[Item]:
    """Items whose tick has come; exact ones only while the world holds at their tick."""
    return [k for k in todo if launcher.tick >= k.tick
            and not (exact and _held_for(k) and not (launcher.held and launcher.tick == k.tick))]


def _continue(launcher: Launcher, conts: list[tuple[float, str]]) -> None:
    """SIGCONT the stopped actors whose stop is over."""
    now = time.monotonic()
    for when, name in [c for c in conts if c[0] <= now]:
        conts.remove((when, name))
        launcher.kill(name, signal.SIGCONT)


def _resume_when_dead(launcher: Launcher, killed: list[str]) -> None:
    launcher.wait_for(lambda: not any(launcher.alive.get(n) for n in killed), 10)
    launcher.resume_world()


def _note_exits(launcher: Launcher, events: list, scheduled: set[str], exits: dict[str, str]) -> None:
    for ev in events:
        if ev.kind == "exited" and ev.name != "world" and ev.name not in scheduled \
                and launcher.procs[ev.name].returncode != 0:  # 0: it stopped as asked (the world's end)
            last = (launcher.log_tail(ev.name, 1) or "no log").strip()
            exits[ev.name] = f"exit code {launcher.procs[ev.name].returncode}; last log line: {last}"


def _note_routers(launcher: Launcher, lost: dict[int, int]) -> None:
    for i in launcher.routers_lost():
        lost.setdefault(i, launcher.tick)


DISK_EVERY_S = 0.5


def _supervise(launcher: Launcher, schedule: list[Item], show: bool, label: str, exact: bool,
               exits: dict[str, str], lost: dict[int, int]) -> int | None:
    """The world's exit code, once it ended; None if the run's disk filled up first."""
    todo = sorted(schedule, key=lambda k: k.tick)
    scheduled = {k.name for k in schedule if isinstance(k, Kill)}
    resumed: set[int] = set()
    conts: list[tuple[float, str]] = []
    disk_checked = time.monotonic()
    with _bar(show) as bar:
        task = bar.add_task(label, total=None)
        while launcher.procs["world"].poll() is None:
            if time.monotonic() - disk_checked > DISK_EVERY_S:
                disk_checked = time.monotonic()
                if disk_full(launcher.run_dir):
                    return None
            _note_exits(launcher, launcher.poll(), scheduled, exits)
            _note_routers(launcher, lost)
            _continue(launcher, conts)
            due = _due(todo, launcher, exact)
            for item in due:
                todo.remove(item)
                _fire(launcher, item, conts)
            if exact and launcher.held and launcher.tick not in resumed:
                resumed.add(launcher.tick)
                _resume_when_dead(launcher, [k.name for k in due if isinstance(k, Kill) and _held_for(k)])
            bar.update(task, completed=launcher.tick, total=launcher.max_ticks or None)
            time.sleep(0.002 if exact and (todo or conts) else 0.02)  # fast only while an exact fault is to come
        bar.update(task, completed=launcher.tick)
    return launcher.wait_exit("world")


def _holds(items: list[Item], kind: type | tuple[type, ...]) -> dict[int, tuple[str, ...]]:
    """A world's hold table: tick -> names of the actors killed (``Kill``) or started again or
    for the first time (``Restart``, ``Spawn``) before it."""
    hold: dict[int, tuple[str, ...]] = {}
    for k in items:
        if isinstance(k, kind) and _held_for(k):
            hold[k.tick] = (*hold.get(k.tick, ()), k.name)
    return hold


@dataclass(frozen=True)
class RunOptions:
    """How a run is started and kept, beside what runs in it.

    ``recordings``: the folder its recording goes to (``record=False``: none).
    ``kills``: the schedule of kills, stops, restarts and late starts, fired as the world
    reaches their tick.
    ``progress``: a progress bar on the terminal.
    ``listen``: where the router listens (another host's actors connect there).
    ``run``: the run's id (default: a new one).
    ``viewer``: a rerun gRPC url that the recording processes also stream to (live viewing).
    ``routers``: more than one makes a mesh that the clients fail over in (kill ``router``).
    ``settings_file``: the run's resolved experiment file (:mod:`evomas.experiments.runfile`), written
    beside its recording (``<run>.toml``) once the recording is merged.
    ``spawn``: ``warm`` (processes forked from the host's warm parent) or ``fresh`` (each a new
    interpreter); empty: ``EVOMAS_SPAWN``, else warm (docs/design/warm.md).
    """

    recordings: Path = Path("recordings")
    record: bool = True
    kills: tuple[Item, ...] | list[Item] = ()
    progress: bool = True
    listen: Endpoint | None = None
    run: str | None = None
    viewer: str | None = None
    routers: int = 1
    settings_file: str = ""
    spawn: str = ""


def run_experiment(experiment: str, topology: dict[str, list[str]], world: ActorSpec,
                   actors: list[ActorSpec], options: RunOptions = RunOptions()) -> RunResult:
    """Start everything, supervise until the world exits, clean up, return the result.

    With the lockstep clock kills and restarts are exact: the world holds before their tick
    until the actor is dead, or back (see :mod:`evomas.world.clock`), so the run stays deterministic.
    """
    started = time.monotonic()
    began = COMMAND_BEGAN.pop() if COMMAND_BEGAN else started
    o = options
    run, recordings, kills, progress = o.run or new_run_id(experiment), o.recordings, o.kills, o.progress
    if full := disk_full(recordings):
        raise RunFailed(f"{full}: no run was started")
    cores.prepare(progress)  # every experiment's, compiled once here, so that no actor process compiles them
    fd, summary_path = tempfile.mkstemp(prefix=f"{run}-", suffix=".json")
    os.close(fd)
    clock = world.settings.clock
    exact = clock.mode == "lockstep"
    clock = replace(clock, summary_path=summary_path, hold=_holds(list(kills), Kill) if exact else {},
                    rejoin=_holds(list(kills), (Restart, Spawn)) if exact else {})
    world = replace(world, settings=replace(world.settings, clock=clock))
    failure, launcher = None, None
    try:
        lost: dict[int, int] = {}
        spawner = make_spawner(o.spawn or None, warm_plan())
        with Launcher(run, topology, recordings, o.record, o.listen, o.viewer, o.routers, spawner) as launcher:
            for spec in (world, *actors):
                launcher.spawn(spec)
            _wait_started(launcher, run, [world.name, *(a.name for a in actors)])
            exits: dict[str, str] = {}
            code = _supervise(launcher, list(kills), progress, experiment, exact, exits, lost)
            failure = _infrastructure_fault(launcher, code) if code is not None else _disk_fault(launcher)
        text = Path(summary_path).read_text()
        if not failure and not text:  # a world whose end was lost with the warm parent, and that wrote none
            failure = f"the world process ended at cycle {launcher.tick} without its summary"
        if failure:
            kept = f"; the recording so far: {launcher.merged}" if launcher.merged else ""
            raise RunFailed(f"run {run}: {failure}{kept}", json.loads(text) if text else None)
        summary = json.loads(text)
    finally:
        os.unlink(summary_path)
        if o.settings_file and launcher is not None and launcher.merged:  # an interrupted run's too
            write_atomic(launcher.merged.with_suffix(".toml"), o.settings_file)
    result = RunResult(run, summary, launcher.merged, launcher.events, time.monotonic() - started, exits,
                       summary["first_tick_at"] - began, routers_lost=lost, spawn=_spawned(spawner))
    if (finished := FINISHED.get()) is not None:
        finished.append(result)
    return result


COMMAND_BEGAN: list[float] = []  # when the ``evomas`` command began (time.monotonic), until its first run takes it


def _spawned(spawner) -> str:
    """How a run's processes were started: warm, fresh, or fresh after the warm parent failed."""
    return spawner.mode if getattr(spawner, "fresh", None) is None else "fresh (the warm parent could not serve)"


def warm_plan() -> str:
    """What a new warm parent imports and runs while it waits, as the JSON it takes: every
    registered world's module, then every process kind's (a world's import tells the parent that
    it needs a spare, so first: the spare is ready soonest); each experiment's warm-up of its
    compiled cores with the modules of its processes (run before the first of them is forked),
    and the joints' compiled waves if numba's cache holds them (never compiled there)."""
    modules, warmers = [], []
    for e in plugins.registered():
        users = [m for m in [*e.worlds.values(), *(module for module, _ in e.actors.values())] if not m.endswith(".py")]
        modules += users
        warmers += [[users, f"{e.warm.__module__}:{e.warm.__qualname__}"]] if e.warm is not None else []
    joint = registry.actors().get("joint")
    if joint is not None and cores.joint_waves_cached():
        warmers.append([[joint[0]], f"{cores.__name__}:{cores.warm_joint_waves.__name__}"])
    worlds = [m for m in modules if m in registry.worlds().values()]
    return json.dumps({"modules": list(dict.fromkeys([*worlds, *modules])), "warmers": warmers})


# The runs of the command being called from Python (:func:`evomas.experiments.cli.call`) are
# collected here as they end; None outside such a call.
FINISHED: ContextVar[list[RunResult] | None] = ContextVar("finished_runs", default=None)

START_S, START_PER_PROCESS_S = 20.0, 1.0  # 22 joints on two busy cores took more than 20 s


def _wait_started(launcher: Launcher, run: str, names: list[str]) -> None:
    """Every process of the run alive, or RunFailed in one line naming a missing one (one that
    has ended, if any: its log says why)."""
    try:
        launcher.wait_alive(names, START_S + START_PER_PROCESS_S * len(names))
    except RouterEnded as err:
        raise RunFailed(f"run {run}: {err}: no actor was declared dead") from None
    except TimeoutError as err:
        missing = [n for n in names if not launcher.alive.get(n)] or names
        missing = next((n for n in missing if launcher.procs[n].poll() is not None), missing[0])
        last = launcher.log_tail(missing, 1).strip()
        raise RunFailed(f"run {run}: {str(err).splitlines()[0]}" + (f"; {missing}'s last log line: {last}" if last
                                                                  else "")) from None


class RunFailed(RuntimeError):
    """The run's infrastructure failed (the router or the world): one line says which;
    ``summary`` is the world's, if it could still write one."""

    def __init__(self, message: str, summary: dict | None = None) -> None:
        super().__init__(message)
        self.summary = summary


def _disk_fault(launcher: Launcher) -> str:
    """A run whose disk filled up: stopped, and its recording's parts removed (a full disk
    cannot hold their merge)."""
    launcher.record = False
    full = disk_full(launcher.run_dir) or f"the disk of {launcher.run_dir} filled up"
    return f"{full} at cycle {launcher.tick}: the run stopped there and its recording's " \
        "parts were removed to free the disk"


def _infrastructure_fault(launcher: Launcher, world_code: int) -> str | None:
    """What failed, in one line, when the world did not end normally: the router (the world
    then stops without declaring anyone dead) or the world itself."""
    router = launcher.router_code()
    if router is not None:
        return f"the router ended ({ended(router)}) at cycle {launcher.tick}: the bus is gone and the run stopped " \
               "there; no actor was declared dead"
    if world_code == STATUS_LOST and launcher.spawner.mode == "warm":  # its end went with the warm parent:
        return None  # the summary it wrote at its end says whether it ended well (read next)
    if world_code != 0:
        last = launcher.log_tail("world", 1).strip()
        return f"the world process ended ({ended(world_code)}) at cycle {launcher.tick}" + \
            (f"; its last log line: {last}" if last else "")
    return None
