"""``evomas planar``: the 3R planar robot of the chapter's figures 9 and 10, three joint processes.

Three coefficient settings (section 4.3), each a run of three joint actors plus a world:
``A3 > A2 > A1`` = (0.1, 0.4, 1.0), the last link does most of the motion; ``A1 = A2`` =
(0.5, 0.5, 1.0); ``all equal`` = (1, 1, 1), with the large step the hand first moves away from
the target, then comes back. Unit links, start (0, 0.5, 0.5) rad, target (2, 1), K_s = 20 /s
at 5 ms (a step of about 0.1 rad per unit gradient: "large"), reached within 1 cm. Writes
``figure10.png`` (arm every few cycles, hand path, target) and ``figure10.csv`` (per setting:
cycles, hand path length, how far the hand moved away, each joint's share of the motion).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from evomas.agents.humanoid.coefficients import Coefficients
from evomas.agents.humanoid.joint_rule import ReachParams
from evomas.agents.humanoid.joint_tree import BodySpec
from evomas.experiments.humanoid.humanoid_cli import add_body_options, body_world, point, print_summary, run_body
from evomas.experiments.outputs import pyplot, write_csv
from evomas.world.humanoid.reach import TargetPath, planar_measure

SETTINGS = {"A3 > A2 > A1": (0.1, 0.4, 1.0), "A1 = A2": (0.5, 0.5, 1.0), "all equal": (1.0, 1.0, 1.0)}
LENGTHS = (1.0, 1.0, 1.0)
START = (0.0, 0.5, 0.5)


def measures(q: np.ndarray, target: np.ndarray) -> dict:
    """Figures of one traced run ``q (T+1, 3)``."""
    hand = planar_measure(LENGTHS, q).hand
    distance = np.linalg.norm(hand - target, axis=1)
    motion = np.abs(np.diff(q, axis=0)).sum(axis=0)
    return {"path_length": float(np.linalg.norm(np.diff(hand, axis=0), axis=1).sum()),
            "moved_away": float(max(0.0, distance.max() - distance[0])),
            **{f"share_A{i + 1}": float(m / motion.sum()) for i, m in enumerate(motion)}}


def draw(traces: dict[str, np.ndarray], target: np.ndarray, path: Path) -> Path:
    plt = pyplot()
    fig, axes = plt.subplots(1, len(traces), figsize=(4.2 * len(traces), 4.2))
    for ax, (label, q) in zip(axes, traces.items(), strict=True):
        m = planar_measure(LENGTHS, q)
        every = max(1, len(q) // 12)
        for t in range(0, len(q), every):
            pts = np.vstack([m.joints[t], m.hand[t]])
            ax.plot(pts[:, 0], pts[:, 1], "-o", color="tab:blue", alpha=0.15 + 0.85 * t / len(q), ms=3)
        ax.plot(m.hand[:, 0], m.hand[:, 1], color="tab:orange", lw=1.5, label="hand")
        ax.plot(*target[:2], "r*", ms=12, label="target")
        ax.set_title(f"{label}: {SETTINGS[label]}")
        ax.set_aspect("equal")
        ax.set_xlim(-1, 3.2)
        ax.set_ylim(-1, 3.2)
    axes[0].legend(loc="lower left", fontsize=7)
    fig.suptitle("3R planar robot, three coefficient settings (chapter figure 10)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run(ns: argparse.Namespace) -> int:
    spec = BodySpec("planar", LENGTHS)
    agents = ("A1", "A2", "A3")
    target = np.asarray(ns.target, float)
    traces, rows = {}, []
    with tempfile.TemporaryDirectory() as tmp:
        for label, alphas in SETTINGS.items():
            coeffs = Coefficients(agents, np.array(alphas), np.array(alphas))
            trace = Path(tmp) / "trace.npz"
            world = body_world(ns, spec, ReachParams(ns.speed, ns.threshold, max_speed=100.0),
                               TargetPath("fixed", tuple(ns.target)), q0=START, trace_path=str(trace))
            result = run_body("planar", coeffs, world, ns)
            print(f"[{label}]", end=" ")
            print_summary(result, TargetPath("fixed", tuple(ns.target)))
            traces[label] = np.load(trace)["q"]
            rows.append({"setting": label, "alphas": " ".join(map(str, alphas)),
                         "cycles": result.summary["reached_at"] or -1, **measures(traces[label], target)})
    ns.out.mkdir(parents=True, exist_ok=True)
    paths = [write_csv(ns.out / "figure10.csv", rows), draw(traces, target, ns.out / "figure10.png")]
    for r in rows:
        shares = "/".join(f"{r[f'share_A{i}']:.2f}" for i in (1, 2, 3))
        print(f"  {r['setting']:13s} cycles {r['cycles']:4d}  hand path {r['path_length']:.2f}  moved away "
              f"{r['moved_away']:.2f}  motion shares A1/A2/A3 {shares}")
    print(f"wrote {', '.join(map(str, paths))}")
    return 0


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("planar", help="figure 10: the 3R planar robot, three joint processes, three settings")
    p.add_argument("--target", type=point, default=(2.0, 1.0, 0.0), metavar="X,Y,Z",
                   help="target of the hand (m, the arm's plane; z ignored)")
    p.add_argument("--out", type=Path, default=Path("results/planar"), help='folder of figure10.png and figure10.csv')
    add_body_options(p, 1000)
    p.set_defaults(func=run, speed=20.0)
