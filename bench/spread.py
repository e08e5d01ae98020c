"""Medians of repeated runs, with their spread: what every bench's JSON line reports."""

from __future__ import annotations

import statistics
from collections.abc import Callable


def medians(runs: list[dict], prefix: str = "") -> dict:
    """``{prefix + key: median}`` over the runs (numbers only), and ``spread``: ``{prefix + key:
    [min, max]}`` of each."""
    keys = [k for k, v in runs[0].items() if isinstance(v, int | float) and not isinstance(v, bool)]
    out: dict = {f"{prefix}{k}": statistics.median(r[k] for r in runs) for k in keys}
    out["spread"] = {f"{prefix}{k}": [min(r[k] for r in runs), max(r[k] for r in runs)] for k in keys}
    return out


def merged(*parts: dict) -> dict:
    """Several :func:`medians` results in one, their spreads joined."""
    out: dict = {"spread": {}}
    for part in parts:
        out["spread"].update(part.get("spread", {}))
        out.update({k: v for k, v in part.items() if k != "spread"})
    return out


class Repeats:
    """``med(fn, *args)`` calls ``fn`` ``repeat`` times and returns the median; ``spread`` keeps
    each figure's [min, max] under the name it is given with :meth:`named`."""

    def __init__(self, repeat: int) -> None:
        self.repeat, self.spread = repeat, {}

    def named(self, name: str, fn: Callable, *args) -> float:
        values = [fn(*args) for _ in range(self.repeat)]
        self.spread[name] = [min(values), max(values)]
        return statistics.median(values)


def rounded(out: dict, digits: int = 4) -> dict:
    """Floats rounded for the JSON line, the spread's too."""
    def r(v):
        return round(v, digits) if isinstance(v, float) else v
    return {k: ({n: [r(x) for x in pair] for n, pair in v.items()} if k == "spread" else r(v)) for k, v in out.items()}
