"""``evomas landscape``: the fitness landscape around table 3's optima, with fixed chromosomes.

Every robot of a run carries the same chromosome for the whole run (no crossover, no
mutation); eq. 1 gives its fitness R, reported as R / R_max and averaged over the robots
and the seeded runs. For the two optima (front -> left or right) and every chromosome one
word away from either (28 in all), or with ``--all`` for the best of all 1024, the table
gives that mean, its standard error over the runs, and the share of cycles the robots spent
in each state of table 1, and the last line says how far the optimum stands above the best
non-optimal chromosome. It is the measurement behind figure 4: crossover (eq. 2) and the
fitness-conditioned mutation can only tell apart what this table tells apart.

``--arena FIELD=VALUE`` (repeatable) changes any field of :class:`evomas.world.swarm.arena.ArenaParams`,
so a candidate mechanism can be tried without editing code.
"""

from __future__ import annotations

import argparse
from contextlib import nullcontext
from dataclasses import replace
from pathlib import Path

import numpy as np

from evomas.agents.swarm.robot_rule import RobotParams
from evomas.agents.swarm.swarm_ops import is_optimal
from evomas.agents.swarm.tables import ACTION_NAMES, N_ACTIONS, N_WORDS, State
from evomas.experiments import cores, overrides
from evomas.experiments.args import add_arena_settings, add_pool_options, positive_int, usage_errors
from evomas.experiments.outputs import pyplot, write_csv
from evomas.experiments.pool import Pool
from evomas.experiments.swarm.swarm_kernel import SwarmBatch
from evomas.world.swarm.arena import ArenaParams
from evomas.world.swarm.swarm_world import SwarmSettings

OPTIMUM = np.array([0, 1, 2, 2, 3])  # forward, right, left, left, backward (table 3)
OTHER_OPTIMUM = np.array([0, 1, 2, 1, 3])  # forward, right, left, right, backward
SCREEN_SEEDS, SCREEN_TICKS = 4, 5000  # ``--all``: the first pass over the 1024 chromosomes
REFINED = 16  # ``--all``: the best non-optimal chromosomes of the first pass measured in full


def neighbours(chrom: np.ndarray) -> np.ndarray:
    """(1 + 15, 5): ``chrom``, then every chromosome that differs from it in one word."""
    out = [chrom]
    for word in range(N_WORDS):
        for action in range(N_ACTIONS):
            if action != chrom[word]:
                out.append(chrom.copy())
                out[-1][word] = action
    return np.array(out)


def near_optima() -> np.ndarray:
    """(28, 5): both optima and every chromosome one word away from either (mirror errors
    such as "always turn left" and "always turn right" among them)."""
    both = np.concatenate([neighbours(OPTIMUM), neighbours(OTHER_OPTIMUM)])
    _, first = np.unique(both, axis=0, return_index=True)
    return both[np.sort(first)]


def every_chromosome() -> np.ndarray:
    """(1024, 5): all of table 3's chromosomes, one action per state."""
    return np.stack(np.meshgrid(*[np.arange(N_ACTIONS)] * N_WORDS, indexing="ij"), -1).reshape(-1, N_WORDS)


def fixed_runs(settings: SwarmSettings, chroms: np.ndarray, robots: int, seeds: np.ndarray, ticks: int
               ) -> tuple[np.ndarray, np.ndarray]:
    """Per chromosome ``chroms (C, 5)`` and seed ``(S,)``: R / R_max of its robots after
    ``ticks`` cycles ``(C, S)``, and the share of cycles spent in each table 1 state ``(C, 5)``."""
    frozen = replace(settings, robot=replace(settings.robot, refractory=ticks + 1, mutation_period=ticks + 1))
    c, s = len(chroms), len(seeds)
    batch = SwarmBatch(frozen, np.tile(seeds, c).astype(np.uint64), np.full(c * s, robots))
    batch.brain = batch.brain._replace(chrom=np.repeat(chroms, s * robots, axis=0).reshape(c * s, robots, N_WORDS))
    counts = np.zeros((c, N_WORDS))
    group = np.repeat(np.arange(c), s * robots)
    for tick in range(ticks):
        counts += np.bincount(group * N_WORDS + batch.obs.state.ravel(), minlength=c * N_WORDS).reshape(c, N_WORDS)
        batch.step(tick)
    fitness = batch.brain.fitness.mean(axis=1).reshape(c, s) / frozen.robot.r_max
    return fitness, counts / counts.sum(axis=1, keepdims=True)


def fixed_runs_shared(settings: SwarmSettings, chroms: np.ndarray, robots: int, seeds: np.ndarray, ticks: int,
                      pool: Pool | None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`fixed_runs`, the chromosomes dealt into ``pool.workers`` tasks (every run keeps its
    own clock and draws, so the split changes nothing); here without a pool."""
    if pool is None:
        return fixed_runs(settings, chroms, robots, seeds, ticks)
    parts = pool.map(fixed_runs, [(settings, part, robots, seeds, ticks)
                                  for part in np.array_split(chroms, pool.workers) if len(part)])
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


def describe(chrom: np.ndarray) -> str:
    """The chromosome as table 3 reads it: "forward, right, left, left, backward"."""
    return ", ".join(ACTION_NAMES[int(a)].replace("turn ", "") for a in chrom)


def differences(chrom: np.ndarray) -> str:
    """The states whose words differ from the nearer optimum, "+"-joined ("" for an optimum)."""
    diffs = [np.flatnonzero(chrom != opt) for opt in (OPTIMUM, OTHER_OPTIMUM)]
    return "+".join(State(int(w)).name.lower() for w in min(diffs, key=len))


def candidates(settings: SwarmSettings, robots: int, seed: int, exhaustive: bool,
               pool: Pool | None = None) -> np.ndarray:
    """The chromosomes to measure: :func:`near_optima`, or with ``exhaustive`` the optima and
    the ``REFINED`` best others of a short first pass over all 1024."""
    if not exhaustive:
        return near_optima()
    every = every_chromosome()
    first, _ = fixed_runs_shared(settings, every, robots, np.arange(seed, seed + SCREEN_SEEDS), SCREEN_TICKS, pool)
    optimal = is_optimal(every)
    rank = np.argsort(np.argsort(-np.where(optimal, -np.inf, first.mean(axis=1))))
    return every[optimal | (rank < REFINED)]


def landscape_rows(settings: SwarmSettings, chroms: np.ndarray, robots: int, seeds: np.ndarray, ticks: int,
                   pool: Pool | None = None) -> list[dict]:
    """One row per chromosome of ``chroms (C, 5)``, best mean fitness first."""
    fitness, share = fixed_runs_shared(settings, chroms, robots, seeds, ticks, pool)
    rows = [{"chromosome": describe(ch), "differs_in": differences(ch), "optimal": bool(is_optimal(ch)),
             "fitness": round(float(f.mean()), 4),
             "stderr": round(float(f.std(ddof=1) / np.sqrt(len(f))) if len(f) > 1 else 0.0, 4),
             **{f"share_{st.name.lower()}": round(float(share[k, st.value]), 4) for st in State}}
            for k, (ch, f) in enumerate(zip(chroms, fitness, strict=True))]
    return sorted(rows, key=lambda r: -r["fitness"])


def margin(rows: list[dict]) -> str:
    """How far the better optimum stands above the best non-optimal chromosome (what eq. 2's
    crossover and the mutation rule have to see)."""
    best = max(r["fitness"] for r in rows if r["optimal"])
    rival = max((r for r in rows if not r["optimal"]), key=lambda r: r["fitness"])
    return (f"the optimum ({best:.4f}) stands {100 * (best - rival['fitness']) / best:.1f} % above the best "
            f"non-optimal chromosome ({rival['chromosome']}: {rival['fitness']:.4f})")


def write_outputs(rows: list[dict], out: Path) -> list[Path]:
    plt = pyplot()
    paths = [write_csv(out / "landscape.csv", rows), out / "landscape.png"]
    fig, ax = plt.subplots(figsize=(8, 5))
    y = np.arange(len(rows))[::-1]
    ax.barh(y, [r["fitness"] for r in rows], xerr=[r["stderr"] for r in rows],
            color=["tab:green" if r["optimal"] else "tab:gray" for r in rows])
    ax.set_yticks(y, [f"{r['chromosome']}" for r in rows], fontsize=7)
    ax.set_xlabel("fitness R / R_max with the chromosome fixed (eq. 1)")
    ax.set_title("Table 3's optima and their one-word neighbours (green: the two optima)")
    fig.tight_layout()
    fig.savefig(paths[1], dpi=120)
    plt.close(fig)
    return paths


def run(ns: argparse.Namespace) -> int:
    arena = replace(ArenaParams(), **dict(ns.arena))
    with usage_errors():
        settings = overrides.apply(SwarmSettings(arena=arena, robot=RobotParams(), arena_seed=ns.arena_seed),
                                   dict(ns.changes))
    cores.prepare(ns.progress)
    with usage_errors(), Pool(ns.scheduler, ns.workers) if ns.workers > 1 or ns.scheduler else nullcontext() as pool:
        chroms = candidates(settings, ns.robots, ns.seed, ns.all, pool)
        rows = landscape_rows(settings, chroms, ns.robots, np.arange(ns.seed, ns.seed + ns.seeds), ns.ticks, pool)
        if pool is not None and pool.summary():
            print(pool.summary())
    print(f"{'chromosome':42s} {'R/Rmax':>7s} {'+-':>6s}  share of cycles: " +
          " ".join(f"{st.name.lower()[:5]:>6s}" for st in State))
    for r in rows:
        print(f"{r['chromosome']:42s} {r['fitness']:7.4f} {r['stderr']:6.4f}  {'':17s}" +
              " ".join(f"{r[f'share_{st.name.lower()}']:6.3f}" for st in State))
    print(f"{margin(rows)}\nwrote {', '.join(map(str, write_outputs(rows, ns.out)))}")
    return 0


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("landscape", help="fitness of table 3's optima and of their one-word neighbours (kernel)")
    p.add_argument("--robots", type=positive_int, default=4, help="robots per run")
    p.add_argument("--seeds", type=positive_int, default=8, help="seeded runs per chromosome")
    p.add_argument("--seed", type=int, default=0, help="seed of the first run")
    p.add_argument("--ticks", type=positive_int, default=5000, help="cycles per run")
    p.add_argument("--arena-seed", type=int, default=0, help="seed of the obstacles' layout")
    p.add_argument("--all", action="store_true",
                   help=f"all 1024 chromosomes: a first pass ({SCREEN_SEEDS} seeds x {SCREEN_TICKS} cycles), then "
                        f"the optima and the {REFINED} best others measured in full")
    add_arena_settings(p)
    overrides.add_set_option(p)
    p.add_argument("--out", type=Path, default=Path("results/landscape"), help="folder of landscape.png and .csv")
    add_pool_options(p, "kernel processes, or the tasks the chromosomes are dealt into with --scheduler")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True,
                   help="say so while the cores compile (default: on)")
    p.set_defaults(func=run)
