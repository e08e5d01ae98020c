"""Traces: per-tick copies of named arrays, the trajectories that the actor = kernel tests
compare. The world processes and the batch kernels write them through this one class."""

from __future__ import annotations

from pathlib import Path

import numpy as np


class Trace:
    """Rows of the arrays ``names``, one per :meth:`add`; :meth:`arrays` stacks them."""

    def __init__(self, *names: str) -> None:
        self.rows: dict[str, list[np.ndarray]] = {name: [] for name in names}

    def add(self, **values: np.ndarray) -> None:
        """One row of every array (copied: the caller may reuse its buffers)."""
        for name, value in values.items():
            self.rows[name].append(np.array(value, copy=True))

    def __len__(self) -> int:
        return len(next(iter(self.rows.values()), []))

    def arrays(self) -> dict[str, np.ndarray]:
        """Every array stacked over the rows: ``(T, ...)``."""
        return {name: np.array(rows) for name, rows in self.rows.items()}

    def save(self, path: Path) -> None:
        """Write the arrays to ``path`` (npz)."""
        np.savez(path, **self.arrays())
