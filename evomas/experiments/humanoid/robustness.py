"""``evomas humanoid failures`` and ``evomas humanoid compare`` (chapter section 4.6), on the kernel.

failures: for each coefficient set (uniform, then every ``--params`` file), the share of the
targets reached with 0, 1, 2 and 3 locked actuators, the locked joints drawn at random among
the 22 agents (``--draws`` draws per count, counter-based on ``--seed``). Writes
``failures.csv`` and ``failures.png``.

compare: for each set, on the targets: reach rate, cycles to reach (mean over the reached),
hand path (m), energy (eq. 7, J), the largest COM excursion from the footprint's centre (m),
the smallest COM margin (m) and the hand's mean squared jerk (m^2/s^6, third differences of
the hand's position per 5 ms cycle): the chapter finds the energy fitness the smoothest; and
the three fitnesses of :mod:`evomas.experiments.humanoid.evolve` (penalties included).
Writes ``compare.csv``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from evomas.agents import rng
from evomas.agents.humanoid.coefficients import Coefficients, load
from evomas.experiments.args import positive_int, usage_errors
from evomas.experiments.humanoid.evolve import TARGET_SETS, failed_mask, targets
from evomas.experiments.humanoid.humanoid_kernel import Humanoid, RolloutOptions, rollout
from evomas.experiments.outputs import pyplot, write_csv
from evomas.world.humanoid.fitness import CHAPTER


def coefficient_sets(files: list[Path], agents: tuple[str, ...]) -> dict[str, Coefficients]:
    """Uniform coefficients, then those of every file (ValueError for a file that does not fit)."""
    return {"uniform": Coefficients.uniform(agents), **{f.stem: load(f, agents) for f in files}}


def failure_masks(seed: int, count: int, draws: int, agents: int) -> np.ndarray:
    """(draws, agents) bool: ``count`` distinct locked joints per draw."""
    keys = rng.uniform(seed, np.arange(draws)[:, None], count, rng.Purpose.FAILURES, np.arange(agents)[None, :])
    order = np.argsort(keys, axis=1, kind="stable")[:, :count]
    masks = np.zeros((draws, agents), bool)
    np.put_along_axis(masks, order, True, axis=1)
    return masks


def failures(h: Humanoid, sets: dict[str, Coefficients], points: np.ndarray, counts: list[int], draws: int,
             seed: int, budget: int) -> list[dict]:
    a, t = len(h.tree.agents), len(points)
    rows = []
    for name, c in sets.items():
        for count in counts:
            masks = failure_masks(seed, count, draws if count else 1, a)
            held = np.repeat(masks, t, axis=0)
            n = len(held)
            out = rollout(h, h.start(n), np.tile(points, (len(masks), 1)), np.tile(c.alpha_target, (n, 1)),
                          np.tile(c.alpha_com, (n, 1)), budget, RolloutOptions(held=held))
            share = (out.totals.reached_at >= 0).reshape(len(masks), t).mean(axis=1)
            rows.append({"coefficients": name, "failed_joints": count, "draws": len(masks),
                         "reached_share": float(share.mean()), "worst_draw": float(share.min()),
                         "best_draw": float(share.max()), "falls": int((out.totals.margin < 0).sum())})
    return rows


def jerk(hand: np.ndarray, dt: float) -> np.ndarray:
    """(B,) mean squared jerk (m^2/s^6) of hand trajectories ``(T+1, B, 3)``."""
    third = np.diff(hand, n=3, axis=0) / dt**3
    return (third ** 2).sum(axis=2).mean(axis=0)


def compare(h: Humanoid, sets: dict[str, Coefficients], points: np.ndarray, budget: int,
            held: np.ndarray | None = None) -> list[dict]:
    rows, t = [], len(points)
    held = None if held is None else np.broadcast_to(held, (t, len(held)))
    for name, c in sets.items():
        out = rollout(h, h.start(t), points, np.tile(c.alpha_target, (t, 1)), np.tile(c.alpha_com, (t, 1)), budget,
                      RolloutOptions(held=held, trace=True))
        m = out.totals
        reached = m.reached_at >= 0
        rows.append({"coefficients": name, "reach_rate": float(reached.mean()),
                     "cycles": float(m.reached_at[reached].mean()) if reached.any() else float("nan"),
                     "path_m": float(m.path.mean()), "energy_J": float(m.energy.mean()),
                     "com_excursion_m": float(m.excursion.max()), "com_margin_m": float(m.margin.min()),
                     "jerk": float(jerk(out.hand, h.dt).mean()),
                     **{f"F_{f.name}": float(f.of(m, budget).mean()) for f in CHAPTER.values()}})
    return rows


def draw_failures(rows: list[dict], path: Path) -> Path:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    names = list(dict.fromkeys(r["coefficients"] for r in rows))
    width = 0.8 / len(names)
    for i, name in enumerate(names):
        mine = [r for r in rows if r["coefficients"] == name]
        x = np.array([r["failed_joints"] for r in mine]) + (i - (len(names) - 1) / 2) * width
        share = np.array([r["reached_share"] for r in mine])
        err = [share - [r["worst_draw"] for r in mine], [r["best_draw"] for r in mine] - share]
        ax.bar(x, share, width, yerr=err, capsize=3, label=name)
    ax.set_xlabel("locked joints (random)")
    ax.set_ylabel("share of targets reached")
    ax.set_ylim(0, 1.05)
    ax.set_title("Robustness to actuator failures (chapter section 4.6)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _print(rows: list[dict]) -> None:
    keys = list(rows[0])
    print("  ".join(f"{k:>15s}" for k in keys))
    for r in rows:
        print("  ".join(f"{v:15.4g}" if isinstance(v, float) else f"{v!s:>15s}" for v in r.values()))


def run_failures(ns: argparse.Namespace) -> int:
    h = Humanoid()
    with usage_errors():
        sets = coefficient_sets(ns.params, h.tree.agents)
    rows = failures(h, sets, targets(ns.targets, ns.seed), [0, 1, 2, 3], ns.draws, ns.seed, ns.cycles)
    _print(rows)
    paths = [write_csv(ns.out / "failures.csv", rows), draw_failures(rows, ns.out / "failures.png")]
    print(f"wrote {', '.join(map(str, paths))}")
    return 0


def run_compare(ns: argparse.Namespace) -> int:
    h = Humanoid()
    with usage_errors():
        sets, held = coefficient_sets(ns.params, h.tree.agents), failed_mask(ns.fail, h.tree)
    rows = compare(h, sets, targets(ns.targets, ns.seed), ns.cycles, held)
    _print(rows)
    print(f"wrote {write_csv(ns.out / 'compare.csv', rows)}")
    return 0


def add_parsers(verbs: argparse._SubParsersAction) -> None:
    for verb, func, text in (("failures", run_failures, "share of targets reached with 0-3 locked joints"),
                             ("compare", run_compare, "evolved against uniform coefficients on the targets")):
        p = verbs.add_parser(verb, help=text)
        p.add_argument("--params", type=Path, nargs="*", default=[], help="coefficients files to test")
        p.add_argument("--targets", choices=TARGET_SETS, default="grid18", help="the 18-point grid or 7 random points")
        p.add_argument("--cycles", type=positive_int, default=500, help="step budget per target")
        p.add_argument("--seed", type=int, default=1, help="seed of the random targets and failure draws")
        p.add_argument("--out", type=Path, default=Path("results/robustness"), help="folder of the CSV and PNG")
        if verb == "failures":
            p.add_argument("--draws", type=positive_int, default=10, help="random failure draws per count")
        else:
            p.add_argument("--fail", metavar="JOINT[,JOINT...]", help="lock these actuators")
        p.set_defaults(func=func)
