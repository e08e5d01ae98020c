"""The strict checks of a message body's fields, one specialised function per field.

A :class:`Field` describes one body field; :func:`checker` builds its check once, at
registration (:mod:`evomas.bus.codec`). A check returns the value as the actors get it (a number, a
string, a read-only numpy array) or raises :class:`DecodeError` with a short, stable reason.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

import numpy as np

ARRAY_DTYPES = frozenset({"float64", "float32", "int64", "int32", "int8", "uint8", "uint64", "bool"})
INT64 = (-(1 << 63), (1 << 63) - 1)
SMALL = 64  # arrays up to this many elements are checked in Python, which is faster for them than numpy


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

    def int_bounds(self) -> tuple[int, int]:
        """An int field's inclusive bounds, inside int64."""
        return (INT64[0] if self.lo is None else max(self.lo, INT64[0]),
                INT64[1] if self.hi is None else min(self.hi, INT64[1]))


def checker(spec: Field) -> Callable[[Any], Any]:
    """The check of one field, specialised once at registration: an interpreter that looked the
    field's kind, bounds and dtype up again for every value cost the world more than the rest of
    its decoding (the same checks, specialised: docs/design/codec.md)."""
    if spec.kind == "int":
        return int_checker(spec)
    if spec.kind == "float":
        return _check_float
    if spec.kind == "bool":
        return _check_bool
    if spec.kind == "str":
        return _str_checker(spec.max_len)
    return _array_checker(spec)


def int_checker(spec: Field) -> Callable[[Any], int]:
    lo, hi = spec.int_bounds()

    def check(value: Any) -> int:
        if type(value) is not int:  # msgpack gives plain ints; a bool is not one
            raise DecodeError("wrong type", "expected int")
        if not lo <= value <= hi:
            raise DecodeError("out of range")
        return value
    return check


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
    """The check of an array field on the wire: ``[dtype name, shape, bytes]``."""
    dtype, shape_of, values = array_dtype(spec), _shape_checker(spec), values_checker(spec)

    def check(value: Any) -> np.ndarray:
        if type(value) is not list or len(value) != 3:
            raise DecodeError("wrong type", "expected [dtype, shape, bytes]")
        name, shape, data = value
        if name != spec.dtype:
            raise DecodeError("wrong dtype")
        dims, size = shape_of(shape)
        if type(data) is not bytes or len(data) != size * dtype.itemsize:
            raise DecodeError("wrong size")
        return values(np.frombuffer(data, dtype).reshape(dims))
    return check


def array_dtype(spec: Field) -> np.dtype:
    """An array field's dtype (one of ``ARRAY_DTYPES``)."""
    if spec.dtype not in ARRAY_DTYPES:
        raise ValueError(f"array dtype {spec.dtype!r}: expected one of {', '.join(sorted(ARRAY_DTYPES))}")
    return np.dtype(spec.dtype)


def values_checker(spec: Field) -> Callable[[np.ndarray], np.ndarray]:
    """The check of an array field's elements: finite floats, integers inside ``lo..hi``."""
    finite, bounded = array_dtype(spec).kind == "f", spec.lo is not None or spec.hi is not None
    lo = -math.inf if spec.lo is None else spec.lo
    hi = math.inf if spec.hi is None else spec.hi

    def check(arr: np.ndarray) -> np.ndarray:
        size = arr.size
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
            if not INT64[0] <= got <= INT64[1]:
                raise DecodeError("out of range")
        size = 1
        for got, w in zip(shape, want, strict=True):
            if got < 0 or (w >= 0 and got != w) or (w < 0 and got > max_len):
                raise DecodeError("wrong shape")
            size *= got
        return tuple(shape), size
    return check


def check_columns(body: Mapping[str, Any], same_length: tuple[str, ...]) -> None:
    """The columns of one table (the fields ``same_length`` names) have equal lengths."""
    if same_length and len({len(body[name]) for name in same_length if name in body}) > 1:
        raise DecodeError("wrong shape", "columns of unequal length")
