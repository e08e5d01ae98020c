"""The chapter's tables of the swarm experiment (section 3), each defined once.

Integer codes on the wire and in the batch arrays; the values are part of every recorded
result, so they are fixed here, never derived from an order. In numpy expressions on the hot
paths write ``Kind.ACCEPT.value``: numpy takes an IntEnum member through a slow path (an
``array == member`` costs several times what it costs with the plain int).
"""

from __future__ import annotations

from enum import IntEnum


class State(IntEnum):
    """Table 1: the sensory state a robot reads each cycle."""

    NO_OBSTACLE = 0
    LEFT_OBSTACLE = 1
    RIGHT_OBSTACLE = 2
    FRONT_OBSTACLE = 3
    JAMMED = 4


class Action(IntEnum):
    """Table 2: the wheel action of one cycle (one chromosome word per state)."""

    FORWARD = 0
    TURN_RIGHT = 1
    TURN_LEFT = 2
    BACKWARD = 3


STOPPED = -1  # a body without an action this cycle (dead, absent): it does not move
N_WORDS, N_ACTIONS = len(State), len(Action)
ACTION_NAMES = {a: a.name.lower().replace("_", " ") for a in Action}


class Kind(IntEnum):
    """The IR messages of the crossover handshake (``NONE``: nothing sent, or padding)."""

    NONE = 0
    BEACON = 1
    PROPOSE = 2
    ACCEPT = 3


class Event(IntEnum):
    """What happened to a robot's chromosome in a cycle."""

    NONE = 0
    ACCEPTED = 1   # it accepted a proposal and crossed over at once
    CROSSED = 2    # its proposal was accepted: it crossed over
    MUTATED = 3
    ABORTED = 4    # its proposal timed out: unchanged
    ADOPTED = 5    # it took a genome another robot sent (another rule's exchange, e.g. mEDEA's)
    IDLE = 6       # it has no genome left: it stands still and listens
