"""The swarm world process's settings, apart from the process: the command line builds them
without importing what the process imports (rerun, whose import starts threads and takes a
large share of a command's start)."""

from __future__ import annotations

from dataclasses import dataclass, field

from evomas.world.clock import ClockSettings
from evomas.world.swarm.swarm_world import SwarmSettings


@dataclass(frozen=True)
class SwarmWorldSettings:
    """The swarm world: its clock, the experiment, the run's ``seed``, the robot ``slots`` of the
    access-control list (the first ones start, the others are for robots that join), whether
    to stop once converged, and where to write the trace (npz, '' for none)."""

    clock: ClockSettings
    slots: int
    seed: int = 0
    swarm: SwarmSettings = field(default_factory=SwarmSettings)
    until_converged: bool = True
    trace_path: str = ""
    rule: str = ""  # the robots' rule, package.module:NAME ('': the chapter's): its blueprint, observations, goal
