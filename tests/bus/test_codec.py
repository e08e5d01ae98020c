import copy

import msgpack
import msgspec
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evomas.agents.humanoid import joint_messages  # noqa: F401
from evomas.agents.swarm import robot_messages  # noqa: F401
from evomas.bus import codec

# the actors' own message types too: the fast path and the reference are compared on every schema on the wire
from evomas.bus import messages as bus_messages  # noqa: F401
from evomas.bus.codec import MAX_BYTES, SCHEMAS, DecodeError, Decoder, Field, Schema, decode, encode, register
from tests.unchecked import unchecked_bytes

ARRAY = register(Schema("test_array", {"pose": Field("array", "float64", (3,)),
                                       "ids": Field("array", "int64", (-1,), max_len=8),
                                       "note": Field("str", max_len=8, required=False)}))


def sample_body(schema: Schema) -> dict:
    values = {"int": 7, "float": 1.5, "bool": True, "str": "abc"}
    body = {}
    for name, f in schema.fields.items():
        if f.kind == "array":
            shape = tuple(d if d >= 0 else 2 for d in f.shape)
            body[name] = np.arange(np.prod(shape), dtype=f.dtype).reshape(shape)
            if f.hi is not None:  # a table's codes: keep inside the range
                body[name] = body[name] % (f.hi - f.lo + 1) + f.lo
        else:
            body[name] = values[f.kind] if f.lo is None else f.lo if f.hi is None else f.hi
    return body


CODES = register(Schema("test_codes", {"state": Field("int", lo=0, hi=4),
                                       "words": Field("array", "int64", (-1,), 8, lo=0, hi=3),
                                       "other": Field("array", "float64", (-1,), 8)},
                        same_length=("words", "other")))


@pytest.mark.parametrize("body, reason", [
    ({"state": 5, "words": np.zeros(2, np.int64), "other": np.zeros(2)}, "out of range"),
    ({"state": -1, "words": np.zeros(2, np.int64), "other": np.zeros(2)}, "out of range"),
    ({"state": 0, "words": np.array([0, 4]), "other": np.zeros(2)}, "out of range"),
    ({"state": 0, "words": np.array([-1, 0]), "other": np.zeros(2)}, "out of range"),
    ({"state": 0, "words": np.zeros(2, np.int64), "other": np.zeros(3)}, "wrong shape"),
])
def test_codes_out_of_range_and_unequal_columns_are_dropped_and_counted(body, reason):
    dec = Decoder("r1")
    assert dec(unchecked_bytes("r1", 1, "test_codes", **body)) is None
    assert dec.dropped == {reason: 1}
    with pytest.raises(DecodeError) as err:  # and a body built with it is refused where it is made
        CODES(**body)
    assert err.value.reason == reason


def test_codes_at_their_bounds_and_empty_columns_pass():
    ok = decode(encode("r1", 1, CODES(state=4, words=np.array([0, 3]), other=np.zeros(2))), "r1")
    assert ok.body.state == 4
    empty = decode(encode("r1", 1, CODES(state=0, words=np.zeros(0, np.int64), other=np.zeros(0))), "r1")
    assert len(empty.body.words) == 0


@pytest.mark.parametrize("type_", sorted(SCHEMAS))
def test_every_registered_type_round_trips(type_):
    body = sample_body(SCHEMAS[type_])
    payload = encode("r1", 42, SCHEMAS[type_](**body))
    msg = decode(payload, "r1")
    assert (msg.type, msg.run, msg.tick) == (type_, "r1", 42)
    assert isinstance(msg.body, SCHEMAS[type_].struct)
    for name, value in body.items():
        np.testing.assert_array_equal(getattr(msg.body, name), value)
    assert payload == msgpack.packb(msgpack.unpackb(payload), use_bin_type=True)  # msgpack's own bytes


def raw(**over):
    msg = {"v": 1, "run": "r1", "tick": 3, "type": "test_array",
           "body": {"pose": ["float64", [3], np.zeros(3).tobytes()],
                    "ids": ["int64", [2], np.zeros(2, np.int64).tobytes()]}}
    msg.update(over)
    return msgpack.packb(msg, use_bin_type=True)


def reason(payload: bytes, max_bytes: int = MAX_BYTES) -> str:
    with pytest.raises(DecodeError) as err:
        decode(payload, "r1", max_bytes)
    return err.value.reason


def test_valid_raw_message_decodes():
    assert decode(raw(), "r1").body.ids.shape == (2,)


@pytest.mark.parametrize(("payload", "expected"), [
    (raw(v=2), "wrong version"),
    (raw(run="other"), "wrong run"),
    (raw(type="nope"), "unknown type"),
    (raw(tick=1.5), "wrong type"),
    (raw(tick=True), "wrong type"),
    (raw(body={"pose": ["float64", [3], np.array([0, np.nan, 0]).tobytes()],
               "ids": ["int64", [0], b""]}), "not finite"),
    (raw(body={"pose": ["float64", [4], np.zeros(4).tobytes()], "ids": ["int64", [0], b""]}),
     "wrong shape"),
    (raw(body={"pose": ["float64", [3], np.zeros(3).tobytes()],
               "ids": ["int64", [9], np.zeros(9, np.int64).tobytes()]}), "wrong shape"),
    (raw(body={"pose": ["float32", [3], np.zeros(3, np.float32).tobytes()],
               "ids": ["int64", [0], b""]}), "wrong dtype"),
    (raw(body={"pose": ["float64", [3], b"12"], "ids": ["int64", [0], b""]}), "wrong size"),
    (raw(body={"ids": ["int64", [0], b""]}), "missing field"),
    (raw(body={"pose": ["float64", [3], np.zeros(3).tobytes()], "ids": ["int64", [0], b""],
               "extra": 1}), "unknown field"),
    (msgpack.packb([1, 2, 3]), "bad envelope"),
    (b"\xc1\xc1\xc1", "not msgpack"),
])
def test_bad_messages_are_rejected_with_a_reason(payload, expected):
    assert reason(payload) == expected


def test_scalar_nan_and_inf_are_rejected():
    msg = {"v": 1, "run": "r1", "tick": 0, "type": "demo_tick", "body": {"value": float("inf")}}
    assert reason(msgpack.packb(msg)) == "not finite"


def test_oversized_payload_is_rejected_before_parsing():
    big = encode("r1", 0, ARRAY(pose=np.zeros(3), ids=np.zeros(8, np.int64), note="x"))
    assert reason(big, max_bytes=len(big) - 1) == "oversized"


def test_encode_refuses_what_no_registered_schema_built():
    with pytest.raises(ValueError, match="not a registered message body"):
        encode("r1", 0, {"value": 1.0})
    unregistered = Schema("test_unregistered", {"value": Field("float")})
    with pytest.raises(ValueError, match="not a registered message body"):
        encode("r1", 0, unregistered(value=1.0))


@pytest.mark.parametrize(("fields", "expected"), [
    ({"ids": np.zeros(2, np.int64)}, "missing field"),
    ({"pose": np.zeros(3, np.float32), "ids": np.zeros(2, np.int64)}, "wrong dtype"),
    ({"pose": np.zeros((3, 1)), "ids": np.zeros(2, np.int64)}, "wrong shape"),
    ({"pose": np.zeros(3), "ids": np.zeros(9, np.int64)}, "wrong shape"),
    ({"pose": [0.0, 0.0, 0.0], "ids": np.zeros(2, np.int64)}, "wrong type"),
    ({"pose": np.array([0, np.inf, 0]), "ids": np.zeros(2, np.int64)}, "not finite"),
    ({"pose": np.zeros(3), "ids": np.zeros(2, np.int64), "note": "x" * 9}, "wrong type"),
])
def test_a_body_is_checked_where_it_is_built(fields, expected):
    with pytest.raises(DecodeError) as err:
        ARRAY(**fields)
    assert err.value.reason == expected


def test_a_built_body_holds_plain_numbers_and_leaves_an_unset_field_off_the_wire():
    tick = SCHEMAS["demo_act"](value=np.float64(2.5), name="a")
    assert type(tick.value) is float and tick.value == 2.5
    assert type(SCHEMAS["heartbeat"](seq=np.int64(3), pid=1).seq) is int
    with pytest.raises(DecodeError, match="wrong type"):
        SCHEMAS["heartbeat"](seq=True, pid=1)
    body = msgpack.unpackb(encode("r1", 0, ARRAY(pose=np.zeros(3), ids=np.zeros(0, np.int64))))["body"]
    assert list(body) == ["pose", "ids"]
    with pytest.raises(TypeError):
        ARRAY(pose=np.zeros(3), ids=np.zeros(0, np.int64), extra=1)


def test_decoder_counts_per_reason_and_keeps_going():
    dec = Decoder("r1")
    assert dec(raw(v=9)) is None and dec(raw(v=9)) is None and dec(b"\xc1") is None
    assert dec(raw()) is not None
    assert dec.dropped == {"wrong version": 2, "not msgpack": 1}


@settings(max_examples=400, deadline=None)
@given(st.binary(max_size=300))
def test_garbage_bytes_never_raise_and_are_counted(payload):
    dec = Decoder("r1")
    assert dec(payload) is None
    assert sum(dec.dropped.values()) == 1


json_like = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**63), 2**64 - 1) | st.floats() | st.text(max_size=10)
    | st.binary(max_size=20),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=5), inner, max_size=4),
    max_leaves=20)


@settings(max_examples=400, deadline=None)
@given(st.fixed_dictionaries({"v": st.sampled_from([1, 2]), "run": st.sampled_from(["r1", "x"]),
                              "tick": json_like, "type": st.sampled_from(sorted(SCHEMAS)),
                              "body": json_like}))
def test_structured_garbage_never_raises(msg):
    dec = Decoder("r1")
    out = dec(msgpack.packb(msg, use_bin_type=True))
    assert (out is None) == (sum(dec.dropped.values()) == 1)


@pytest.mark.parametrize("type_", sorted(SCHEMAS))
def test_valid_messages_take_the_fast_path(type_, monkeypatch):
    def refuse(*_):
        raise AssertionError("the reference path was taken")
    monkeypatch.setattr(codec, "decode_checked", refuse)
    body = sample_body(SCHEMAS[type_])
    msg = decode(encode("r1", 42, SCHEMAS[type_](**body)), "r1")
    for name, value in body.items():
        np.testing.assert_array_equal(getattr(msg.body, name), value)


def wire_body(type_: str) -> dict:
    """A valid body of ``type_`` as it is on the wire (arrays as [dtype, shape, bytes])."""
    return msgpack.unpackb(encode("r1", 0, SCHEMAS[type_](**sample_body(SCHEMAS[type_]))))["body"]


EDGES = [None, True, False, 0, -1, 4, 5, 1.0, 1.5, float("nan"), float("inf"), "", "x" * 9, "x" * 5000, b"",
         2**63 - 1, 2**63, 2**64 - 1, -(2**63), [], {}, ["int64", [2], b"\0" * 16], ["float64", [1], b"\0" * 8],
         ["float64", [1], np.array([np.nan]).tobytes()], ["int64", [2, 5], b"\0" * 80], ["int64", [1], 7]]
edge_values = (st.sampled_from(EDGES)
               | st.tuples(st.sampled_from(["float64", "int64", "int8", "x", 1]),
                           st.lists(st.integers(-1, 9) | st.sampled_from([2**63, 1.0]), max_size=3),
                           st.binary(max_size=40) | st.just("s")).map(list)
               | json_like)


def verdict(decoder, payload: bytes):
    try:
        msg = decoder(payload, "r1")
    except DecodeError as err:
        return err.reason
    return msg.type, msg.tick, {k: (v.dtype.str, v.shape, v.tobytes()) if isinstance(v, np.ndarray)
                                else (type(v), repr(v)) for k, v in msgspec.structs.asdict(msg.body).items()}


@pytest.mark.parametrize("type_", sorted(SCHEMAS))
def test_the_fast_path_and_the_reference_agree_on_every_edge_value_of_every_field(type_):
    for name in [*SCHEMAS[type_].fields, "extra"]:
        for value in [*EDGES, "missing"]:
            msg = {"v": 1, "run": "r1", "tick": 5, "type": type_, "body": wire_body(type_)}
            if value == "missing":
                msg["body"].pop(name, None)
            else:
                msg["body"][name] = copy.deepcopy(value)
            payload = msgpack.packb(msg, use_bin_type=True)
            assert verdict(decode, payload) == verdict(codec.decode_checked, payload), (name, value)


@settings(max_examples=1500, deadline=None)
@given(st.sampled_from(sorted(SCHEMAS)), st.data())
def test_the_fast_path_and_the_reference_give_the_same_verdict(type_, data):
    msg = {"v": 1, "run": "r1", "tick": 5, "type": type_, "body": wire_body(type_)}
    for _ in range(data.draw(st.integers(0, 3))):
        where = data.draw(st.sampled_from(["body", "envelope"]))
        target = msg["body"] if where == "body" and isinstance(msg.get("body"), dict) else msg
        name = data.draw(st.sampled_from(sorted(target) + ["extra"]))
        if data.draw(st.booleans()) and name in target:
            del target[name]
        else:
            target[name] = copy.deepcopy(data.draw(edge_values))  # the constants must stay unchanged
    payload = msgpack.packb(msg, use_bin_type=True)
    assert verdict(decode, payload) == verdict(codec.decode_checked, payload)
