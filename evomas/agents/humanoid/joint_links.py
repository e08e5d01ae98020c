"""What a joint's wave links do to the messages it receives: losses and delays, a lab setting.

Both are injected at the receiving joint (the sender never knows) and are pure functions of
the run's seed, so the same seed loses and delays the same messages:

- ``loss``: each ``up`` or ``down`` message is lost with that probability, keyed by (seed,
  receiving agent, the message's tick, ``LINK_LOSS``, 2 x sender's node + down). A link's
  first message is never lost: there is nothing before it to fall back on. The receiver
  cannot tell a lost message from a late one, so it uses, in its place, the last value it
  heard from that node *before* the lost one (never a later one: which later ones have come
  yet depends on timing).
- ``delay``: a message of tick t serves the receiver's tick t + D (the message of tick 0 also
  serves ticks 0 to D - 1, which have nothing older), as a link D ticks slow would.

:class:`LinkFaults` keeps, per (type, node), the values heard by tick, ``keep`` ticks deep:
with a delay a receiver may hear a link's later messages before the wait for a lost one is
over (it does not need them yet), and the value it then falls back on must still be there.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from evomas.agents import rng

_LINK_LOSS = int(rng.Purpose.LINK_LOSS)
Link = tuple[str, int]  # (message type, sender's node)


@dataclass
class LinkFaults:
    """The link faults seen by joint ``agent``: ``loss`` per message, ``delay`` ticks, keyed by ``seed``."""

    agent: int
    loss: float = 0.0
    delay: int = 0
    seed: int = 0
    keep: int = 16  # ticks of values kept per link (beyond the delay)
    heard: dict[Link, dict[int, Any]] = field(default_factory=dict)

    def serves(self, tick: int) -> list[int]:
        """The receiver's ticks that a message of ``tick`` serves."""
        return [tick + self.delay] + (list(range(self.delay)) if tick == 0 else [])

    def lost(self, link: Link, tick: int) -> bool:
        """Whether the message of ``link`` of ``tick`` is lost (never a link's first)."""
        if not self.loss or link not in self.heard:
            return False
        lane = 2 * link[1] + (link[0] == "joint_down")
        return rng.draw_uniform(np.uint64(self.seed), self.agent, tick, _LINK_LOSS, lane) < self.loss

    def hear(self, link: Link, tick: int, value: Any) -> None:
        """A message that came through; the oldest of a link's values are forgotten. Without
        losses nothing is kept: only a fall-back reads the values (the hot path stays bare)."""
        if not self.loss:
            return
        values = self.heard.setdefault(link, {})
        values[tick] = value
        for old in [t for t in values if t < tick - self.delay - self.keep]:
            del values[old]

    def before(self, link: Link, tick: int) -> tuple[int, Any] | None:
        """(its tick, the value): the last value of ``link`` heard before ``tick``; None after
        more losses in a row than the values kept (the caller then treats it as too old)."""
        values = self.heard[link]
        earlier = [t for t in values if t < tick]
        return (max(earlier), values[max(earlier)]) if earlier else None

    def oldest(self, link: Link) -> tuple[int, Any]:
        """(its tick, the value): the oldest value of ``link`` still kept."""
        then = min(self.heard[link])
        return then, self.heard[link][then]
