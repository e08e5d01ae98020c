"""Where batch work runs: local worker processes, or a Dask cluster.

A task is a top-level function and its arguments (picklable, pure: its result depends on its
arguments only), so it gives the same result wherever it runs, and a task whose worker dies can
simply be run again. :func:`run_tasks` yields ``(index, result)`` as tasks finish, in any order.

- Local (the default): ``workers`` processes started with ``spawn``; a task may report its
  progress through :func:`report` (the number of its runs still going).
- Dask (``scheduler="tcp://HOST:PORT"``, the optional ``cluster`` extra): each task is one
  future of a ``distributed.Client``. Dask runs a task again on another worker when its worker
  dies. The workers need evomas installed (the same version); each worker process's first task
  loads the compiled cores (:func:`experiments.cores.warm`), from numba's cache when the worker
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
from pathlib import Path
from typing import Any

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
        from experiments import cores

        _warm_s = took = cores.warm()
    return fn(*args), took, socket.gethostname()


def run_tasks(fn: Callable, tasks: list[tuple], scheduler: str | None = None, workers: int = 2,
              on_progress: Callable[[int, int], None] | None = None,
              on_remote: Callable[[float | None, str], None] | None = None) -> Iterator[tuple[int, Any]]:
    """``fn(*tasks[i])`` for every i, yielded as ``(i, result)`` when each is done.

    ``on_progress(i, left)``: a local task's own report (:func:`report`); ``on_remote(seconds,
    host)``: where a Dask task ran, and what loading the compiled cores took it (None when its
    worker process had loaded them already)."""
    if not tasks:
        return
    if scheduler is None:
        yield from _local(fn, tasks, workers, on_progress)
    else:
        yield from _dask(fn, tasks, scheduler, on_remote)


def _local(fn: Callable, tasks: list[tuple], workers: int,
           on_progress: Callable[[int, int], None] | None) -> Iterator[tuple[int, Any]]:
    context = multiprocessing.get_context("spawn")
    progress = context.Queue()
    pool = context.Pool(min(workers, len(tasks)), initializer=_init_worker, initargs=(progress,))
    try:
        results = pool.imap_unordered(_call_local, [(i, fn, args) for i, args in enumerate(tasks)])
        done = 0
        while done < len(tasks):
            with contextlib.suppress(multiprocessing.TimeoutError):
                yield results.next(timeout=0.25)
                done += 1
            _drain(progress, on_progress)
    finally:
        pool.terminate()
        pool.join()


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


def _dask(fn: Callable, tasks: list[tuple], scheduler: str,
          on_remote: Callable[[float | None, str], None] | None) -> Iterator[tuple[int, Any]]:
    from distributed import as_completed

    client = connect(scheduler)
    futures = {}
    try:
        for i, args in enumerate(tasks):
            futures[client.submit(_call_remote, fn, args, pure=False)] = i
        for future in as_completed(futures):
            result, seconds, host = future.result()
            if on_remote is not None:
                on_remote(seconds, host)
            yield futures[future], result
    finally:
        client.cancel(list(futures))
        client.close()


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
