"""The world's compiled fan-out (:class:`evomas.agents.swarm.robot_wire.SenseWire`) against the codec: every
robot's sensing written byte for byte as :func:`evomas.bus.codec.encode` writes it, so that each robot's
compiled reader takes it (a message in another layout would go, silently and slower, to the
codec). No network."""

from typing import NamedTuple

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from evomas.agents.swarm import robot_messages as rm
from evomas.agents.swarm.robot_messages import INBOX_COLUMNS
from evomas.agents.swarm.robot_rule import owned
from evomas.agents.swarm.robot_wire import RobotWire, SenseWire
from evomas.agents.swarm.rule import Messages
from evomas.agents.swarm.tables import N_WORDS, Kind
from evomas.agents.wire import INT64_MAX
from evomas.bus.codec import decode, encode
from tests.agents.swarm.test_robot_wire import PARAMS, brain_of

RUN = "run-9"


class Seen(NamedTuple):
    """A world's observation of one run, as ``SenseWire.write`` reads it (any value with these fields)."""

    state: np.ndarray
    forward: np.ndarray
    inbox: Messages
    rays: np.ndarray
    neighbours: np.ndarray


def by_the_codec(world: tuple, run: str = RUN, observes: tuple[str, ...] = ()) -> list[bytes]:
    """Each robot's sensing as the world sent it through the codec: its inbox's entries that are
    not NONE, in order, and the observations ``observes``. ``world``: ``SenseWire.write``'s
    arguments (tick, rows, seen)."""
    tick, rows, seen = world
    out = []
    for i in rows:
        got = np.flatnonzero(seen.inbox.kind[i] != Kind.NONE)
        columns = {name: column[i][got] for name, column in zip(INBOX_COLUMNS, seen.inbox, strict=True)}
        extra = {name: getattr(seen, name)[i] for name in observes}
        out.append(encode(run, tick, rm.SENSE(state=int(seen.state[i]), forward=float(seen.forward[i]), **columns,
                                              **extra)))
    return out


def observation(draw, robots: int, entries: int) -> Seen:
    """A world's observation of ``robots`` slots with an inbox of ``entries`` columns, drawn."""
    ints = st.integers(-INT64_MAX - 1, INT64_MAX)
    state = np.array(draw(st.lists(st.integers(0, 4), min_size=robots, max_size=robots)), np.int64)
    forward = np.array(draw(st.lists(st.floats(allow_nan=False, allow_infinity=False, width=64),
                                     min_size=robots, max_size=robots)))
    shape = (robots, entries)
    size = robots * entries

    def column(strategy, dtype, n=size):
        return np.array(draw(st.lists(strategy, min_size=n, max_size=n)), dtype)

    kind = column(st.sampled_from([0, 0, 1, 2, 3]), np.int64).reshape(shape)
    src, dst = column(ints, np.int64).reshape(shape), column(ints, np.int64).reshape(shape)
    fitness = column(st.floats(allow_nan=False, allow_infinity=False), float).reshape(shape)
    chrom = column(st.integers(0, 3), np.int64, size * N_WORDS).reshape(*shape, N_WORDS)
    rays = column(st.floats(allow_nan=False, allow_infinity=False), float, robots * 7).reshape(robots, 7)
    near = column(st.integers(0, INT64_MAX), np.int64, robots)
    return Seen(state, forward, Messages(kind, src, dst, fitness, chrom), rays, near)


@st.composite
def ticks_of_the_world(draw):
    robots, entries = draw(st.integers(1, 12)), draw(st.integers(1, 9))
    rows = np.array(sorted(draw(st.sets(st.integers(0, robots - 1), min_size=1))), np.int64)
    tick = draw(st.sampled_from([0, 127, 128, 255, 256, 65535, 65536, 2**32, 2**40]) | st.integers(0, 10**7))
    return tick, rows, observation(draw, robots, entries)


@settings(max_examples=200, deadline=None)
@given(world=ticks_of_the_world(), observes=st.sampled_from([(), ("rays",), ("neighbours",), ("rays", "neighbours")]))
def test_the_compiled_fan_out_writes_what_the_codec_writes(world, observes):
    assert SenseWire(RUN, observes).write(*world) == by_the_codec(world, observes=observes)


def test_one_wire_writes_ticks_of_any_size_and_bins_of_every_header():
    """The buffer grows with the tick (1 to 40 robots, up to 40 messages each: bins of 8 bytes to
    12.8 kB, msgpack's bin8 and bin16), and a smaller tick after a larger one is still exact."""
    wire, rng = SenseWire("r" * 64), np.random.default_rng(3)  # a str8 run id, not a fixstr
    for robots, entries in [(1, 1), (40, 40), (3, 2), (33, 7)]:
        kind = rng.integers(0, 4, (robots, entries))
        inbox = Messages(kind, rng.integers(-5, 50, kind.shape), rng.integers(-5, 50, kind.shape),
                         rng.random(kind.shape), rng.integers(0, 4, (*kind.shape, N_WORDS)))
        world = (12_345, np.arange(robots), Seen(rng.integers(0, 5, robots), rng.normal(0, 0.01, robots), inbox,
                                                 rng.random((robots, 7)), rng.integers(0, 9, robots)))
        assert wire.write(*world) == by_the_codec(world, run="r" * 64)


def test_a_robot_takes_what_the_world_writes_by_its_compiled_path():
    kind = np.array([[0, 2, 0, 1], [0, 0, 0, 0]])
    inbox = Messages(kind, np.array([[0, 1, 0, 3]] * 2), np.array([[-1, 0, -1, -1]] * 2), np.full((2, 4), 0.25),
                     np.ones((2, 4, N_WORDS), np.int64))
    seen = Seen(np.array([1, 2]), np.array([0.004, 0.0]), inbox, np.full((2, 7), 0.1), np.array([2, 0]))
    for payload in SenseWire(RUN).write(7, np.array([0, 1]), seen):
        assert RobotWire(RUN, PARAMS, 10).tick(payload, owned(brain_of(0, 1, (5, 5, 5), -1, 0))[0]) is not None
        assert decode(payload, RUN).tick == 7
