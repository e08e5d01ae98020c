"""Named settings of a frozen settings tree, changed from the command line: ``robot.p_min=1e-3``.

A path names a field of the settings dataclass, nested fields joined by dots (for the swarm:
``robot.<field>`` of :class:`evomas.agents.swarm.robot_rule.RobotParams`, ``arena.<field>`` of
:class:`evomas.world.swarm.arena.ArenaParams`, ``arena_seed``, ``dead_mode``, ``stop_rule``). A value is
read as the type the field has now (int, float, bool, str), and the changed tree is rebuilt by
:func:`evomas.bus.settings.from_params`, so each settings class checks its own fields: whatever it
refuses is a ``ValueError`` of one line naming the field.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import io
import textwrap
import tokenize
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

from evomas.bus.settings import from_params, to_params

T = TypeVar("T")


def split(text: str) -> tuple[str, list[str]]:
    """``PATH=V1,V2,...`` -> (path, the values as written); ValueError if there is no ``=``."""
    path, sep, values = text.partition("=")
    if not sep or not path or not values:
        raise ValueError(f"bad setting {text!r}: expected PATH=VALUE, e.g. robot.p_min=1e-3")
    return path.strip(), [v.strip() for v in values.split(",")]


def paths(settings: Any) -> list[str]:
    """Every settable path of ``settings`` (leaves of its tree), in the order of its fields."""
    def walk(node: dict, prefix: str) -> list[str]:
        return [p for k, v in node.items()
                for p in (walk(v, f"{prefix}{k}.") if isinstance(v, dict) else [f"{prefix}{k}"])]
    return walk(to_params(settings), "")


def current(settings: Any, path: str) -> Any:
    """The value of ``path`` in ``settings``; ValueError naming the known paths if there is none."""
    node: Any = to_params(settings)
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            raise ValueError(f"unknown setting {path!r}: expected one of {', '.join(paths(settings))}")
        node = node[part]
    if isinstance(node, dict):
        raise ValueError(f"setting {path!r} is a group: name one of its fields ({path}.<field>)")
    return node


def typed(example: Any, value: Any, path: str) -> Any:
    """``value`` (text, or a number from a sampler) as the type of ``example``."""
    kind = type(example)
    try:
        if kind is bool:
            if str(value).lower() not in ("true", "false", "1", "0"):
                raise ValueError
            return str(value).lower() in ("true", "1")
        if kind is int:
            number = float(value)
            if number != round(number) and isinstance(value, str):
                raise ValueError
            return int(round(number))
        return kind(value)
    except (TypeError, ValueError):
        raise ValueError(f"setting {path}: {value!r} is not {kind.__name__}") from None


def apply(settings: T, changes: Mapping[str, Any]) -> T:
    """A copy of ``settings`` with each ``path: value`` of ``changes`` set (values typed by
    :func:`typed`), checked by the settings classes themselves."""
    params = to_params(settings)
    for path, value in changes.items():
        example = current(settings, path)
        node = params
        *groups, leaf = path.split(".")
        for part in groups:
            node = node[part]
        node[leaf] = typed(example, value, path)
    return from_params(type(settings), params)


def setting(text: str) -> tuple[str, str]:
    """argparse type of ``--set PATH=VALUE`` (one value)."""
    try:
        path, values = split(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None
    if len(values) != 1:
        raise argparse.ArgumentTypeError(f"bad setting {text!r}: one value here (a study takes several)")
    return path, values[0]


def add_set_option(p: argparse.ArgumentParser) -> None:
    """``--set PATH=VALUE`` (repeatable), applied after every other option."""
    p.add_argument("--set", dest="changes", type=setting, action="append", default=[], metavar="PATH=VALUE",
                   help="change any setting of the experiment, e.g. robot.p_min=1e-3, robot.refractory=150, "
                        "arena.n_obstacles=12, stop_rule=each (repeatable; applied last)")


def field_help(cls: type) -> dict[str, str]:
    """Each field of the dataclass ``cls`` and what documents it: its ``metadata["help"]``,
    else the comment that ends its line or the string under it in the class's source (as
    tyro reads them); '' where nothing does."""
    found = {}
    try:
        source = textwrap.dedent(inspect.getsource(cls))
    except (OSError, TypeError):  # a class made at run time has no source
        source = ""
    if source:
        lines, body = source.splitlines(), ast.parse(source).body[0].body
        for stmt, after in zip(body, [*body[1:], None], strict=True):
            if isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name):
                under = after.value.value if isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant) \
                    and isinstance(after.value.value, str) else ""
                found[stmt.target.id] = _comment(lines[stmt.end_lineno - 1]) or inspect.cleandoc(under)
    return {f.name: f.metadata.get("help", found.get(f.name, "")) for f in dataclasses.fields(cls)}


def _comment(line: str) -> str:
    try:
        tokens = list(tokenize.generate_tokens(io.StringIO(line).readline))
    except (tokenize.TokenError, SyntaxError):
        return ""
    return next((t.string.lstrip("#").strip() for t in tokens if t.type == tokenize.COMMENT), "")


def add_field_options(p: argparse.ArgumentParser, params: type, path: str, title: str) -> list[str]:
    """One option per leaf of the frozen settings dataclass ``params`` (nested ones too), in a
    group ``title``: ``--p-min`` for field ``p_min``, ``--ga-p-min`` for ``ga.p_min``, typed as
    its default, with its help (:func:`field_help`). Each is stored as the change ``{path}.<leaf>``
    of the namespace (:func:`field_changes`); returns those names. ValueError if an option
    is one the parser has."""
    group, made = p.add_argument_group(title), []
    defaults = params()
    for leaf in paths(defaults):
        default, option = current(defaults, leaf), "--" + leaf.replace(".", "-").replace("_", "-")
        if option in p._option_string_actions:
            raise ValueError(f"{params.__name__}.{leaf} would be {option}, an option {p.prog} has: rename it")
        owner = _owner(params, leaf)
        words = field_help(owner).get(leaf.rsplit(".", 1)[-1], "")
        kind = {bool: argparse.BooleanOptionalAction}.get(type(default), "store")
        typed_as = {} if type(default) is bool else {"type": _parser_of(default, f"{path}.{leaf}"),
                                                     "metavar": type(default).__name__.upper()}
        group.add_argument(option, dest=f"{path}.{leaf}", action=kind, default=default,
                           help=f"{words} (default: %(default)s)".lstrip(), **typed_as)
        made.append(f"{path}.{leaf}")
    return made


def _owner(params: type, leaf: str) -> type:
    """The dataclass that declares the field ``leaf`` (a dotted path) of ``params``."""
    owner = params
    for part in leaf.split(".")[:-1]:
        owner = typing.get_type_hints(owner)[part]
    return owner


def _parser_of(example: Any, path: str):
    def parse(text: str) -> Any:
        try:
            return typed(example, text, path)
        except ValueError as err:
            raise argparse.ArgumentTypeError(str(err)) from None
    return parse


def field_changes(ns: argparse.Namespace, made: list[str]) -> list[tuple[str, Any]]:
    """The changes of the options :func:`add_field_options` made, then those of ``--set``
    (which come last, as its help says)."""
    return [(name, getattr(ns, name)) for name in made] + list(ns.changes)
