"""One tick of the swarm world, composed from :mod:`evomas.world.swarm.arena`: the single implementation
that the world actor and the batch kernel both call.

Per tick t the robots act on the observation of tick t; the world then moves them, senses,
and delivers the IR messages sent with the actions of tick t, which form the observation of
tick t+1. What a dead robot becomes is a setting: a stopped ``obstacle`` (still solid, no
action, silent), a ``broken`` robot (solid and still executing its last action, silent), or
``removed`` (no longer solid).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field, fields, replace

import numpy as np

from evomas.agents import rng
from evomas.agents.swarm.robot_rule import RobotParams
from evomas.agents.swarm.rule import MESSAGE, STAMPED, Messages, column_spec
from evomas.agents.swarm.tables import STOPPED
from evomas.world.swarm.arena import Arena, ArenaParams, Links, ir_links, neighbours, place_robots, sense, step_bodies
from evomas.world.swarm.arena_core import Bodies, deliver_core, gather_core
from evomas.world.trace import Trace

DEAD_MODES = ("obstacle", "broken", "removed")
# The two readings of the chapter's stop rule (section 3.5: "when each individual had performed
# the chromosomal sequence"): every live robot carries an optimum at the same tick, or every
# live robot has carried one at some tick of its present life.
STOP_RULES = ("together", "each")


@dataclass(frozen=True)
class SwarmSettings:
    """Everything that defines a swarm experiment except the run seeds and group sizes: the
    arena, the robot rule, the obstacles' seed, what a dead robot becomes (``DEAD_MODES``) and
    which reading of the stop rule ends a run (``STOP_RULES``)."""

    arena: ArenaParams = field(default_factory=ArenaParams)
    robot: RobotParams = field(default_factory=RobotParams)
    arena_seed: int = 0
    dead_mode: str = "obstacle"
    stop_rule: str = "together"

    def __post_init__(self) -> None:
        if self.dead_mode not in DEAD_MODES:
            raise ValueError(f"dead mode {self.dead_mode!r}: expected one of {', '.join(DEAD_MODES)}")
        if self.stop_rule not in STOP_RULES:
            raise ValueError(f"stop rule {self.stop_rule!r}: expected one of {', '.join(STOP_RULES)}")


@dataclass(frozen=True)
class SwarmState:
    """World state for a batch: ``pos (B, N, 2)``, ``heading (B, N)``, masks ``(B, N)``.

    ``solid``: the body is in the arena; ``talking``: its brain is alive (sends, receives, acts);
    ``last_action``: what a broken robot keeps doing; ``jammed``: the contact mask of the last
    sensing, which stops rotation in the next move; ``flight``: the IR messages still on their
    way, ``(B, N_receiver, D, M)`` for the next D ticks (``ArenaParams.ir_delay``; D = 0: none).
    """

    pos: np.ndarray
    heading: np.ndarray
    solid: np.ndarray
    talking: np.ndarray
    last_action: np.ndarray
    jammed: np.ndarray
    flight: Messages


@dataclass(frozen=True)
class Observation:
    """What the world observes for each robot at a tick: what every robot gets, ``state (B, N)``
    (table 1), ``forward (B, N)`` m and the IR messages ``inbox (B, N, M)``; and what a rule may
    ask for besides (:data:`evomas.agents.swarm.rule.OBSERVATIONS`): ``rays (B, N, 7)`` m, each ray's free
    distance (:func:`evomas.world.swarm.arena.sense`), and ``neighbours (B, N)``, the robots in IR reach."""

    state: np.ndarray
    forward: np.ndarray
    inbox: Messages
    rays: np.ndarray
    neighbours: np.ndarray

    def of_run(self, run: int) -> Observation:
        """The observation of run ``run`` alone: every field without its batch axis."""
        return Observation(**{f.name: Messages(*(c[run] for c in value)) if isinstance(value, Messages) else value[run]
                              for f in fields(self) for value in [getattr(self, f.name)]})


def initial_state(params: ArenaParams, arena: Arena, seeds, n_slots: int, present: np.ndarray) -> SwarmState:
    """Robots placed by seed; ``present (B, N)`` says which slots hold a robot at the start."""
    b = len(seeds)
    pos = np.zeros((b, n_slots, 2))
    heading = np.zeros((b, n_slots))
    for run, seed in enumerate(seeds):
        ids = np.flatnonzero(present[run])
        pos[run, ids], heading[run, ids] = place_robots(params, arena, int(seed), ids)
    return SwarmState(pos, heading, present.copy(), present.copy(), np.full((b, n_slots), STOPPED),
                      np.zeros((b, n_slots), dtype=bool), Messages.empty((b, n_slots, params.ir_delay, 1)))


def deliver(outbox: Messages, links: Links, loss: float = 0.0, seeds=0, tick=0) -> Messages:
    """Inbox ``(B, N_receiver, M)``: the messages (kind not ``Kind.NONE``) of the senders linked to each
    receiver, NONE-padded; M is the largest number any receiver gets (at least 1). With ``loss``
    (``ArenaParams.ir_loss``) each message is lost with that probability, keyed by (the run's
    seed, receiver, ``tick``, sender): the same seed loses the same messages in the kernel and
    in the actors' world.

    Compact rather than one column per sender: messages are few, and every robot-rule
    operation on the inbox costs in proportion to its size.
    """
    seed, at = _run_keys(seeds, tick, outbox.kind.shape[0])
    link_rows = np.stack([links.b, links.receiver, links.sender]).astype(np.int64)
    return received(outbox, deliver_core(np.asarray(outbox.kind, np.int64), link_rows, seed, at, float(loss)))


def received(outbox: Messages, delivered: tuple[np.ndarray, int]) -> Messages:
    """The inbox ``(B, N, M)`` of the messages of ``outbox (B, N)`` delivered as ``delivered``
    says (:func:`evomas.world.swarm.arena_core.deliver_core`), every column of the message
    (:data:`evomas.agents.swarm.rule.MESSAGE`) taken by name, empty slots empty; the sender
    stamped (``STAMPED``: its robot id, whatever the rule wrote there), as the actors' world
    stamps it from the key. One compiled call per dtype of the columns: this runs every tick."""
    deliveries, m = delivered
    b, n = outbox.kind.shape[:2]
    columns = [_robot_ids(b, n) if c == _STAMPED_AT else _as_column(column, dtype).reshape(b, n, -1)
               for c, (column, dtype) in enumerate(zip(outbox, _DTYPES, strict=True))]
    inbox: list[np.ndarray] = [np.empty(0)] * len(columns)
    for group, empties in _GROUPS:
        flat, at = gather_core(tuple(columns[c] for c in group), deliveries, (b, n, m), empties), 0
        for c in group:  # each column's inbox is its own stretch of the group's buffer
            size = b * n * m * _WIDTHS[c]
            inbox[c], at = flat[at:at + size].reshape(b, n, m, *_TAILS[c]), at + size
    return Messages(*inbox)


def _as_column(column: np.ndarray, dtype: np.dtype) -> np.ndarray:
    """``column`` as a C-contiguous, writable array of ``dtype`` (numba types a read-only
    array apart, and the columns of a dtype go to one call as one homogeneous tuple)."""
    fit = column.dtype == dtype and column.flags.c_contiguous and column.flags.writeable
    return column if fit else np.array(column, dtype, order="C")


@functools.lru_cache(maxsize=8)  # a batch's shape changes only as runs end or join
def _robot_ids(b: int, n: int) -> np.ndarray:
    """``(b, n, 1)``: each slot's robot id, the stamped sender of its messages (shared: never
    written; writable, so that numba types it as the other int columns)."""
    return np.tile(np.arange(n).reshape(1, n, 1), (b, 1, 1))


_DTYPES = [column_spec(carried.field)[0] for carried in MESSAGE.values()]
_TAILS = [column_spec(carried.field)[1] for carried in MESSAGE.values()]
_WIDTHS = [int(np.prod(tail)) for tail in _TAILS]


def _dtype_groups() -> list[tuple[tuple[int, ...], np.ndarray]]:
    """The message's columns by dtype: each group's column indices and their empty values."""
    empties, groups = [carried.empty for carried in MESSAGE.values()], {}
    for c, dtype in enumerate(_DTYPES):
        groups.setdefault(dtype, []).append(c)
    return [(tuple(group), np.array([empties[c] for c in group], dtype)) for dtype, group in groups.items()]


_GROUPS = _dtype_groups()
_STAMPED_AT = list(MESSAGE).index(STAMPED)


def _run_keys(seeds, tick, runs: int) -> tuple[np.ndarray, np.ndarray]:
    """The runs' seeds ``(runs,)`` uint64 and ticks ``(runs,)`` int64 (each broadcast from one
    value or given per run)."""
    return tuple(rng.lanes(np.asarray(x, t).reshape(-1), t, (runs,)) for x, t in ((seeds, np.uint64), (tick, np.int64)))


def sense_all(params: ArenaParams, arena: Arena, s: SwarmState, seeds, tick) -> tuple[np.ndarray, ...]:
    """Table 1 readings, contact masks and rays at ``tick`` (noise keyed by run seed, robot,
    tick) of every slot with a body or a brain; empty slots read "no obstacle"."""
    ids = np.arange(s.pos.shape[1])[None]
    return sense(params, arena, s.pos, s.heading, s.solid, (np.asarray(seeds)[:, None], ids, tick), s.solid | s.talking)


def first_observation(params: ArenaParams, arena: Arena, s: SwarmState, seeds) -> Observation:
    """The observation of tick 0: no distance travelled yet, no message sent yet."""
    b, n = s.solid.shape
    state, _, rays = sense_all(params, arena, s, seeds, 0)
    links = ir_links(params, arena, s.pos, s.talking)
    return Observation(state, np.zeros((b, n)), Messages.empty((b, n, 1)), rays, neighbours(links, b, n))


def world_tick(params: ArenaParams, arena: Arena, s: SwarmState, actions: np.ndarray, outbox: Messages,
               seeds, tick: int, dead_mode: str = "obstacle") -> tuple[SwarmState, Observation]:
    """Move with the actions of tick t (the bodies execute: a talking robot its own, a broken
    one its last, any other none), then sense (as :func:`sense_all`) and deliver (as
    :func:`deliver` over :func:`evomas.world.swarm.arena.ir_links`) for tick t+1; ``tick``: an int, or per
    run ``(B,)`` or ``(B, 1)``. These steps run in one compiled call
    (:func:`evomas.world.swarm.arena.step_bodies`): at a few robots, the Python around four calls cost more
    than their work (a test holds the call equal to the steps composed)."""
    seed, at = _run_keys(seeds, tick, s.solid.shape[0])
    bodies = Bodies(s.pos, s.heading, s.solid, s.talking, s.last_action, s.jammed)
    pos, heading, last, jammed, forward, state, rays, neighbours, delivered = step_bodies(
        params, arena, bodies, np.asarray(actions, np.int64), dead_mode == "broken",
        np.asarray(outbox.kind, np.int64), seed, at)
    s = SwarmState(pos, heading, s.solid, s.talking, last, jammed, s.flight)
    inbox = received(outbox, delivered)
    if params.ir_delay:
        inbox, flight = delayed(s.flight, inbox)
        s = replace(s, flight=flight)
    return s, Observation(state, forward, inbox, rays, neighbours)


def delayed(flight: Messages, sent: Messages) -> tuple[Messages, Messages]:
    """IR messages that take D ticks longer (``ArenaParams.ir_delay``): ``sent (B, N, M)``
    joins the back of the queue ``flight (B, N, D, M')``; its front is what arrives now.
    Returns (arriving ``(B, N, M*)``, the queue moved on by one tick)."""
    m = max(flight.kind.shape[-1], sent.kind.shape[-1])
    flight, sent = flight.padded(m), sent.padded(m)
    queue = Messages(*(np.concatenate([old, new[:, :, None]], axis=2) for old, new in zip(flight, sent, strict=True)))
    return Messages(*(a[:, :, 0] for a in queue)), Messages(*(a[:, :, 1:] for a in queue))


def converged(optimal: np.ndarray, talking: np.ndarray) -> np.ndarray:
    """(B,) the stop rule of figure 4: every live robot carries one of the two optima of table 3
    (and some robot lives); ``optimal`` (:func:`evomas.agents.swarm.swarm_ops.is_optimal` of the
    chromosomes) and ``talking`` are ``(B, N)``. Under the ``each`` reading, ``optimal`` is
    :func:`carried` instead: every live robot has carried an optimum."""
    return (optimal | ~talking).all(axis=-1) & talking.any(axis=-1)


def carried(before: np.ndarray, optimal: np.ndarray, talking: np.ndarray) -> np.ndarray:
    """(B, N) the robots that have carried an optimum while alive: ``before`` (the same mask a
    tick earlier, cleared for a restarted robot's fresh brain) or optimal and talking now."""
    return before | (optimal & talking)


def stop_mask(rule: str, optimal: np.ndarray, have_carried: np.ndarray) -> np.ndarray:
    """(B, N) what :func:`converged` tests under stop rule ``rule`` (``STOP_RULES``)."""
    return have_carried if rule == "each" else optimal


class SwarmTrace(Trace):
    """The trajectory of one run, as the world actor and the kernel both write it."""

    def __init__(self) -> None:
        super().__init__("pos", "heading", "chrom", "event")

    def tick(self, s: SwarmState, chrom: np.ndarray, event: np.ndarray, run: int = 0) -> None:
        """One row of run ``run``: ``pos (N, 2)``, ``heading (N,)``, ``chrom (N, 5)`` and the
        events of the live robots ``(N,)`` (0 for the others)."""
        self.add(pos=s.pos[run], heading=s.heading[run], chrom=chrom, event=np.where(s.talking[run], event, 0))


def kill(s: SwarmState, run: int, robot: int, dead_mode: str) -> SwarmState:
    """Copy of ``s`` where robot ``robot`` of run ``run`` has died."""
    talking = s.talking.copy()
    talking[run, robot] = False
    solid = s.solid.copy()
    if dead_mode == "removed":
        solid[run, robot] = False
    return replace(s, talking=talking, solid=solid)


def joiner_seed(seed: int, tick: int) -> int:
    """The placement seed of a robot that joins (or rejoins without a body) after ``tick``."""
    return seed + 7919 * (tick + 1)


def revive(params: ArenaParams, arena: Arena, s: SwarmState, run: int, robot: int, seed: int) -> SwarmState:
    """Copy of ``s`` where dead robot ``robot`` of run ``run`` lives again (a restarted
    process): its body where it stood, or, if the body was removed, placed at a free spot
    with placement seed ``seed`` (:func:`joiner_seed`)."""
    if not s.solid[run, robot]:
        return add_robot(params, arena, s, run, robot, seed)
    talking = s.talking.copy()
    talking[run, robot] = True
    return replace(s, talking=talking)


def add_robot(params: ArenaParams, arena: Arena, s: SwarmState, run: int, robot: int, seed: int) -> SwarmState:
    """Copy of ``s`` with robot ``robot`` of run ``run`` placed at a free spot and alive."""
    taken = s.pos[run][s.solid[run]]
    pos_new, heading_new = place_robots(params, arena, seed, [robot], taken)
    pos, heading = s.pos.copy(), s.heading.copy()
    pos[run, robot], heading[run, robot] = pos_new[0], heading_new[0]
    solid, talking = s.solid.copy(), s.talking.copy()
    solid[run, robot] = talking[run, robot] = True
    return replace(s, pos=pos, heading=heading, solid=solid, talking=talking)
