"""The ``evomas`` command line.

Every argument is checked before anything is created; a bad one prints a single line
``evomas: error: ...`` and exits with code 2, leaving no run folder behind.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from evomas.bus import interrupts
from evomas.bus.keys import check_actor_name, check_run_id, user_of
from evomas.bus.launcher import STOP_GRACE_S, RouterEnded
from evomas.bus.routing.acl import SUPERVISORS, write_private
from evomas.bus.warm import warm_spawn
from evomas.bus.warm.warm_spawn import make_spawner, start_early
from evomas.experiments import plugins, registry, runfile, runner, shot, viewer
from evomas.experiments.args import Parser, UsageError, argument_type, endpoint
from evomas.experiments.runner import SIGNALS, RunFailed


def cmd_replay(ns: argparse.Namespace) -> int:
    if ns.serve_web:
        grpc, web = ns.web_port + 1, ns.web_port
        print(f"serving {ns.file} to a browser: open http://127.0.0.1:{web}?url=rerun%2Bhttp%3A%2F%2Flocalhost%3A"
              f"{grpc}%2Fproxy (Ctrl-C stops)", flush=True)
        return viewer.serve(["--serve-web", "--web-viewer-port", str(web), "--port", str(grpc), str(ns.file)])
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        sys.stderr.write(f"evomas: no display for the viewer (neither DISPLAY nor WAYLAND_DISPLAY is set): "
                         f"`evomas replay --serve-web {ns.file}` serves it to a browser, `evomas shot {ns.file} "
                         f"OUT.png` renders it to a picture, `evomas inspect {ns.file}` prints what it holds\n")
        return 1
    return viewer.serve([str(ns.file)])


def cmd_inspect(ns: argparse.Namespace) -> int:
    from evomas.bus.recorder import summarise

    print("\n".join(summarise(ns.file).lines()))
    return 0


def _find_run(recordings: Path, run: str | None, marker: str = "pids.json") -> Path:
    """The folder of the one running run (or of ``run``) that holds ``marker``."""
    runs = sorted(p.parent for p in recordings.glob(f"*/{marker}"))
    if run is not None:
        runs = [r for r in runs if r.name == run]
    if len(runs) != 1:
        found = ", ".join(r.name for r in runs) or "none"
        raise UsageError(f"need exactly one running run (found: {found}); use --run")
    return runs[0]


def cmd_kill(ns: argparse.Namespace) -> int:
    pids = json.loads((_find_run(ns.recordings, ns.run) / "pids.json").read_text())
    if ns.name not in pids:
        raise UsageError(f"no actor {ns.name!r} in this run")
    os.kill(pids[ns.name], SIGNALS[ns.signal])
    print(f"sent SIG{ns.signal.upper()} to {ns.name} (pid {pids[ns.name]})")
    return 0


def cmd_actor(ns: argparse.Namespace) -> int:
    """Run one actor in the foreground, e.g. on another host, against a running router."""
    name = ns.kind if ns.id is None else f"{ns.kind}/{ns.id}"
    module = ns.module or registry.actors()[ns.kind][0]
    if ns.connect.tls and ns.ca is None:
        raise UsageError(f"--connect {ns.connect.locator} needs the run's CA certificate: --ca FILE")
    argv = ["-m", module, "--run", ns.run, "--name", check_actor_name(name),
            "--connect", ns.connect.locator, "--credentials", str(ns.credentials)]
    argv += (["--ca", str(ns.ca)] if ns.ca else []) + (["--params", ns.params] if ns.params else [])
    spawner = make_spawner(ns.spawn, runner.warm_plan())  # this host's warm parent, as a run's launcher uses
    actor = spawner.start([*argv, "--parent-pid", str(os.getpid())], dict(os.environ), None, None, name)
    try:
        return actor.wait()
    except KeyboardInterrupt:
        with interrupts.held():
            _stop(actor)
        sys.stderr.write(f"evomas: interrupted; {name} stopped and left the run\n")
        return 130


def cmd_warm(ns: argparse.Namespace) -> int:
    """``evomas warm status|start|stop``: this host's warm parents (docs/design/warm.md)."""
    if ns.action == "start":
        warm_spawn.wait_ready(warm_spawn.ensure_started(runner.warm_plan()))
    if ns.action == "stop":
        stopped = warm_spawn.stop_all()
        print(f"stopped {stopped} warm parent{'s' * (stopped != 1)}")
        return 0
    found = warm_spawn.parents()
    current = warm_spawn.host_digest()
    for parent in found:
        print(warm_spawn.status_line(parent, current))
    if not found:
        print(f"no warm parent in {warm_spawn.warm_folder()}: the next run starts one")
    return 0


def _stop(actor: subprocess.Popen) -> None:
    """Ask the actor to stop (it closes its recording and withdraws its token: the run sees it
    gone at once); killed if it has not within ``STOP_GRACE_S``."""
    actor.send_signal(signal.SIGTERM)
    try:
        actor.wait(STOP_GRACE_S)
    except subprocess.TimeoutExpired:
        actor.kill()
        actor.wait()


def cmd_credentials(ns: argparse.Namespace) -> int:
    """Only the named actors' lines of a running run's credentials file: what one host needs."""
    path = _find_run(ns.recordings, ns.run, "credentials") / "credentials"
    lines = dict(line.split(":", 1) for line in path.read_text().splitlines() if ":" in line)
    users = [user_of(check_actor_name(n)) for n in ns.names]
    unknown = [u for u in users if u not in lines or u in SUPERVISORS]
    if unknown:
        raise UsageError(f"no actor user {unknown[0]!r} in this run (the world's and the launcher's are never given)")
    text = "".join(f"{u}:{lines[u]}\n" for u in users)
    if ns.out is None:
        sys.stdout.write(text)
    else:
        write_private(ns.out, text)
        print(f"wrote {ns.out} (mode 0600): {', '.join(ns.names)}")
    return 0


def build_parser() -> Parser:
    parser = Parser(prog="evomas", description="Distributed evolutionary robotics laboratory.")
    parser.set_defaults(resolved="")  # a run's resolved experiment file: main() fills it in
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for experiment in plugins.registered():
        try:
            experiment.commands(sub)
        except (ValueError, argparse.ArgumentError) as err:  # an option it adds clashes with one there is
            raise plugins.PluginError(f"the experiment {experiment.name!r} cannot add its commands: {err}") from None
    p = sub.add_parser("run", help="run what an experiment file describes (FILE.toml, evomas/experiments/runfile.py); "
                                   "a recorded run writes its resolved file beside its recording")
    p.add_argument("file", type=Path, help="the experiment file, e.g. recordings/<run>.toml to repeat a run")
    p.add_argument("more", nargs=argparse.REMAINDER, help="options after the file's, which win: -- --seed 4")
    p.set_defaults(needs_file=True)
    p = sub.add_parser("replay", help="open a recording in the rerun viewer")
    p.add_argument("file", type=Path, help="a merged recording, recordings/<run>.rrd")
    p.add_argument("--serve-web", action="store_true", help="serve it to a browser instead (no display needed)")
    p.add_argument("--web-port", type=int, default=9090, help="the web viewer's port (its data: the next one)")
    p.set_defaults(func=cmd_replay, needs_file=True)
    shot.add_parser(sub)
    p = sub.add_parser("inspect", help="print what a recording holds (no viewer)")
    p.add_argument("file", type=Path, help="a merged recording, recordings/<run>.rrd")
    p.set_defaults(func=cmd_inspect, needs_file=True)
    p = sub.add_parser("kill", help="signal one actor of a running experiment")
    p.add_argument("name", type=argument_type(check_actor_name), help="the actor, e.g. robot/3")
    p.add_argument("--run", type=argument_type(check_run_id), help="the run (needed when several are going)")
    p.add_argument("--signal", choices=sorted(SIGNALS), default="kill", help="kill, term or stop (freeze)")
    p.add_argument("--recordings", type=Path, default=Path("recordings"), help="folder of the running runs")
    p.set_defaults(func=cmd_kill)
    p = sub.add_parser("actor", help="run one actor against a running router (multi-host)")
    p.add_argument("kind", choices=sorted(registry.actors()), help="the kind of actor")
    p.add_argument("--id", help="its id within the kind, e.g. 7 for robot/7")
    p.add_argument("--run", required=True, type=argument_type(check_run_id), help="the run to join")
    p.add_argument("--connect", required=True, type=endpoint, help="the run's router, tls/HOST:PORT or tcp/HOST:PORT")
    p.add_argument("--credentials", required=True, type=Path, help="the credentials file holding its password")
    p.add_argument("--ca", type=Path, help="the run's CA certificate, recordings/<run>/tls/ca.pem (tls/ endpoints)")
    p.add_argument("--params", help="its settings as JSON, as the launcher gives the actors it starts "
                                    "(default: the kind's defaults)")
    p.add_argument("--module", help="the module to run instead of the kind's: a robot of another rule than the "
                                    "chapter's is evomas.agents.swarm.rule_actor, its rule in --params")
    p.set_defaults(func=cmd_actor)
    p.add_argument("--spawn", choices=("warm", "fresh"), default=None,
                   help="warm: forked from this host's warm parent (default: $EVOMAS_SPAWN, else warm)")
    p = sub.add_parser("warm", help="this host's warm parent, which forks the processes of runs: "
                                    "status, start (and wait until it is ready) or stop")
    p.add_argument("action", choices=("status", "start", "stop"),
                   help="status: every warm parent of this host; start: one for this code, ready; stop: all")
    p.set_defaults(func=cmd_warm)
    p = sub.add_parser("credentials", help="the passwords of some actors of a running run, for another host")
    p.add_argument("names", nargs="+", help="the actors, e.g. robot/2 robot/3")
    p.add_argument("--run", type=argument_type(check_run_id), help="the run (needed when several are going)")
    p.add_argument("--out", type=Path, help="write them to this file, mode 0600 (default: standard output)")
    p.add_argument("--recordings", type=Path, default=Path("recordings"), help="folder of the running runs")
    p.set_defaults(func=cmd_credentials)
    return parser


def main(argv: list[str] | None = None) -> int:
    signal.signal(signal.SIGPIPE, signal.SIG_DFL)  # `evomas inspect ... | head` ends quietly
    interrupts.defer()  # held while the parser loads the experiments: nothing is started yet
    try:
        parser = build_parser()
    except plugins.PluginError as err:
        sys.stderr.write(f"evomas: error: {err}\n")
        return 2
    given = sys.argv[1:] if argv is None else list(argv)
    ns = parser.parse_args(given)
    if getattr(ns, "needs_file", False) and not ns.file.is_file():
        parser.error(f"no such {'file' if ns.command == 'run' else 'recording'}: {ns.file}")
    if ns.command == "run":
        ns, given = _from_file(parser, ns)
    ns.resolved = runfile.resolved(parser, given)
    if hasattr(ns, "spawn") and (ns.spawn or "warm") == "warm":
        start_early(runner.warm_plan())  # the warm parent imports while this command prepares its run
    interrupts.install()  # SIGTERM like Ctrl-C: every command cleans up after itself
    try:
        interrupts.check()  # one that came while the command was importing
        return ns.func(ns)
    except UsageError as err:
        parser.error(str(err))
    except KeyboardInterrupt:
        return _interrupted()
    except Exception as err:
        return _failed(err)
    return 1


@dataclass(frozen=True)
class Run:
    """What a command called from Python gave: its ``command`` words, its ``settings`` (every
    option by its long name, as the run's resolved experiment file holds them), and for a run
    of processes (``evomas swarm``, ``evomas humanoid reach``, a package's rule) its ``run`` id,
    the world's ``summary`` (what the command prints) and its merged ``recording`` (None when
    not recorded); ``files``: what it wrote besides (a ``--trace``, the PNGs and CSVs of its
    ``--out``), sorted."""

    command: str
    settings: dict[str, Any]
    run: str = ""
    summary: dict[str, Any] = field(default_factory=dict)
    recording: Path | None = None
    files: tuple[Path, ...] = ()


def call(command: str, **options: Any) -> Run:
    """Run ``evomas COMMAND`` with ``options``, named as its long options with dashes turned
    to underscores (``until_converged=False`` is ``--no-until-converged``, a list an option
    given several times), with the same defaults, checks and output, and return what it gave.
    The processes are started as the command starts them (this process is never forked); an
    interrupt stops them all, then is raised again. Bad options raise :class:`UsageError`
    with the command's one line."""
    parser = build_parser()
    table = {"command": command, "options": {k.replace("_", "-"): v for k, v in options.items()}}
    given = runfile.words(parser, table)
    errors = io.StringIO()
    try:
        with contextlib.redirect_stderr(errors):
            ns = parser.parse_args(given)
    except SystemExit:
        raise UsageError(errors.getvalue().strip().removeprefix("evomas: error: ")) from None
    ns.resolved = runfile.resolved(parser, given)
    started, finished = time.time(), runner.FINISHED.set([])
    try:
        ns.func(ns)
        runs = runner.FINISHED.get()
    except KeyboardInterrupt:
        interrupts.delivered()  # raised to the caller: the notebook's next cell must not see it again
        raise
    finally:
        runner.FINISHED.reset(finished)
    last = runs[-1] if runs else None
    settings = {k.replace("-", "_"): v for k, v in tomllib.loads(ns.resolved)["options"].items()}
    return Run(command, settings, last.run if last else "", last.summary if last else {},
               last.recording if last else None, _written(ns, started))


def _written(ns: argparse.Namespace, since: float) -> tuple[Path, ...]:
    """The files a command wrote from ``since`` on: its trace, and what it put in its ``--out``."""
    found = [Path(ns.trace)] if getattr(ns, "trace", None) else []
    out = getattr(ns, "out", None)
    if isinstance(out, Path) and out.is_dir():
        found += [p for p in out.rglob("*") if p.is_file()]
    return tuple(sorted(p for p in found if p.exists() and p.stat().st_mtime >= since - 1))


def swarm(**options: Any) -> Run:
    """``evomas swarm`` from Python (:func:`call`): ``evomas.swarm(robots=3, ticks=1500)``."""
    return call("swarm", **options)


def sweep(**options: Any) -> Run:
    """``evomas sweep`` (figure 4 by the batch kernel) from Python (:func:`call`)."""
    return call("sweep", **options)


def study(**options: Any) -> Run:
    """``evomas study`` (a parameter study, local or on a Dask cluster) from Python (:func:`call`)."""
    return call("study", **options)


def reach(**options: Any) -> Run:
    """``evomas humanoid reach`` (the 22 joint processes) from Python (:func:`call`)."""
    return call("humanoid reach", **options)


def evolve(**options: Any) -> Run:
    """``evomas humanoid evolve`` (the GA over the 44 coefficients) from Python (:func:`call`)."""
    return call("humanoid evolve", **options)


def _from_file(parser: Parser, ns: argparse.Namespace) -> tuple[argparse.Namespace, list[str]]:
    """The options of ``evomas run FILE [-- MORE]``, parsed, and their command line."""
    more = ns.more[1:] if ns.more[:1] == ["--"] else ns.more
    try:
        given = runfile.words(parser, runfile.read(ns.file)) + more
    except UsageError as err:
        parser.error(str(err))
    if given[0] == "run":
        parser.error(f"{ns.file}: an experiment file runs a command, not another file")
    return parser.parse_args(given), given


def _failed(err: Exception) -> int:
    """The exit code and one line of a command that raised ``err``."""
    if interrupts.received():  # an interrupt dropped inside a library (numba's compiler) can leave it
        return _interrupted()  # broken, and what it raises then is the interrupt's doing
    if not isinstance(err, RunFailed | RouterEnded | OSError):  # OSError: a full disk, an unwritable folder
        raise err
    sys.stderr.write(f"evomas: {err}\n")
    return 1


def _interrupted() -> int:
    sys.stderr.write("evomas: interrupted; every process of the run was stopped\n")
    return 130


if __name__ == "__main__":
    sys.exit(main())
