"""msgpack codec with strict, schema-checked decoding.

A message on the wire is a msgpack map ``{"v": VERSION, "run": str, "tick": int,
"type": str, "body": {field: value}}``. Arrays travel as ``[dtype, shape, bytes]``.
Every message type is described by a :class:`Schema` registered with :func:`register`;
the decoder refuses anything that does not match exactly: wrong version, other run,
unknown type, missing or unknown field, wrong type, wrong dtype or shape, NaN or inf where
a number is required, oversized payload. It raises :class:`DecodeError` with a short
reason, and :class:`Decoder` turns that into a per-reason count and one log line per
reason, so an actor never crashes on input. That a sender writes only inside its own area
is enforced by the router's access-control list, not here.
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any

import msgpack
import numpy as np

VERSION = 1
MAX_BYTES = 1 << 20
ARRAY_DTYPES = frozenset({"float64", "float32", "int64", "int32", "int8", "uint8", "uint64", "bool"})
_INT64 = (-(1 << 63), (1 << 63) - 1)
_ENVELOPE = frozenset({"v", "run", "tick", "type", "body"})
log = logging.getLogger(__name__)


class DecodeError(ValueError):
    """A refused message; ``reason`` is a short, stable label used for counting."""

    def __init__(self, reason: str, detail: str = "") -> None:
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason


@dataclass(frozen=True)
class Field:
    """One body field: ``kind`` is int, float, str, bool or array.

    For arrays, ``dtype`` names the numpy dtype and ``shape`` gives each dimension, ``-1``
    meaning any length up to ``max_len``. ``max_len`` also caps strings. ``lo`` and ``hi``
    bound an int, or every element of an integer array, inclusively (a table's codes).
    """

    kind: str
    dtype: str = "float64"
    shape: tuple[int, ...] = ()
    max_len: int = 4096
    required: bool = True
    lo: int | None = None
    hi: int | None = None

    @classmethod
    def code(cls, table: type[IntEnum], shape: tuple[int, ...] | None = None, max_len: int = 4096) -> Field:
        """An int (or int64 array of ``shape``) holding one of ``table``'s values."""
        lo, hi = int(min(table)), int(max(table))  # plain ints: numpy compares IntEnum members slowly
        if shape is None:
            return cls("int", lo=lo, hi=hi)
        return cls("array", "int64", shape, max_len, lo=lo, hi=hi)


@dataclass(frozen=True)
class Schema:
    """A message type and its body fields; the array fields named in ``same_length`` must
    have the same first dimension (the columns of one table)."""

    type: str
    fields: Mapping[str, Field] = field(default_factory=dict)
    same_length: tuple[str, ...] = ()
    # name -> (its specialised check, required): built once, not part of the schema's identity
    checks: dict[str, tuple[Callable[[Any], Any], bool]] = field(init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        checks = {name: (_checker(spec), spec.required) for name, spec in self.fields.items()}
        object.__setattr__(self, "checks", checks)


@dataclass(frozen=True)
class Message:
    """A decoded message: its type, run id, tick and checked body."""

    type: str
    run: str
    tick: int
    body: dict[str, Any]


SCHEMAS: dict[str, Schema] = {}


def register(schema: Schema) -> Schema:
    """Add ``schema`` to the registry (idempotent for an identical schema) and return it."""
    known = SCHEMAS.get(schema.type)
    if known is not None and known != schema:
        raise ValueError(f"message type {schema.type!r} registered twice with different fields")
    SCHEMAS[schema.type] = schema
    return schema


_DTYPE_NAMES = {np.dtype(name): name for name in ARRAY_DTYPES}  # dtype.name is slow (~8 us)


def _encode_value(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        arr = np.ascontiguousarray(value)
        return [_DTYPE_NAMES.get(arr.dtype) or arr.dtype.name, list(arr.shape), arr.tobytes()]
    if isinstance(value, np.generic):
        return value.item()
    return value


def encode(run: str, tick: int, type_: str, **body: Any) -> bytes:
    """Encode one message of a registered type; raises ValueError if it would not decode."""
    if type_ not in SCHEMAS:
        raise ValueError(f"unknown message type {type_!r}")
    msg = {"v": VERSION, "run": run, "tick": int(tick), "type": type_,
           "body": {k: _encode_value(v) for k, v in body.items()}}
    return msgpack.packb(msg, use_bin_type=True)


def _checker(spec: Field) -> Callable[[Any], Any]:
    """The check of one field, specialised once at registration: an interpreter that looked
    the field's kind, bounds and dtype up again for every value cost a robot's world 44 us a
    message here (the same checks, specialised: see docs/decisions.md)."""
    if spec.kind == "int":
        return _int_checker(spec)
    if spec.kind == "float":
        return _check_float
    if spec.kind == "bool":
        return _check_bool
    if spec.kind == "str":
        return _str_checker(spec.max_len)
    return _array_checker(spec)


def _int_checker(spec: Field) -> Callable[[Any], int]:
    lo = _INT64[0] if spec.lo is None else max(spec.lo, _INT64[0])
    hi = _INT64[1] if spec.hi is None else min(spec.hi, _INT64[1])

    def check(value: Any) -> int:
        if type(value) is not int:  # msgpack gives plain ints; a bool is not one
            raise DecodeError("wrong type", "expected int")
        if not lo <= value <= hi:
            raise DecodeError("out of range")
        return value
    return check


_check_tick = _int_checker(Field("int"))


def _check_float(value: Any) -> float:
    if type(value) is not float and type(value) is not int:
        raise DecodeError("wrong type", "expected number")
    if not math.isfinite(value):
        raise DecodeError("not finite")
    return float(value)


def _check_bool(value: Any) -> bool:
    if type(value) is not bool:
        raise DecodeError("wrong type", "expected bool")
    return value


def _str_checker(max_len: int) -> Callable[[Any], str]:
    def check(value: Any) -> str:
        if type(value) is not str or len(value) > max_len:
            raise DecodeError("wrong type", "expected short str")
        return value
    return check


def _array_checker(spec: Field) -> Callable[[Any], np.ndarray]:
    if spec.dtype not in ARRAY_DTYPES:
        raise ValueError(f"array dtype {spec.dtype!r}: expected one of {', '.join(sorted(ARRAY_DTYPES))}")
    dtype, shape_of = np.dtype(spec.dtype), _shape_checker(spec)
    finite, bounded = dtype.kind == "f", spec.lo is not None or spec.hi is not None
    lo = -math.inf if spec.lo is None else spec.lo
    hi = math.inf if spec.hi is None else spec.hi

    def check(value: Any) -> np.ndarray:
        if type(value) is not list or len(value) != 3:
            raise DecodeError("wrong type", "expected [dtype, shape, bytes]")
        name, shape, data = value
        if name != spec.dtype:
            raise DecodeError("wrong dtype")
        dims, size = shape_of(shape)
        if type(data) is not bytes or len(data) != size * dtype.itemsize:
            raise DecodeError("wrong size")
        arr = np.frombuffer(data, dtype).reshape(dims)
        if not size or not (finite or bounded):
            return arr
        small = arr.ravel().tolist() if size <= SMALL else None  # a Python scan beats numpy's reductions here
        if finite and not (all(map(math.isfinite, small)) if small is not None else np.isfinite(arr).all()):
            raise DecodeError("not finite")
        if bounded:
            low, high = (min(small), max(small)) if small is not None else (arr.min(), arr.max())
            if low < lo or high > hi:
                raise DecodeError("out of range")
        return arr
    return check


def _shape_checker(spec: Field) -> Callable[[Any], tuple[tuple[int, ...], int]]:
    """(dims, element count) of an array's shape, checked against ``spec.shape``."""
    want, max_len = spec.shape, spec.max_len

    def check(shape: Any) -> tuple[tuple[int, ...], int]:
        if type(shape) is not list or len(shape) != len(want):
            raise DecodeError("wrong shape")
        for got in shape:  # every dimension's type first, then its length (the reasons' order)
            if type(got) is not int:
                raise DecodeError("wrong type", "expected int")
            if not _INT64[0] <= got <= _INT64[1]:
                raise DecodeError("out of range")
        size = 1
        for got, w in zip(shape, want, strict=True):
            if got < 0 or (w >= 0 and got != w) or (w < 0 and got > max_len):
                raise DecodeError("wrong shape")
            size *= got
        return tuple(shape), size
    return check


SMALL = 64  # arrays up to this many elements are checked in Python (measured here: faster up to about 64)


def _check_body(body: Any, schema: Schema) -> dict[str, Any]:
    if type(body) is not dict or not body.keys() <= schema.checks.keys():
        _refuse_keys(body, schema)
    out: dict[str, Any] = {}
    for name, (check, required) in schema.checks.items():
        if name in body:
            out[name] = check(body[name])
        elif required:
            raise DecodeError("missing field", name)
    if schema.same_length and len({len(out[name]) for name in schema.same_length if name in out}) > 1:
        raise DecodeError("wrong shape", "columns of unequal length")
    return out


def _refuse_keys(body: Any, schema: Schema) -> None:
    """The reason a body that is not a map of the schema's fields is refused."""
    if not isinstance(body, dict) or not all(isinstance(k, str) for k in body):
        raise DecodeError("bad envelope", "body is not a map")
    raise DecodeError("unknown field", sorted(set(body) - set(schema.fields))[0])


def _unpack(payload: bytes, max_bytes: int) -> dict[str, Any]:
    if len(payload) > max_bytes:
        raise DecodeError("oversized")
    try:
        msg = msgpack.unpackb(payload, raw=False, strict_map_key=False)
    except Exception as exc:  # msgpack raises many types on garbage; all mean the same here
        raise DecodeError("not msgpack", type(exc).__name__) from None
    if type(msg) is not dict or msg.keys() != _ENVELOPE:
        raise DecodeError("bad envelope")
    return msg


def decode(payload: bytes, run: str, max_bytes: int = MAX_BYTES) -> Message:
    """Decode and check ``payload`` for run ``run``; raises :class:`DecodeError`."""
    msg = _unpack(payload, max_bytes)
    if msg["v"] != VERSION:
        raise DecodeError("wrong version")
    if msg["run"] != run:
        raise DecodeError("wrong run")
    tick = _check_tick(msg["tick"])
    schema = SCHEMAS.get(msg["type"]) if isinstance(msg["type"], str) else None
    if schema is None:
        raise DecodeError("unknown type")
    return Message(schema.type, run, tick, _check_body(msg["body"], schema))


class Decoder:
    """Decodes for one run, counting refusals per reason and logging each reason once."""

    def __init__(self, run: str, max_bytes: int = MAX_BYTES, owner: str = "") -> None:
        self.run = run
        self.max_bytes = max_bytes
        self.owner = owner
        self.dropped: Counter[str] = Counter()

    def __call__(self, payload: bytes, key: str = "") -> Message | None:
        """The decoded message, or None if it was refused (and counted)."""
        try:
            return decode(payload, self.run, self.max_bytes)
        except DecodeError as err:
            if not self.dropped[err.reason]:
                log.warning("%s dropped a message on %s: %s", self.owner or "decoder", key, err)
            self.dropped[err.reason] += 1
            return None
