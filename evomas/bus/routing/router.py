"""The embedded Zenoh router: a Python session in router mode holding the run's ACL.

Run as ``python -m evomas.bus.routing.router CONFIG.json [PARENT_PID]`` where the JSON file (mode 0600)
holds the endpoint, the credentials file, the router password and the access-control
section. It serves until SIGTERM or SIGINT (or until its parent dies), then closes its session.
"""

from __future__ import annotations

import json
import signal
import sys
import threading
from pathlib import Path

import zenoh

from evomas.bus.routing.acl import write_private
from evomas.bus.routing.config import Endpoint, router_config
from evomas.bus.session import parent_gone


def write_router_file(path: Path, endpoint: Endpoint, credentials: Path, password: str,
                      access_control: dict, tls: tuple[str, str] | None = None, mesh: tuple[str, ...] = ()) -> Path:
    """Store everything the router process needs in one private JSON file (``tls``: its key
    and certificate files on a TLS endpoint; ``mesh``: the routers it connects to)."""
    spec = {"endpoint": endpoint.locator, "credentials": str(credentials),
            "password": password, "access_control": access_control, "tls": tls, "mesh": list(mesh)}
    return write_private(path, json.dumps(spec))


def serve(spec_path: Path, parent_pid: int | None = None) -> None:
    """Open the router session and block until SIGTERM/SIGINT."""
    spec = json.loads(Path(spec_path).read_text())
    conf = router_config(Endpoint(spec["endpoint"]), spec["credentials"], spec["password"],
                         spec["access_control"], spec.get("tls"), tuple(spec.get("mesh", ())))
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    session = zenoh.open(conf)
    try:
        print("router ready", flush=True)
        while not stop.wait(0.2):
            if parent_pid is not None and parent_gone(parent_pid):
                break
    finally:
        session.close()


if __name__ == "__main__":
    serve(Path(sys.argv[1]), int(sys.argv[2]) if len(sys.argv) > 2 else None)
