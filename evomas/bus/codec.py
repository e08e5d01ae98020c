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

Two paths, one set of rules. The checked path (:func:`decode_checked`: msgpack, then the
field checks of :mod:`evomas.bus.checks`) is the reference and names every refusal. The fast path
(msgspec: the envelope and each schema's body decoded and type-checked in C, then the same
array and finiteness checks) takes the messages it accepts, and it accepts only what the
reference accepts (tests hold the two to the same verdict, on every edge value of every
field and on random input); whatever it refuses goes to the reference, which refuses it with
its reason (or, where msgspec is stricter than needed, such as ``v`` sent as ``1.0``, accepts
it). Why: decoding was the largest part of the world's event loop at 32 robots
(docs/design/codec.md).
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Annotated, Any, Literal

import msgpack
import msgspec
import numpy as np

from evomas.bus.bodies import body_struct, built_checker, built_fields
from evomas.bus.checks import (
    ARRAY_DTYPES,
    INT64,
    DecodeError,
    Field,
    array_dtype,
    checker,
    int_checker,
)

VERSION = 1
MAX_BYTES = 1 << 20
_ENVELOPE = frozenset({"v", "run", "tick", "type", "body"})
log = logging.getLogger(__name__)
__all__ = ["DecodeError", "Decoder", "Field", "Message", "Schema", "decode", "encode", "register"]


@dataclass(frozen=True)
class Schema:
    """A message type and its body fields; the array fields named in ``same_length`` must
    have the same first dimension (the columns of one table). Calling it builds a checked body
    (:mod:`evomas.bus.bodies`): ``SCHEMA(field=value, ...)``, an instance of ``struct``."""

    type: str
    fields: Mapping[str, Field] = field(default_factory=dict)
    same_length: tuple[str, ...] = ()
    # name -> (its specialised check, required): built once, not part of the schema's identity
    checks: dict[str, tuple[Callable[[Any], Any], bool]] = field(init=False, compare=False, repr=False)
    struct: type[msgspec.Struct] = field(init=False, compare=False, repr=False)
    builds: tuple[tuple[str, Callable[[Any, str], Any], bool], ...] = field(init=False, compare=False, repr=False)
    fast: FastBody = field(init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        checks = {name: (checker(spec), spec.required) for name, spec in self.fields.items()}
        object.__setattr__(self, "checks", checks)
        object.__setattr__(self, "struct", body_struct(self.type, self.fields, self.same_length))
        object.__setattr__(self, "builds", tuple((name, built_checker(spec), spec.required)
                                                 for name, spec in self.fields.items()))
        object.__setattr__(self, "fast", FastBody(self))

    def __call__(self, **fields: Any) -> Any:
        """A body of this type, checked (DecodeError names the first field refused)."""
        return self.struct(**built_fields(self.type, self.builds, fields))


class Message(msgspec.Struct, frozen=True):
    """A decoded message: its type, run id, tick and checked body (its schema's ``struct``).
    A frozen msgspec struct, not a frozen dataclass: one is built for every message, at a
    fraction of a dataclass's cost."""

    type: str
    run: str
    tick: int
    body: Any


SCHEMAS: dict[str, Schema] = {}


def register(schema: Schema) -> Schema:
    """Add ``schema`` to the registry and return it; an identical schema registered again
    returns the first, so that every module holds one struct per type."""
    known = SCHEMAS.get(schema.type)
    if known is not None and known != schema:
        raise ValueError(f"message type {schema.type!r} registered twice with different fields")
    return SCHEMAS.setdefault(schema.type, schema)


class FastBody:
    """A schema's body on the fast path: msgspec checks every field's type, an int's bounds
    and a string's length in C; the arrays' sizes are checked as they are read, and building
    the body's struct runs the rest (finite floats, the arrays' elements, equal columns).
    Raises on anything it does not accept."""

    def __init__(self, schema: Schema) -> None:
        specs = schema.fields.items()
        struct = msgspec.defstruct(f"{schema.type}_wire", [(name, *_wire_type(spec)) for name, spec in specs],
                                   kw_only=True, forbid_unknown_fields=True)
        self.decoder = msgspec.msgpack.Decoder(struct)
        self.arrays = tuple((name, _array_of(spec)) for name, spec in specs if spec.kind == "array")
        self.optional = any(not spec.required for _, spec in specs)
        self.body = schema.struct

    def __call__(self, raw: msgspec.Raw) -> Any:
        body = msgspec.structs.asdict(self.decoder.decode(raw))
        if self.optional:
            body = {name: value for name, value in body.items() if value is not msgspec.UNSET}
        for name, parts in self.arrays:
            if name in body:
                body[name] = parts(body[name])
        return self.body(**body)


def _wire_type(spec: Field) -> tuple:
    """(msgspec type, and the default UNSET for an optional field) of one field."""
    if spec.kind == "int":
        lo, hi = spec.int_bounds()
        kind: Any = Annotated[int, msgspec.Meta(ge=lo, le=hi)]
    elif spec.kind == "str":
        kind = Annotated[str, msgspec.Meta(max_length=spec.max_len)]
    else:
        kind = {"float": float, "bool": bool, "array": _wire_array(spec)}[spec.kind]
    return (kind,) if spec.required else (kind | msgspec.UnsetType, msgspec.UNSET)


def _wire_array(spec: Field) -> Any:
    """An array field on the wire, ``[dtype, shape, bytes]``, with its dtype and every dimension
    checked by msgspec (``-1``: any length up to ``max_len``)."""
    dims = tuple(Annotated[int, msgspec.Meta(ge=0, le=spec.max_len) if w < 0 else msgspec.Meta(ge=w, le=w)]
                 for w in spec.shape)
    return tuple[Literal[spec.dtype], tuple[dims] if dims else tuple[()], bytes]


def _array_of(spec: Field) -> Callable[[tuple], np.ndarray]:
    """An array field read on the fast path, its size checked (its elements are checked by the
    body's struct)."""
    dtype, flat = array_dtype(spec), len(spec.shape) == 1

    def check(wire: tuple) -> np.ndarray:
        _, dims, data = wire
        size = dims[0] if flat else math.prod(dims)
        if len(data) != size * dtype.itemsize:
            raise DecodeError("wrong size")
        return np.frombuffer(data, dtype) if flat else np.frombuffer(data, dtype).reshape(dims)
    return check


class _Envelope(msgspec.Struct, forbid_unknown_fields=True):
    v: int
    run: str
    tick: Annotated[int, msgspec.Meta(ge=INT64[0], le=INT64[1])]
    type: str
    body: msgspec.Raw


_ENVELOPE_DECODER = msgspec.msgpack.Decoder(_Envelope)


_ENCODER = msgspec.msgpack.Encoder()
_DTYPE_NAMES = {np.dtype(name): name for name in ARRAY_DTYPES}  # dtype.name is slow


def _encode_value(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        arr = np.ascontiguousarray(value)
        return [_DTYPE_NAMES.get(arr.dtype) or arr.dtype.name, list(arr.shape), arr.tobytes()]
    if isinstance(value, np.generic):
        return value.item()
    return value


def encode(run: str, tick: int, body: Any) -> bytes:
    """Encode one message: ``body`` is a registered schema's struct (``SCHEMA(field=...)``),
    already checked; its fields go out in the schema's order, the optional ones left None
    not at all. Raises ValueError for a value of no registered type."""
    schema = SCHEMAS.get(getattr(body, "TYPE", None))
    if schema is None or type(body) is not schema.struct:
        raise ValueError(f"not a registered message body: {type(body).__name__}")
    values = {name: _encode_value(value)
              for name, value in zip(body.__struct_fields__, msgspec.structs.astuple(body), strict=True)
              if value is not None}
    msg = {"v": VERSION, "run": run, "tick": int(tick), "type": schema.type, "body": values}
    return _ENCODER.encode(msg)  # msgspec's: the same bytes as msgpack.packb's here, a quarter of its time


_check_tick = int_checker(Field("int"))


def _check_body(body: Any, schema: Schema) -> Any:
    if type(body) is not dict or not body.keys() <= schema.checks.keys():
        _refuse_keys(body, schema)
    out: dict[str, Any] = {}
    for name, (check, required) in schema.checks.items():
        if name in body:
            out[name] = check(body[name])
        elif required:
            raise DecodeError("missing field", name)
    return schema.struct(**out)


def _refuse_keys(body: Any, schema: Schema) -> None:
    """The reason a body that is not a map of the schema's fields is refused."""
    if not isinstance(body, dict) or not all(isinstance(k, str) for k in body):
        raise DecodeError("bad envelope", "body is not a map")
    raise DecodeError("unknown field", sorted(set(body) - set(schema.fields))[0])


def _unpack(payload: bytes) -> dict[str, Any]:
    try:
        msg = msgpack.unpackb(payload, raw=False, strict_map_key=False)
    except Exception as exc:  # msgpack raises many types on garbage; all mean the same here
        raise DecodeError("not msgpack", type(exc).__name__) from None
    if type(msg) is not dict or msg.keys() != _ENVELOPE:
        raise DecodeError("bad envelope")
    return msg


def decode(payload: bytes, run: str, max_bytes: int = MAX_BYTES) -> Message:
    """Decode and check ``payload`` for run ``run``; raises :class:`DecodeError`."""
    if len(payload) > max_bytes:
        raise DecodeError("oversized")
    try:
        env = _ENVELOPE_DECODER.decode(payload)
        schema = SCHEMAS.get(env.type) if env.v == VERSION and env.run == run else None
        if schema is not None:
            return Message(schema.type, run, env.tick, schema.fast(env.body))
    except Exception:  # noqa: BLE001  (whatever the fast path refuses, the reference decides and names)
        pass
    return decode_checked(payload, run)


def decode_checked(payload: bytes, run: str) -> Message:
    """:func:`decode` by the reference path alone: msgpack, then every field's check."""
    msg = _unpack(payload)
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
