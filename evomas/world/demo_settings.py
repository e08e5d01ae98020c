"""The bus demo world's settings, apart from its process (which imports rerun)."""

from __future__ import annotations

from dataclasses import dataclass

from evomas.world.clock import ClockSettings


@dataclass(frozen=True)
class DemoWorldSettings:
    """The demo world has a clock and nothing else."""

    clock: ClockSettings
