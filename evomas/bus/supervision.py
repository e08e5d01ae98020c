"""Restart policies, OTP style: which ended actors come back, and how often at most.

``never`` (OTP's temporary child), ``on-crash`` (transient: back after a crash, i.e. a
non-zero exit code or a signal, not after a clean stop) and ``always`` (permanent). The
intensity limit is OTP's: at most ``max_restarts`` restarts within any ``window_s`` seconds,
then the actor stays dead. One rule, two clocks: the launcher applies it in wall time
(realtime runs, hand kills), the lockstep fault schedule in run time (ticks x period), so
that a lockstep run's restarts are decided before it starts and are the same every time.
"""

from __future__ import annotations

from dataclasses import dataclass

RESTART_MODES = ("never", "on-crash", "always")


@dataclass(frozen=True)
class RestartPolicy:
    """``mode`` (``RESTART_MODES``); at most ``max_restarts`` restarts of one actor in any
    ``window_s`` seconds (OTP's restart intensity and period), beyond which it stays dead."""

    mode: str = "never"
    max_restarts: int = 1000
    window_s: float = 60.0

    def __post_init__(self) -> None:
        if self.mode not in RESTART_MODES:
            raise ValueError(f"restart {self.mode!r}: expected one of {', '.join(RESTART_MODES)}")
        if self.max_restarts < 0 or not self.window_s > 0:
            raise ValueError(f"restart intensity {self.max_restarts} in {self.window_s} s: expected R >= 0, T > 0")

    @classmethod
    def parse(cls, mode: str, intensity: str | None = None) -> RestartPolicy:
        """``mode`` and an optional intensity ``R/T`` (R restarts in T seconds), e.g. ``5/10``."""
        if not intensity:
            return cls(mode)
        count, sep, window = intensity.partition("/")
        try:
            return cls(mode, int(count), float(window))
        except ValueError:
            raise ValueError(f"bad restart intensity {intensity!r}: expected R/T, e.g. 5/10") from None

    def wants(self, returncode: int) -> bool:
        """Whether an actor that ended with ``returncode`` (negative: a signal) is restarted."""
        return self.mode == "always" or (self.mode == "on-crash" and returncode != 0)


def within_intensity(policy: RestartPolicy, recent: tuple[float, ...], now: float) -> bool:
    """True if one more restart at ``now`` keeps ``recent`` (the actor's earlier restart
    times, same clock) within the policy's intensity."""
    return sum(1 for t in recent if now - t < policy.window_s) < policy.max_restarts
