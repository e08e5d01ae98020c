"""``evomas medea-compare``: the chapter's GA against mEDEA on the same arena, as the share of
live robots that carry an optimum over cycles (median and quartiles over runs), one panel per
group size; a CSV and a PNG."""

from __future__ import annotations

import argparse
from pathlib import Path

import evomas
import numpy as np
from rich.progress import Progress

from medea.rule import MEDEA, MedeaParams

RULES = {"chapter GA": (evomas.CHAPTER_RULE, None), "mEDEA": (MEDEA, MedeaParams())}


def shares(robots: list[int], runs: int, ticks: int, every: int, seed: int) -> dict[tuple[str, int], np.ndarray]:
    """(rule, group size) -> ``(ticks // every, runs)`` shares, runs of seeds ``seed ...``."""
    out, seeds = {}, list(range(seed, seed + runs))
    with Progress() as bar:
        task = bar.add_task("GA vs mEDEA", total=ticks * len(robots) * len(RULES))
        for n in robots:
            for label, (rule, params) in RULES.items():
                options = evomas.KernelOptions(rule, params, on_tick=lambda *_: bar.advance(task))
                out[label, n] = evomas.optimal_share(evomas.SwarmSettings(), seeds, n, ticks, every, options)
    return out


def rows(found: dict[tuple[str, int], np.ndarray], every: int) -> list[dict]:
    """One CSV row per (rule, group size, cycle): median and quartiles of the share."""
    return [{"rule": label, "robots": n, "cycle": (i + 1) * every, "median": q[1], "q25": q[0], "q75": q[2]}
            for (label, n), share in found.items()
            for i, q in enumerate(np.quantile(share, [0.25, 0.5, 0.75], axis=1).T)]


def draw(table: list[dict], runs: int, path: Path) -> None:
    """The figure of :func:`rows`' table: one panel per group size, a median line and a
    quartile band per rule."""
    plt = evomas.pyplot()
    sizes = sorted({int(r["robots"]) for r in table})
    fig, axes = plt.subplots(1, len(sizes), figsize=(4.2 * len(sizes), 3.6), sharey=True, squeeze=False)
    for ax, n in zip(axes[0], sizes, strict=True):
        for label in RULES:
            mine = [r for r in table if r["rule"] == label and int(r["robots"]) == n]
            cycles = np.array([float(r["cycle"]) for r in mine]) / 1000
            ax.plot(cycles, [float(r["median"]) for r in mine], label=label)
            ax.fill_between(cycles, [float(r["q25"]) for r in mine], [float(r["q75"]) for r in mine], alpha=0.25)
        ax.set(title=f"{n} robots", xlabel="thousands of cycles", ylim=(-0.02, 1.02))
    axes[0, 0].set_ylabel(f"share of live robots on an optimum\n(median, quartiles of {runs} runs)")
    axes[0, 0].legend(loc="upper left")
    fig.tight_layout()
    with evomas.replacing(path) as scratch:
        fig.savefig(scratch, format="png", dpi=110)
    plt.close(fig)


def run(ns: argparse.Namespace) -> int:
    found = shares(ns.robots, ns.runs, ns.ticks, ns.every, ns.seed)
    table = rows(found, ns.every)
    evomas.write_csv(ns.out / "medea_compare.csv", table)
    draw(table, ns.runs, ns.out / "medea_compare.png")
    for (label, n), share in found.items():
        print(f"{label:10s} {n:3d} robots: median share {np.median(share[-1]):.2f} after {ns.ticks} cycles")
    print(f"wrote {ns.out / 'medea_compare.csv'} and {ns.out / 'medea_compare.png'}")
    return 0


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("medea-compare", help="the chapter's GA against mEDEA: share of robots on an optimum")
    p.add_argument("--robots", type=int, nargs="+", default=[4, 10, 30], help="group sizes (default 4 10 30)")
    p.add_argument("--runs", type=int, default=20, help="runs per rule and group size (default 20)")
    p.add_argument("--ticks", type=int, default=40_000, help="cycles per run (default 40000)")
    p.add_argument("--every", type=int, default=500, help="cycles between two samples (default 500)")
    p.add_argument("--seed", type=int, default=1, help="the first run's seed (run k: seed + k)")
    p.add_argument("--out", type=Path, default=Path("recordings/medea-compare"), help="folder of the CSV and PNG")
    p.set_defaults(func=run)
