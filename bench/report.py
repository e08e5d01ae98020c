"""Write ``docs/benchmarks.md``: every bench of this folder run on this machine, on one page.

    python bench/report.py                  # runs every bench (about 20 minutes here), then writes the page
    python bench/report.py --from DIR       # reads DIR/<bench>.json (each bench's JSON line) instead
    python bench/report.py --only bench_launch   # runs that bench again, the others' lines kept

The page gives the machine (cores, CPU model, load, versions), the commit and the date, then per
figure its median and spread over the bench's repeats, the baseline measured in the same run
and the ratio to it, the command that measures it and what the figure means. The JSON lines
of a run are kept in ``--save`` (default ``results/bench/``), so a page can be written again
without measuring again. Nothing of yours should run meanwhile: the page says which other
evomas processes were running when it started.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import time
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
# Each bench and the arguments the page is measured with.
BENCHES = {
    "bench_bus": ["--bound"],
    "bench_actors": ["--bound", "--no-stages"],
    "bench_swarm": ["--bound"],
    "bench_humanoid": ["--bound"],
    "bench_evolve": [],
    "bench_study": [],
    "bench_launch": [],
}


@dataclass(frozen=True)
class Figure:
    """One line of the page: ``key`` of ``bench``'s JSON, and ``baseline``, the key (or a
    constant) it is judged against, measured in the same run; the page's ratio is figure over
    baseline."""

    bench: str
    key: str
    unit: str
    meaning: str
    baseline: str | float | None = None
    baseline_meaning: str = ""


FIGURES = (
    Figure("bench_bus", "rtt_us", "us", "round trip between two actors (asyncio shell, strict codec)", "raw_rtt_us",
           "bare zenoh-python ping-pong, same router"),
    Figure("bench_bus", "rtt_p99_us", "us", "its 99th percentile", "raw_rtt_p99_us", "bare zenoh-python's p99"),
    Figure("bench_bus", "bound_rtt_us", "us", "the actors' round trip with the codec removed", "raw_rtt_us",
           "bare zenoh-python"),
    Figure("bench_bus", "msgs_per_s", "msg/s", "one-way messages per second, actor to actor"),
    Figure("bench_actors", "cpu_ms_per_tick_robot", "ms", "a robot's CPU per lockstep tick (4 robots)",
           "bare_loaded_cpu_us_per_msg", "a bare echo's CPU per message, same router and load"),
    Figure("bench_actors", "bound_cpu_ms_per_tick_robot", "ms", "the same with the rule and codec removed",
           "bare_loaded_cpu_us_per_msg", "the bare echo"),
    Figure("bench_actors", "cpu_ms_per_tick_world", "ms", "the world's CPU per tick (4 robots)"),
    Figure("bench_actors", "cpu_ms_per_tick_router", "ms", "the router's CPU per tick (4 robots)"),
    Figure("bench_swarm", "realtime_factor_4", "x", "4 robot processes in lockstep, against real time (15 ms cycles)",
           1.0, "real time"),
    Figure("bench_swarm", "realtime_factor_32", "x", "32 robot processes in lockstep, against real time",
           "bound_realtime_factor_32", "the same with the robots' rule and codec removed"),
    Figure("bench_swarm", "late_fraction_16", "", "late actions, realtime clock at 15 ms, 16 robots",
           "bound_late_fraction_16", "the same with the robots' rule and codec removed"),
    Figure("bench_swarm", "late_fraction_32", "", "late actions, realtime clock at 15 ms, 32 robots",
           "bound_late_fraction_32", "the same, rule and codec removed"),
    Figure("bench_swarm", "launch_s_4", "s", "launch to the first tick, 4 robots"),
    Figure("bench_swarm", "kernel_robot_steps_per_s", "steps/s", "batch kernel, 500 runs x 10 robots",
           "mesa_robot_steps_per_s", "Mesa, the same arena and 10 robots"),
    Figure("bench_swarm", "kernel_robot_steps_per_s_30", "steps/s", "batch kernel, 100 runs x 30 robots"),
    Figure("bench_swarm", "kernel_call_ms", "ms", "one kernel cycle of a single 2-robot run (the fixed cost)"),
    Figure("bench_humanoid", "actor_cycles_per_s", "cycles/s", "22 joint processes in lockstep (Python waves)",
           "bound_cycles_per_s", "the same 22 processes with the rule and decoder removed"),
    Figure("bench_humanoid", "compiled_cycles_per_s", "cycles/s", "the same with --compiled-joints",
           "bound_cycles_per_s", "the bound above"),
    Figure("bench_humanoid", "launch_s_22", "s", "launch to the first tick, 22 joints", "launch_s_22_compiled",
           "with --compiled-joints"),
    Figure("bench_humanoid", "hop_us", "us", "one actor hop (half a lockstep tick with one echo actor)"),
    Figure("bench_humanoid", "kernel_us_per_robot_cycle", "us", "batch kernel, per body and cycle (1000 bodies)"),
    Figure("bench_humanoid", "agent_cycle_ms", "ms", "one body cycle computed agent by agent", 0.68,
           "the chapter's Matlab simulator"),
    Figure("bench_launch", "launch_s_4", "s", "the command's start to the first tick, 4 robots, warm parent up",
           "launch_s_4_fresh", "the same with --spawn fresh"),
    Figure("bench_launch", "launch_s_4_cold", "s", "the same when the run starts the warm parent", "launch_s_4_fresh",
           "--spawn fresh"),
    Figure("bench_launch", "launch_s_22_compiled", "s", "the command's start to the first tick, 22 compiled joints",
           "launch_s_22_compiled_fresh", "the same with --spawn fresh"),
    Figure("bench_launch", "restart_hold_ms", "ms", "the world's hold per restart of a killed robot (median of 20+)",
           "floor_ms", "a fork of the warm parent to its first message through the router"),
    Figure("bench_launch", "restart_hold_ms", "ms", "the same", "restart_hold_ms_fresh", "with --spawn fresh"),
    Figure("bench_launch", "pss_mb_32", "MB", "memory (PSS) of a 32-robot run, warm parent and spare included",
           "pss_mb_32_fresh", "the same with --spawn fresh"),
    Figure("bench_evolve", "generation_s", "s", "one GA generation, 40 x 18 targets x 500 cycles, 2 workers",
           "single_worker_s", "the same in one process"),
    Figure("bench_study", "dask_s", "s", "a 100-point study on a loopback Dask cluster, one of its two workers "
           "killed a third of the way", "local_s", "the same study in two local processes"),
    Figure("bench_study", "lost", "points", "points lost by the Dask study (stored once each: 0)"),
    Figure("bench_study", "tasks_run", "tasks", "tasks completed on the cluster (a killed worker's task runs again, "
           "and completes once)", "points", "the study's points"),
)


def measure(save: Path, only: list[str] | None = None) -> None:
    """Run every bench in turn (or those ``only`` names), keeping each one's last line as
    ``save/<bench>.json``, and the state of the machine and the commit before the first as
    ``save/run.json`` (for a bench run alone, as ``save/<bench>.run.json``: its section says so)."""
    save.mkdir(parents=True, exist_ok=True)
    state = json.dumps({"commit": commit(), "machine": machine(), "busy": others_running(), "when": time.time()})
    if only is None:
        (save / "run.json").write_text(state)
        for alone in save.glob("*.run.json"):
            alone.unlink()
    for bench in only or []:
        (save / f"{bench}.run.json").write_text(state)
    for bench, args in [(b, a) for b, a in BENCHES.items() if only is None or b in only]:
        print(f"running {bench} {' '.join(args)}", file=sys.stderr, flush=True)
        out = subprocess.run([sys.executable, str(HERE / f"{bench}.py"), *args], capture_output=True, text=True,
                             check=True, cwd=ROOT)
        (save / f"{bench}.json").write_text(out.stdout.strip().splitlines()[-1] + "\n")


def others_running() -> list[str]:
    """Command lines of other evomas processes now (anything that would skew a benchmark)."""
    mine, found = os.getpid(), []
    for proc in Path("/proc").glob("[0-9]*"):
        try:
            cmd = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode().strip()
        except OSError:
            continue
        if int(proc.name) != mine and ("evomas" in cmd or "/bench/" in cmd or "experiments." in cmd):
            found.append(cmd[:100])
    return found


def machine() -> list[tuple[str, str]]:
    model = next((line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                  if line.startswith("model name")), platform.processor())
    versions = ", ".join(f"{name} {metadata.version(name)}" for name in
                         ("numpy", "numba", "eclipse-zenoh", "rerun-sdk", "msgspec", "uvloop"))
    return [("cores", str(os.cpu_count())), ("CPU", model), ("load (1, 5, 15 min)", " ".join(
        f"{x:.2f}" for x in os.getloadavg())), ("Python", platform.python_version()), ("libraries", versions)]


def commit() -> str:
    def git(*args: str) -> str:
        return subprocess.run(["git", *args], capture_output=True, text=True, cwd=ROOT).stdout.strip()
    return git("rev-parse", "--short", "HEAD") + (" (with local changes)" if git("status", "--porcelain") else "")


def _number(v: float) -> str:
    return f"{v:.3g}" if abs(v) < 1000 else f"{v:,.0f}"


def row(figure: Figure, data: dict) -> str:
    """One markdown table row for ``figure`` from its bench's JSON."""
    value = data.get(figure.key)
    if value is None:
        return f"| {figure.meaning} | not measured | | | | |"
    low, high = data.get("spread", {}).get(figure.key, [value, value])
    base = figure.baseline if isinstance(figure.baseline, float) else data.get(figure.baseline or "")
    if figure.key.startswith("cpu_ms") or figure.key.startswith("bound_cpu_ms"):
        base = None if base is None else base / 1e3  # the bare echo's us per message, as ms
    ratio = "" if not base else _number(value / base)
    base_text = "" if base is None else f"{_number(base)} ({figure.baseline_meaning})"
    return (f"| {figure.meaning} | {_number(value)} {figure.unit} | {_number(low)}-{_number(high)} | {base_text} | "
            f"{ratio} | `{figure.key}` |")


def page(results: dict[str, dict], run: dict, measured: float, alone: dict[str, dict] | None = None) -> str:
    """The page, from each bench's JSON; ``run``: the commit, machine and other processes seen
    before the benches ran (``run.json``); ``measured``: when the newest bench wrote (epoch s);
    ``alone``: the same state for each bench run again on its own (``<bench>.run.json``)."""
    alone = alone or {}
    busy = run.get("busy", [])
    when = datetime.datetime.fromtimestamp(measured, datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    lines = ["# Benchmarks", "",
             "Generated by `python bench/report.py` (do not edit by hand). Each figure is the median of the bench's "
             "repeats, with their spread (min-max); its baseline is measured in the same run, and the ratio is the "
             "figure over its baseline. This "
             "machine's speed moves by up to 3x between hours: compare ratios, not raw figures, between pages.", "",
             f"Measured {when} on commit `{run.get('commit', 'unknown')}`.", "", "| machine (before the benches) | |",
             "| --- | --- |"]
    lines += [f"| {k} | {v} |" for k, v in run.get("machine", [])]
    if busy:
        lines += ["", f"Other evomas processes were running when it started: {len(busy)} (the figures may be low)."]
    for bench, args in BENCHES.items():
        lines += ["", f"## {bench}", "", f"`python bench/{bench}.py {' '.join(args)}`".replace(" `", "`"), ""]
        if bench not in results:
            lines.append("Not measured in this run.")
            continue
        if bench in alone:
            a = alone[bench]
            when_alone = datetime.datetime.fromtimestamp(a["when"], datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
            load = dict(a.get("machine", [])).get("load (1, 5, 15 min)", "?")
            lines += [f"Measured on its own, {when_alone} on commit `{a['commit']}` (load {load}"
                      + (f", {len(a['busy'])} other evomas processes running" if a.get("busy") else "") + ").", ""]
        lines += ["| figure | median | spread | baseline | ratio | key |", "| --- | --- | --- | --- | --- | --- |"]
        lines += [row(f, results[bench]) for f in FIGURES if f.bench == bench]
    lines += ["", "Every bench prints one JSON line with more figures than this page shows; its docstring says "
                  "what each means. Why the code is shaped the way these figures show: "
                  "[the performance design record](design/performance.md)."]
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--from", dest="source", type=Path, help="read <bench>.json from this folder instead of running")
    ap.add_argument("--save", type=Path, default=ROOT / "results" / "bench", help="where the JSON lines are kept")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "benchmarks.md")
    ap.add_argument("--only", nargs="+", choices=sorted(BENCHES), help="run only these benches, keep the others' lines")
    ns = ap.parse_args()
    if ns.source is None:
        measure(ns.save, ns.only)
    folder = ns.source or ns.save
    files = [p for p in sorted(folder.glob("*.json")) if p.stem in BENCHES]
    results = {p.stem: json.loads(p.read_text()) for p in files}
    run = json.loads((folder / "run.json").read_text()) if (folder / "run.json").is_file() else {}
    alone = {p.name.removesuffix(".run.json"): json.loads(p.read_text()) for p in folder.glob("*.run.json")}
    measured = max((p.stat().st_mtime for p in files if p.stem not in alone), default=0.0)
    ns.out.write_text(page(results, run, measured, alone))
    print(f"wrote {ns.out} from {len(results)} benches in {folder}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
