"""A randomised soak: runs of the CLI with faults at any moment, and a checker of what must hold
after each (``python bench/soak.py --runs N``; one JSON line).

Each run's settings and fault schedule are drawn from its seed (:func:`draw_run`): the swarm or
the humanoid, lockstep or realtime, one router or two, recorded or not; then up to three faults,
each a moment 0-15 s after launch (while the CLI imports, loads the compiled cores, starts
processes, runs or merges the recording), a target (the launcher itself, the world, a router,
an actor) and a signal (SIGKILL, SIGTERM, SIGSTOP then SIGCONT; SIGINT to the launcher). The
run's processes are found by the launcher's pid in their command lines (every actor gets
``--parent-pid``, every router the launcher's pid as its last argument).

After each run :func:`check` holds: nothing of the run is left; the exit code means what the
docs say (0 done, 1 failed with one line saying why, 2 usage, 130 interrupted; a launcher
killed by SIGKILL has no code of its own); the summary names only deaths of actors that were
signalled; a run that ended with 0 and was recorded has its merged recording, and ``rerun rrd
verify`` passes it; no temporary file is left beside the results.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

EVOMAS = str(Path(sys.executable).with_name("evomas"))
RERUN = str(Path(sys.executable).with_name("rerun"))
SIGNALS = {"KILL": signal.SIGKILL, "TERM": signal.SIGTERM, "INT": signal.SIGINT, "STOP": signal.SIGSTOP}
TARGETS = ("launcher", "world", "router", "actor")
DOCUMENTED = {0, 1, 2, 130}
LEFT_GRACE_S = 15.0  # how long the run's processes may take to go after the launcher did: one that was starting
# then first gives the viewer (5 s) and the bus (CONNECT_TIMEOUT_MS) their time, then stops


@dataclass(frozen=True)
class Fault:
    at_s: float
    target: str
    signal: str
    stopped_s: float = 0.0  # SIGSTOP: how long before SIGCONT


@dataclass(frozen=True)
class Run:
    seed: int
    argv: tuple[str, ...]
    record: bool
    faults: tuple[Fault, ...]
    disk: str = ""  # the recordings folder a tmpfs of this size ("": the machine's disk)
    viewer_s: float = -1.0  # a rerun viewer the run streams into, killed this long after launch (-1: none)
    repeat: bool = False  # lockstep with exact faults only: run twice, the same result
    fresh_cache: bool = False  # an empty numba cache: the CLI compiles the cores while the faults come


def draw_run(seed: int) -> Run:
    """A run's settings and fault schedule, a pure function of ``seed``."""
    rng = np.random.default_rng(seed)
    swarm = rng.random() < 0.7
    record = bool(rng.random() < 0.5)
    clock = "realtime" if rng.random() < 0.3 else "lockstep"
    argv = _swarm_argv(rng, clock) if swarm else _humanoid_argv(rng, clock)
    repeat = swarm and clock == "lockstep" and rng.random() < 0.15
    if repeat:
        return Run(seed, (*argv, *_exact_faults(rng, argv), "--no-record", "--no-progress"), False, (), repeat=True)
    disk = str(rng.choice(["200k", "1200k", "2m", "4m"])) if rng.random() < 0.1 else ""
    viewer_s = round(float(rng.uniform(1, 15)), 2) if rng.random() < 0.1 else -1.0
    record = record or viewer_s >= 0
    argv += ["--record" if record else "--no-record", "--no-progress"]
    faults = [_fault(rng) for _ in range(int(rng.integers(0, 4)))]
    return Run(seed, tuple(argv), record, tuple(sorted(faults, key=lambda f: f.at_s)), disk, viewer_s)


def draw_startup(seed: int) -> Run:
    """A run interrupted once at its start-up: SIGTERM or SIGINT to the launcher 0-15 s after
    launch, a third of them with an empty numba cache."""
    rng = np.random.default_rng([seed, 2])
    argv = _swarm_argv(rng, "lockstep") if rng.random() < 0.7 else _humanoid_argv(rng, "lockstep")
    argv[argv.index("--ticks") + 1] = "300000"  # still going at 15 s, so that the signal always lands
    fault = Fault(round(float(rng.uniform(0, 15)), 2), "launcher", str(rng.choice(["TERM", "INT"])))
    return Run(seed, (*argv, "--no-record", "--no-progress"), False, (fault,), fresh_cache=bool(rng.random() < 1 / 3))


def _swarm_argv(rng: np.random.Generator, clock: str) -> list[str]:
    argv = ["swarm", "--robots", str(int(rng.integers(2, 5))), "--ticks", str(int(rng.integers(300, 3000))),
            "--seed", str(int(rng.integers(1, 100))), "--clock", clock,
            "--routers", str(1 if rng.random() < 0.7 else 2)]
    if rng.random() < 0.2:  # lossy and delayed IR links
        argv += ["--ir-loss", f"{rng.uniform(0.05, 0.5):.2f}", "--ir-delay", str(int(rng.integers(0, 6)))]
    return argv


def _humanoid_argv(rng: np.random.Generator, clock: str) -> list[str]:
    argv = ["humanoid", "reach", "--ticks", str(int(rng.integers(50, 200))), "--clock", clock]
    if rng.random() < 0.2:  # lossy and slow wave links
        delay = int(rng.integers(0, 3)) if clock == "lockstep" else 0  # realtime takes the newest anyway
        argv += ["--link-loss", f"{rng.uniform(0.01, 0.2):.2f}", "--link-delay", str(delay)]
    return argv


def _exact_faults(rng: np.random.Generator, argv: list[str]) -> list[str]:
    """Kills at ticks of the run (and restarts of the killed, half the time): what lockstep
    makes exact."""
    robots, ticks = int(argv[argv.index("--robots") + 1]), int(argv[argv.index("--ticks") + 1])
    out = []
    for name in rng.choice(robots, size=int(rng.integers(1, robots)), replace=False):
        out += ["--kill", f"robot/{name}@{int(rng.integers(1, ticks))}"]
    return out + (["--restart", "on-crash"] if rng.random() < 0.5 else [])


def _fault(rng: np.random.Generator) -> Fault:
    target = str(rng.choice(TARGETS, p=[0.3, 0.15, 0.15, 0.4]))
    sig = str(rng.choice(["KILL", "TERM", "INT", "STOP"] if target == "launcher" else ["KILL", "TERM", "STOP"]))
    return Fault(round(float(rng.uniform(0, 15)), 2), target, sig,
                 round(float(rng.uniform(0.1, 3)), 2) if sig == "STOP" else 0.0)


def processes_of(launcher: int, runs: tuple[str, ...] = ()) -> dict[int, str]:
    """pid -> command line of every process that belongs to the run of the launcher ``launcher``,
    or that names one of the run ids ``runs``."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == launcher:
            continue
        try:
            argv = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        words = [w.decode(errors="replace") for w in argv if w]
        if any(a == "--parent-pid" and b == str(launcher) for a, b in zip(words, words[1:], strict=False)) \
                or ("evomas.bus.routing.router" in words and words[-1:] == [str(launcher)]) \
                or any(run in word for run in runs for word in words):
            found[int(entry.name)] = " ".join(words)
    return found


RUN_ID = re.compile(r"\b(?:swarm|humanoid|planar|demo)-\d{8}-\d{6}-[0-9a-f]{4}\b")


def run_ids(folder: Path) -> tuple[str, ...]:
    """The run ids a finished run names in its output or left in its recordings folder."""
    text = (folder / "stdout").read_text() + (folder / "stderr").read_text()
    names = [p.name for p in (folder / "recordings").iterdir()] if (folder / "recordings").is_dir() else []
    return tuple(sorted(set(RUN_ID.findall(text + " " + " ".join(names)))))


def name_of(cmdline: str) -> str:
    """The actor name in a process's command line, or ``router``."""
    found = re.search(r"--name (\S+)", cmdline)
    return found.group(1) if found else "router"


def pick(target: str, procs: dict[int, str], launcher: int, rng: np.random.Generator) -> tuple[int, str] | None:
    """(pid, name) of a process of the run that ``target`` names, or None if there is none yet."""
    if target == "launcher":
        return launcher, "launcher"
    names = {pid: name_of(cmd) for pid, cmd in procs.items()}
    want = {"world": lambda n: n == "world", "router": lambda n: n == "router",
            "actor": lambda n: n not in ("world", "router")}[target]
    pids = sorted(pid for pid, n in names.items() if want(n))
    if not pids:
        return None
    pid = int(rng.choice(pids))
    return pid, names[pid]


@dataclass
class Outcome:
    run: Run
    rc: int | None = None
    hung: bool = False
    injected: list[tuple[str, str]] = field(default_factory=list)  # (signal, name) sent
    missed: int = 0  # faults whose target did not exist at their moment
    left: list[str] = field(default_factory=list)
    unverified: list[str] = field(default_factory=list)  # recordings that ``rerun rrd verify`` refused
    stdout: str = ""
    stderr: str = ""
    folder: Path = Path()
    differs: bool = False  # a run to repeat gave another result the second time


def play(run: Run, folder: Path, max_s: float) -> Outcome:
    """Run ``run`` in ``folder`` with its faults, then wait for it and its processes to end
    (twice for a run to ``repeat``: the second's summary must be the first's)."""
    out = _play_once(run, folder, max_s)
    if run.repeat and out.rc == 0:
        again = _play_once(run, folder / "again", max_s)
        out.differs = _result(again.stdout) != _result(out.stdout)
        out.left += again.left
    return out


def _play_once(run: Run, folder: Path, max_s: float) -> Outcome:
    out = Outcome(run, folder=folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "recordings").mkdir()
    rng = np.random.default_rng([run.seed, 1])
    viewer, argv = _viewer(run)
    with open(folder / "stdout", "w") as so, open(folder / "stderr", "w") as se:
        proc = subprocess.Popen(_command(run, [*argv, "--recordings", "recordings"]), cwd=folder, stdout=so, stderr=se,
                                stdin=subprocess.DEVNULL, start_new_session=True, env=_env(run, folder))
    start, pending, resume = time.monotonic(), list(run.faults), []
    while proc.poll() is None and time.monotonic() - start < max_s:
        now = time.monotonic() - start
        if viewer is not None and now >= run.viewer_s and ("KILL", "viewer") not in out.injected:
            os.killpg(viewer.pid, signal.SIGKILL)  # the viewer goes away during the run
            out.injected.append(("KILL", "viewer"))
        for pid, at in [r for r in resume if r[1] <= now]:
            _signal(pid, signal.SIGCONT)
            resume.remove((pid, at))
        while pending and pending[0].at_s <= now:
            fault = pending.pop(0)
            chosen = pick(fault.target, processes_of(proc.pid), proc.pid, rng) if proc.poll() is None else None
            if chosen is None:
                out.missed += 1
                continue
            _signal(chosen[0], SIGNALS[fault.signal])
            out.injected.append((fault.signal, chosen[1]))
            if fault.signal == "STOP":
                resume.append((chosen[0], now + fault.stopped_s))
        time.sleep(0.02)
    for pid, _ in resume:
        _signal(pid, signal.SIGCONT)
    out.missed += len(pending)  # the run had ended before their moment
    if proc.poll() is None:
        out.hung = True
        os.killpg(proc.pid, signal.SIGKILL)
    out.rc = proc.wait()
    if viewer is not None:
        _signal(-viewer.pid, signal.SIGKILL)
        viewer.wait()
    out.left = _wait_gone(proc.pid, run_ids(folder))
    out.stdout, out.stderr = (folder / "stdout").read_text(), (folder / "stderr").read_text()
    if out.rc == 0 and run.record and not run.disk:
        out.unverified = [path.name for path in (folder / "recordings").glob("*.rrd")
                          if subprocess.run([RERUN, "rrd", "verify", str(path)], capture_output=True,
                                            timeout=120).returncode]
    return out


def _command(run: Run, argv: list[str]) -> list[str]:
    """The CLI's command line; with a small disk, run in a tmpfs of its own (a user and mount
    namespace: it goes with the run, and the CLI keeps the pid, its faults' target)."""
    if not run.disk:
        return [EVOMAS, *argv]
    return ["unshare", "-rm", "sh", "-c", f"mount -t tmpfs -o size={run.disk} tmpfs recordings && exec "
            + " ".join([EVOMAS, *argv])]


def _env(run: Run, folder: Path) -> dict[str, str]:
    env = dict(os.environ)
    if run.fresh_cache:
        env["NUMBA_CACHE_DIR"] = str(folder / "numba-cache")
    return env


def _viewer(run: Run) -> tuple[subprocess.Popen | None, list[str]]:
    """A rerun viewer serving on a free port, once it listens, and the run's argv streaming into it."""
    if run.viewer_s < 0:
        return None, list(run.argv)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    viewer = subprocess.Popen([RERUN, "--serve-grpc", "--port", str(port)], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, start_new_session=True)
    end = time.monotonic() + 60
    while time.monotonic() < end:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                break
        time.sleep(0.1)
    return viewer, [*run.argv, "--connect-viewer", f"rerun+http://127.0.0.1:{port}/proxy"]


def _result(stdout: str) -> str:
    """A run's summary without what the wall clock decides (its id, its seconds)."""
    return re.sub(r"run \S+:|[\d.]+ m?s\b", "", stdout)


def _signal(pid: int, sig: int) -> None:
    try:
        os.kill(pid, sig)
    except ProcessLookupError:
        pass


def _wait_gone(launcher: int, runs: tuple[str, ...]) -> list[str]:
    """The run's processes still there ``LEFT_GRACE_S`` after its launcher ended (then killed)."""
    end = time.monotonic() + LEFT_GRACE_S
    while (left := processes_of(launcher, runs)) and time.monotonic() < end:
        time.sleep(0.1)
    for pid in left:
        _signal(pid, signal.SIGCONT)
        _signal(pid, signal.SIGKILL)
    return sorted(left.values())


def check(out: Outcome) -> list[str]:
    """What failed to hold after the run (empty: every check held)."""
    failed = ["hung"] if out.hung else []
    if out.left:
        failed.append("left behind")
    told = [s for s, name in out.injected if name == "launcher" and s != "STOP"]  # a STOP is undone
    if out.rc is not None and out.rc < 0:  # ended by a signal: SIGKILL, or one before its handlers were set
        if not out.hung and not ("KILL" in told or told and SIGNALS[told[0]] == -out.rc):
            failed.append("killed by a signal it should handle")
    elif out.rc not in DOCUMENTED:
        failed.append("undocumented exit code")
    elif told and told[0] in ("INT", "TERM") and out.rc != 130:
        failed.append("an interrupt not reported as one")
    last = out.stderr.strip().splitlines()[-1:]
    if out.rc == 1 and not (last and last[0].startswith("evomas: ")):
        failed.append("a failure without its one line")
    signalled = {name for sig, name in out.injected if sig != "INT"}
    argv = out.run.argv
    signalled |= {argv[i + 1].split("@")[0] for i, flag in enumerate(argv[:-1]) if flag == "--kill"}
    if set(re.findall(r"^\s+(\S+) died at cycle", out.stdout, re.MULTILINE)) - signalled:
        failed.append("a phantom death")
    if out.rc == 0 and out.run.record and not out.run.disk and not list((out.folder / "recordings").glob("*.rrd")):
        failed.append("no recording")
    if out.unverified:
        failed.append("a recording that does not verify")
    if [p for p in out.folder.rglob("*.tmp") if "numba-cache" not in p.parts]:
        failed.append("a temporary file left")
    if out.differs:
        failed.append("a rerun differs")
    return failed


def conditions_of(run: Run) -> list[str]:
    """The run's conditions beside its signals: its experiment, clock, links, disk, viewer, cache."""
    argv = run.argv
    flags = {"lossy links": "--ir-loss" in argv or "--link-loss" in argv,
             "two routers": "--routers" in argv and argv[argv.index("--routers") + 1] == "2",
             f"disk {run.disk}": bool(run.disk), "viewer": run.viewer_s >= 0, "rerun": run.repeat,
             "empty numba cache": run.fresh_cache, "recorded": run.record}
    return [argv[0], argv[argv.index("--clock") + 1]] + [name for name, on in flags.items() if on]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0, help="the first run's seed (run i: seed + i)")
    ap.add_argument("--max-s", type=float, default=120.0, help="a run still going after this long is hung")
    ap.add_argument("--keep", action="store_true", help="keep every run's folder (failed ones are always kept)")
    ap.add_argument("--startup", action="store_true", help="runs interrupted once at start-up (draw_startup)")
    args = ap.parse_args()
    faults, conditions, failures, failed_runs, missed = Counter(), Counter(), Counter(), {}, 0
    for i in range(args.runs):
        run = (draw_startup if args.startup else draw_run)(args.seed + i)
        folder = Path(tempfile.mkdtemp(prefix=f"soak-{run.seed}-"))
        out = play(run, folder, args.max_s)
        failed = check(out)
        faults.update(f"{sig} {name.split('/')[0]}" for sig, name in out.injected)
        conditions.update(conditions_of(run))
        missed += out.missed
        failures.update(failed)
        if failed:
            failed_runs[run.seed] = {"failed": failed, "folder": str(folder), "argv": list(run.argv),
                                     "injected": out.injected, "rc": out.rc}
        elif not args.keep:
            shutil.rmtree(folder, ignore_errors=True)
        print(f"run {i + 1}/{args.runs} seed {run.seed}: rc {out.rc}, {len(out.injected)} faults, "
              f"{'ok' if not failed else ', '.join(failed)}", file=sys.stderr)
    print(json.dumps({"runs": args.runs, "faults": dict(faults), "conditions": dict(conditions),
                      "missed_faults": missed, "failures": dict(failures), "failed_runs": failed_runs}))


if __name__ == "__main__":
    main()
