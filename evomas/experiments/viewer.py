"""Live viewing: a run streams into a rerun viewer while it still writes its ``.rrd``.

``--connect-viewer URL`` streams to a viewer that is already open (its gRPC url,
``rerun+http://HOST:9876/proxy``); ``--serve-web`` starts rerun's gRPC server and web viewer
for a machine without a display (open the printed address in a browser); ``--view`` spawns
a native viewer (it needs a display). Every recording process (the world) streams to the same
url under the run's recording id, as its parts share that id in the file. The server buffers
at most ``SERVER_MEMORY`` for late viewers and drops the oldest beyond that; the file is
written by its own stream and stays whole whatever the viewer does (:class:`evomas.bus.recorder.Recorder`).
A viewer that goes away during the run costs nothing while it runs; at its end rerun's SDK waits
5 s for it before dropping what it could not send.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import os
import re
import signal
import socket
import subprocess
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from evomas.bus import interrupts
from evomas.experiments.args import UsageError

GRPC_PORT, WEB_PORT = 9876, 9090
SERVER_MEMORY = "256MiB"
STOP_GRACE_S = 10.0  # a viewer asked to stop that is still there after this is killed


def rerun_executable() -> str:
    """The rerun binary that comes with rerun-sdk (the one ``python -m rerun_cli`` runs), run
    here directly: through that wrapper, a Ctrl-C could kill the wrapper before it had stopped
    the binary, which then outlived the command."""
    override = os.environ.get("RERUN_CLI_PATH")
    if override:
        return override
    spec = importlib.util.find_spec("rerun_cli")
    if spec is None or spec.origin is None:
        raise UsageError("no rerun viewer: rerun-sdk's rerun_cli is not installed")
    return str(Path(spec.origin).parent / "rerun")


def stop(proc: subprocess.Popen, how: int = signal.SIGINT) -> None:
    """Ask the viewer ``proc`` to stop (``how``), wait for it, kill it after ``STOP_GRACE_S``:
    once this returns it is gone."""
    with contextlib.suppress(ProcessLookupError):
        proc.send_signal(how)
    try:
        proc.wait(STOP_GRACE_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def serve(args: list[str]) -> int:
    """Run the viewer with ``args`` until it exits (its exit code) or Ctrl-C (130, after it
    has stopped: nothing of the command outlives it)."""
    proc = subprocess.Popen([rerun_executable(), *args])
    try:
        return proc.wait()
    except KeyboardInterrupt:
        with interrupts.held():
            stop(proc)
        return 130


def _wait_port(port: int, proc: subprocess.Popen, timeout: float = 20.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc.poll() is not None:
            raise UsageError(f"the rerun viewer exited at once (code {proc.returncode})")
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.1)
    raise UsageError(f"the rerun viewer did not listen on port {port} within {timeout:.0f} s")


def _check_listening(url: str) -> None:
    """A one-line error unless something listens at the gRPC ``url``: rerun's SDK waits 5 s
    for a viewer that is not there each time a stream ends (measured), so this is refused
    before the run starts rather than paid at its end."""
    found = re.fullmatch(r"rerun\+https?://([^/:]+):(\d+)(/.*)?", url)
    if not found:
        raise UsageError(f"bad viewer url {url!r}: expected rerun+http://HOST:PORT/proxy")
    with socket.socket() as s:
        s.settimeout(2.0)
        if s.connect_ex((found[1], int(found[2]))) != 0:
            raise UsageError(f"no rerun viewer listens at {url} (start one with `rerun`, or use --serve-web)")


@contextmanager
def live_viewer(ns: argparse.Namespace) -> Iterator[str | None]:
    """The gRPC url the run streams to (None: no live viewing), with the viewer or server it
    needs started first; a server started here is stopped after the run, a viewer is left open."""
    if ns.connect_viewer:
        _check_listening(ns.connect_viewer)
        yield ns.connect_viewer
        return
    if not (ns.serve_web or ns.view):
        yield None
        return
    if ns.view and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise UsageError("--view needs a display (neither DISPLAY nor WAYLAND_DISPLAY is set): use --serve-web")
    args = ["--serve-web", "--web-viewer-port", str(WEB_PORT), "--server-memory-limit", SERVER_MEMORY] \
        if ns.serve_web else ["--memory-limit", "25%"]
    proc = subprocess.Popen([rerun_executable(), "--port", str(GRPC_PORT), *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        _wait_port(GRPC_PORT, proc)
        url = f"rerun+http://127.0.0.1:{GRPC_PORT}/proxy"
        if ns.serve_web:
            print(f"web viewer: http://127.0.0.1:{WEB_PORT}/?url={url}", flush=True)
        yield url
    finally:
        if ns.serve_web:
            stop(proc, signal.SIGTERM)
