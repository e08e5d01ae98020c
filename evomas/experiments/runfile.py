"""Experiment files: a run described in TOML (``evomas run FILE.toml``), and the resolved file
that every recorded run writes beside its recording, ``<recordings>/<run>.toml``.

A file names a command and gives its options by their long names, as its ``--help`` lists them::

    command = "swarm"            # or "humanoid reach", "medea", "sweep", any registered command
    [options]
    robots = 6
    seed = 3
    kill = ["robot/2@5000"]      # an option given several times: a list
    set = ["robot.p_min=1e-3"]
    until-converged = false      # a switch: true or false

An option the file does not give takes the command's default. The resolved file holds every
option of the command: those given, as given, and the defaults of the others, so that ``evomas
run`` of it repeats the run (exactly under the lockstep clock) even once a default has changed.
Options given on the command line after the file (``evomas run FILE -- --seed 4``) come after
the file's and win.
"""

from __future__ import annotations

import argparse
import json
import tomllib
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from evomas.experiments.args import UsageError

HEADER = "# evomas experiment file, resolved: `evomas run` of it repeats the run\n"


def read(path: Path) -> dict[str, Any]:
    """The file's table; :class:`UsageError` in one line if it is not an experiment file."""
    try:
        table = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError) as err:
        raise UsageError(f"cannot read {path}: {err}") from None
    except tomllib.TOMLDecodeError as err:
        raise UsageError(f"{path} is not TOML: {err}") from None
    unknown = sorted(set(table) - {"command", "options"})
    if not isinstance(table.get("command"), str) or unknown or not isinstance(table.get("options", {}), dict):
        raise UsageError(f"{path}: expected `command = \"NAME\"` and an [options] table"
                         + (f", not {unknown[0]!r}" if unknown else ""))
    return table


def words(parser: argparse.ArgumentParser, table: dict[str, Any]) -> list[str]:
    """The command line of a file's table: its command's words, then each option."""
    command = table["command"].split()
    sub = command_parser(parser, command)
    out = list(command)
    for key, value in table.get("options", {}).items():
        out += _option_words(sub, command, key, value)
    return out


def command_parser(parser: argparse.ArgumentParser, command: list[str]) -> argparse.ArgumentParser:
    """The parser of ``command`` (``["humanoid", "reach"]``); :class:`UsageError` if there is none."""
    for i, word in enumerate(command):
        choices = _commands(parser)
        if word not in choices:
            raise UsageError(f"no command {' '.join(command[:i + 1])!r} (known: {', '.join(sorted(choices))})")
        parser = choices[word]
    return parser


def _option_words(sub: argparse.ArgumentParser, command: list[str], key: str, value: Any) -> list[str]:
    action = next((a for a in sub._actions if f"--{key}" in a.option_strings), None)
    if action is None:
        raise UsageError(f"evomas {' '.join(command)} has no option --{key}")
    if isinstance(value, bool):
        if isinstance(action, argparse.BooleanOptionalAction):
            return [f"--{key}" if value else f"--no-{key}"]
        if action.nargs == 0:
            return [f"--{key}"] if value != action.default else []
        raise UsageError(f"--{key} takes a value, not {str(value).lower()}")
    if isinstance(value, list):
        if isinstance(action, argparse._AppendAction):
            return [w for v in value for w in (f"--{key}", _text(v))]
        if action.nargs in ("+", "*"):
            return [f"--{key}", *map(_text, value)]
        raise UsageError(f"--{key} takes one value, not a list")
    if action.nargs == 0:
        raise UsageError(f"--{key} is a switch: true or false")
    return [f"--{key}", _text(value)]


def _text(value: Any) -> str:
    return str(value).lower() if isinstance(value, bool) else str(value)


def resolved(parser: argparse.ArgumentParser, given: list[str]) -> str:
    """The resolved file of the command line ``given`` (a command's words, then its options):
    each option of the command, as given or at its default (options whose default is none,
    and the help, are left out)."""
    command = given[:_depth(parser, given)]
    sub = command_parser(parser, command)
    with _raw(sub):
        ns = parser.parse_args(given)
    options = {}
    for action in sub._actions:
        key = next((o[2:] for o in action.option_strings if o.startswith("--")), None)
        value = getattr(ns, action.dest, None)
        if key is not None and key != "help" and value is not None and _representable(value):
            options[key] = _value(value)
    lines = [HEADER, f"command = {json.dumps(' '.join(command))}\n", "\n[options]\n"]
    lines += [f"{key} = {_toml(v)}\n" for key, v in options.items()]
    return "".join(lines)


def _depth(parser: argparse.ArgumentParser, given: list[str]) -> int:
    """How many of ``given``'s first words name the command (``humanoid reach``: 2)."""
    depth = 0
    for word in given:
        choices = _commands(parser)
        if word not in choices:
            return depth
        parser, depth = choices[word], depth + 1
    return depth


def _commands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """``parser``'s subcommands by name (none: empty)."""
    return next((a.choices for a in parser._actions if isinstance(a, argparse._SubParsersAction)), {})


@contextmanager
def _raw(sub: argparse.ArgumentParser):
    """``sub``'s options parse to the text given (no type, no choices) while the block runs."""
    saved = [(a, a.type, a.choices) for a in sub._actions if a.option_strings]
    for action, _, _ in saved:
        action.type, action.choices = None, None
    try:
        yield
    finally:
        for action, kind, choices in saved:
            action.type, action.choices = kind, choices


def _representable(value: Any) -> bool:
    if isinstance(value, list | tuple):
        return all(_representable(v) for v in value)
    return isinstance(value, str | int | float | bool | Path)


def _value(value: Any) -> Any:
    """A value for the file: a list stays a list, a path is its text, a number given as text a number."""
    if isinstance(value, list | tuple):
        return [_value(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, str):
        for kind in (int, float):
            try:
                return kind(value)
            except ValueError:
                pass
    return value


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, float):
        return repr(value) if value == value and abs(value) != float("inf") else json.dumps(str(value))
    return json.dumps(value) if isinstance(value, str) else str(value)
