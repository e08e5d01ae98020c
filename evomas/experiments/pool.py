"""Where batch work runs: local worker processes, or a Dask cluster.

A task is a top-level function and its arguments (picklable, pure: its result depends on its
arguments only), so it gives the same result wherever it runs, and a task whose worker dies can
simply be run again. :class:`Pool` runs batches of tasks (:meth:`Pool.run` yields ``(index,
result)`` as they finish, :meth:`Pool.map` returns them in order); :func:`run_tasks` is one
batch in a pool of its own. Studies and sweeps, the landscape and the humanoid GA use it.

- Local (the default): ``workers`` processes started with ``spawn``; a task may report its
  progress through :func:`report` (the number of its runs still going).
- Dask (``scheduler="tcp://HOST:PORT"``, the optional ``cluster`` extra): each task is one
  future of a ``distributed.Client``. Dask runs a task again on another worker when its worker
  dies. The workers need evomas installed (the same version); each worker process's first task
  loads the compiled cores (:func:`evomas.experiments.cores.warm`), from numba's cache when the worker
  shares an installation whose cache is filled, else by compiling them once, and says how
  long that took (a few seconds to load them, a minute or more to compile them).
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing
import os
import queue
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from evomas.bus import interrupts

_progress = None  # a local worker's progress queue, set by the pool's initializer
_task = -1  # the task a local worker is running


def report(left: int) -> None:
    """Tell the parent how many of the current task's runs are still going (local pools only;
    a no-op on a Dask worker)."""
    if _progress is not None:
        _progress.put((_task, left))


def _init_worker(progress) -> None:
    global _progress
    _progress = progress


def _call_local(item: tuple[int, Callable, tuple]) -> tuple[int, Any]:
    global _task
    index, fn, args = item
    _task = index
    return index, fn(*args)


_warm_s: float | None = None  # what loading the cores took this worker process, once it has


def _call_remote(fn: Callable, args: tuple) -> tuple[Any, float | None, str]:
    """On a Dask worker: the cores loaded (or compiled) by the process's first task, then the task;
    with the seconds the cores took (None after the first task) and the worker's host."""
    global _warm_s
    took = None
    if _warm_s is None:
        from evomas.experiments import cores

        _warm_s = took = cores.warm()
    return fn(*args), took, socket.gethostname()


@dataclass(frozen=True)
class Dispatch:
    """Where a batch's tasks go: ``workers`` local processes, or the Dask cluster at
    ``scheduler`` (``tcp://HOST:PORT``); ``progress`` shows a bar while they run."""

    workers: int = 2
    scheduler: str | None = None
    progress: bool = True


LOCAL = Dispatch()  # two local workers and a bar


class Pool:
    """Where tasks run, open for several batches of them (a GA's generations): ``workers``
    local processes, or the Dask cluster at ``scheduler``. Use as a context manager."""

    def __init__(self, scheduler: str | None = None, workers: int = 2) -> None:
        self.scheduler, self.workers = scheduler, workers
        self.seen: list[tuple[float | None, str]] = []  # (seconds loading the cores, host) per Dask task
        self._local = self._client = self._progress = None

    def __enter__(self) -> Pool:
        if self.scheduler is not None:
            self._client = connect(self.scheduler)
        return self

    def __exit__(self, *exc) -> None:
        with interrupts.held():  # a second Ctrl-C does not leave workers going
            if self._local is not None:
                self._local.terminate()
                self._local.join()
            if self._client is not None:
                self._client.close()

    def run(self, fn: Callable, tasks: list[tuple],
            on_progress: Callable[[int, int], None] | None = None) -> Iterator[tuple[int, Any]]:
        """``fn(*tasks[i])`` for every i, yielded as ``(i, result)`` when each is done;
        ``on_progress(i, left)``: a local task's own report (:func:`report`)."""
        if not tasks:
            return
        if self._client is not None:
            yield from self._dask(fn, tasks)
        else:
            yield from self._processes(fn, tasks, on_progress)

    def map(self, fn: Callable, tasks: list[tuple]) -> list[Any]:
        """The results of :meth:`run` in the order of ``tasks``."""
        done = dict(self.run(fn, tasks))
        return [done[i] for i in range(len(tasks))]

    def _processes(self, fn: Callable, tasks: list[tuple],
                   on_progress: Callable[[int, int], None] | None) -> Iterator[tuple[int, Any]]:
        if self._local is None:
            context = multiprocessing.get_context("spawn")
            self._progress = context.Queue()
            self._local = context.Pool(self.workers, initializer=_init_worker, initargs=(self._progress,))
        results = self._local.imap_unordered(_call_local, [(i, fn, args) for i, args in enumerate(tasks)])
        done = 0
        while done < len(tasks):
            interrupts.check()
            with contextlib.suppress(multiprocessing.TimeoutError):
                yield results.next(timeout=0.25)
                done += 1
            _drain(self._progress, on_progress)

    def _dask(self, fn: Callable, tasks: list[tuple]) -> Iterator[tuple[int, Any]]:
        from distributed import as_completed

        futures = {self._client.submit(_call_remote, fn, args, pure=False): i for i, args in enumerate(tasks)}
        try:
            for future in as_completed(futures):
                result, seconds, host = future.result()
                self.seen.append((seconds, host))
                yield futures[future], result
        finally:
            self._client.cancel(list(futures))

    def summary(self) -> str | None:
        """One line on where the Dask tasks went and what loading the cores cost (None locally)."""
        return None if self.scheduler is None else remote_summary(self.seen)


def run_tasks(fn: Callable, tasks: list[tuple], scheduler: str | None = None, workers: int = 2,
              on_progress: Callable[[int, int], None] | None = None) -> Iterator[tuple[int, Any]]:
    """:meth:`Pool.run` in a pool of its own; prints the Dask summary at the end."""
    with Pool(scheduler, min(workers, max(1, len(tasks)))) as pool:
        yield from pool.run(fn, tasks, on_progress)
        if pool.summary():
            print(pool.summary())


def _drain(progress, on_progress: Callable[[int, int], None] | None) -> None:
    while True:
        try:
            task, left = progress.get_nowait()
        except (queue.Empty, OSError, ValueError):
            return
        if on_progress is not None:
            on_progress(task, left)


def remote_summary(seen: list[tuple[float | None, str]]) -> str:
    """One line on where a Dask run's tasks went and what loading the cores cost the workers."""
    loads = [s for s, _ in seen if s is not None]
    return (f"{len(seen)} tasks ran on {len({h for _, h in seen})} host(s); {len(loads)} worker processes loaded "
            f"the compiled cores ({sum(loads):.0f} s in all, at most {max(loads, default=0):.0f} s: "
            "a minute or more means they compiled them)")


def connect(scheduler: str):
    """A ``distributed.Client`` of the scheduler at ``scheduler``; ValueError (one line) when
    Dask is not installed or nothing answers there."""
    try:
        from distributed import Client
    except ImportError:
        raise ValueError("--scheduler needs Dask's distributed package: pip install 'evomas[cluster]'") from None
    try:
        return Client(scheduler, timeout=float(os.environ.get("EVOMAS_SCHEDULER_TIMEOUT_S", "10")))
    except (OSError, TimeoutError) as err:
        raise ValueError(f"no Dask scheduler answers at {scheduler}: {err}") from None


@contextlib.contextmanager
def loopback_cluster(folder: Path, workers: int = 2, timeout_s: float = 90.0) -> Iterator[tuple[str, list]]:
    """A real Dask cluster on 127.0.0.1, for tests, benches and trying ``--scheduler`` on one
    machine: ``dask scheduler`` and ``workers`` single-threaded ``dask worker`` processes with no
    nanny (so a killed worker stays dead, as a lost machine would). Yields the scheduler's address
    and the workers' ``Popen`` objects; every process is stopped when the block ends."""
    file = folder / "scheduler.json"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "start_new_session": True}
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                               "--port", "0", "--no-dashboard", "--scheduler-file", str(file)], **quiet)]
    try:
        deadline = time.monotonic() + timeout_s
        while not file.is_file() and time.monotonic() < deadline and procs[0].poll() is None:
            time.sleep(0.05)
        if not file.is_file():
            raise RuntimeError(f"the Dask scheduler did not start within {timeout_s:.0f} s")
        address = json.loads(file.read_text())["address"]
        procs += [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
                                    "--no-nanny", "--no-dashboard", "--name", f"w{i}"], **quiet)
                  for i in range(workers)]
        client = connect(address)
        try:
            client.wait_for_workers(workers, timeout=timeout_s)
        finally:
            client.close()
        yield address, procs[1:]
    finally:
        for proc in procs:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
