"""A robot rule of the arena world, as one value: what the framework needs to run it as robot
processes, in the batch kernel and in studies.

A rule is pure, over a batch axis, as the chapter's is (:mod:`evomas.agents.swarm.robot_rule`):

- ``new_brains(params, seed, ids, born) -> brain``: fresh brains of the robots ``ids`` (any
  batch shape ``B``) of the run(s) ``seed``, born at tick ``born`` (a restarted robot's);
  ``brain`` is a named tuple of arrays of shape ``B`` (a genome ``(*B, 5)``), with at least
  ``ids``, ``seed``, ``chrom`` (the genome the robot acts by, table 2 codes, -1 words for none),
  ``fitness`` (what it measures of itself, reported, not necessarily used) and the two
  counters named in ``counts``;
- ``step(params, brain, sensed) -> (brain', action, outbox, event)``: one sensorimotor cycle.
  ``sensed`` (:class:`Sensed`) is what the arena world gives every robot this tick, and the
  observations the rule declares (``observes``). It returns the action
  ``(B,)`` (table 2, or ``STOPPED`` to stand still), one IR message per robot
  (``Messages (B,)``, kind ``NONE`` for none; the world stamps the sender), and an event code
  ``(B,)`` (:class:`evomas.agents.swarm.tables.Event`, ``NONE`` when the genome did not change). Its
  inputs are never modified.
- ``goal(chrom) -> (...)``: whether genomes ``(..., 5)`` are what the stop rule waits for
  every live robot to carry (under the settings' reading, :data:`evomas.world.swarm.swarm_world.STOP_RULES`);
  the chapter's two optima by default. A genome, not a fitness: the world knows every
  robot's genome at every tick, exactly, from its telemetry.
- ``observes``: what else the rule sees, by name among :data:`OBSERVATIONS`; each is a field of
  :class:`Sensed` (None when not declared). The world computes every observation, and sends a
  robot process only those its rule declares (they are optional fields of ``robot_sense``).
- ``telemetry(before, after, event, out, tick, every) -> (due, partner)``: whether a robot
  process reports the tick just stepped (from the brain ``before`` to ``after``, with its
  ``event`` and outbox ``out``, batches of one) and the partner it names;
  :func:`counted_telemetry` by default: on an event or a change of the counts, and every
  ``every`` ticks.
- ``compiled``: ``module:NAME`` of the rule's compiled path, an option of any rule: a class
  ``(run, params, telemetry_every)`` whose ``own(brain) -> (mem, views)`` keeps a brain of
  one in a buffer of its own, ``store(views, brain)`` writes a brain into it, ``warm(mem)``
  loads its code, and ``tick(payload, mem) -> (act, telemetry) | None`` answers a sensing's
  bytes with the action's and the telemetry's bytes (``b""``: none due), the same bytes as the
  codec's path, or None for a message it does not take. ``""``: the codec's path only.

Every draw of a rule is keyed by (the run's seed, the robot, the tick, a purpose)
(:mod:`evomas.agents.rng`), so a robot process and the kernel draw the same numbers.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from evomas.agents.swarm.swarm_ops import is_optimal
from evomas.agents.swarm.tables import N_WORDS, Action, Kind
from evomas.bus.checks import Field


class Observed(NamedTuple):
    """One observation a rule may declare: its ``field`` in a robot's ``robot_sense`` message
    (one robot's value, an optional field there) and ``doc``, what it is."""

    field: Field
    doc: str


# What a rule may observe besides the state, the forward distance and the IR messages: the one
# declaration of each (``robot_sense`` takes its field, :class:`Sensed` its name; the world's
# :class:`evomas.world.swarm.swarm_world.Observation` computes it; ``(B,)`` is the robots' batch shape).
OBSERVATIONS = {
    "rays": Observed(Field("array", "float64", (-1,), 64),
                     "(*B, 7) m: the free distance each IR ray reads, at most its range (right to left, noise-free)"),
    "neighbours": Observed(Field("int", lo=0),
                           "(*B,) int: how many robots are in IR reach (within range and in line of sight)"),
}


class Carried(NamedTuple):
    """One field of an IR message: its ``field`` (one message's value: in ``robot_act`` as
    ``out_<name>``, in ``robot_sense`` as the column ``in_<name>`` of the delivered messages),
    its value in an empty slot (``empty``) and ``doc``, what it is."""

    field: Field
    empty: Any
    doc: str


# The IR message, declared once: :class:`Messages` takes its columns from here, ``robot_act``
# its ``out_`` fields and ``robot_sense`` its ``in_`` columns; the world delivers, delays and
# pads every column by name. The world stamps ``src`` from the sender's key (``STAMPED``).
MESSAGE = {
    "kind": Carried(Field.code(Kind), int(Kind.NONE), "int: a :class:`evomas.agents.swarm.tables.Kind`, NONE: none"),
    "src": Carried(Field("int"), -1, "int: the sender's robot id, stamped by the world"),
    "dst": Carried(Field("int"), -1, "int: the robot addressed, -1 for all in reach"),
    "fitness": Carried(Field("float"), 0.0, "float: the sender's fitness"),
    "chrom": Carried(Field.code(Action, (N_WORDS,)), 0, "(5,) int: the sender's chromosome, table 2 codes"),
}
STAMPED = "src"


def column_spec(field: Field) -> tuple[np.dtype, tuple[int, ...]]:
    """The dtype and the trailing shape of a column of values of ``field``: one value per
    message (an int or a code: int64, a float: float64, an array: its dtype and shape)."""
    if field.kind == "array":
        return np.dtype(field.dtype), field.shape
    return np.dtype({"int": np.int64, "float": np.float64, "bool": np.bool_}[field.kind]), ()


class Messages(NamedTuple("MessageColumns", [(name, np.ndarray) for name in MESSAGE])):
    """IR messages, one column per field of :data:`MESSAGE` (``kind, src, dst, fitness`` of
    shape S, ``chrom`` of shape S + (5,)). A column not given is empty (its ``empty`` value)
    over the shape of ``kind``, so a producer sets only what it sends.

    An outbox has S = (B,): one message (or NONE) per robot. An inbox has S = (B, M):
    up to M delivered messages per robot, NONE-padded; their order does not matter.
    """

    __slots__ = ()

    def __new__(cls, *columns: np.ndarray, **named: np.ndarray) -> Messages:
        if len(columns) == len(MESSAGE):
            return tuple.__new__(cls, columns)
        given = dict(zip(MESSAGE, columns, strict=False)) | named
        shape = np.shape(given["kind"])
        return super().__new__(cls, **{name: given[name] if name in given else _empty_column(carried, shape)
                                       for name, carried in MESSAGE.items()})

    @classmethod
    def empty(cls, shape: tuple[int, ...]) -> Messages:
        return cls(**{name: _empty_column(carried, shape) for name, carried in MESSAGE.items()})

    def padded(self, m: int) -> Messages:
        """The same messages NONE-padded to ``m`` along the message axis (the last of ``kind``)."""
        axis, extra = self.kind.ndim - 1, m - self.kind.shape[-1]
        if extra <= 0:
            return self
        more = Messages.empty((*self.kind.shape[:-1], extra))
        return Messages(*(np.concatenate([mine, extra], axis=axis) for mine, extra in zip(self, more, strict=True)))


def _empty_column(carried: Carried, shape: tuple[int, ...]) -> np.ndarray:
    dtype, tail = column_spec(carried.field)
    return np.full((*shape, *tail), carried.empty, dtype)


class Sensed(NamedTuple):
    """What a batch of robots (batch shape ``B``) senses at one tick: a rule step's input.

    ``state (*B,)`` int: table 1; ``forward (*B,)`` m: the encoders' forward distance of the
    last cycle (the instantaneous reward F of eq. 1); ``inbox``: the IR messages delivered
    this tick (:class:`Messages` ``(*B, M)``); ``tick``: an int, or
    per robot (anything that broadcasts to ``B``: the kernel keeps runs that started at
    different times in one batch); ``active (*B,)`` bool: the robots whose brains run (None:
    all). Then one field per name of :data:`OBSERVATIONS`, None unless the rule declares it.
    """

    state: np.ndarray
    forward: np.ndarray
    inbox: Messages
    tick: Any
    active: np.ndarray | None = None
    rays: np.ndarray | None = None
    neighbours: np.ndarray | None = None


def counted_telemetry(counts: tuple[str, str], before: Any, after: Any, event: np.ndarray,
                      tick: int, every: int) -> tuple[bool, int]:
    """A tick is reported on an event, when one of the two ``counts`` changed, and every
    ``every`` ticks; the partner is the brain's ``partner`` if it has one, else -1."""
    changed = any(int(getattr(before, c)[0]) != int(getattr(after, c)[0]) for c in counts)
    partner = int(getattr(after, "partner", np.array([-1]))[0])
    return bool(event[0]) or changed or tick % every == 0, partner


@dataclass(frozen=True)
class RobotRule:
    """A robot rule: its ``name``, its frozen ``params`` class (the settings it takes, all
    defaulted), ``new_brains`` and ``step`` (module docstring), the brain's two ``counts``
    fields, added up over the run and reported as its summary's genome changes taken from
    others and mutations, the ``blueprint(width, height)`` its recordings open on (a
    ``rerun.blueprint.Blueprint``; None: the chapter's, :func:`evomas.world.blueprints.swarm`),
    the observations it takes besides the chapter's (``observes``, names of :data:`OBSERVATIONS`),
    the genomes its stop rule waits for (``goal``), when its robots report (``telemetry``) and
    its compiled path (``compiled``), each in the module docstring."""

    name: str
    params: type
    new_brains: Callable[..., Any]
    step: Callable[..., tuple[Any, Any, Any, Any]]
    counts: tuple[str, str] = ("crossovers", "mutations")
    blueprint: Callable[[float, float], Any] | None = None
    observes: tuple[str, ...] = ()
    goal: Callable[[np.ndarray], np.ndarray] = is_optimal
    telemetry: Callable[..., tuple[bool, int]] | None = None
    compiled: str = ""

    def __post_init__(self) -> None:
        unknown = [name for name in self.observes if name not in OBSERVATIONS]
        if unknown:
            raise ValueError(f"rule {self.name!r} observes {', '.join(unknown)}: "
                             f"a rule may observe {', '.join(OBSERVATIONS)}")

    def sensed(self, source: Any, tick: Any, active: np.ndarray | None = None) -> Sensed:
        """``step``'s input from ``source`` (:class:`evomas.world.swarm.swarm_world.Observation`, or
        any value with its fields): what every robot senses, and each observation the rule
        declares, as the attribute of that name of ``source``."""
        seen = {name: getattr(source, name) for name in self.observes}
        return Sensed(source.state, source.forward, source.inbox, tick, active, **seen)

    def counters(self, brain: Any) -> tuple[Any, Any]:
        """The brain's two counters (arrays of its batch shape)."""
        return tuple(getattr(brain, name) for name in self.counts)

    def reports(self, before: Any, after: Any, event: np.ndarray, out: Any, tick: int,
                every: int) -> tuple[bool, int]:
        """(due, partner) of a robot's tick: the rule's ``telemetry``, else :func:`counted_telemetry`."""
        if self.telemetry is not None:
            return self.telemetry(before, after, event, out, tick, every)
        return counted_telemetry(self.counts, before, after, event, tick, every)


def load_rule(ref: str) -> RobotRule:
    """The rule named ``module:NAME``; ValueError in one line if there is none."""
    return load_named(ref, RobotRule, "robot rule")


def load_named(ref: str, kind: type, what: str) -> Any:
    """The ``kind`` named ``module:NAME`` (a package's rule, fitness ...); ValueError in one
    line, calling it a ``what``, if there is none."""
    module, _, name = ref.partition(":")
    try:
        found = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError, ValueError) as err:  # ValueError: an empty module name
        raise ValueError(f"no {what} {ref!r}: {err}") from None
    if not isinstance(found, kind):
        raise ValueError(f"{ref!r} is a {type(found).__name__}, not a {kind.__name__}")
    return found
