"""Messages' layouts on the wire, from their schemas: what a compiled fast path needs of them.

A fast path (:mod:`evomas.agents.swarm.robot_wire`, :mod:`evomas.agents.humanoid.joint_wire`) reads and writes
messages laid out exactly as :func:`evomas.bus.codec.encode` writes them, without building Python objects, by the
generic compiled reader and writer of :mod:`evomas.agents.wire`. All they need of a message follows
from its :class:`evomas.bus.codec.Schema`:

- its fixed bytes: the envelope up to the tick, the type, then each body field's key (and an
  array's ``[dtype, shape`` head; its whole shape and bin header when no dimension varies);
- a table of its fields (kind, bounds, shape, required, where its values go);
- the named positions of its values in one int64 buffer, the *words* (a float as its bits).

A :class:`Plan` lays out the messages one actor reads and writes in one words buffer. The words
hold, in order: per message its description (:data:`DESC` words), its fields' table (:data:`ROW`
words each), its values and its lengths (per field: the rows of a variable array, the index of a
string among the plan's ``strings``, 1 for any other present field, -1 for an absent optional
one); then the caller's own words; then where each fixed part ends. Adding a field to a schema
is all a layout needs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import msgspec
import numpy as np

from evomas.bus.checks import INT64, Field
from evomas.bus.codec import VERSION, Schema

INT, FLOAT, BOOL, STR, ARRAY = range(5)  # a field's kind
# a field's row: kind, float elements, lo, hi, rows vary, most rows (a string: its most
# characters), words per row, values' position, required, one of the equal columns, dimensions
KIND, FLOATS, LO, HI, VARIES, MOST, WIDTH, AT, REQUIRED, COLUMN, DIMS = range(11)
ROW = 11
DESC = 7  # a message's: first part, fields, table, values, lengths, where the ends are, first string part
_KINDS = {"int": INT, "float": FLOAT, "bool": BOOL, "str": STR, "array": ARRAY}


def msgpack_of(*values) -> bytes:
    return b"".join(msgspec.msgpack.encode(v) for v in values)


def chunks(*parts: bytes) -> tuple[np.ndarray, np.ndarray]:
    """The parts end to end ``(bytes,)`` uint8 and where each ends ``(parts,)``: two arrays,
    because numba's dispatcher types a tuple of arrays several times slower than an array."""
    return np.frombuffer(b"".join(parts), np.uint8), np.cumsum([len(p) for p in parts])


def _row(spec: Field, column: bool) -> tuple[list[int], int]:
    """A field's row (its values' position left 0) and how many value words it takes."""
    lo, hi = spec.int_bounds() if spec.kind in ("int", "array") else INT64
    varies = int(spec.kind == "array" and bool(spec.shape) and spec.shape[0] < 0)
    if spec.kind == "array" and (spec.dtype not in ("int64", "float64") or any(w < 0 for w in spec.shape[1:])
                                 or varies and len(spec.shape) > 2):
        raise ValueError(f"no fast layout for an array of {spec.dtype} {spec.shape}")
    width = math.prod(spec.shape[varies:]) if spec.kind == "array" else 1
    row = [_KINDS[spec.kind], int(spec.dtype == "float64"), lo, hi, varies, spec.max_len, width, 0,
           int(spec.required), int(column), len(spec.shape)]
    return row, width * (spec.max_len if varies else 1)


def _field_part(name: str, spec: Field) -> bytes:
    """A field's fixed bytes: its key, an array's head, and its shape and bin header if fixed."""
    if spec.kind != "array":
        return msgpack_of(name)
    head = msgpack_of(name) + b"\x93" + msgpack_of(spec.dtype) + bytes([0x90 | len(spec.shape)])
    if spec.shape and spec.shape[0] < 0:
        return head
    size = 8 * math.prod(spec.shape)
    return head + msgpack_of(*spec.shape) + (bytes([0xc4, size]) if size <= 0xff else b"\xc5" + size.to_bytes(2, "big"))


class Plan:
    """The layouts of ``schemas`` in one words buffer, ``extra`` words of the caller's own after
    them. All of it but the fixed bytes' values is independent of the run: the named positions
    (:meth:`at`, :meth:`length`) are constants of compiled code."""

    def __init__(self, schemas: Sequence[Schema], extra: int = 0) -> None:
        self.schemas = tuple(schemas)
        self.descs, self.tables = [], []
        self.values: list[dict[str, int]] = []
        self.lengths: list[dict[str, int]] = []
        at, part = DESC * len(self.schemas), 0
        for schema in self.schemas:
            table, values, n = at, at + ROW * len(schema.fields), len(schema.fields)
            rows = [_row(spec, name in schema.same_length) for name, spec in schema.fields.items()]
            offsets = np.cumsum([0] + [words for _, words in rows]).tolist()
            for (row, _), offset in zip(rows, offsets, strict=False):
                row[AT] = values + offset
            lengths = values + offsets[-1]
            self.tables.append((table, [w for row, _ in rows for w in row]))
            self.descs.append([part, n, table, values, lengths])
            self.values.append(dict(zip(schema.fields, (values + o for o in offsets), strict=False)))
            self.lengths.append({name: lengths + i for i, name in enumerate(schema.fields)})
            at, part = lengths + n, part + 2 + n
        self.extra, self.ends, self.parts = at, at + extra, part  # the caller's words, the ends, the strings

    def at(self, message: int, name: str) -> int:
        """Where field ``name`` of message ``message`` (its index in the plan) has its values."""
        return self.values[message][name]

    def length(self, message: int, name: str) -> int:
        """Where field ``name`` of message ``message`` has its length (see the module's docstring)."""
        return self.lengths[message][name]

    def values_of(self, words: np.ndarray, strings: Sequence[str] = ()) -> Values:
        """The values in ``words`` (built by :meth:`build`) as Python reads and writes them."""
        return Values(self, words, strings)

    def parts_of(self, run: str, strings: Sequence[str] = ()) -> list[bytes]:
        """Every message's fixed bytes for run ``run``, in order, then each of ``strings``."""
        head = b"\x85" + msgpack_of("v", VERSION, "run", run, "tick")
        out = []
        for schema in self.schemas:
            out += [head, msgpack_of("type", schema.type, "body")]
            out += [_field_part(name, spec) for name, spec in schema.fields.items()]
        return out + [msgpack_of(s) for s in strings]

    def build(self, run: str, strings: Sequence[str] = (), out_bytes: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """(the words int64, every message's fields present; the bytes uint8: the fixed bytes,
        then ``out_bytes`` of room for output) for run ``run``."""
        data, ends = chunks(*self.parts_of(run, strings))
        words = np.zeros(self.ends + ends.size, np.int64)
        for i, desc in enumerate(self.descs):
            words[DESC * i:DESC * (i + 1)] = [*desc, self.ends, self.parts]
            words[desc[4]:desc[4] + desc[1]] = 1
        for at, table in self.tables:
            words[at:at + len(table)] = table
        words[self.ends:] = ends
        return words, np.concatenate([data, np.zeros(out_bytes, np.uint8)])

    def most_bytes(self, run: str, strings: Sequence[str] = ()) -> int:
        """A bound on the size of one message of the plan: every fixed byte, 9 per value word."""
        fixed = sum(len(p) for p in self.parts_of(run, strings))
        return fixed + 9 * (self.extra - DESC * len(self.descs)) + 16 * max(len(s.fields) for s in self.schemas)


class Values:
    """A plan's words as a process that compiles nothing uses them: a message's body, checked by
    the codec, put in the words as the compiled reader would (:meth:`fill`), and a body taken out
    of them as the codec encodes it (:meth:`body`), through views of the words made once."""

    def __init__(self, plan: Plan, words: np.ndarray, strings: Sequence[str]) -> None:
        self.words, self.strings, self.index = words, tuple(strings), {s: i for i, s in enumerate(strings)}
        self.schemas = plan.schemas
        self.fields = [[self._field(plan, m, name, spec) for name, spec in schema.fields.items()]
                       for m, schema in enumerate(plan.schemas)]

    def _field(self, plan: Plan, message: int, name: str, spec: Field) -> tuple:
        """(name, kind, a view of its values, where its length is, whether its rows vary)."""
        at, varies = plan.at(message, name), spec.kind == "array" and bool(spec.shape) and spec.shape[0] < 0
        dtype = np.float64 if spec.kind == "float" or spec.dtype == "float64" and spec.kind == "array" else np.int64
        shape = ((spec.max_len, *spec.shape[1:]) if varies else spec.shape) if spec.kind == "array" else (1,)
        view = self.words[at:at + math.prod(shape)].view(dtype).reshape(shape)
        return name, _KINDS[spec.kind], view, plan.length(message, name), varies

    def fill(self, message: int, body: Any) -> None:
        words = self.words
        for name, kind, view, length, varies in self.fields[message]:
            value = getattr(body, name)
            if value is None:
                words[length] = -1
            elif kind == STR:
                words[length] = self.index[value]
            elif varies:
                view[:len(value)] = value
                words[length] = len(value)
            else:
                view[...] = value
                words[length] = 1

    def body(self, message: int) -> Any:
        out, words = {}, self.words
        for name, kind, view, length, varies in self.fields[message]:
            n = words[length]
            if n >= 0:
                out[name] = view[:n] if varies else view if kind == ARRAY else self.strings[n] if kind == STR \
                    else float(view[0]) if kind == FLOAT else bool(view[0]) if kind == BOOL else int(view[0])
        return self.schemas[message](**out)
