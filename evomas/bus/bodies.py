"""A message's body as a typed value: one frozen msgspec struct per message type, generated
from its declaration (:class:`evomas.bus.codec.Schema`) and checked where it is built.

A producer builds the body by calling its schema (``ACT(action=2, out_kind=0, ...)``), a
consumer reads its fields as attributes (``msg.body.action``): one declaration gives the
encoder, the decoder, the check and the type that both sides hold. Building a body runs every
check the decoder runs on the same field (a wrong type, a value out of its range, a NaN, an
array of another dtype or shape, columns of unequal length, a required field left out), so a
value that would be dropped on arrival is refused where it is made. The checks come in two
parts: the schema's call checks what msgspec's decoder checks in C (types, ranges, dtypes,
shapes), the struct's ``__post_init__`` the rest, which the decoder runs too. Numpy scalars are
taken as the plain number they hold; an optional field left out is None and absent on the wire.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import msgspec
import numpy as np

from evomas.bus.checks import DecodeError, Field, array_dtype, check_columns, values_checker

_PYTHON_TYPES = {"int": int, "float": float, "bool": bool, "str": str, "array": np.ndarray}


def body_struct(type_: str, specs: Mapping[str, Field], same_length: tuple[str, ...]) -> type[msgspec.Struct]:
    """The frozen struct of the body of message type ``type_`` (``robot_act`` -> ``RobotAct``),
    its type name in ``TYPE``, the fields ``specs`` in their order, each optional one defaulting
    to None; the columns ``same_length`` of equal lengths. Its
    ``__post_init__`` checks what msgspec's decoder does not (finite floats, the arrays'
    elements, equal columns), so that a decoded body and a built one pass the same checks."""
    rest = tuple((name, _finite if spec.kind == "float" else values_checker(spec))
                 for name, spec in specs.items() if spec.kind in ("float", "array"))

    def __post_init__(self: msgspec.Struct) -> None:
        for name, check in rest:
            value = getattr(self, name)
            if value is not None:
                check(value)
        if same_length:
            check_columns({name: getattr(self, name) for name in same_length if getattr(self, name) is not None},
                          same_length)

    fields = [(name, _PYTHON_TYPES[spec.kind]) if spec.required else (name, _PYTHON_TYPES[spec.kind] | None, None)
              for name, spec in specs.items()]
    return msgspec.defstruct(_class_name(type_), fields, kw_only=True, frozen=True,
                             namespace={"__post_init__": __post_init__, "TYPE": type_})


def built_fields(type_: str, builds: tuple, fields: dict[str, Any]) -> dict[str, Any]:
    """``fields`` as a body of message type ``type_`` holds them, each checked by its entry of
    ``builds`` ((name, :func:`built_checker`, required) per field) as msgspec's decoder checks
    it (type, range, dtype, shape; a numpy scalar becomes the number it holds), a required one
    present; DecodeError names the first field refused."""
    for name, check, required in builds:
        value = fields.get(name)
        if value is None:
            if required:
                raise DecodeError("missing field", f"{type_}.{name}")
            continue
        fields[name] = check(value, name)
    return fields


def _finite(value: float) -> None:
    if not math.isfinite(value):
        raise DecodeError("not finite")


def _class_name(type_: str) -> str:
    return "".join(part.capitalize() for part in type_.split("_")) or "Body"


def built_checker(spec: Field) -> Callable[[Any, str], Any]:
    """The check of one field of a body being built, before its struct's own: the value as the
    body holds it (a plain int, float, bool or str; an array of the field's dtype and shape),
    or DecodeError."""
    if spec.kind == "array":
        return _array_checker(spec)
    return {"int": _int_checker(spec), "float": _check_float, "bool": _check_bool,
            "str": _str_checker(spec.max_len)}[spec.kind]


def _int_checker(spec: Field) -> Callable[[Any, str], int]:
    lo, hi = spec.int_bounds()

    def check(value: Any, name: str) -> int:
        if type(value) is not int:
            if not isinstance(value, int | np.integer) or isinstance(value, bool | np.bool_):
                raise DecodeError("wrong type", f"{name}: expected int")
            value = int(value)
        if not lo <= value <= hi:
            raise DecodeError("out of range", name)
        return value
    return check


def _check_float(value: Any, name: str) -> float:
    if type(value) is not float:
        if not isinstance(value, int | float | np.integer | np.floating) or isinstance(value, bool | np.bool_):
            raise DecodeError("wrong type", f"{name}: expected number")
        value = float(value)
    return value


def _check_bool(value: Any, name: str) -> bool:
    if type(value) is not bool:
        if not isinstance(value, np.bool_):
            raise DecodeError("wrong type", f"{name}: expected bool")
        value = bool(value)
    return value


def _str_checker(max_len: int) -> Callable[[Any, str], str]:
    def check(value: Any, name: str) -> str:
        if type(value) is not str or len(value) > max_len:
            raise DecodeError("wrong type", f"{name}: expected short str")
        return value
    return check


def _array_checker(spec: Field) -> Callable[[Any, str], np.ndarray]:
    dtype, want, max_len = array_dtype(spec), spec.shape, spec.max_len

    def check(value: Any, name: str) -> np.ndarray:
        if not isinstance(value, np.ndarray):
            raise DecodeError("wrong type", f"{name}: expected an array")
        if value.dtype != dtype:
            raise DecodeError("wrong dtype", name)
        if value.ndim != len(want) or any(got != w if w >= 0 else got > max_len
                                          for got, w in zip(value.shape, want, strict=True)):
            raise DecodeError("wrong shape", name)
        return value
    return check
