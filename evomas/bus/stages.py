"""Where a message's time goes in one actor process, measured only when asked.

Off unless the environment variable ``EVOMAS_STAGES`` names a folder (read once, at import:
the actors' hot path then pays one boolean test per message). When on, every put carries its
send time (``time.perf_counter_ns``, the system-wide monotonic clock, so comparable between
processes on one host) as a Zenoh attachment, and each process records per message, in
microseconds:

- ``hop``: the sender's put to our Zenoh callback (router and both Zenoh stacks);
- ``queue``: our callback to the event loop's drain taking the message (the loop's wake-up);
- ``decode``: the strict codec;
- ``handle``: the actor's ``on_message`` (``rule`` is it without ``encode`` and ``put``);
- ``encode`` and ``put``: per message sent;
- ``compiled``: a message taken by the actor's ``on_raw`` (its compiled path: decoding, rule
  and encoding in one call, :mod:`evomas.agents.swarm.robot_wire`), without its puts; such a message has no
  ``decode``, ``rule`` or ``encode``.

At exit it writes ``<folder>/<user>.json``: per stage the count, p50 and p99 (us), and the
process's ``received`` count.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

ENV = "EVOMAS_STAGES"
FOLDER = os.environ.get(ENV, "")
ON = bool(FOLDER)
now = time.perf_counter_ns


def stamp() -> bytes:
    """The attachment of a put: its send time."""
    return now().to_bytes(8, "little")


def sent_at(attachment) -> int | None:
    """The send time a put carried, if any."""
    if attachment is None:
        return None
    raw = attachment.to_bytes()
    return int.from_bytes(raw, "little") if len(raw) == 8 else None


class Stages:
    """Per-stage durations of one process (ns), summarised at :meth:`save`."""

    def __init__(self, user: str) -> None:
        self.user = user
        self.samples: dict[str, list[int]] = {}
        self.io_ns = 0  # encode + put time so far: what a handler spent sending

    def add(self, stage: str, ns: int) -> None:
        self.samples.setdefault(stage, []).append(ns)

    def summary(self) -> dict[str, dict[str, float]]:
        """Per stage: ``n``, ``p50_us``, ``p99_us``."""
        out = {}
        for stage, values in self.samples.items():
            us = np.asarray(values, float) / 1e3
            out[stage] = {"n": len(us), "p50_us": float(np.percentile(us, 50)), "p99_us": float(np.percentile(us, 99))}
        return out

    def save(self) -> None:
        if ON:
            Path(FOLDER, f"{self.user}.json").write_text(json.dumps(self.summary()))
