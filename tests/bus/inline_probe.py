"""An ``inline`` actor that records where and how its messages were handled (``test_actor.py``).

It subscribes to its ``sense`` key twice, so that each message is delivered by two of
zenoh-python's callback threads; each handling sleeps a millisecond (which lets another
thread run if nothing held it off). The first message also sets a timer through
:meth:`evomas.bus.actor.Actor.later`. Once ``expect`` messages have been handled it writes what it saw
to ``out`` as JSON and stops.
"""

from __future__ import annotations

import json
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from evomas.bus.actor import Actor, run_actor
from evomas.bus.codec import Message
from evomas.bus.session import parse_context


@dataclass(frozen=True)
class ProbeSettings:
    out: str = ""
    expect: int = 0


class InlineProbe(Actor):
    Settings = ProbeSettings
    inline = True

    async def on_start(self) -> None:
        self.subscribe(self.keys.sense(self.name))
        self.subscribe(self.keys.sense(self.name))
        self.loop_thread, self.threads, self.ticks = threading.get_ident(), set(), []
        self.busy, self.overlaps, self.timer = False, 0, {}

    def on_message(self, key: str, msg: Message) -> None:
        self.overlaps += self.busy
        self.busy = True
        self.threads.add(threading.get_ident())
        time.sleep(0.001)
        self.ticks.append(msg.tick)
        if len(self.ticks) == 1:
            self.later(0.01, self._timer)
        self.busy = False
        if len(self.ticks) == self.settings.expect:
            self._report()

    def _timer(self) -> None:
        self.timer = {"on_loop": threading.get_ident() == self.loop_thread, "during_a_message": self.busy}

    def _report(self) -> None:
        Path(self.settings.out).write_text(json.dumps({
            "on_loop": self.loop_thread in self.threads, "threads": len(self.threads), "overlaps": self.overlaps,
            "ticks": sorted(self.ticks), "timer": self.timer}))
        self.stop()


if __name__ == "__main__":
    run_actor(InlineProbe, parse_context())
