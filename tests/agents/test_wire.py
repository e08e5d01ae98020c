"""The generic compiled reader and writer (:mod:`evomas.agents.wire`) of the layouts that follow from the
schemas (:mod:`evomas.bus.layout`), against the codec: on hypothesis-generated messages, valid and
malformed, the fast path takes only what the codec's reference accepts, reads the same values
and writes the same bytes; a field added to a copy of a real schema is carried by all three.
No network."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evomas.agents.humanoid import joint_messages as jm
from evomas.agents.swarm import robot_messages as rm
from evomas.agents.wire import read, write
from evomas.bus.codec import DecodeError, Field, decode_checked, encode
from evomas.bus.layout import Plan
from tests.unchecked import unchecked_bytes

RUN = "run-3"
NODES = ("waist", "chest", "leg_l1")
SCHEMAS = (rm.SENSE, rm.ACT, rm.TELEMETRY, jm.SENSE, jm.UP, jm.DOWN, jm.ACT)
FINITE = st.floats(allow_nan=False, allow_infinity=False)


def value_of(spec: Field, rows: int):
    """A strategy for a valid value of field ``spec`` (a variable array: ``rows`` rows)."""
    if spec.kind == "int":
        return st.integers(*spec.int_bounds())
    if spec.kind == "float":
        return FINITE
    if spec.kind == "bool":
        return st.booleans()
    if spec.kind == "str":
        return st.sampled_from(NODES)
    shape = (rows, *spec.shape[1:]) if spec.shape and spec.shape[0] < 0 else spec.shape
    n = int(np.prod(shape))
    element = FINITE if spec.dtype == "float64" else st.integers(*spec.int_bounds())
    return st.lists(element, min_size=n, max_size=n).map(lambda v: np.array(v, spec.dtype).reshape(shape))


@st.composite
def messages(draw, schemas=SCHEMAS):
    """(the schema's index, a valid body in the schema's field order) of one of ``schemas``."""
    i = draw(st.integers(0, len(schemas) - 1))
    rows, body = draw(st.integers(0, 6)), {}
    for name, spec in schemas[i].fields.items():
        if spec.required or draw(st.booleans()):
            body[name] = draw(value_of(spec, rows))
    return i, body


def fast(plan: Plan, i: int, payload: bytes) -> bytes | None:
    """The message read by the fast path as message ``i`` of ``plan`` and written again, or None
    if it was not taken."""
    words, data = plan.build(RUN, NODES, out_bytes=plan.most_bytes(RUN, NODES))
    tick, taken = read(payload, data, words, i)
    if not taken:
        return None
    out = data[data.size - plan.most_bytes(RUN, NODES):]
    return out[:write(out, 0, data, words, i, tick)].tobytes()


def reference(payload: bytes) -> bytes | None:
    """The message decoded by the codec's reference and encoded again, or None if refused."""
    try:
        msg = decode_checked(payload, RUN)
    except DecodeError:
        return None
    return encode(RUN, msg.tick, msg.body)


PLAN = Plan(SCHEMAS)
TICKS = st.integers(0, 2**63 - 1) | st.sampled_from([0, 127, 128, 255, 256, 65535, 65536, 2**32])


@settings(max_examples=300, deadline=None)
@given(message=messages(), tick=TICKS)
def test_a_valid_message_is_taken_and_written_again_byte_for_byte(message, tick):
    i, body = message
    payload = encode(RUN, tick, SCHEMAS[i](**body))
    assert fast(PLAN, i, payload) == payload == reference(payload)


NAN = np.array([np.nan]).tobytes()  # as an array's element
BIG = np.array([2**62]).tobytes()


def mutated(payload: bytes, draw) -> bytes:
    """``payload`` with a byte changed, a span dropped, bytes inserted or appended, or eight
    bytes overwritten by a NaN or a large int."""
    at = draw(st.integers(0, len(payload) - 1))
    how = draw(st.sampled_from(["set", "drop", "insert", "cut", "append", "word"]))
    if how == "word":
        return payload[:at] + draw(st.sampled_from([NAN, BIG])) + payload[at + 8:]
    if how == "append":
        return payload + draw(st.binary(min_size=1, max_size=3))
    if how == "set":
        return payload[:at] + bytes([draw(st.integers(0, 255))]) + payload[at + 1:]
    if how == "drop":
        return payload[:at] + payload[at + draw(st.integers(1, 9)):]
    if how == "cut":
        return payload[:at]
    return payload[:at] + draw(st.binary(min_size=1, max_size=9)) + payload[at:]


@settings(max_examples=600, deadline=None)
@given(message=messages(), tick=TICKS, data=st.data())
def test_a_malformed_message_is_taken_only_if_the_reference_accepts_it_with_the_same_values(message, tick, data):
    i, body = message
    payload = mutated(encode(RUN, tick, SCHEMAS[i](**body)), data.draw)
    for j in range(len(SCHEMAS)):  # read as any of the plan's messages
        got = fast(PLAN, j, payload)
        if got is not None:
            assert got == payload == reference(payload)


@pytest.mark.parametrize("bad", [{"forward": float("nan")}, {"state": 99}, {"in_src": np.zeros(2, np.int64)},
                                 {"in_fitness": np.array([np.inf])}, {"in_kind": np.array([7])}])
def test_what_the_reference_refuses_is_not_taken(bad):
    columns = {"in_kind": np.zeros(1, np.int64), "in_src": np.zeros(1, np.int64), "in_dst": np.zeros(1, np.int64),
               "in_fitness": np.zeros(1), "in_chrom": np.zeros((1, 5), np.int64)}
    payload = unchecked_bytes(RUN, 1, "robot_sense", **{"state": 0, "forward": 0.0, **columns, **bad})
    assert reference(payload) is None
    assert fast(PLAN, 0, payload) is None


def test_a_field_added_to_a_schema_is_carried_by_the_codec_the_checks_and_the_fast_path():
    fields = {**rm.SENSE.fields, "light": Field("float"), "seen": Field("array", "int64", (-1,), 8, lo=0, hi=3)}
    schema = dataclasses.replace(rm.SENSE, type="robot_sense_lit", fields=fields)
    columns = {"in_kind": np.array([1]), "in_src": np.array([4]), "in_dst": np.array([-1]),
               "in_fitness": np.array([0.25]), "in_chrom": np.arange(5)[None] % 4}
    try:
        from evomas.bus.codec import SCHEMAS as REGISTRY
        from evomas.bus.codec import register

        register(schema)
        payload = encode(RUN, 9, schema(state=2, forward=0.5, **columns, light=0.75, seen=np.array([3, 0])))
        plan = Plan([schema])
        words, data = plan.build(RUN)
        tick, taken = read(payload, data, words, 0)
        assert taken and tick == 9
        assert words.view(np.float64)[plan.at(0, "light")] == 0.75
        assert words[plan.length(0, "seen")] == 2
        assert words[plan.at(0, "seen"):plan.at(0, "seen") + 2].tolist() == [3, 0]
        assert fast(plan, 0, payload) == payload == reference(payload)
        assert decode_checked(payload, RUN).body.light == 0.75
        for bad in ({"light": float("inf")}, {"seen": np.array([4])}):  # the checks carry the new fields
            wrong = unchecked_bytes(RUN, 9, schema.type, **{"state": 2, "forward": 0.5, **columns, "light": 0.75,
                                                            "seen": np.array([3, 0]), **bad})
            assert reference(wrong) is None and fast(plan, 0, wrong) is None
    finally:
        REGISTRY.pop(schema.type, None)
