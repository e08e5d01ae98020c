"""The exact fault schedule of a :class:`evomas.world.clock.ClockedWorld` (docs/design/faults.md).

``ClockSettings.hold`` maps ticks to actor names. Before such a tick the world reports itself
held and waits; the launcher kills those actors and sends ``resume``; the world then waits until
their liveliness tokens are gone and runs the tick without them. ``ClockSettings.rejoin`` maps
ticks to actors restarted the same way: the world holds, the launcher starts them again, and the
world waits until their tokens are back, tells the subclass (``actor_rejoined``) and runs the
tick with them. A lockstep run with kills and restarts is therefore as deterministic as one
without (and equals the batch kernel given the same schedule). Every wait is on an event: the
launcher's ``resume``, and each change of a token.
"""

from __future__ import annotations

import asyncio
import time

from evomas.bus.messages import PROGRESS

START_TIMEOUT_S = 30.0


class FaultSchedule:
    """The held ticks of a world (a mixin of :class:`evomas.world.clock.ClockedWorld`, whose state it uses)."""

    def on_control(self, command: str) -> None:
        if command == "resume":  # on zenoh's callback thread: the event is the loop's
            self._loop.call_soon_threadsafe(self._resumed.set)

    async def _held(self) -> None:
        """Wait for the launcher's resume, then for the killed actors' tokens to go and the
        restarted ones' to come back."""
        began = time.monotonic()
        self._resumed.clear()
        self.publish(self.keys.progress(), self.tick, PROGRESS(max_ticks=self.max_ticks, held=True))
        await asyncio.wait_for(self._resumed.wait(), START_TIMEOUT_S)
        killed, back = set(self.hold.get(self.tick, ())), set(self.rejoin.get(self.tick, ()))
        end = time.monotonic() + START_TIMEOUT_S
        while True:
            for name in sorted(killed & self._dying.keys()):  # killed on purpose: no grace to wait
                self._locked(self._judge, name)
            if not (killed & self.live or back - self.live) or not await self._token_changed(end):
                break
        if back - self.live:
            raise TimeoutError(f"restarted actors never came back at tick {self.tick}: {sorted(back - self.live)}")
        with self._lock:
            for name in sorted(back):
                self.unresponsive.discard(name)
                self.actor_rejoined(name)
        self.held_s += time.monotonic() - began
        if back:
            self.restart_holds_s.append(time.monotonic() - began)

    async def _token_changed(self, end: float) -> bool:
        """Whether a liveliness token came or went before ``end`` (time.monotonic)."""
        self._tokens.clear()
        try:
            await asyncio.wait_for(self._tokens.wait(), max(0.0, end - time.monotonic()))
        except TimeoutError:
            return False
        return True
