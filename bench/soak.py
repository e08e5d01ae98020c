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
LEFT_GRACE_S = 10.0  # how long the run's processes may take to go after the launcher did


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


def draw_run(seed: int) -> Run:
    """A run's settings and fault schedule, a pure function of ``seed``."""
    rng = np.random.default_rng(seed)
    swarm = rng.random() < 0.7
    record = bool(rng.random() < 0.5)
    clock = "realtime" if rng.random() < 0.3 else "lockstep"
    if swarm:
        argv = ["swarm", "--robots", str(int(rng.integers(2, 5))), "--ticks", str(int(rng.integers(300, 3000))),
                "--seed", str(int(rng.integers(1, 100))), "--clock", clock,
                "--routers", str(1 if rng.random() < 0.7 else 2)]
    else:
        argv = ["humanoid", "reach", "--ticks", str(int(rng.integers(50, 200))), "--clock", clock]
    argv += ["--record" if record else "--no-record", "--no-progress"]
    faults = []
    for _ in range(int(rng.integers(0, 4))):
        target = str(rng.choice(TARGETS, p=[0.3, 0.15, 0.15, 0.4]))
        sig = str(rng.choice(["KILL", "TERM", "INT", "STOP"] if target == "launcher" else ["KILL", "TERM", "STOP"]))
        faults.append(Fault(round(float(rng.uniform(0, 15)), 2), target, sig,
                            round(float(rng.uniform(0.1, 3)), 2) if sig == "STOP" else 0.0))
    return Run(seed, tuple(argv), record, tuple(sorted(faults, key=lambda f: f.at_s)))


def processes_of(launcher: int) -> dict[int, str]:
    """pid -> command line of every process that belongs to the run of the launcher ``launcher``."""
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
                or ("bus.router" in words and words[-1:] == [str(launcher)]):
            found[int(entry.name)] = " ".join(words)
    return found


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


def play(run: Run, folder: Path, max_s: float) -> Outcome:
    """Run ``run`` in ``folder`` with its faults, then wait for it and its processes to end."""
    out = Outcome(run, folder=folder)
    rng = np.random.default_rng([run.seed, 1])
    with open(folder / "stdout", "w") as so, open(folder / "stderr", "w") as se:
        proc = subprocess.Popen([EVOMAS, *run.argv, "--recordings", str(folder / "recordings")], cwd=folder,
                                stdout=so, stderr=se, stdin=subprocess.DEVNULL, start_new_session=True)
    start, pending, resume = time.monotonic(), list(run.faults), []
    while proc.poll() is None and time.monotonic() - start < max_s:
        now = time.monotonic() - start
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
    if proc.poll() is None:
        out.hung = True
        os.killpg(proc.pid, signal.SIGKILL)
    out.rc = proc.wait()
    out.left = _wait_gone(proc.pid)
    out.stdout, out.stderr = (folder / "stdout").read_text(), (folder / "stderr").read_text()
    if out.rc == 0 and run.record:
        out.unverified = [path.name for path in (folder / "recordings").glob("*.rrd")
                          if subprocess.run([RERUN, "rrd", "verify", str(path)], capture_output=True,
                                            timeout=120).returncode]
    return out


def _signal(pid: int, sig: int) -> None:
    try:
        os.kill(pid, sig)
    except ProcessLookupError:
        pass


def _wait_gone(launcher: int) -> list[str]:
    """The run's processes still there ``LEFT_GRACE_S`` after its launcher ended (then killed)."""
    end = time.monotonic() + LEFT_GRACE_S
    while (left := processes_of(launcher)) and time.monotonic() < end:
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
    told = [s for s, name in out.injected if name == "launcher"]
    if out.rc is not None and out.rc < 0:  # ended by a signal: SIGKILL, or one before its handlers were set
        if not out.hung and not (told and told[0] in ("KILL", "INT", "TERM")):
            failed.append("killed by a signal it should handle")
    elif out.rc not in DOCUMENTED:
        failed.append("undocumented exit code")
    elif told and told[0] in ("INT", "TERM") and out.rc != 130:
        failed.append("an interrupt not reported as one")
    last = out.stderr.strip().splitlines()[-1:]
    if out.rc == 1 and not (last and last[0].startswith("evomas: ")):
        failed.append("a failure without its one line")
    signalled = {name for sig, name in out.injected if sig != "INT"}
    if set(re.findall(r"^\s+(\S+) died at cycle", out.stdout, re.MULTILINE)) - signalled:
        failed.append("a phantom death")
    if out.rc == 0 and out.run.record and not list((out.folder / "recordings").glob("*.rrd")):
        failed.append("no recording")
    if out.unverified:
        failed.append("a recording that does not verify")
    if list(out.folder.rglob("*.tmp")):
        failed.append("a temporary file left")
    return failed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0, help="the first run's seed (run i: seed + i)")
    ap.add_argument("--max-s", type=float, default=120.0, help="a run still going after this long is hung")
    ap.add_argument("--keep", action="store_true", help="keep every run's folder (failed ones are always kept)")
    args = ap.parse_args()
    faults, failures, failed_runs, missed = Counter(), Counter(), {}, 0
    for i in range(args.runs):
        run = draw_run(args.seed + i)
        folder = Path(tempfile.mkdtemp(prefix=f"soak-{run.seed}-"))
        out = play(run, folder, args.max_s)
        failed = check(out)
        faults.update(f"{sig} {name.split('/')[0]}" for sig, name in out.injected)
        missed += out.missed
        failures.update(failed)
        if failed:
            failed_runs[run.seed] = {"failed": failed, "folder": str(folder), "argv": list(run.argv),
                                     "injected": out.injected, "rc": out.rc}
        elif not args.keep:
            shutil.rmtree(folder, ignore_errors=True)
        print(f"run {i + 1}/{args.runs} seed {run.seed}: rc {out.rc}, {len(out.injected)} faults, "
              f"{'ok' if not failed else ', '.join(failed)}", file=sys.stderr)
    print(json.dumps({"runs": args.runs, "faults": dict(faults), "missed_faults": missed,
                      "failures": dict(failures), "failed_runs": failed_runs}))


if __name__ == "__main__":
    main()
