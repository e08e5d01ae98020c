"""The body world process's settings, apart from the process: the command line builds them
without importing what the process imports (rerun, whose import starts threads and takes a
large share of a command's start)."""

from __future__ import annotations

from dataclasses import dataclass, field

from evomas.agents.humanoid.joint_rule import ReachParams
from evomas.agents.humanoid.joint_tree import BodySpec
from evomas.world.clock import ClockSettings
from evomas.world.humanoid.reach import TargetPath


@dataclass(frozen=True)
class BodyWorldSettings:
    """The body world: its clock, the body, the rule's settings (for the reach threshold),
    the time step ``dt`` (s), the target's path, whether to stop once reached, the age in
    ticks after which a command is void (realtime), the locked actuators, the start posture
    ``q0`` (rad per agent; None: half-sitting) and where to write the trace (npz, '' for none)."""

    clock: ClockSettings
    tree: BodySpec = field(default_factory=BodySpec)
    reach: ReachParams = field(default_factory=ReachParams)
    dt: float = 0.005
    target: TargetPath = field(default_factory=TargetPath)
    until_reached: bool = True
    command_ttl: int = 2
    failed: tuple[str, ...] = ()
    q0: tuple[float, ...] | None = None
    trace_path: str = ""
