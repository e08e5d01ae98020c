"""``evomas sweep``: the chapter's figure 4, convergence time against the number of robots.

For each group size (default 1 to 30) and each of ``--runs`` seeds (default 20), the batch
kernel runs the swarm in the same arena until every robot carries one of the two optima or
the cycle budget is spent (such a run is reported as not converged and counted at the
budget, a lower bound). The runs are shared among ``--workers`` processes (default 2, this
machine's cores). In each, the group sizes are split into a few bands (``BANDS``), each with
its own batch of about ``ROBOTS_PER_BATCH`` robot slots; a finished run's place goes to the
next waiting run of its band at once, so the batches stay full until their queues are empty
(a nearly empty batch costs per cycle almost what a full one does), and all bands start at
the first tick, so the small groups, which converge slowest, are not left for the end. As
the bands thin out, their batches are merged (``merge_cheap``) whenever one batch costs less
per cycle than two, so the long tail of slow small groups pays a cycle's fixed cost
once per cycle, not once per band.
Writes ``figure4_runs.csv`` (one row per run), ``figure4.csv`` (per size: runs, converged,
mean, std, median) and ``figure4.png``, and says whether the chapter's shape holds: the mean
falls up to about 10 robots, then stays flat.
"""

from __future__ import annotations

import argparse
import os
import textwrap
import time
from dataclasses import replace
from itertools import combinations
from pathlib import Path
from typing import Any

import numpy as np
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from evomas.agents.swarm.rule import load_rule
from evomas.experiments import cores, overrides, pool
from evomas.experiments.args import (
    add_arena_settings,
    add_pool_options,
    add_stop_rule,
    positive_int,
    probability,
    usage_errors,
)
from evomas.experiments.outputs import pyplot, write_csv
from evomas.experiments.swarm.swarm_cli import RuleProcess, rule_process, rule_ref
from evomas.experiments.swarm.swarm_kernel import KernelOptions, KernelResult, RunQueue
from evomas.world.swarm.arena import ArenaParams
from evomas.world.swarm.swarm_world import SwarmSettings

# Group sizes stepped in one batch: a run is padded to the largest group of its band, and
# every band of a worker costs a cycle's fixed cost at each tick, so a few narrow bands.
BANDS = ((1, 2), (3, 4), (5, 7), (8, 11), (12, 17), (18, 25), (26, 10_000))
ROBOTS_PER_BATCH = 2400  # a band's batch holds about this many robot slots (amortises the per-call cost)
PROGRESS_EVERY = 200  # ticks between a worker's progress reports
MERGE_EVERY = 1000  # ticks between looks at whether the bands' batches are cheaper merged
# The fixed cost of one batch cycle, in robot slots: measured on a tail like the full sweep's
# (the runs still going at cycle 200 000, in their bands and merged), the cost of a call over the
# cost of a slot. It decides when batches merge, never a result.
CALL_SLOTS = 700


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


def _plan(sizes: list[int], runs: int, seed: int, workers: int) -> list[list[list[tuple[int, int]]]]:
    """Per worker, per band of group sizes, its (robots, seed) runs, largest groups first.

    Run k of the sweep (sizes in order, ``runs`` each) has seed ``seed + k``. Each band's runs
    are dealt round-robin, so the workers get the same mix of sizes and finish together."""
    items = sorted(((int(n), seed + k) for k, n in enumerate(np.repeat(sizes, runs))), key=lambda i: (-i[0], i[1]))
    bands = [[i for i in items if lo <= i[0] <= hi] for lo, hi in BANDS]
    return [[band[w::workers] for band in bands if band[w::workers]] for w in range(workers)]


def simulate_share(settings: SwarmSettings, bands: list[list[tuple[int, int]]], budget: int,
                   rule: str = "", params: Any = None) -> list[dict]:
    """A share of a sweep's runs: one queue per band, all advancing side by side from the first
    tick, so the long-lived small groups do not wait for the large ones; queues are merged as
    they thin out (:func:`merge_cheap`). Rows in the order of ``bands``. A task of
    :func:`evomas.experiments.pool.run_tasks` (it reports how many of its runs are left). ``rule``:
    ``package.module:NAME`` of the robots' :class:`evomas.agents.swarm.rule.RobotRule` ('': the chapter's),
    with its ``params``."""
    parent = os.getppid()
    robots = {"rule": load_rule(rule), "params": params} if rule else {}
    items = [item for band in bands for item in band]
    out = KernelResult.empty(len(items), max(n for n, _ in items))
    first = np.cumsum([0] + [len(band) for band in bands])
    queues = [RunQueue(settings, [i[1] for i in band], [i[0] for i in band], budget,
                       KernelOptions(width=max(1, ROBOTS_PER_BATCH // max(i[0] for i in band)), **robots), out,
                       np.arange(first[k], first[k + 1])) for k, band in enumerate(bands)]
    tick = 0
    while queues:
        for q in queues:
            q.advance(tick)
        tick += 1
        if tick % MERGE_EVERY == 0:
            queues = merge_cheap(queues)
        if tick % PROGRESS_EVERY == 0:
            if os.getppid() != parent:  # the sweep was killed: do not run on as an orphan
                raise SystemExit(1)
            pool.report(sum(q.left for q in queues))
        queues = [q for q in queues if q.left]
    return [_row(out, k, n, seed, budget) for k, (n, seed) in enumerate(items)]


def merge_cheap(queues: list[RunQueue]) -> list[RunQueue]:
    """The queues with runs left, after merging pairs of them (both with nothing waiting) for
    as long as one batch costs less per cycle than two: ``CALL_SLOTS`` plus the slots of both
    apart, against their runs padded to the wider of the two together. Runs keep their clocks,
    so merging changes when the sweep ends, never its results."""
    live = [q for q in queues if q.left]
    while True:
        gains = [(CALL_SLOTS + a.slots + b.slots - (len(a.batch.active) + len(b.batch.active))
                  * max(a.batch.width, b.batch.width), k, j)
                 for (k, a), (j, b) in combinations(enumerate(live), 2) if not a.waiting and not b.waiting]
        gain, k, j = max(gains, default=(0, 0, 0))
        if gain <= 0:
            return live
        live[k].absorb(live[j])
        live.pop(j)


def _row(out: KernelResult, k: int, robots: int, seed: int, budget: int) -> dict:
    done = bool(out.converged[k] > 0)
    return {"robots": robots, "seed": seed, "cycles": int(out.converged[k]) if done else budget, "converged": done,
            "crossovers": int(out.crossovers[k]), "mutations": int(out.mutations[k])}


def run_sweep(settings: SwarmSettings, sizes: list[int], runs: int, budget: int, seed: int,
              dispatch: pool.Dispatch = pool.LOCAL, rule: RuleProcess | None = None) -> list[dict]:
    """One dict per run: robots, seed, cycles (budget if not converged), converged, counts.

    Run k of the sweep (sizes in order, ``runs`` each) has seed ``seed + k``; its result does
    not depend on ``dispatch``: how many workers, or where the runs go (a Dask cluster,
    :mod:`evomas.experiments.pool`), since each run keeps its own clock in the kernel. The worker
    processes end with the sweep, also when it is interrupted. ``rule``: the robots' rule and
    params (None: the chapter's)."""
    progress, workers, scheduler = dispatch.progress, dispatch.workers, dispatch.scheduler
    cores.prepare(progress)  # compiled once here, not in every worker
    plan = [share for share in _plan(sizes, runs, seed, workers) if share]
    sizes_of = [sum(len(band) for band in share) for share in plan]
    rows: list[dict] = []
    with Progress(TextColumn("figure 4"), BarColumn(), TextColumn("{task.completed}/{task.total} runs done"),
                  TimeElapsedColumn(), disable=not progress) as bar:
        task = bar.add_task("sweep", total=sum(sizes_of))
        left = list(sizes_of)

        def moved(share: int, runs_left: int) -> None:
            left[share] = runs_left
            bar.update(task, completed=sum(sizes_of) - sum(left))
        robots = (rule.rule, rule.params) if rule else ("", None)
        tasks = [(settings, share, budget, *robots) for share in plan]
        for share, share_rows in pool.run_tasks(simulate_share, tasks, scheduler, workers, moved):
            rows += share_rows
            moved(share, 0)
    return sorted(rows, key=lambda r: r["seed"])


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


def survival(rows: list[dict], budget: int, points: int = 101) -> list[dict]:
    """Per group size, the share of runs not yet converged at ``points`` cycle counts from 0 to
    the budget: a run at the budget never leaves it, so the curve shows what the mean hides."""
    out = []
    for n in sorted({r["robots"] for r in rows}):
        done = np.array([r["cycles"] for r in rows if r["robots"] == n and r["converged"]])
        total = sum(r["robots"] == n for r in rows)
        for t in np.linspace(0, budget, points).astype(int):
            out.append({"robots": n, "cycles": int(t), "not_converged": round(1 - (done <= t).sum() / total, 4)})
    return out


def draw_survival(curves: list[dict], path: Path) -> Path:
    """The survival curves of :func:`survival`, one line per group size."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    sizes = sorted({c["robots"] for c in curves})
    colours = plt.get_cmap("viridis")(np.linspace(0, 0.9, len(sizes)))
    for n, colour in zip(sizes, colours, strict=True):
        mine = [c for c in curves if c["robots"] == n]
        ax.step([c["cycles"] for c in mine], [c["not_converged"] for c in mine], where="post", color=colour,
                label=f"{n}" if len(sizes) <= 12 or n in (sizes[0], sizes[-1]) or n % 5 == 0 else None)
    ax.set_xlabel("cycles")
    ax.set_ylabel("share of runs not converged")
    ax.set_ylim(0, 1.02)
    ax.set_title("Runs still going, by group size")
    ax.legend(title="robots", fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def write_outputs(rows: list[dict], stats: list[dict], out: Path, verdict: str, budget: int,
                  stop_rule: str = "together") -> list[Path]:
    plt = pyplot()
    curves = survival(rows, budget)
    paths = [write_csv(out / "figure4_runs.csv", rows), write_csv(out / "figure4.csv", stats), out / "figure4.png",
             write_csv(out / "survival.csv", curves), draw_survival(curves, out / "survival.png")]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    n = [s["robots"] for s in stats]
    ax.errorbar(n, [s["mean"] for s in stats], yerr=[s["std"] for s in stats], fmt="o-", capsize=3, label="mean ± sd")
    ax.plot(n, [s["median"] for s in stats], "s--", alpha=0.6, label="median")
    for st in stats:  # how many runs converged: the others count at the budget (a lower bound)
        ax.annotate(f"{st['converged']}/{st['runs']}", (st["robots"], st["mean"]), textcoords="offset points",
                    xytext=(4, 6), fontsize=7)
    ax.set_xlabel("number of robots")
    ax.set_ylabel("convergence time (cycles)")
    ax.set_title(f"Convergence time versus number of robots (chapter figure 4; stop rule: {stop_rule})")
    ax.legend()
    fig.text(0.01, 0.01, "\n".join(textwrap.wrap(verdict, 130)), fontsize=7)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    fig.savefig(paths[2], dpi=120)
    plt.close(fig)
    return paths


def run(ns: argparse.Namespace) -> int:
    arena = replace(ArenaParams(n_obstacles=ns.obstacles, ir_loss=ns.ir_loss, ir_delay=ns.ir_delay), **dict(ns.arena))
    with usage_errors():
        settings = overrides.apply(SwarmSettings(arena=arena, arena_seed=ns.arena_seed, stop_rule=ns.stop_rule),
                                   {path: v for path, v in ns.changes if not path.startswith("rule.")})
        rule = rule_process(ns) if ns.rule else None
        start = time.monotonic()
        rows = run_sweep(settings, ns.robots, ns.runs, ns.budget, ns.seed,
                         pool.Dispatch(ns.workers, ns.scheduler, ns.progress), rule)
    stats = per_size(rows)
    ok, verdict = shape_holds(stats)
    paths = write_outputs(rows, stats, ns.out, verdict, ns.budget, settings.stop_rule)
    wall = time.monotonic() - start
    for s in stats:
        print(f"  {s['robots']:3d} robots: {s['converged']}/{s['runs']} converged, mean {s['mean']:9.0f} "
              f"sd {s['std']:8.0f} median {s['median']:9.0f} cycles")
    steps = sum(r["robots"] * r["cycles"] for r in rows)
    print(f"{verdict}\nwall time {wall:.0f} s ({steps / 1e6:.0f} M robot-steps, {steps / wall / 1e6:.2f} M/s "
          f"over {ns.workers} workers); wrote {', '.join(map(str, paths))}")
    return 0


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="figure 4: convergence time versus number of robots (batch kernel)")
    p.add_argument("--robots", type=size_range, default=list(range(1, 31)), metavar="LO-HI",
                   help='group sizes: LO-HI, N or a comma list (default 1-30)')
    p.add_argument("--runs", type=positive_int, default=20, help='seeded runs per group size')
    p.add_argument("--budget", type=positive_int, default=300_000, help="cycle budget per run")
    p.add_argument("--seed", type=int, default=1000, help='seed of the first run (run k has seed + k)')
    p.add_argument("--obstacles", type=int, default=ArenaParams.n_obstacles, choices=range(0, 31), metavar="K",
                   help='circular obstacles in the arena')
    p.add_argument("--arena-seed", type=int, default=0, help="seed of the obstacles' layout")
    p.add_argument("--ir-loss", type=probability, default=0.0,
                   help="probability that one IR message is lost on its link (keyed by the seed)")
    p.add_argument("--ir-delay", type=int, default=0, choices=range(0, 101), metavar="CYCLES",
                   help="every IR message arrives CYCLES cycles later than the next one (a slow relay)")
    add_arena_settings(p)
    add_stop_rule(p)
    overrides.add_set_option(p)
    p.add_argument("--rule", type=rule_ref, metavar="PACKAGE.MODULE:NAME",
                   help="the robots' rule, a RobotRule of an installed package (default: the chapter's GA); "
                        "its settings as --set rule.<field>=V")
    p.add_argument("--out", type=Path, default=Path("results/sweep"), help='folder of figure4.png and the CSVs')
    add_pool_options(p, "kernel processes, or the tasks the runs are dealt into with --scheduler")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True,
                   help='show a progress bar (default: on)')
    p.set_defaults(func=run, field_options=())  # the rule is named at parse time: its settings by --set
