"""``evomas landscape``: the fitness landscape around table 3's optima, with fixed chromosomes.

Every robot of a run carries the same chromosome for the whole run (no crossover, no
mutation); eq. 1 gives its fitness R, reported as R / R_max and averaged over the robots
and the seeded runs. For the optimum (front -> left) and every chromosome one word away
from it (its 15 neighbours, the other optimum among them), the table gives that mean, its
standard error over the runs, and the share of cycles the robots spent in each state of
table 1. It is the measurement behind figure 4: crossover (eq. 2) and the
fitness-conditioned mutation can only tell apart what this table tells apart.

``--arena FIELD=VALUE`` (repeatable) changes any field of :class:`world.arena.ArenaParams`,
so a candidate mechanism can be tried without editing code.
"""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import replace
from pathlib import Path

import numpy as np

from agents.robot_rule import RobotParams
from agents.swarm_ops import is_optimal
from agents.tables import ACTION_NAMES, N_ACTIONS, N_WORDS, State
from experiments import cores
from experiments.args import positive_int
from experiments.swarm_kernel import SwarmBatch
from experiments.tables import pyplot, write_csv
from world.arena import ArenaParams
from world.swarm import SwarmSettings

OPTIMUM = np.array([0, 1, 2, 2, 3])  # forward, right, left, left, backward (table 3)


def neighbours(chrom: np.ndarray) -> np.ndarray:
    """(1 + 15, 5): ``chrom``, then every chromosome that differs from it in one word."""
    out = [chrom]
    for word in range(N_WORDS):
        for action in range(N_ACTIONS):
            if action != chrom[word]:
                out.append(chrom.copy())
                out[-1][word] = action
    return np.array(out)


def fixed_runs(settings: SwarmSettings, chroms: np.ndarray, robots: int, seeds: np.ndarray, ticks: int
               ) -> tuple[np.ndarray, np.ndarray]:
    """Per chromosome ``chroms (C, 5)`` and seed ``(S,)``: R / R_max of its robots after
    ``ticks`` cycles ``(C, S)``, and the share of cycles spent in each table 1 state ``(C, 5)``."""
    frozen = replace(settings, robot=replace(settings.robot, refractory=ticks + 1, mutation_period=ticks + 1))
    c, s = len(chroms), len(seeds)
    batch = SwarmBatch(frozen, np.tile(seeds, c).astype(np.uint64), np.full(c * s, robots))
    batch.brain = replace(batch.brain, chrom=np.repeat(chroms, s * robots, axis=0).reshape(c * s, robots, N_WORDS))
    counts = np.zeros((c, N_WORDS))
    group = np.repeat(np.arange(c), s * robots)
    for tick in range(ticks):
        counts += np.bincount(group * N_WORDS + batch.obs.state.ravel(), minlength=c * N_WORDS).reshape(c, N_WORDS)
        batch.step(tick)
    fitness = batch.brain.fitness.mean(axis=1).reshape(c, s) / frozen.robot.r_max
    return fitness, counts / counts.sum(axis=1, keepdims=True)


def describe(chrom: np.ndarray) -> str:
    """The chromosome as table 3 reads it: "forward, right, left, left, backward"."""
    return ", ".join(ACTION_NAMES[int(a)].replace("turn ", "") for a in chrom)


def landscape_rows(settings: SwarmSettings, robots: int, seeds: np.ndarray, ticks: int) -> list[dict]:
    """One row per chromosome (the optimum and its neighbours), best mean fitness first."""
    chroms = neighbours(OPTIMUM)
    fitness, share = fixed_runs(settings, chroms, robots, seeds, ticks)
    rows = [{"chromosome": describe(ch), "changed_word": "" if k == 0 else State(int(np.flatnonzero(ch != OPTIMUM)[0]))
             .name.lower(), "optimal": bool(is_optimal(ch)), "fitness": round(float(f.mean()), 4),
             "stderr": round(float(f.std(ddof=1) / np.sqrt(len(f))) if len(f) > 1 else 0.0, 4),
             **{f"share_{st.name.lower()}": round(float(share[k, st.value]), 4) for st in State}}
            for k, (ch, f) in enumerate(zip(chroms, fitness, strict=True))]
    return sorted(rows, key=lambda r: -r["fitness"])


def arena_override(text: str) -> tuple[str, float]:
    """``FIELD=VALUE`` of :class:`ArenaParams` (numbers only)."""
    name, sep, value = text.partition("=")
    names = {f.name for f in dataclasses.fields(ArenaParams)}
    if not sep or name not in names:
        raise argparse.ArgumentTypeError(f"bad arena setting {text!r}: expected FIELD=NUMBER, FIELD one of "
                                         f"{', '.join(sorted(names))}")
    try:
        return name, float(value) if name != "n_obstacles" else int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"bad arena setting {text!r}: {value!r} is not a number") from None


def write_outputs(rows: list[dict], out: Path) -> list[Path]:
    plt = pyplot()
    paths = [write_csv(out / "landscape.csv", rows), out / "landscape.png"]
    fig, ax = plt.subplots(figsize=(8, 5))
    y = np.arange(len(rows))[::-1]
    ax.barh(y, [r["fitness"] for r in rows], xerr=[r["stderr"] for r in rows],
            color=["tab:green" if r["optimal"] else "tab:gray" for r in rows])
    ax.set_yticks(y, [f"{r['chromosome']}" for r in rows], fontsize=7)
    ax.set_xlabel("fitness R / R_max with the chromosome fixed (eq. 1)")
    ax.set_title("The optimum of table 3 and its one-word neighbours (green: the two optima)")
    fig.tight_layout()
    fig.savefig(paths[1], dpi=120)
    plt.close(fig)
    return paths


def run(ns: argparse.Namespace) -> int:
    arena = replace(ArenaParams(), **dict(ns.arena))
    settings = SwarmSettings(arena=arena, robot=RobotParams(), arena_seed=ns.arena_seed)
    cores.prepare(ns.progress)
    rows = landscape_rows(settings, ns.robots, np.arange(ns.seed, ns.seed + ns.seeds), ns.ticks)
    print(f"{'chromosome':42s} {'R/Rmax':>7s} {'+-':>6s}  share of cycles: " +
          " ".join(f"{st.name.lower()[:5]:>6s}" for st in State))
    for r in rows:
        print(f"{r['chromosome']:42s} {r['fitness']:7.4f} {r['stderr']:6.4f}  {'':17s}" +
              " ".join(f"{r[f'share_{st.name.lower()}']:6.3f}" for st in State))
    print(f"wrote {', '.join(map(str, write_outputs(rows, ns.out)))}")
    return 0


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("landscape", help="fitness of table 3's optimum and of its one-word neighbours (kernel)")
    p.add_argument("--robots", type=positive_int, default=4, help="robots per run")
    p.add_argument("--seeds", type=positive_int, default=8, help="seeded runs per chromosome")
    p.add_argument("--seed", type=int, default=0, help="seed of the first run")
    p.add_argument("--ticks", type=positive_int, default=5000, help="cycles per run")
    p.add_argument("--arena-seed", type=int, default=0, help="seed of the obstacles' layout")
    p.add_argument("--arena", type=arena_override, action="append", default=[], metavar="FIELD=VALUE",
                   help="change one arena setting, e.g. miss_rate=0 or side_range=0.2 (repeatable)")
    p.add_argument("--out", type=Path, default=Path("results/landscape"), help="folder of landscape.png and .csv")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True,
                   help="say so while the cores compile (default: on)")
    p.set_defaults(func=run)
