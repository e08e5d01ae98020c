"""The ``evomas humanoid evolve`` command: progress bar, figure 12 (CSV and PNG), best coefficients.

Writes, ``<fitness>`` being the fitness's name, ``<out>/evolve_<fitness>.csv`` (per
generation: mean, best, the best's share of targets reached), ``<out>/evolve_<fitness>.png``
(average and best fitness per generation, like the chapter's figure 12) and
``<out>/best_<fitness>.json``, a coefficients file that ``evomas humanoid reach --params`` and
the joint actors load. The same seed gives the same evolution (counter-based draws; the split
over worker processes does not change any number).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from evomas.agents.humanoid.coefficients import Coefficients
from evomas.experiments.args import add_scheduler, positive_int, usage_errors
from evomas.experiments.humanoid.evolve import TARGET_SETS, EvolveSettings, evolve
from evomas.experiments.humanoid.humanoid_kernel import Humanoid
from evomas.experiments.outputs import pyplot, write_csv
from evomas.world.humanoid.fitness import CHAPTER, fitness_named


def settings_from(ns: argparse.Namespace) -> EvolveSettings:
    """The evolution the options ask for; a refused setting is the CLI's one-line error."""
    with usage_errors():
        return EvolveSettings(ns.fitness, ns.population, ns.generations, ns.cycles, ns.targets, ns.mutation, ns.elite,
                              ns.seed, ns.workers, ns.fail or "", ns.scheduler or "")


def fitness_ref(text: str) -> str:
    """argparse type of ``--fitness``: a name :func:`evomas.world.humanoid.fitness.fitness_named` knows."""
    try:
        fitness_named(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None
    return text


def draw(history: list[dict], fitness: str, path: Path) -> Path:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    gens = [r["generation"] for r in history]
    ax.plot(gens, [r["mean"] for r in history], "o-", label="population average")
    ax.plot(gens, [r["best"] for r in history], "s-", label="best individual")
    ax.set_xlabel("generation")
    ax.set_ylabel(f"fitness ({fitness}, {fitness_named(fitness).unit}, minimised, penalties included)")
    ax.set_title(f"Evolution of the fitness ({fitness}), chapter figure 12")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def run(ns: argparse.Namespace) -> int:
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
               TextColumn("{task.fields[note]}"))
    settings = settings_from(ns)
    start = time.monotonic()
    with Progress(*columns, disable=not ns.progress) as bar:
        task = bar.add_task(f"evolve ({ns.fitness})", total=ns.generations, note="")

        def tick(row: dict) -> None:
            bar.update(task, advance=1, note=f"best {row['best']:.1f} mean {row['mean']:.1f}")

        with usage_errors():  # a scheduler that does not answer
            history, best, best_f = evolve(settings, tick)
    ns.out.mkdir(parents=True, exist_ok=True)
    agents = Humanoid().tree.agents
    info = {"fitness": ns.fitness, "failed": ns.fail or "", "seed": ns.seed, "population": ns.population,
            "generations": ns.generations, "best_fitness": best_f, "targets": ns.targets}
    a = len(agents)
    name = fitness_named(ns.fitness).name
    coeffs = Coefficients(agents, best[:a], best[a:], info).save(ns.out / f"best_{name}.json")
    paths = [write_csv(ns.out / f"evolve_{name}.csv", history),
             draw(history, ns.fitness, ns.out / f"evolve_{name}.png"), coeffs]
    first, last = history[0], history[-1]
    wall = time.monotonic() - start
    print(f"fitness {ns.fitness}: best {first['best']:.1f} -> {last['best']:.1f} (best ever {best_f:.1f}), "
          f"mean {first['mean']:.1f} -> {last['mean']:.1f} over {ns.generations} generations; "
          f"the last best reaches {100 * last['best_reached']:.0f} % of the targets")
    print(f"wall time {wall:.0f} s ({np.median([r['seconds'] for r in history]):.1f} s per generation, median); "
          f"wrote {', '.join(map(str, paths))}")
    return 0


def add_parser(verbs: argparse._SubParsersAction) -> None:
    e = verbs.add_parser("evolve", help="evolve the 44 coefficients (figure 12)")
    e.add_argument("--fitness", type=fitness_ref, default="time", metavar="|".join(CHAPTER) + "|MODULE:NAME",
                   help="what is minimised: cycles to reach, hand path or eq. 7 energy, or a package's "
                        "evomas.ReachFitness")
    e.add_argument("--population", type=positive_int, default=40, help='individuals per generation')
    e.add_argument("--generations", type=positive_int, default=50, help='generations to evolve')
    e.add_argument("--cycles", type=positive_int, default=500, help="step budget per target")
    e.add_argument("--targets", choices=TARGET_SETS, default="grid18", help="the 18-point grid or 7 random points")
    e.add_argument("--mutation", type=float, default=0.1, help="share of the population mutated")
    e.add_argument("--elite", type=int, default=0, help="best individuals kept unchanged (0: the chapter)")
    e.add_argument("--seed", type=int, default=1, help='seed of every draw of the GA')
    e.add_argument("--workers", type=positive_int, default=2,
                   help="evaluation processes (tasks per generation with --scheduler)")
    add_scheduler(e)
    e.add_argument("--fail", metavar="JOINT[,JOINT...]", help="lock these actuators while evolving")
    e.add_argument("--out", type=Path, default=Path("results/evolve"),
                   help='folder of the CSV, PNG and best coefficients')
    e.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True,
                   help='show a progress bar (default: on)')
    e.set_defaults(func=run)
