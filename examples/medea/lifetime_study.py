"""The study that sets mEDEA's default lifetime on the chapter's arena (``python
lifetime_study.py``; one JSON line). Stated in ``examples/medea/README.md`` before it ran."""

import json
import sys

import evomas
import numpy as np

from medea.rule import MEDEA, MedeaParams

LIFETIMES = (200, 400, 1000, 2000, 4000)
ROBOTS, TICKS, EVERY = 10, 20_000, 500


def survival(lifetime: int, seeds: list[int], arena_seed: int) -> float:
    """Median over runs of the mean share of live robots with a genome over the second half."""
    rule = evomas.KernelOptions(MEDEA, MedeaParams(lifetime=lifetime))
    share = evomas.optimal_share(evomas.SwarmSettings(arena_seed=arena_seed), seeds, ROBOTS, TICKS, EVERY, rule,
                                 carries=lambda chrom: chrom[..., 0] >= 0)
    return float(np.median(share[len(share) // 2:].mean(axis=0)))


def main() -> None:
    train = {t: survival(t, list(range(1, 11)), 0) for t in LIFETIMES}
    best = max(LIFETIMES, key=lambda t: (train[t], -t))
    check = {t: survival(t, list(range(101, 111)), 5) for t in LIFETIMES}
    print(json.dumps({"train": train, "chosen": best, "validation": check}))
    sys.stdout.flush()


if __name__ == "__main__":
    main()
