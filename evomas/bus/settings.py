"""Typed process settings: one frozen dataclass per kind of actor, sent over the wire as JSON.

The launcher sends ``asdict(settings)``; the process rebuilds it with :func:`from_params`,
which is strict: an unknown (misspelt) key, a missing required one or a value of the wrong
type is a :class:`SettingsError` naming the field's path, at start, never a silent default
somewhere in the code. :func:`round_trip` runs both halves in the launcher before a process
is started, so a bad setting fails there, in one line. Nested dataclasses, ``tuple[X, ...]``,
fixed tuples, ``dict[int, V]`` (JSON keys are strings), ``X | None`` and the scalars are
understood.
"""

from __future__ import annotations

import dataclasses
import json
import types
import typing
from functools import cache
from typing import Any, TypeVar

T = TypeVar("T")
_MISSING = dataclasses.MISSING


class SettingsError(ValueError):
    """A settings dict that does not rebuild its dataclass; the message names the field."""


@cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _required(f: dataclasses.Field) -> bool:
    return f.default is _MISSING and f.default_factory is _MISSING


def _dataclass(cls: type, data: Any, where: str) -> Any:
    if not isinstance(data, dict):
        raise SettingsError(f"{where or cls.__name__}: expected a mapping of {cls.__name__}, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise SettingsError(f"{where + '.' if where else ''}{unknown[0]}: unknown setting of {cls.__name__} "
                            f"(known: {', '.join(fields)})")
    missing = [name for name, f in fields.items() if _required(f) and name not in data]
    if missing:
        raise SettingsError(f"{where + '.' if where else ''}{missing[0]}: required setting of {cls.__name__} missing")
    hints = _hints(cls)
    return cls(**{k: _value(hints[k], v, f"{where}.{k}" if where else k) for k, v in data.items()})


def _scalar(kind: type, value: Any, where: str) -> Any:
    ok = isinstance(value, kind) and not (kind is not bool and isinstance(value, bool))
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if not ok:
        raise SettingsError(f"{where}: expected {kind.__name__}, got {value!r}")
    return value


def _sequence(args: tuple, value: Any, where: str) -> tuple:
    if not isinstance(value, list | tuple):
        raise SettingsError(f"{where}: expected a list, got {value!r}")
    if len(args) == 2 and args[1] is Ellipsis:
        return tuple(_value(args[0], v, f"{where}[{i}]") for i, v in enumerate(value))
    if len(args) != len(value):
        raise SettingsError(f"{where}: expected {len(args)} values, got {len(value)}")
    return tuple(_value(a, v, f"{where}[{i}]") for i, (a, v) in enumerate(zip(args, value, strict=True)))


def _mapping(args: tuple, value: Any, where: str) -> dict:
    if not isinstance(value, dict):
        raise SettingsError(f"{where}: expected a mapping, got {value!r}")
    key_type, value_type = args
    out = {}
    for k, v in value.items():
        try:
            key = int(k) if key_type is int else _scalar(key_type, k, where)
        except ValueError:
            raise SettingsError(f"{where}: key {k!r} is not an int") from None
        out[key] = _value(value_type, v, f"{where}[{k!r}]")
    return out


def _value(hint: Any, value: Any, where: str) -> Any:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if dataclasses.is_dataclass(hint):
        return _dataclass(hint, value, where)
    if origin in (types.UnionType, typing.Union):
        if value is None and type(None) in args:
            return None
        return _value(next(a for a in args if a is not type(None)), value, where)
    if origin is tuple:
        return _sequence(args, value, where)
    if origin is dict:
        return _mapping(args, value, where)
    if hint in (int, float, str, bool):
        return _scalar(hint, value, where)
    return value


def from_params(cls: type[T], params: dict[str, Any]) -> T:
    """Rebuild settings ``cls`` from their wire form; :class:`SettingsError` if they do not fit."""
    return _dataclass(cls, params, "")


def to_params(settings: Any) -> dict[str, Any]:
    """The wire form of ``settings`` (a dataclass instance): plain JSON-ready values."""
    return json.loads(json.dumps(dataclasses.asdict(settings)))


def round_trip(settings: T) -> T:
    """``settings`` sent and rebuilt as a process would; raises unless it comes back equal."""
    back = from_params(type(settings), to_params(settings))
    if back != settings:
        raise SettingsError(f"{type(settings).__name__} does not survive the wire: {settings!r}")
    return back
