"""The realtime clock of a :class:`evomas.world.clock.ClockedWorld` (docs/design/clock.md).

The world steps every ``period_s`` of wall time with the latest action it has from each live
actor; an action that has not arrived for the tick is counted late, never waited for. The next
tick's start is a timer on the loop (one sleep to its due time), not a poll.
"""

from __future__ import annotations

import asyncio
import time


class RealtimeTicks:
    """The realtime ticks of a world (a mixin of :class:`evomas.world.clock.ClockedWorld`, whose state it uses)."""

    async def _realtime(self) -> None:
        while self.tick < self.max_ticks and not self.finished(self.tick):
            if self.tick in self.hold or self.tick in self.rejoin:
                await self._held()
            began = time.monotonic()
            with self._lock:
                names = self._publish_sense()
            await asyncio.sleep(max(0.0, self.started_at + (self.tick + 1) * self.period_s - time.monotonic()))
            with self._lock:
                self.late += sum(1 for n in names if n not in self.actions or self.actions[n].tick != self.tick)
                self.step(self.tick, {n: m for n, m in self.actions.items() if n in self.live})
                self._ticked(began)
