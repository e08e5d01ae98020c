"""The lockstep clock of a :class:`evomas.world.clock.ClockedWorld` (docs/design/clock.md).

Each tick waits until every live, responsive actor has answered it, or until its liveliness
token disappears, or until ``deadline_s`` passes (the actor is then set aside as unresponsive
until it answers again). Given the seed, the run is deterministic. The tick whose last answer
arrives steps and sends the next tick's sensing on the thread that received it
(:meth:`LockstepTicks._run_ticks`): each tick through the event loop cost the world a wake-up of
its thread and of the clock's task, most of the world's event-loop CPU at 4 robots. The loop only
starts each stretch of ticks, holds between stretches, and keeps one timer for the open tick's
deadline.
"""

from __future__ import annotations

import time

SLOW_TICK_S = 0.25  # a lockstep tick that waits longer for its last answer is an event of the recording


class LockstepTicks:
    """The lockstep ticks of a world (a mixin of :class:`evomas.world.clock.ClockedWorld`, whose state it uses)."""

    async def _lockstep(self) -> None:
        while self.tick < self.max_ticks and not self.finished(self.tick) and not self.stopping:
            if self.tick in self.hold or self.tick in self.rejoin:
                await self._held()
            self._stretch = self._loop.create_future()
            with self._lock:
                self._open_tick()
                if not self._pending:
                    self._run_ticks()
            self._arm_deadline()
            await self._stretch

    def _open_tick(self) -> None:
        """Send tick ``self.tick``'s sensing and await every responsive live actor's answer."""
        self.actions, self._pending = {}, set(self.live - self.unresponsive)
        self._began, self._open = time.monotonic(), True
        self._publish_sense()

    def _answered(self, name: str) -> None:
        self._pending.discard(name)
        if not self._pending and self._open:
            self._open = False
            self._note_slow(time.monotonic() - self._began, f"the last answer was {name}'s")
            self._run_ticks()

    def _run_ticks(self) -> None:
        """The open tick's answers are in, or given up on: step it, then open the next ticks
        while they need nothing of the loop (a hold, a restart, the end), stepping at once those
        with no one to wait for; the stretch ends at the first tick that does."""
        while True:
            self._open = False
            self.step(self.tick, self.actions)
            self._ticked(self._began)
            if self.tick >= self.max_ticks or self.finished(self.tick) or self.tick in self.hold \
                    or self.tick in self.rejoin or self.stopping:
                self._loop.call_soon_threadsafe(self._end_stretch)
                return
            self._open_tick()
            if self._pending:
                return

    def _end_stretch(self) -> None:
        if self._stretch is not None and not self._stretch.done():
            self._stretch.set_result(None)

    def _arm_deadline(self) -> None:
        """(On the loop.) A timer for the open tick's deadline, unless one is set: ticks open on
        zenoh's thread, and a timer per tick would wake the loop every tick."""
        if self._deadline is None and self._open:
            wait = max(0.0, self._began + self.deadline_s - time.monotonic())
            self._deadline = self._loop.call_later(wait, self._deadline_due)

    def _deadline_due(self) -> None:
        """The timer fired: give up on the open tick's missing answers if its deadline passed
        (the tick then open may be a later one, with its own deadline still to come)."""
        self._deadline = None
        with self._lock:
            if self._open and time.monotonic() >= self._began + self.deadline_s and not self.stopping:
                self.late += len(self._pending)
                self.unresponsive |= self._pending
                self._open = False
                self._note_slow(time.monotonic() - self._began, f"gave up on {', '.join(sorted(self._pending))}")
                self._run_ticks()
        self._arm_deadline()

    def _note_slow(self, waited_s: float, why: str) -> None:
        """A tick that waited long (a stopped actor, messages lost in a failover) goes into the
        recording's events, so that what a fault did can be seen where it happened."""
        if waited_s > SLOW_TICK_S:
            self.slow_ticks += 1
            self.recorder.text(self.tick, "events", f"tick {self.tick} waited {waited_s:.2f} s: {why}", "WARN")

    def _cancel_deadline(self) -> None:
        if self._deadline is not None:
            self._deadline.cancel()
            self._deadline = None

