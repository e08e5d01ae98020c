"""How a process of a run identifies itself and opens its Zenoh session.

Every process started by the launcher gets the same command-line shape
(``--run RUN --name NAME --connect ENDPOINT [--ca FILE] [--parent-pid PID] [--recordings DIR]
[--params JSON]``) and its password in the environment (``EVOMAS_PASSWORD``), or reads it
from a credentials file (``--credentials FILE``) when started by hand on another host.
"""

from __future__ import annotations

import argparse
import json
import os
import select
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh

from evomas.bus.keys import check_actor_name, check_run_id, user_of
from evomas.bus.routing.acl import read_password
from evomas.bus.routing.config import CONNECT_TIMEOUT_MS, Endpoint, client_config, use_one_thread_runtime

PASSWORD_ENV = "EVOMAS_PASSWORD"


@dataclass(frozen=True)
class ProcessContext:
    """Identity of one process of a run, and its settings."""

    run: str
    name: str
    endpoint: Endpoint
    password: str
    parent_pid: int | None = None
    recordings: Path | None = None
    params: dict[str, Any] = field(default_factory=dict)
    viewer: str | None = None  # a rerun gRPC url that a recording process also streams to
    incarnation: int = 0  # how many times this actor was started before (0: its first start)

    @property
    def user(self) -> str:
        return user_of(self.name)

    def open_session(self, connect_timeout_ms: int = CONNECT_TIMEOUT_MS) -> zenoh.Session:
        """A client session with this process's credentials (close it!)."""
        use_one_thread_runtime()
        return zenoh.open(client_config(self.endpoint, self.user, self.password,
                                        connect_timeout_ms))

    def argv(self) -> list[str]:
        """The command-line arguments that rebuild this context (password excluded)."""
        args = ["--run", self.run, "--name", self.name, "--connect", self.endpoint.locator]
        for backup in self.endpoint.backups:
            args += ["--backup", backup]
        if self.endpoint.ca:
            args += ["--ca", self.endpoint.ca]
        if self.parent_pid is not None:
            args += ["--parent-pid", str(self.parent_pid)]
        if self.recordings is not None:
            args += ["--recordings", str(self.recordings)]
        if self.params:
            args += ["--params", json.dumps(self.params)]
        if self.viewer:
            args += ["--viewer", self.viewer]
        if self.incarnation:
            args += ["--incarnation", str(self.incarnation)]
        return args


def parse_context(argv: list[str] | None = None, name: str | None = None) -> ProcessContext:
    """Parse the standard process arguments; ``name`` fixes the actor name if given."""
    parser = argparse.ArgumentParser()
    parser.add_argument("--run", required=True)
    parser.add_argument("--name", default=name, required=name is None)
    parser.add_argument("--connect", required=True)
    parser.add_argument("--parent-pid", type=int)
    parser.add_argument("--recordings", type=Path)
    parser.add_argument("--params", default="{}")
    parser.add_argument("--credentials", type=Path)
    parser.add_argument("--ca", default="", help="the run's CA certificate (a tls/ endpoint)")
    parser.add_argument("--backup", action="append", default=[], help="another router of the run (failover)")
    parser.add_argument("--viewer")
    parser.add_argument("--incarnation", type=int, default=0, help="earlier starts of this actor (a restart: >= 1)")
    ns = parser.parse_args(argv)
    check_run_id(ns.run)
    check_actor_name(ns.name)
    password = os.environ.get(PASSWORD_ENV)
    if password is None:
        if ns.credentials is None:
            parser.error(f"no password: set {PASSWORD_ENV} or pass --credentials FILE")
        password = read_password(ns.credentials, user_of(ns.name))
    endpoint = Endpoint(Endpoint.parse(ns.connect, ns.ca).locator, ns.ca, tuple(Endpoint.parse(b).locator
                                                                                for b in ns.backup))
    return ProcessContext(ns.run, ns.name, endpoint, password, ns.parent_pid,
                          ns.recordings, json.loads(ns.params), ns.viewer, ns.incarnation)


_WATCHED: dict[int, int | None] = {}  # pid -> a pidfd of it (None: it was gone when first asked)


def parent_gone(pid: int) -> bool:
    """Whether process ``pid``, the launcher that started this one, has ended. It need not be
    this process's parent: a process forked by the warm parent has that one as its parent, so
    the launcher is watched through a pidfd (opened on the first call), not ``getppid``."""
    if os.getppid() == pid:
        return False
    if pid not in _WATCHED:
        try:
            _WATCHED[pid] = os.pidfd_open(pid)
        except ProcessLookupError:
            _WATCHED[pid] = None
    fd = _WATCHED[pid]
    return fd is None or bool(select.select([fd], [], [], 0)[0])
