"""The 44 coefficients of the chapter's table 4 (22 alpha^Target, then 22 alpha^COM), as a file.

The file is JSON: ``{"agents": [22 names], "alpha_target": [22], "alpha_com": [22]}`` plus
free-form provenance (fitness, seed, generation). Agents are matched by name, so a file
stays valid whatever order a tool uses. ``evomas humanoid evolve`` writes it; ``evomas
humanoid reach --params`` and the joint actors read it.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from evomas.bus.files import write_atomic


@dataclass(frozen=True)
class Coefficients:
    """``alpha_target``, ``alpha_com (A,)`` in the order of ``agents``."""

    agents: tuple[str, ...]
    alpha_target: np.ndarray
    alpha_com: np.ndarray
    info: dict = field(default_factory=dict)

    @classmethod
    def uniform(cls, agents: tuple[str, ...], value: float = 1.0) -> Coefficients:
        """Every coefficient equal: the Jacobian-transpose baseline (the chapter's remark that
        only differences between coefficients matter, their scale being K_s)."""
        return cls(tuple(agents), np.full(len(agents), value), np.full(len(agents), value))

    def of(self, agent: str) -> tuple[float, float]:
        i = self.agents.index(agent)
        return float(self.alpha_target[i]), float(self.alpha_com[i])

    def chromosome(self) -> np.ndarray:
        """(2A,) table 4's string."""
        return np.concatenate([self.alpha_target, self.alpha_com])

    def save(self, path: Path) -> Path:
        data = {"agents": list(self.agents), "alpha_target": self.alpha_target.tolist(),
                "alpha_com": self.alpha_com.tolist(), **self.info}
        return write_atomic(Path(path), json.dumps(data, indent=1))


def load(path: Path, agents: tuple[str, ...]) -> Coefficients:
    """Read a coefficients file for ``agents``; ValueError with a one-line reason if it is bad."""
    try:
        data = json.loads(Path(path).read_text())
        names, target, com = data["agents"], data["alpha_target"], data["alpha_com"]
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ValueError(f"cannot read coefficients from {path}: {err}") from None
    if sorted(names) != sorted(agents) or len(target) != len(names) or len(com) != len(names):
        raise ValueError(f"{path}: expected one alpha_target and one alpha_com for each of {len(agents)} agents")
    values = [*target, *com]
    if not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in values):
        raise ValueError(f"{path}: coefficients must be finite numbers")
    order = [names.index(a) for a in agents]
    info = {k: v for k, v in data.items() if k not in ("agents", "alpha_target", "alpha_com")}
    return Coefficients(tuple(agents), np.asarray(target, float)[order], np.asarray(com, float)[order], info)
