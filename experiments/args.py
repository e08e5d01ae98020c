"""Argument types and options shared by the experiments' command lines."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from bus.config import Endpoint
from experiments.runner import Kill
from world.clock import CLOCKS, ClockSettings


class UsageError(Exception):
    """A bad argument found after parsing (reported like argparse's own errors)."""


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


def endpoint(text: str) -> Endpoint:
    try:
        return Endpoint.parse(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def kill_spec(text: str) -> Kill:
    try:
        return Kill.parse(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def clock_settings(ns: argparse.Namespace, actors: list[str], max_ticks: int) -> ClockSettings:
    """The world's clock as the run options (``--clock``, ``--period-ms``) say."""
    return ClockSettings(tuple(actors), ns.clock, ns.period_ms / 1e3, max_ticks=max_ticks)


def add_run_options(p: argparse.ArgumentParser) -> None:
    """Options every multi-process experiment shares."""
    p.add_argument("--clock", choices=CLOCKS, default="lockstep",
                   help="lockstep: the world waits for every actor each tick (deterministic); realtime: fixed period")
    p.add_argument("--record", action=argparse.BooleanOptionalAction, default=True,
                   help="write recordings/<run>.rrd (default: on)")
    p.add_argument("--recordings", type=Path, default=Path("recordings"))
    p.add_argument("--kill", type=kill_spec, action="append", default=[],
                   metavar="NAME@TICK", help="SIGKILL an actor once the world reaches TICK")
    p.add_argument("--listen", type=endpoint, metavar="tcp/HOST:PORT",
                   help="router endpoint for multi-host runs (default: a Unix socket)")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True)


