"""``evomas sweep``: the chapter's figure 4, convergence time against the number of robots.

For each group size (default 1 to 30) and each of ``--runs`` seeds (default 20), the batch
kernel runs the swarm in the same arena until every robot carries one of the two optima or
the cycle budget is spent (such a run is reported as not converged and counted at the
budget, a lower bound). Sizes are batched together in blocks, and finished runs leave the
batch, so the sweep costs what its slowest runs cost. Writes ``figure4_runs.csv`` (one row
per run), ``figure4.csv`` (per size: runs, converged, mean, std, median) and ``figure4.png``,
and says whether the chapter's shape holds: the mean falls up to about 10 robots, then stays
flat.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from experiments.args import positive_int
from experiments.swarm_kernel import SwarmSettings, simulate
from experiments.tables import pyplot, write_csv
from world.arena import ArenaParams

BLOCK = 5  # group sizes simulated together (padding to the largest costs at most BLOCK - 1 slots)


def size_range(text: str) -> list[int]:
    """``LO-HI``, ``N`` or a comma list of those (``1-10,15,20,30``) -> sorted group sizes."""
    sizes: set[int] = set()
    for part in text.split(","):
        lo, sep, hi = part.partition("-")
        try:
            sizes.update(range(int(lo), int(hi) + 1) if sep else [int(lo)])
            ok = int(lo) >= 1 and (not sep or int(hi) >= int(lo))
        except ValueError:
            ok = False
        if not ok:
            raise argparse.ArgumentTypeError(f"bad sizes {text!r}: expected LO-HI, N or a comma list, e.g. 1-10,15,30")
    return sorted(sizes)


def run_sweep(settings: SwarmSettings, sizes: list[int], runs: int, budget: int, seed: int,
              progress: bool = True) -> list[dict]:
    """One dict per run: robots, seed, cycles (budget if not converged), converged, counts."""
    rows: list[dict] = []
    blocks = [sizes[i:i + BLOCK] for i in range(0, len(sizes), BLOCK)]
    with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.fields[left]} runs left"),
                  TimeElapsedColumn(), disable=not progress) as bar:
        for block in blocks:
            task = bar.add_task(f"robots {block[0]}-{block[-1]}", total=budget, left=len(block) * runs)
            counts = np.repeat(block, runs)
            seeds = seed + np.arange(len(counts))
            out = simulate(settings, seeds, counts, budget,
                           on_tick=lambda t, left, task=task: bar.update(task, completed=t, left=left)
                           if t % 100 == 0 else None)
            bar.update(task, completed=budget, left=0)
            for k, n in enumerate(counts):
                done = out.converged[k] > 0
                cycles = int(out.converged[k]) if done else budget
                rows.append({"robots": int(n), "seed": int(seeds[k]), "cycles": cycles, "converged": bool(done),
                             "crossovers": int(out.crossovers[k]), "mutations": int(out.mutations[k])})
    return rows


def per_size(rows: list[dict]) -> list[dict]:
    out = []
    for n in sorted({r["robots"] for r in rows}):
        cycles = np.array([r["cycles"] for r in rows if r["robots"] == n], float)
        conv = sum(r["converged"] for r in rows if r["robots"] == n)
        out.append({"robots": n, "runs": len(cycles), "converged": conv, "mean": cycles.mean(),
                    "std": cycles.std(ddof=1) if len(cycles) > 1 else 0.0, "median": float(np.median(cycles))})
    return out


def shape_holds(stats: list[dict], knee: int = 10) -> tuple[bool, str]:
    """Falls up to ``knee`` robots (negative slope of log mean), then flat (|slope| small)."""
    n = np.array([s["robots"] for s in stats], float)
    mean = np.array([s["mean"] for s in stats])
    low, high = n <= knee, n >= knee
    if low.sum() < 3 or high.sum() < 3:
        return False, "need at least 3 sizes on each side of the knee to judge the shape"
    fall = np.polyfit(n[low], np.log(mean[low]), 1)[0]
    flat = np.polyfit(n[high], np.log(mean[high]), 1)[0]
    ok = fall < 0 and abs(flat) < abs(fall) / 3
    censored = sum(s["runs"] - s["converged"] for s in stats)
    caveat = f" ({censored} runs hit the budget: their sizes' means are lower bounds)" if censored else ""
    return ok, (f"log-mean slope {fall:+.3f} per robot up to {knee}, {flat:+.3f} beyond: "
                f"{'the shape of figure 4 holds' if ok else 'the shape of figure 4 does NOT hold'}{caveat}")


def write_outputs(rows: list[dict], stats: list[dict], out: Path, verdict: str) -> list[Path]:
    plt = pyplot()
    paths = [write_csv(out / "figure4_runs.csv", rows), write_csv(out / "figure4.csv", stats), out / "figure4.png"]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    n = [s["robots"] for s in stats]
    ax.errorbar(n, [s["mean"] for s in stats], yerr=[s["std"] for s in stats], fmt="o-", capsize=3, label="mean ± sd")
    ax.plot(n, [s["median"] for s in stats], "s--", alpha=0.6, label="median")
    for st in stats:  # how many runs converged: the others count at the budget (a lower bound)
        ax.annotate(f"{st['converged']}/{st['runs']}", (st["robots"], st["mean"]), textcoords="offset points",
                    xytext=(4, 6), fontsize=7)
    ax.set_xlabel("number of robots")
    ax.set_ylabel("convergence time (cycles)")
    ax.set_title("Convergence time versus number of robots (chapter figure 4)")
    ax.legend()
    fig.text(0.01, 0.01, verdict, fontsize=7)
    fig.tight_layout()
    fig.savefig(paths[2], dpi=120)
    plt.close(fig)
    return paths


def run(ns: argparse.Namespace) -> int:
    settings = SwarmSettings(arena=ArenaParams(n_obstacles=ns.obstacles), arena_seed=ns.arena_seed)
    start = time.monotonic()
    rows = run_sweep(settings, ns.robots, ns.runs, ns.budget, ns.seed, ns.progress)
    stats = per_size(rows)
    ok, verdict = shape_holds(stats)
    paths = write_outputs(rows, stats, ns.out, verdict)
    wall = time.monotonic() - start
    for s in stats:
        print(f"  {s['robots']:3d} robots: {s['converged']}/{s['runs']} converged, mean {s['mean']:9.0f} "
              f"sd {s['std']:8.0f} median {s['median']:9.0f} cycles")
    print(f"{verdict}\nwall time {wall:.0f} s; wrote {', '.join(map(str, paths))}")
    return 0


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="figure 4: convergence time versus number of robots (batch kernel)")
    p.add_argument("--robots", type=size_range, default=list(range(1, 31)), metavar="LO-HI")
    p.add_argument("--runs", type=positive_int, default=20)
    p.add_argument("--budget", type=positive_int, default=300_000, help="cycle budget per run")
    p.add_argument("--seed", type=int, default=1000)
    p.add_argument("--obstacles", type=int, default=ArenaParams.n_obstacles, choices=range(0, 31), metavar="K")
    p.add_argument("--arena-seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("results/sweep"))
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True)
    p.set_defaults(func=run)
