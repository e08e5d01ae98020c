"""Benchmark of starting processes: warm (forked from the host's warm parent) against fresh.

Every figure is a median of ``--repeat`` runs of the ``evomas`` command itself (a new process
each time, as a user types it), measured in the same minutes, so the ratios hold whatever the
hour's speed:

- ``launch_s_4``: 4 robots, from the command's start to the world's first tick (the run prints
  it), the warm parent already up and ready; ``launch_s_4_cold``: no warm parent yet (the run
  starts one); ``launch_s_4_fresh``: ``--spawn fresh``.
- ``launch_s_22_compiled``, ``launch_s_22_compiled_fresh``: the 22 joints on their compiled path
  (``evomas humanoid reach --compiled-joints``), warm parent up / fresh.
- ``restart_hold_ms``, ``restart_hold_ms_fresh``: the median time the lockstep world holds per
  restart, over at least ``--kills`` kills of a 4-robot run (``--chaos every=N --restart always``).
- ``floor_ms``: the bound: a process forked from the warm parent, to its first message through
  the router (it opens its session and puts once), median of ``--floor`` forks.
- ``pss_mb_32``, ``pss_mb_32_fresh``: the summed PSS of every process of a 32-robot run (the
  command, router, world, robots; warm: also the warm parent and its spare), read from
  ``/proc/PID/smaps_rollup`` once it has settled while the run goes (every process up).

Usage: ``python bench/bench_launch.py``; the last line is JSON (ratios in ``*_vs_*``).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import zenoh
from spread import rounded

from evomas.bus.keys import user_of
from evomas.bus.launcher import Launcher
from evomas.bus.routing.config import client_config
from evomas.bus.session import PASSWORD_ENV
from evomas.bus.warm import warm_spawn
from evomas.experiments import runner

EVOMAS = [sys.executable, "-m", "evomas.experiments.main"]
FLOOR_PUT = str(Path(__file__).with_name("floor_put.py"))
SWARM_4 = ["swarm", "--robots", "4", "--ticks", "20", "--no-until-converged", "--no-progress"]
REACH_22 = ["humanoid", "reach", "--compiled-joints", "--ticks", "20", "--target", "1.5,0.25,0.9", "--no-progress"]


def command(words: list[str], folder: Path) -> str:
    """Run ``evomas WORDS`` in ``folder``; its output (RuntimeError with it if it failed)."""
    done = subprocess.run([*EVOMAS, *words], cwd=folder, capture_output=True, text=True, timeout=600)
    if done.returncode != 0:
        raise RuntimeError(f"evomas {' '.join(words)} failed ({done.returncode}):\n{done.stdout}\n{done.stderr}")
    return done.stdout


def launch_s(words: list[str], folder: Path) -> float:
    out = command(words, folder)
    return float(re.search(r"first cycle ([0-9.]+) s after the command started", out).group(1))


def warm_ready(folder: Path) -> None:
    command(["warm", "start"], folder)


def warm_stop(folder: Path) -> None:
    command(["warm", "stop"], folder)


def restart_hold_ms(mode: str, kills: int, folder: Path) -> float:
    every = 60
    words = ["swarm", "--robots", "4", "--ticks", str(every * (kills + 2)), "--no-until-converged",
             "--no-progress", "--no-record", "--restart", "always", "--spawn", mode,
             "--chaos", f"kill=0,every={every},until={every * (kills + 1)}"]
    out = command(words, folder)
    found = re.search(r"each restart held the world ([0-9]+) ms \(median of ([0-9]+)", out)
    if int(found.group(2)) < kills:
        raise RuntimeError(f"only {found.group(2)} restarts:\n{out}")
    return float(found.group(1))


def floor_ms(forks: int) -> float:
    """Fork to first message through the router, through the warm parent (ready)."""
    spawner = warm_spawn.WarmSpawner(runner.warm_plan())
    took = []
    with Launcher(f"floor-{os.getpid()}", {"demo/0": []}, record=False, spawner=spawner) as launcher:
        cfg = client_config(launcher.endpoint, "world", launcher.passwords["world"])
        with zenoh.open(cfg) as world:
            got: list[float] = []
            sub = world.declare_subscriber(launcher.keys.act("demo/0"), lambda _: got.append(time.monotonic()))
            env = {**os.environ, PASSWORD_ENV: launcher.passwords[user_of("demo/0")]}
            args = [FLOOR_PUT, launcher.run, "demo/0", launcher.endpoint.locator]
            for _ in range(forks):
                got.clear()
                start = time.monotonic()
                child = spawner.start(args, env, None, None, "demo/0")
                end = start + 10
                while not got and time.monotonic() < end:
                    time.sleep(0.0005)
                child.wait(10)
                took.append(1e3 * (got[0] - start))
            sub.undeclare()
    return statistics.median(took)


def pss_mb(mode: str, folder: Path) -> float:
    """The summed PSS of a 32-robot run's processes, read while it goes."""
    words = ["swarm", "--robots", "32", "--ticks", "100000", "--no-until-converged", "--no-progress",
             "--no-record", "--spawn", mode]
    proc = subprocess.Popen([*EVOMAS, *words], cwd=folder, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        run = _wait_run(33)
        extra = set()
        if mode == "warm":
            for parent in warm_spawn.parents():
                extra |= {parent["pid"], *([parent["spare"]] if parent["spare"] else [])}
        return _settled_mb(lambda: {proc.pid, *_pids_of(run), *extra})
    finally:
        proc.terminate()
        proc.wait(60)


def _settled_mb(pids, timeout: float = 180.0) -> float:
    """The summed PSS (MB) of ``pids()`` once it has settled (every process imported and
    running: three samples half a second apart within 2 % of each other)."""
    samples: list[float] = []
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        samples.append(sum(_pss_kb(pid) for pid in pids()) / 1024)
        last = samples[-3:]
        if len(last) == 3 and max(last) - min(last) < 0.02 * max(last) and len(samples) > 4:
            return last[-1]
        time.sleep(0.5)
    raise TimeoutError(f"the run's memory did not settle: {samples[-5:]}")


def _cmdlines() -> dict[int, str]:
    out = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                out[int(entry.name)] = (entry / "cmdline").read_text().replace("\0", " ")
            except OSError:
                pass
    return out


def _wait_run(processes: int, timeout: float = 120.0) -> str:
    """The id of the run whose ``processes`` robot and world processes are all up."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        runs = [m.group(1) for line in _cmdlines().values() if (m := re.search(r"--run (swarm-\S+)", line))]
        for run in set(runs):
            if runs.count(run) >= processes:
                return run
        time.sleep(0.2)
    raise TimeoutError(f"no run with {processes} processes came up")


def _pids_of(run: str) -> list[int]:
    return [pid for pid, line in _cmdlines().items() if run in line]


def _pss_kb(pid: int) -> int:
    try:
        text = Path(f"/proc/{pid}/smaps_rollup").read_text()
    except OSError:
        return 0
    return int(re.search(r"^Pss:\s+(\d+) kB", text, re.M).group(1))


def _others() -> int:
    """evomas processes running before the bench (the figures are only meaningful without)."""
    me = os.getpid()
    return sum(1 for pid, line in _cmdlines().items() if pid != me and "evomas" in line and "bench_launch" not in line)


def measure(ns: argparse.Namespace, folder: Path) -> dict[str, float]:
    out: dict[str, list[float]] = {}

    def add(key: str, value: float) -> None:
        out.setdefault(key, []).append(value)
        print(f"{key}: {value:.3f}", file=sys.stderr, flush=True)

    for _ in range(ns.repeat):  # interleaved: each figure and its baseline in the same minutes
        warm_stop(folder)
        add("launch_s_4_cold", launch_s(SWARM_4, folder))
        warm_ready(folder)
        add("launch_s_4", launch_s(SWARM_4, folder))
        add("launch_s_4_fresh", launch_s([*SWARM_4, "--spawn", "fresh"], folder))
        warm_ready(folder)
        add("launch_s_22_compiled", launch_s(REACH_22, folder))
        add("launch_s_22_compiled_fresh", launch_s([*REACH_22, "--spawn", "fresh"], folder))
        warm_ready(folder)
        add("restart_hold_ms", restart_hold_ms("warm", ns.kills, folder))
        add("restart_hold_ms_fresh", restart_hold_ms("fresh", ns.kills, folder))
        warm_ready(folder)
        add("floor_ms", floor_ms(ns.floor))
    warm_ready(folder)
    out["pss_mb_32"] = [pss_mb("warm", folder)]
    out["pss_mb_32_fresh"] = [pss_mb("fresh", folder)]
    spread = {k: [min(v), max(v)] for k, v in out.items()}
    return {**{k: statistics.median(v) for k, v in out.items()}, "spread": spread}


def ratios(m: dict) -> dict[str, float]:
    return {"launch_4_vs_fresh": m["launch_s_4"] / m["launch_s_4_fresh"],
            "launch_4_cold_vs_fresh": m["launch_s_4_cold"] / m["launch_s_4_fresh"],
            "launch_22_compiled_vs_fresh": m["launch_s_22_compiled"] / m["launch_s_22_compiled_fresh"],
            "restart_hold_vs_floor": m["restart_hold_ms"] / m["floor_ms"],
            "restart_hold_vs_fresh": m["restart_hold_ms"] / m["restart_hold_ms_fresh"],
            "pss_32_vs_fresh": m["pss_mb_32"] / m["pss_mb_32_fresh"]}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3, help="runs per figure (medians)")
    ap.add_argument("--kills", type=int, default=20, help="kills per restart run")
    ap.add_argument("--floor", type=int, default=20, help="forks measured for the floor")
    ns = ap.parse_args()
    others = _others()
    with tempfile.TemporaryDirectory(prefix="bench-launch-") as tmp:
        os.environ[warm_spawn.WARM_DIR_ENV] = str(Path(tmp) / "warm")  # a parent of its own, stopped at the end
        folder = Path(tmp)
        try:
            m = measure(ns, folder)
        finally:
            warm_stop(folder)
    m.update(ratios(m))
    print(json.dumps(rounded({**m, "evomas_processes_before": others, "load_1min": os.getloadavg()[0]})))


if __name__ == "__main__":
    main()
