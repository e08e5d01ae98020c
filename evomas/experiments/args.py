"""Argument types and options shared by the experiments' command lines."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TypeVar

from evomas.bus.routing.config import Endpoint
from evomas.bus.supervision import RESTART_MODES
from evomas.experiments.faults import Chaos
from evomas.experiments.runner import Kill
from evomas.world.clock import BUS_GRACE_S, CLOCKS, FAILOVER_GRACE_S, ClockSettings
from evomas.world.swarm.arena import ArenaParams
from evomas.world.swarm.swarm_world import STOP_RULES

T = TypeVar("T")
INTEGER_FIELDS = ("n_obstacles", "ir_delay")  # the ArenaParams fields that count


class UsageError(Exception):
    """A bad argument found after parsing (reported like argparse's own errors)."""


@contextmanager
def usage_errors() -> Iterator[None]:
    """Turn the ValueError of a settings class or compute function that refuses its input
    into the CLI's one-line error (compute modules know nothing of the command line)."""
    try:
        yield
    except ValueError as err:
        raise UsageError(str(err)) from None


def argument_type(parse: Callable[[str], T]) -> Callable[[str], T]:
    """An argparse ``type`` from a parser that raises ValueError on bad text."""
    def check(text: str) -> T:
        try:
            return parse(text)
        except ValueError as err:
            raise argparse.ArgumentTypeError(str(err)) from None
    check.__name__ = parse.__name__
    return check


class Parser(argparse.ArgumentParser):
    """argparse with a one-line error and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"evomas: error: {message}\n")
        raise SystemExit(2)


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text}")
    return value


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text}")
    return value


def probability(text: str) -> float:
    """A probability in [0, 1)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a probability, got {text!r}") from None
    if not 0 <= value < 1:
        raise argparse.ArgumentTypeError(f"expected a probability in [0, 1), got {text}")
    return value


def arena_setting(text: str) -> tuple[str, float]:
    """``FIELD=VALUE`` of :class:`evomas.world.swarm.arena.ArenaParams` (numbers only), for ``--arena``."""
    name, sep, value = text.partition("=")
    names = {f.name for f in dataclasses.fields(ArenaParams)}
    if not sep or name not in names:
        raise argparse.ArgumentTypeError(f"bad arena setting {text!r}: expected FIELD=NUMBER, FIELD one of "
                                         f"{', '.join(sorted(names))}")
    try:
        number = float(value) if name not in INTEGER_FIELDS else int(value)
    except ValueError:
        kind = "an integer" if name in INTEGER_FIELDS else "a number"
        raise argparse.ArgumentTypeError(f"bad arena setting {text!r}: {value!r} is not {kind}") from None
    try:
        ArenaParams(**{name: number})
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"bad arena setting {text!r}: {err}") from None
    return name, number


def add_pool_options(p: argparse.ArgumentParser, workers_help: str) -> None:
    """``--workers N`` (its help ``workers_help``) and ``--scheduler tcp://HOST:PORT``: local
    processes or a Dask cluster (:mod:`evomas.experiments.pool`)."""
    p.add_argument("--workers", type=positive_int, default=2, help=workers_help)
    add_scheduler(p)


def add_scheduler(p: argparse.ArgumentParser) -> None:
    """``--scheduler tcp://HOST:PORT``: the work goes to a Dask cluster (:mod:`evomas.experiments.pool`)."""
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="send the work to this Dask scheduler's workers instead of local processes "
                        "(pip install 'evomas[cluster]')")


def add_stop_rule(p: argparse.ArgumentParser) -> None:
    """``--stop-rule together|each``: the two readings of the chapter's stop rule."""
    p.add_argument("--stop-rule", choices=STOP_RULES, default=STOP_RULES[0],
                   help="when a run has converged: together, every live robot carries an optimum at once "
                        "(default); each, every live robot has carried one at some time")


def add_arena_settings(p: argparse.ArgumentParser) -> None:
    """``--arena FIELD=VALUE`` (repeatable): any field of the arena's model, applied last."""
    p.add_argument("--arena", type=arena_setting, action="append", default=[], metavar="FIELD=VALUE",
                   help="change one arena setting, e.g. inner_wheel=0.2 for turns on an arc (repeatable; "
                        "the fields and their defaults: evomas/world/swarm/arena.py ArenaParams)")


endpoint = argument_type(Endpoint.parse)
kill_spec = argument_type(Kill.parse)
chaos_spec = argument_type(Chaos.parse)


def intensity(text: str) -> str:
    """``R/T``: at most R restarts in T seconds (checked here, parsed by RestartPolicy)."""
    count, sep, window = text.partition("/")
    try:
        ok = sep and int(count) >= 0 and float(window) > 0
    except ValueError:
        ok = False
    if not ok:
        raise argparse.ArgumentTypeError(f"bad restart intensity {text!r}: expected R/T, e.g. 5/10")
    return text


def clock_settings(ns: argparse.Namespace, actors: list[str], max_ticks: int) -> ClockSettings:
    """The world's clock as the run options (``--clock``, ``--period-ms``) say."""
    if ns.routers > 1 and ns.listen is not None:
        raise UsageError("--routers above 1 runs a mesh on this machine's Unix sockets: drop --listen")
    grace = FAILOVER_GRACE_S if ns.routers > 1 else BUS_GRACE_S
    return ClockSettings(tuple(actors), ns.clock, ns.period_ms / 1e3, grace_s=grace, max_ticks=max_ticks)


def add_spawn_option(p: argparse.ArgumentParser) -> None:
    """``--spawn warm|fresh``: how the command starts its processes."""
    p.add_argument("--spawn", choices=("warm", "fresh"), default=None,
                   help="warm: fork each process from this host's warm parent, started on first use "
                        "(`evomas warm status`); fresh: each a new interpreter (default: $EVOMAS_SPAWN, else warm)")


def add_run_options(p: argparse.ArgumentParser) -> None:
    """Options every multi-process experiment shares."""
    p.add_argument("--clock", choices=CLOCKS, default="lockstep",
                   help="lockstep: the world waits for every actor each tick (deterministic); realtime: fixed period")
    p.add_argument("--record", action=argparse.BooleanOptionalAction, default=True,
                   help="write recordings/<run>.rrd (default: on)")
    p.add_argument("--recordings", type=Path, default=Path("recordings"), help='folder of the recordings')
    p.add_argument("--kill", type=kill_spec, action="append", default=[],
                   metavar="NAME@TICK", help="SIGKILL an actor once the world reaches TICK")
    p.add_argument("--routers", type=positive_int, default=1, metavar="N",
                   help="N routers in a mesh, every client knowing them all: kill the first (--kill router@TICK) "
                        "and the run fails over (this machine's Unix sockets only; a death then takes "
                        f"{FAILOVER_GRACE_S:g} s to be judged)")
    p.add_argument("--restart", choices=RESTART_MODES, default="never",
                   help="restart ended actors: never, on-crash (a signal or an error) or always (default never)")
    p.add_argument("--restart-intensity", type=intensity, metavar="R/T",
                   help="at most R restarts of one actor in T seconds of run time, then it stays dead "
                        "(OTP's intensity; default 1000/60)")
    p.add_argument("--restart-delay", type=positive_int, default=1, metavar="CYCLES",
                   help="lockstep: cycles a killed actor stays down before its restart (default 1)")
    p.add_argument("--chaos", type=chaos_spec, metavar="kill=RATE,stop=RATE,every=N,until=TICK,stop_ms=MS",
                   help="faults drawn from the seed: kills and stops per actor-cycle, or one kill every N "
                        "cycles, until TICK (evomas/experiments/faults.py)")
    p.add_argument("--listen", type=endpoint, metavar="tls/HOST:PORT",
                   help="router endpoint for multi-host runs: tls/ (encrypted, a CA of the run's own) or tcp/ "
                        "(in clear, for a trusted lab network); default: a Unix socket")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True,
                   help='show a progress bar (default: on)')
    add_spawn_option(p)
    view = p.add_mutually_exclusive_group()  # live viewing: evomas/experiments/viewer.py
    view.add_argument("--view", action="store_true", help="spawn a rerun viewer and stream the run into it")
    view.add_argument("--connect-viewer", metavar="URL",
                      help="stream into an open rerun viewer, e.g. rerun+http://127.0.0.1:9876/proxy")
    view.add_argument("--serve-web", action="store_true",
                      help="serve rerun's web viewer on port 9090 and stream the run there (no display needed)")


