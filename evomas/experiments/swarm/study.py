"""``evomas study``: parameter studies of the swarm, each point a figure 4 sweep.

A study names settings (:mod:`evomas.experiments.overrides` paths; with ``--rule``, the rule's as
``rule.<field>``) and their values, draws its points as a grid, a seeded random sample or a
Latin hypercube, and runs at each point the batch kernel's sweep over the chosen group sizes
(:func:`evomas.experiments.swarm.sweep.simulate_share`): the same seeds at every point, so points differ
only by their settings.

Each point is stored on its own, when all its runs are done, as ``points/<key>.json`` under the
study's folder: ``key`` is a hash of everything that decides its runs (the full settings, sizes,
runs, budget and first seed). The file also records a digest of the compiled cores' sources;
a study that finds points stored by other sources says so (they are kept: a changed comment
changes the digest too, so a new ``--out`` is the way to compute them again). A file is written to a
temporary name and renamed, so a point on disk is always whole; an interrupted study run again
runs only the points it lacks, and a point already stored is never run again. The outputs
(``study_runs.csv``, ``study.csv``, ``study_sizes.csv``, ``study.png``) are written from the
stored points.

A point's score is the criterion the study was stated with (:func:`score`): first the runs at
the budget among groups of at least ``--judge-from`` robots (fewest wins), then the mean over
the group sizes of each size's mean convergence time (runs at the budget counted at the budget).
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import itertools
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from evomas.agents.swarm.rule import load_rule
from evomas.bus.settings import to_params
from evomas.experiments import cores, overrides, pool
from evomas.experiments.args import add_pool_options, positive_int, usage_errors
from evomas.experiments.outputs import pyplot, write_csv, write_json
from evomas.experiments.swarm.swarm_cli import rule_process, rule_ref
from evomas.experiments.swarm.sweep import _plan, simulate_share, size_range
from evomas.world.swarm.swarm_world import SwarmSettings


@dataclass(frozen=True)
class Axis:
    """One setting of a study: discrete ``values`` (as written), or a range ``lo..hi`` sampled
    uniformly (``log``: uniformly in its logarithm)."""

    path: str
    values: tuple[str, ...] = ()
    lo: float = 0.0
    hi: float = 0.0
    log: bool = False

    @classmethod
    def parse(cls, text: str) -> Axis:
        """``PATH=V1,V2,...``, ``PATH=LO..HI`` or ``PATH=LO..HI:log``."""
        path, values = overrides.split(text)
        if len(values) == 1 and ".." in values[0]:
            span, _, scale = values[0].partition(":")
            lo, _, hi = span.partition("..")
            try:
                low, high = float(lo), float(hi)
            except ValueError:
                raise ValueError(f"bad range {values[0]!r} of {path}: expected LO..HI or LO..HI:log") from None
            if scale not in ("", "log") or not low < high or (scale == "log" and low <= 0):
                raise ValueError(f"bad range {values[0]!r} of {path}: expected LO < HI (both > 0 for :log)")
            return cls(path, lo=low, hi=high, log=scale == "log")
        return cls(path, tuple(values))

    def at(self, u: float) -> Any:
        """The value at quantile ``u`` in [0, 1) of this axis."""
        if self.values:
            return self.values[min(int(u * len(self.values)), len(self.values) - 1)]
        if self.log:
            return math.exp(math.log(self.lo) + u * (math.log(self.hi) - math.log(self.lo)))
        return self.lo + u * (self.hi - self.lo)


def sample(axes: list[Axis], how: str, n: int, seed: int) -> list[dict[str, Any]]:
    """The study's points, each ``{path: value}``: ``grid`` (every combination of discrete
    axes, in order), ``random`` (``n`` independent draws) or ``lhs`` (a Latin hypercube of
    ``n``: each axis cut into ``n`` equal strata, each stratum drawn once)."""
    if how == "grid":
        ranged = [a.path for a in axes if not a.values]
        if ranged:
            raise ValueError(f"a grid needs listed values, not ranges ({', '.join(ranged)}): use --sample lhs:N")
        return [dict(zip([a.path for a in axes], combo, strict=True)) for combo in
                itertools.product(*(a.values for a in axes))]
    draw = np.random.default_rng(seed)
    if how == "random":
        u = draw.random((n, len(axes)))
    else:
        u = (np.stack([draw.permutation(n) for _ in axes], axis=1) + draw.random((n, len(axes)))) / n
    return [{a.path: a.at(float(u[i, j])) for j, a in enumerate(axes)} for i in range(n)]


def sampling(text: str) -> tuple[str, int]:
    """argparse type of ``--sample``: ``grid``, ``random:N`` or ``lhs:N``."""
    how, _, count = text.partition(":")
    if how == "grid" and not count:
        return how, 0
    if how in ("random", "lhs") and count.isdigit() and int(count) > 0:
        return how, int(count)
    raise argparse.ArgumentTypeError(f"bad sample {text!r}: expected grid, random:N or lhs:N")


@dataclass(frozen=True)
class Plan:
    """What every point of a study shares: group sizes, runs per size, budget, first seed, and
    the robots' ``rule`` (``package.module:NAME`` of an :class:`evomas.agents.swarm.rule.RobotRule`; '': the
    chapter's), whose params a point may change as ``rule.<field>``."""

    sizes: tuple[int, ...]
    runs: int
    budget: int
    seed: int
    rule: str = ""

    def key(self, settings: SwarmSettings, params: Any = None) -> str:
        """The hash that names a point's file: everything its runs depend on (``params``: the
        rule's, with a rule)."""
        spec = {"settings": to_params(settings), "sizes": list(self.sizes), "runs": self.runs,
                "budget": self.budget, "seed": self.seed}
        if self.rule:
            spec |= {"rule": self.rule, "params": to_params(params)}
        return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:20]

    def point(self, base: SwarmSettings, params: Any, changes: dict[str, Any]) -> tuple[SwarmSettings, Any, dict]:
        """(the settings, the rule's params, the changes typed) of a point: ``rule.<field>``
        changes go to the rule's params, the others to the swarm's settings."""
        mine = {path.removeprefix("rule."): v for path, v in changes.items() if path.startswith("rule.")}
        if mine and not self.rule:
            raise ValueError(f"rule.{next(iter(mine))}: a setting of a rule, and the study has none (--rule)")
        settings = overrides.apply(base, {path: v for path, v in changes.items() if not path.startswith("rule.")})
        params = overrides.apply(params, mine) if mine else params
        typed = {path: overrides.current(params, path[5:]) if path.startswith("rule.") else
                 overrides.current(settings, path) for path in changes}
        return settings, params, typed


def stored(folder: Path, key: str) -> dict | None:
    """The point stored under ``key``, or None."""
    path = folder / "points" / f"{key}.json"
    return json.loads(path.read_text()) if path.is_file() else None


def run_study(base: SwarmSettings, points: list[dict[str, Any]], plan: Plan, folder: Path,
              dispatch: pool.Dispatch = pool.LOCAL, chunks: int = 1, where: pool.Pool | None = None,
              params: Any = None) -> tuple[list[dict], int]:
    """Run the points not yet stored under ``folder``; returns every point of the study as stored
    (``key``, ``changes`` typed, ``settings``, with a rule its ``params``, ``rows``: one dict per
    run) and how many ran now. ``params``: the rule's at every point before its changes
    (default: the rule's defaults).

    Each point's runs are dealt into ``chunks`` tasks (:func:`evomas.experiments.swarm.sweep._plan`), sent to
    local workers or a Dask cluster as ``dispatch`` says (:mod:`evomas.experiments.pool`; ``where``: a pool
    already open);
    results do not depend on either."""
    if plan.rule and params is None:
        params = load_rule(plan.rule).params()
    resolved = []
    for changes in points:
        settings, mine, typed = plan.point(base, params, changes)
        resolved.append((plan.key(settings, mine), typed, (settings, mine)))
    todo = list({key: (key, typed, s) for key, typed, s in resolved if stored(folder, key) is None}.values())
    progress = dispatch.progress
    if todo:
        cores.prepare(progress)
        opened = pool.Pool(dispatch.scheduler, dispatch.workers) if where is None else contextlib.nullcontext(where)
        with opened as tasks:
            _run_points(todo, plan, folder, chunks, tasks, progress)
            if where is None and tasks.summary():
                print(tasks.summary())
    done = [{**stored(folder, key), "changes": typed} for key, typed, _ in resolved]
    other = sum(p.get("cores") != cores.source_digest() for p in done)
    if other:
        print(f"{other} of the {len(done)} points were computed with other sources of the compiled cores "
              f"(kept; a new --out computes them again)")
    return done, len(todo)


def _run_points(todo: list[tuple[str, dict, tuple[SwarmSettings, Any]]], plan: Plan, folder: Path, chunks: int,
                tasks_pool: pool.Pool, progress: bool) -> None:
    tasks, owner = [], []
    for key, _, (settings, params) in todo:
        for share in _plan(list(plan.sizes), plan.runs, plan.seed, chunks):
            if share:
                tasks.append((settings, share, plan.budget, plan.rule, params))
                owner.append(key)
    size = [sum(len(band) for band in task[1]) for task in tasks]
    left, pending = list(size), {key: owner.count(key) for key, _, _ in todo}
    rows: dict[str, list[dict]] = {key: [] for key in pending}
    with Progress(TextColumn("study"), BarColumn(), TextColumn("{task.fields[points]}/{task.fields[of]} points, "
                                                               "{task.completed}/{task.total} runs"),
                  TimeElapsedColumn(), disable=not progress) as bar:
        job = bar.add_task("study", total=sum(size), points=0, of=len(todo))

        def moved(task: int, runs_left: int) -> None:
            left[task] = runs_left
            bar.update(job, completed=sum(size) - sum(left))
        for task, task_rows in tasks_pool.run(simulate_share, tasks, moved):
            key = owner[task]
            rows[key] += task_rows
            pending[key] -= 1
            moved(task, 0)
            if not pending[key]:
                settings, params = next(s for k, _, s in todo if k == key)
                mine = {"params": to_params(params)} if plan.rule else {}
                write_json(folder / "points" / f"{key}.json",
                           {"key": key, "settings": to_params(settings), **mine, "plan": plan.__dict__,
                            "cores": cores.source_digest(), "rows": sorted(rows.pop(key), key=lambda r: r["seed"])})
                bar.update(job, points=len(todo) - len(rows))


def score(point: dict, judge_from: int) -> tuple[int, float]:
    """The study's criterion for one point, smaller is better: runs at the budget among groups of
    at least ``judge_from`` robots, then the mean over group sizes of each size's mean time."""
    rows = point["rows"]
    censored = sum(not r["converged"] for r in rows if r["robots"] >= judge_from)
    means = [np.mean([r["cycles"] for r in rows if r["robots"] == n]) for n in sorted({r["robots"] for r in rows})]
    return censored, float(np.mean(means))


def _quartiles(cycles: list[int]) -> dict[str, float]:
    q1, median, q3 = np.percentile(cycles, [25, 50, 75])
    return {"mean": float(np.mean(cycles)), "median": float(median), "q1": float(q1), "q3": float(q3)}


def summaries(points: list[dict], judge_from: int) -> tuple[list[dict], list[dict], list[dict]]:
    """Rows of ``study_runs.csv`` (one per run), ``study.csv`` (one per point, ranked by
    :func:`score`) and ``study_sizes.csv`` (one per point and group size)."""
    runs, per_point, per_size = [], [], []
    ranked = sorted(points, key=lambda p: score(p, judge_from))
    for rank, point in enumerate(ranked, 1):
        changes, rows = point["changes"], point["rows"]
        censored, mean_of_means = score(point, judge_from)
        runs += [{**changes, "key": point["key"], **r} for r in rows]
        per_point.append({"rank": rank, **changes, "key": point["key"], "runs": len(rows),
                          "censored": sum(not r["converged"] for r in rows), f"censored_from_{judge_from}": censored,
                          "mean_of_size_means": round(mean_of_means, 1),
                          **_quartiles([r["cycles"] for r in rows])})
        for n in sorted({r["robots"] for r in rows}):
            mine = [r for r in rows if r["robots"] == n]
            per_size.append({**changes, "key": point["key"], "robots": n, "runs": len(mine),
                             "converged": sum(r["converged"] for r in mine), **_quartiles([r["cycles"] for r in mine])})
    return runs, per_point, per_size


def draw(per_point: list[dict], axes: list[Axis], judge_from: int, path: Path) -> Path:
    """One panel per setting that varies: each point's mean convergence time against that
    setting's value, coloured by its runs at the budget; the best point ringed."""
    plt = pyplot()
    varied = [a for a in axes if len({p[a.path] for p in per_point}) > 1] or axes[:1]
    fig, panels = plt.subplots(1, len(varied), figsize=(3.6 * len(varied) + 1.2, 3.8), squeeze=False, sharey=True)
    censored = np.array([p[f"censored_from_{judge_from}"] for p in per_point])
    y = [p["mean_of_size_means"] for p in per_point]
    for ax, axis in zip(panels[0], varied, strict=True):
        values = [p[axis.path] for p in per_point]
        numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
        labels = None if numeric else sorted({str(v) for v in values})
        x = np.array(values, float) if numeric else np.array([labels.index(str(v)) for v in values], float)
        dots = ax.scatter(x, y, c=censored, cmap="viridis_r", vmin=0, vmax=max(1, censored.max()), s=22)
        ax.scatter([x[0]], [y[0]], s=160, facecolors="none", edgecolors="red", label="best")
        if numeric and min(x) > 0 and max(x) / min(x) >= 10:
            ax.set_xscale("log")
        if labels is not None:
            ax.set_xticks(range(len(labels)), labels)
        ax.set_xlabel(axis.path)
    panels[0][0].set_ylabel("mean over sizes of mean cycles")
    panels[0][0].legend(fontsize=8)
    fig.colorbar(dots, ax=panels[0].tolist(), label=f"runs at the budget ({judge_from}+ robots)")
    fig.suptitle("Parameter study: convergence time by setting")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def run(ns: argparse.Namespace) -> int:
    with usage_errors():
        axes = [Axis.parse(text) for text in ns.axes]
        base = overrides.apply(SwarmSettings(), {p: v for p, v in ns.changes if not p.startswith("rule.")})
        how, count = ns.sample
        points = sample(axes, how, count, ns.sample_seed)
        rule = rule_process(ns) if ns.rule else None
        plan = Plan(tuple(ns.robots), ns.runs, ns.budget, ns.seed, rule.rule if rule else "")
        start = time.monotonic()
        chunks = ns.chunks or (1 if len(points) >= ns.workers else ns.workers)
        done, ran = run_study(base, points, plan, ns.out, pool.Dispatch(ns.workers, ns.scheduler, ns.progress),
                              chunks, params=rule.params if rule else None)
    runs, per_point, per_size = summaries(done, ns.judge_from)
    paths = [write_csv(ns.out / "study_runs.csv", runs), write_csv(ns.out / "study.csv", per_point),
             write_csv(ns.out / "study_sizes.csv", per_size), draw(per_point, axes, ns.judge_from,
                                                                  ns.out / "study.png")]
    best = per_point[0]
    print(f"{len(done)} points ({ran} run now, {len(done) - ran} stored before) in {time.monotonic() - start:.0f} s; "
          f"best: {', '.join(f'{a.path}={best[a.path]}' for a in axes)} "
          f"({best[f'censored_from_{ns.judge_from}']} runs at the budget from {ns.judge_from} robots, "
          f"mean of size means {best['mean_of_size_means']:.0f} cycles); wrote {', '.join(map(str, paths))}")
    return 0


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("study", help="a parameter study: a figure 4 sweep at each point of a grid or sample")
    p.add_argument("--vary", dest="axes", action="append", required=True, metavar="PATH=VALUES",
                   help="a setting and its values: robot.p_min=1e-4,1e-3 (listed) or robot.p_min=1e-5..1e-2:log "
                        "(a range, for random and lhs samples); repeatable")
    overrides.add_set_option(p)
    p.add_argument("--rule", type=rule_ref, metavar="PACKAGE.MODULE:NAME",
                   help="the robots' rule, a RobotRule of an installed package (default: the chapter's GA); "
                        "its settings vary as rule.<field>=VALUES, are set as --set rule.<field>=V")
    p.add_argument("--sample", type=sampling, default=("grid", 0), metavar="grid|random:N|lhs:N",
                   help="every combination of the listed values, or N points drawn at random or as a Latin "
                        "hypercube (default grid)")
    p.add_argument("--sample-seed", type=int, default=0, help="seed of the random and lhs samples")
    p.add_argument("--robots", type=size_range, default=[2, 4, 8, 16], metavar="SIZES",
                   help="group sizes at each point: LO-HI, N or a comma list (default 2,4,8,16)")
    p.add_argument("--runs", type=positive_int, default=10, help="seeded runs per group size and point")
    p.add_argument("--budget", type=positive_int, default=300_000, help="cycle budget per run")
    p.add_argument("--seed", type=int, default=1000, help="seed of each point's first run (run k has seed + k)")
    p.add_argument("--judge-from", type=positive_int, default=2,
                   help="the criterion counts runs at the budget from this group size up (default 2)")
    p.add_argument("--out", type=Path, default=Path("results/study"),
                   help="the study's folder: points/ (one file per finished point) and the CSVs and PNG")
    p.add_argument("--chunks", type=positive_int, default=0,
                   help="tasks per point (default 1, or --workers when there are fewer points than workers)")
    add_pool_options(p, "local kernel processes (with --scheduler, --chunks sets the tasks per point)")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True,
                   help="show a progress bar (default: on)")
    p.set_defaults(func=run, field_options=())  # the rule is named at parse time: its settings by --set
