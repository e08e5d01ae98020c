"""Benchmark of the humanoid GA: one generation (``--population`` x 18 targets x up to
``--cycles`` cycles, random initial coefficients) with the batch kernel over ``--workers``
processes; target 1 s. ``generation_s`` is the median of ``--repeat`` generations (seeds 1..);
``single_worker_s`` the same work in one process, the baseline of ``speedup``.

Usage: ``python bench/bench_evolve.py``; the last line is JSON.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from evomas.agents import ga_ops
from evomas.experiments.humanoid.evolve import evaluate_parallel, targets
from evomas.experiments.humanoid.humanoid_kernel import Humanoid
from evomas.experiments.pool import Pool


def generation_s(pool, workers: int, seed: int, population: int, cycles: int) -> float:
    h, pop = Humanoid(), ga_ops.initial_population(seed, population)
    start = time.perf_counter()
    evaluate_parallel(pool, h, pop, targets("grid18"), "time", cycles, workers)
    return time.perf_counter() - start


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--population", type=int, default=40)
    ap.add_argument("--cycles", type=int, default=500)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    with Pool(None, args.workers) as pool:
        generation_s(pool, args.workers, 0, args.workers, 5)  # start the workers before timing
        runs = [generation_s(pool, args.workers, s, args.population, args.cycles) for s in range(1, args.repeat + 1)]
    single = generation_s(None, 1, 1, args.population, args.cycles)
    med = statistics.median(runs)
    print(json.dumps({"generation_s": round(med, 3), "generation_runs_s": [round(r, 3) for r in runs],
                      "single_worker_s": round(single, 3), "speedup": round(single / med, 3),
                      "ratio_to_1s_target": round(1 / med, 3), "full_run_50_estimate_s": round(50 * med, 1),
                      "spread": {"generation_s": [round(min(runs), 3), round(max(runs), 3)]}}))


if __name__ == "__main__":
    main()
