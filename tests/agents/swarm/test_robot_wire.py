"""The robot's compiled tick (:mod:`evomas.agents.swarm.robot_wire`) against the codec and the rule it
stands for: the same verdict on every message, the same brain, the same bytes. No network."""

import msgpack
import msgspec
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evomas.agents.swarm import robot_messages as rm
from evomas.agents.swarm.robot_actor import RobotActor
from evomas.agents.swarm.robot_messages import INBOX_COLUMNS
from evomas.agents.swarm.robot_rule import Brain, RobotParams, new_brains, owned, robot_step
from evomas.agents.swarm.robot_wire import EMPTY_COLUMNS, RobotWire
from evomas.agents.swarm.rule import Messages, Sensed
from evomas.agents.swarm.tables import N_WORDS, Event
from evomas.agents.wire import put_int
from evomas.bus.actor import DATA
from evomas.bus.codec import DecodeError, decode, encode
from evomas.bus.routing.config import Endpoint
from evomas.bus.session import ProcessContext
from tests.unchecked import unchecked_bytes

RUN = "run-7"
PARAMS = RobotParams(refractory=3, mutation_period=2, evaluation=2, p_min=0.5)  # every branch within a few ticks
INT_EDGES = [0, 1, 31, 32, 127, 128, 255, 256, 65535, 65536, 2**32 - 1, 2**32, 2**63 - 1,
             -1, -32, -33, -128, -129, -32768, -32769, -2**31, -2**31 - 1, -2**63]


def sensing(tick=5, state=1, forward=0.004, columns=EMPTY_COLUMNS, run=RUN) -> bytes:
    return encode(run, tick, rm.SENSE(state=state, forward=forward, **columns))


def columns_of(rows: list) -> dict:
    """A sensing's inbox columns from rows (kind, src, dst, fitness, chromosome)."""
    kind, src, dst, fitness, chrom = zip(*rows, strict=True) if rows else ((),) * 5
    return {"in_kind": np.array(kind, np.int64), "in_src": np.array(src, np.int64),
            "in_dst": np.array(dst, np.int64), "in_fitness": np.array(fitness, float),
            "in_chrom": np.array(chrom, np.int64).reshape(len(rows), N_WORDS)}


def brain_of(robot: int, seed: int, clocks: tuple[int, int, int], partner: int, timer: int) -> Brain:
    b = new_brains(PARAMS, seed, np.array([robot]))
    since, since_cross, since_mutation = (np.array([c]) for c in clocks)
    return b._replace(since=since, since_cross=since_cross, since_mutation=since_mutation,
                      partner=np.array([partner]), timer=np.array([timer]), steps=since.copy())


TELEMETRY_EVERY = 4


def by_the_codec(payload: bytes, brain: Brain, run: str = RUN) -> tuple[bytes, bytes, Brain]:
    """The slow path: the codec's decoding, :func:`robot_step`, the codec's encoding of the
    action and, when it is due, of the telemetry."""
    msg = decode(payload, run)
    b = msg.body
    inbox = Messages(*(getattr(b, k)[None] for k in INBOX_COLUMNS))
    new, action, out, event = robot_step(PARAMS, brain, Sensed(np.array([b.state]), np.array([b.forward]),
                                                               inbox, msg.tick))
    act = encode(run, msg.tick, rm.ACT(action=action[0], out_kind=out.kind[0], out_dst=out.dst[0],
                                       out_fitness=out.fitness[0], out_chrom=out.chrom[0]))
    before, after = int(brain.partner[0]), int(new.partner[0])
    if not (event[0] or before < 0 <= after or msg.tick % TELEMETRY_EVERY == 0):
        return act, b"", new
    partner = {Event.ACCEPTED: int(out.dst[0]), Event.CROSSED: before}.get(Event(event[0]), after)
    told = encode(run, msg.tick, rm.TELEMETRY(chrom=new.chrom[0], fitness=new.fitness[0], crossovers=new.crossovers[0],
                                              mutations=new.mutations[0], event=event[0], partner=partner))
    return act, told, new


def assert_same_tick(payload: bytes, brain: Brain, run: str = RUN) -> None:
    """The compiled path takes ``payload`` and computes what the slow path does."""
    mem, mine = owned(brain)
    got = RobotWire(run, PARAMS, TELEMETRY_EVERY).tick(payload, mem)
    assert got is not None
    act, told, new = by_the_codec(payload, brain, run)
    assert got == (act, told)
    for name, a, b in zip(Brain._fields, new, mine, strict=True):
        np.testing.assert_array_equal(a, b, err_msg=name)


rows = st.lists(st.tuples(st.integers(0, 3), st.integers(-1, 40), st.integers(-1, 40),
                          st.floats(-1, 1, allow_nan=False), st.lists(st.integers(0, 3), min_size=5, max_size=5)),
                max_size=6)


@settings(max_examples=300, deadline=None)
@given(tick=st.sampled_from([t for t in INT_EDGES if t >= 0]) | st.integers(0, 10**6), state=st.integers(0, 4),
       forward=st.floats(-0.01, 0.01, allow_nan=False), inbox=rows,
       brain=st.tuples(st.integers(0, 40), st.integers(0, 2**32), st.tuples(*[st.integers(0, 8)] * 3),
                       st.integers(-1, 40), st.integers(0, 4)))
def test_the_compiled_tick_equals_the_codec_and_the_rule(tick, state, forward, inbox, brain):
    """``brain``: :func:`brain_of`'s robot, seed, clocks, partner and timer."""
    assert_same_tick(sensing(tick, state, forward, columns_of(inbox)), brain_of(*brain))


def test_a_full_inbox_and_a_long_run_id_take_the_compiled_path():
    rows_ = [(1 + i % 3, i, -1, 0.5, [i % 4] * 5) for i in range(256)]
    run = "r" * 64  # msgpack's str8, not a fixstr
    assert_same_tick(sensing(2**33, 3, 0.0, columns_of(rows_), run), brain_of(7, 1, (5, 5, 5), -1, 0), run)


@pytest.mark.parametrize("value", INT_EDGES)
def test_ints_are_written_as_msgspec_writes_them(value):
    out = np.zeros(16, np.uint8)
    n = put_int(out, 0, value)
    assert out[:n].tobytes() == msgspec.msgpack.encode(value)


def packed(**changes) -> bytes:
    """A sensing message built by hand (msgpack), with some parts changed or removed (None)."""
    msg = msgpack.unpackb(sensing(columns=columns_of([(1, 2, -1, 0.25, [0, 1, 2, 3, 0])])))
    for path, value in changes.items():
        where, field = (msg["body"], path[5:]) if path.startswith("body_") else (msg, path)
        if value is None:
            del where[field]
        else:
            where[field] = value
    return msgpack.packb(msg, use_bin_type=True)


def column(dtype: str, shape: list, data: bytes) -> list:
    return [dtype, shape, data]


REFUSED = {
    "wrong run": packed(run="other"),
    "wrong version": packed(v=2),
    "unknown type": packed(type="robot_act"),
    "state out of range": packed(body_state=5),
    "negative state": packed(body_state=-1),
    "forward not finite": packed(body_forward=float("nan")),
    "forward infinite": packed(body_forward=float("inf")),
    "missing field": packed(body_in_src=None),
    "unknown field": packed(body_extra=1),
    "kind out of range": packed(body_in_kind=column("int64", [1], np.array([4]).tobytes())),
    "word out of range": packed(body_in_chrom=column("int64", [1, 5], np.array([0, 0, 4, 0, 0]).tobytes())),
    "unequal columns": packed(body_in_src=column("int64", [2], np.zeros(2, np.int64).tobytes())),
    "short data": packed(body_in_dst=column("int64", [1], b"\x00" * 7)),
    "fitness not finite": packed(body_in_fitness=column("float64", [1], np.array([np.inf]).tobytes())),
    "wrong dtype": packed(body_in_src=column("int32", [1], b"\x00" * 4)),
    "too many messages": unchecked_bytes(RUN, 5, "robot_sense", state=1, forward=0.0,
                                         **columns_of([(1, 0, -1, 0.0, [0] * 5)] * 257)),
    "trailing byte": sensing() + b"\x00",
    "tick beyond int64": packed(tick=2**63),
}


@pytest.mark.parametrize("name", sorted(REFUSED))
def test_what_the_codec_refuses_the_compiled_path_does_not_take(name):
    payload, (mem, brain) = REFUSED[name], owned(brain_of(1, 2, (0, 0, 0), -1, 0))
    with pytest.raises(DecodeError):
        decode(payload, RUN)
    before = [a.copy() for a in brain]
    assert RobotWire(RUN, PARAMS, TELEMETRY_EVERY).tick(payload, mem) is None
    for a, b in zip(before, brain, strict=True):
        np.testing.assert_array_equal(a, b)


def damaged(payload: bytes, how: str, at: int, byte: int) -> bytes:
    """``payload`` with the byte at ``at`` (modulo its length) set to ``byte``, ``byte``
    inserted there, that byte deleted, or everything from there cut."""
    out, i = bytearray(payload), at % len(payload)
    if how == "set":
        out[i] = byte
    elif how == "insert":
        out.insert(i, byte)
    elif how == "delete":
        del out[i]
    else:
        del out[i:]
    return bytes(out)


damages = {"how": st.sampled_from(["set", "insert", "delete", "cut"]), "at": st.integers(0, 400),
           "byte": st.integers(0, 255)}


@settings(max_examples=500, deadline=None)
@given(inbox=rows, **damages)
def test_a_damaged_message_is_taken_only_if_the_codec_takes_it_and_then_alike(inbox, how, at, byte):
    payload, brain = damaged(sensing(columns=columns_of(inbox)), how, at, byte), brain_of(3, 4, (2, 3, 1), -1, 0)
    try:
        decode(payload, RUN)
    except DecodeError:
        assert RobotWire(RUN, PARAMS, TELEMETRY_EVERY).tick(payload, owned(brain)[0]) is None
        return
    if RobotWire(RUN, PARAMS, TELEMETRY_EVERY).tick(payload, owned(brain)[0]) is not None:
        assert_same_tick(payload, brain)


def robot() -> tuple[RobotActor, list[tuple[str, bytes]]]:
    """A robot actor without a bus, whose puts are kept."""
    actor = RobotActor(ProcessContext(RUN, "robot/3", Endpoint("unixsock-stream//nowhere"), "pw",
                                      params={"params": {"refractory": 3}}))
    sent: list[tuple[str, bytes]] = []
    actor._put = lambda key, payload: sent.append((key, payload))
    return actor, sent


def test_the_actor_answers_a_message_in_another_layout_by_the_codec_and_drops_a_bad_one():
    fast, fast_sent = robot()
    slow, slow_sent = robot()
    message = msgpack.unpackb(sensing(tick=0))
    reordered = msgpack.packb(dict(reversed(message.items())), use_bin_type=True)  # valid, not as encode writes it
    assert RobotWire(RUN, fast.params, 10).tick(reordered, owned(fast.brain)[0]) is None
    fast._handle(DATA, fast.sense_key, sensing(tick=0))
    slow._handle(DATA, slow.sense_key, reordered)
    assert fast_sent == slow_sent and [k for k, _ in fast_sent] == [fast.keys.telemetry("robot/3"), fast.act_key]
    slow._handle(DATA, slow.sense_key, REFUSED["state out of range"])
    assert len(slow_sent) == 2 and slow.decode.dropped == {"out of range": 1}

