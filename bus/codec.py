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
from collections.abc import Mapping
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


def _check_int(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise DecodeError("wrong type", "expected int")
    if not _INT64[0] <= value <= _INT64[1]:
        raise DecodeError("out of range")
    return value


def _check_float(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise DecodeError("wrong type", "expected number")
    if not math.isfinite(value):
        raise DecodeError("not finite")
    return float(value)


def _check_shape(shape: Any, spec: Field) -> tuple[int, ...]:
    if not isinstance(shape, list) or len(shape) != len(spec.shape):
        raise DecodeError("wrong shape")
    dims = tuple(_check_int(d) for d in shape)
    for got, want in zip(dims, spec.shape, strict=True):
        if got < 0 or (want >= 0 and got != want) or (want < 0 and got > spec.max_len):
            raise DecodeError("wrong shape")
    return dims


def _check_array(value: Any, spec: Field) -> np.ndarray:
    if not isinstance(value, list) or len(value) != 3:
        raise DecodeError("wrong type", "expected [dtype, shape, bytes]")
    dtype, shape, data = value
    if dtype != spec.dtype or dtype not in ARRAY_DTYPES:
        raise DecodeError("wrong dtype")
    dims = _check_shape(shape, spec)
    if not isinstance(data, bytes) or len(data) != math.prod(dims) * np.dtype(dtype).itemsize:
        raise DecodeError("wrong size")
    arr = np.frombuffer(data, dtype=dtype).reshape(dims)
    finite, bounded = arr.dtype.kind == "f", arr.size and (spec.lo is not None or spec.hi is not None)
    if not (finite or bounded):
        return arr
    small = arr.ravel().tolist() if arr.size <= SMALL else None  # a Python scan beats numpy's reductions here
    if finite and not (all(map(math.isfinite, small)) if small is not None else np.isfinite(arr).all()):
        raise DecodeError("not finite")
    if bounded:
        _check_range(*((min(small), max(small)) if small is not None else (arr.min(), arr.max())), spec)
    return arr


SMALL = 64  # arrays up to this many elements are checked in Python (measured here: faster up to about 64)


def _check_bounds(value: int, spec: Field) -> None:
    if spec.lo is not None or spec.hi is not None:
        _check_range(value, value, spec)


def _check_range(low, high, spec: Field) -> None:
    if (spec.lo is not None and low < spec.lo) or (spec.hi is not None and high > spec.hi):
        raise DecodeError("out of range")


def _check_value(value: Any, spec: Field) -> Any:
    if spec.kind == "int":
        checked = _check_int(value)
        _check_bounds(checked, spec)
        return checked
    if spec.kind == "float":
        return _check_float(value)
    if spec.kind == "bool":
        if not isinstance(value, bool):
            raise DecodeError("wrong type", "expected bool")
        return value
    if spec.kind == "str":
        if not isinstance(value, str) or len(value) > spec.max_len:
            raise DecodeError("wrong type", "expected short str")
        return value
    return _check_array(value, spec)


def _check_body(body: Any, schema: Schema) -> dict[str, Any]:
    if not isinstance(body, dict) or not all(isinstance(k, str) for k in body):
        raise DecodeError("bad envelope", "body is not a map")
    unknown = set(body) - set(schema.fields)
    if unknown:
        raise DecodeError("unknown field", sorted(unknown)[0])
    out: dict[str, Any] = {}
    for name, spec in schema.fields.items():
        if name in body:
            out[name] = _check_value(body[name], spec)
        elif spec.required:
            raise DecodeError("missing field", name)
    if len({len(out[name]) for name in schema.same_length if name in out}) > 1:
        raise DecodeError("wrong shape", "columns of unequal length")
    return out


def _unpack(payload: bytes, max_bytes: int) -> dict[str, Any]:
    if len(payload) > max_bytes:
        raise DecodeError("oversized")
    try:
        msg = msgpack.unpackb(payload, raw=False, strict_map_key=False)
    except Exception as exc:  # msgpack raises many types on garbage; all mean the same here
        raise DecodeError("not msgpack", type(exc).__name__) from None
    if not isinstance(msg, dict) or set(msg) != _ENVELOPE:
        raise DecodeError("bad envelope")
    return msg


def decode(payload: bytes, run: str, max_bytes: int = MAX_BYTES) -> Message:
    """Decode and check ``payload`` for run ``run``; raises :class:`DecodeError`."""
    msg = _unpack(payload, max_bytes)
    if msg["v"] != VERSION:
        raise DecodeError("wrong version")
    if msg["run"] != run:
        raise DecodeError("wrong run")
    tick = _check_int(msg["tick"])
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
