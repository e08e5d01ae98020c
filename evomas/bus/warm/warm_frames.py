"""The warm parent's wire: length-prefixed JSON frames on a Unix socket, the first frame of a
spawn request carrying the child's standard streams as file descriptors (SCM_RIGHTS).

Shared by the parent (:mod:`evomas.bus.warm_parent`) and its callers
(:mod:`evomas.bus.warm_spawn`), so the layout of a frame is written once.
"""

from __future__ import annotations

import json
import os
import select
import socket
import struct
import time
from pathlib import Path
from typing import Any

HEADER = struct.Struct(">I")  # the frame's length in bytes
MAX_FDS = 4  # stdin, stdout, stderr; from the parent to a spare, also the pipe it says it started on
MAX_FRAME = 16 << 20  # a settings JSON of a few MB still fits; anything larger is refused


class FrameError(ConnectionError):
    """The other end closed, timed out or sent something that is not a frame."""


def send_frame(sock: socket.socket, body: dict[str, Any], fds: list[int] = ()) -> None:
    """Send ``body`` as one frame, with ``fds`` (at most three) on its first bytes."""
    data = json.dumps(body).encode()
    frame = HEADER.pack(len(data)) + data
    sent = socket.send_fds(sock, [frame], list(fds)) if fds else sock.send(frame)
    if sent < len(frame):
        sock.sendall(frame[sent:])


def recv_frame(sock: socket.socket, timeout: float | None = None) -> tuple[dict[str, Any], list[int]]:
    """One frame and the file descriptors that came with it; :class:`FrameError` on EOF, on a
    bad frame or after ``timeout`` seconds (None: wait as long as it takes)."""
    end = None if timeout is None else time.monotonic() + timeout
    head, fds = _read(sock, HEADER.size, end, with_fds=True)
    (size,) = HEADER.unpack(head)
    if size > MAX_FRAME:
        _close_all(fds)
        raise FrameError(f"a frame of {size} bytes (at most {MAX_FRAME})")
    body, _ = _read(sock, size, end)
    try:
        return json.loads(body), fds
    except ValueError as err:
        _close_all(fds)
        raise FrameError(f"not a JSON frame: {err}") from None


def _read(sock: socket.socket, n: int, end: float | None, with_fds: bool = False) -> tuple[bytes, list[int]]:
    data, fds = b"", []
    while len(data) < n:
        if end is not None and not select.select([sock], [], [], max(0.0, end - time.monotonic()))[0]:
            _close_all(fds)
            raise FrameError("timed out")
        if with_fds and not data:
            chunk, got, _, _ = socket.recv_fds(sock, n, MAX_FDS)
            fds += got
        else:
            chunk = sock.recv(n - len(data))
        if not chunk:
            _close_all(fds)
            raise FrameError("closed")
        data += chunk
    return data, fds


def _close_all(fds: list[int]) -> None:
    for fd in fds:
        os.close(fd)


def socket_path(folder: Path, digest: str) -> Path:
    """Where the warm parent of ``digest`` listens: ``<folder>/<16 hex>.sock``."""
    return folder / f"{digest[:16]}.sock"
