"""What a child of the warm parent does once forked: become the process its request names,
set up as ``python -m MODULE ARGS`` (or ``python SCRIPT ARGS``) would have set it up, run it and
end with its exit code; or, as a spare, first import the modules that start threads and then
wait for the one request it will serve (:mod:`evomas.bus.warm.warm_parent`)."""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import importlib
import inspect
import os
import runpy
import signal
import socket
import sys
import traceback
from pathlib import Path
from typing import Any, NoReturn

from evomas.bus.warm.warm_frames import FrameError, recv_frame, send_frame

STREAMS = (0, 1, 2)


def become(request: dict[str, Any], fds: list[int]) -> NoReturn:
    """Turn this forked child into the requested process and run it; never returns."""
    code = 1
    try:
        _set_up(request, fds)
        code = _run(str(request["target"]), [str(a) for a in request.get("args", [])])
    except BaseException as err:  # nothing may return into the parent's loop
        code = _exit_code(err)
    _end(code)


def wait_as_spare(sock: socket.socket, modules: tuple[str, ...]) -> NoReturn:
    """Import rerun and ``modules`` (their imports start threads: this child's own), then wait
    for one request on ``sock`` and become it; end quietly if the parent goes first."""
    for module in ("rerun", *modules):
        try:
            importlib.import_module(module)
        except Exception:  # the process it becomes imports it again, and fails as a fresh one would
            traceback.print_exc()
    with contextlib.suppress(OSError):  # the parent may have handed over its request and closed already
        send_frame(sock, {"ready": True})
    try:
        request, fds = recv_frame(sock)
    except FrameError as err:  # the parent went without handing over a request
        print(f"warm spare {os.getpid()}: no request ({err})", file=sys.stderr, flush=True)
        os._exit(1)
    sock.close()
    become(request, fds)


def _set_up(request: dict[str, Any], fds: list[int]) -> None:
    """A session, streams, folder, environment and ``sys`` of its own, as a fresh interpreter's."""
    os.setsid()
    for target, fd in zip(STREAMS, fds[:3], strict=True):
        os.dup2(fd, target)
        os.close(fd)
    os.chdir(request.get("cwd") or "/")
    os.environ.clear()
    os.environ.update({str(k): str(v) for k, v in request.get("env", {}).items()})
    target = str(request["target"])
    sys.path[0] = os.path.dirname(os.path.abspath(target)) if target.endswith(".py") else os.getcwd()
    sys.executable = str(request.get("python") or sys.executable)  # the caller's name for it (python, python3)
    command = [sys.executable, *([] if target.endswith(".py") else ["-m"]), target, *request.get("args", [])]
    retitle([str(word) for word in command])
    for started in fds[3:]:  # the parent answers the caller with this pid once it is closed
        os.close(started)


def retitle(words: list[str]) -> None:
    """Make ``ps`` and ``pgrep -f`` show ``words`` as this process's command line, as they would
    for a fresh ``python -m MODULE ARGS``: the words are written over the parent's own command
    line in place (the memory that Linux's ``/proc/PID/cmdline`` reads), cut to its length."""
    try:
        fields = Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()
        start, end = int(fields[45]), int(fields[46])  # arg_start, arg_end: proc(5) fields 48 and 49
    except (OSError, IndexError, ValueError):
        return
    room = end - start
    if room < 2:
        return
    title = b"\0".join(w.encode(errors="replace") for w in words)[:room - 1]
    ctypes.memmove(start, title + b"\0" * (room - len(title)), room)


def _run(target: str, args: list[str]) -> int:
    """Run the target with ``args`` as its command line; its exit code."""
    if target.endswith(".py"):
        sys.argv = [target, *args]
        runpy.run_path(target, run_name="__main__")
        return 0
    module = importlib.import_module(target)
    sys.argv = [getattr(module, "__file__", None) or target, *args]
    entry = getattr(module, "main", None)
    if callable(entry) and _takes_no_arguments(entry):
        result = entry()
        return result if isinstance(result, int) else 0
    runpy.run_module(target, run_name="__main__", alter_sys=True)
    return 0


def _takes_no_arguments(fn: Any) -> bool:
    try:
        params = inspect.signature(fn).parameters.values()
    except (TypeError, ValueError):
        return False
    return all(p.default is not p.empty or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD) for p in params)


def _exit_code(err: BaseException) -> int:
    """The exit code a fresh interpreter would end with on ``err``."""
    if isinstance(err, SystemExit):
        if err.code is None or isinstance(err.code, int):
            return err.code or 0
        print(err.code, file=sys.stderr)
        return 1
    if isinstance(err, KeyboardInterrupt):  # as CPython does: end by the signal itself
        _flush()
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGINT)
    traceback.print_exception(err)
    return 1


def _flush() -> None:
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass


def _end(code: int) -> NoReturn:
    """End as an interpreter ends: exit hooks, flushed streams, then the exit code."""
    try:
        atexit._run_exitfuncs()
    except BaseException:  # noqa: BLE001 - an exit hook's failure must not hide the exit code
        traceback.print_exc()
    _flush()
    os._exit(code)
