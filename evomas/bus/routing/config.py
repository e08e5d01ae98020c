"""Zenoh configuration, in one place.

Only the router listens; the world, the actors and the launcher are clients (since zenoh
1.9 a router does not relay between peers, and the access-control list is enforced only
at the router). Multicast and gossip scouting are off, the scouting delay is 0 (a router
otherwise takes 0.5 s to start), the lease is about 1 s so a frozen process is declared
dead after it, and clients retry the connection for ``connect_timeout_ms`` in case they
start before the router is ready.

Every actor process (the world included) runs zenoh's network and application tasks on one
tokio thread (:func:`use_one_thread_runtime`: ``ZENOH_RUNTIME``, read when the process opens
its first session; a value already in the environment wins). Zenoh's default spreads a
message's path over several runtimes of two threads each, and every hand-over between them
is a thread wake-up; with two cores and up to 34 processes those wake-ups are most of a
hop's latency: on one thread, same-hour A/Bs ran the 4-robot lockstep and the 22 joints
faster and cut the actor layer's hop by a quarter. (Running the subscriber callbacks on
zenoh's thread as well, ``indirect=False``, was no faster and cut a one-way flood to a third:
the one network thread then waits for the GIL at every sample.) The router keeps zenoh's
default threads: with one thread (or one runtime of two) a router whose queue towards a busy
subscriber is full blocks the thread that could empty it, and bursts through it lost a
quarter to a half of their messages (docs/design/bus.md).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass

import zenoh

LEASE_MS = 1000
KEEP_ALIVE = 4  # keep-alives per lease: a frozen peer misses them within LEASE_MS
CONNECT_TIMEOUT_MS = 5000
RUNTIME_ENV = "ZENOH_RUNTIME"
ONE_THREAD_RUNTIME = "(rx: (handover: app), tx: (handover: app), acc: (handover: app), net: (handover: app), " \
                     "app: (worker_threads: 1))"


KINDS = ("tcp", "tls", "unixsock-stream")


@dataclass(frozen=True)
class Endpoint:
    """Where the router listens: ``unixsock-stream/<path>``, ``tcp/HOST:PORT`` (a trusted lab
    network: in clear) or ``tls/HOST:PORT`` (encrypted; ``ca`` is the run's CA certificate
    that a client verifies the router against, :mod:`evomas.bus.routing.tls`)."""

    locator: str
    ca: str = ""
    backups: tuple[str, ...] = ()  # more routers of the run, tried in order when this one is gone

    @property
    def locators(self) -> list[str]:
        """Every router a client may connect to, the first one first."""
        return [self.locator, *self.backups]

    @property
    def tls(self) -> bool:
        return self.locator.startswith("tls/")

    @property
    def host(self) -> str:
        return self.locator.partition("/")[2].rpartition(":")[0]

    @classmethod
    def unix(cls, path: str) -> Endpoint:
        return cls(f"unixsock-stream/{path}")

    @classmethod
    def parse(cls, text: str, ca: str = "") -> Endpoint:
        """Accept ``tcp/HOST:PORT``, ``tls/HOST:PORT`` or ``unixsock-stream/PATH``; raise
        ValueError otherwise."""
        kind, _, rest = text.partition("/")
        if kind not in KINDS or not rest:
            raise ValueError(f"bad endpoint {text!r}: expected tcp/HOST:PORT, tls/HOST:PORT or unixsock-stream/PATH")
        if kind != "unixsock-stream":
            host, _, port = rest.rpartition(":")
            if not host or not port.isdigit() or not 0 < int(port) < 65536:
                raise ValueError(f"bad endpoint {text!r}: expected {kind}/HOST:PORT")
        return cls(text, ca)


def _common() -> dict:
    return {
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}, "delay": 0},
        "transport": {"link": {"tx": {"lease": LEASE_MS, "keep_alive": KEEP_ALIVE}}},
    }


def use_one_thread_runtime() -> None:
    """Ask zenoh for a single runtime thread in this process (call before the first session)."""
    os.environ.setdefault(RUNTIME_ENV, ONE_THREAD_RUNTIME)


def client_config(endpoint: Endpoint, user: str, password: str,
                  connect_timeout_ms: int = CONNECT_TIMEOUT_MS) -> zenoh.Config:
    """A client session that connects to the run's router with its own credentials."""
    conf = _common()
    conf["mode"] = "client"
    conf["connect"] = {"endpoints": endpoint.locators,
                       "timeout_ms": {"client": connect_timeout_ms}}
    conf["listen"] = {"endpoints": []}
    conf["transport"]["auth"] = {"usrpwd": {"user": user, "password": password}}
    # A put that has waited a lease for room in the send queue closes the link (zenoh's default:
    # 5 s), so that a client whose router died mid-put fails over as fast as the lease tells it
    # to: the world puts from the thread that holds its lock (evomas.world.clock), and waited 5 s there.
    conf["transport"]["link"]["tx"]["queue"] = {"congestion_control": {"block": {"wait_before_close": LEASE_MS * 1000}}}
    if endpoint.tls:
        if not endpoint.ca:
            raise ValueError(f"{endpoint.locator}: a TLS endpoint needs the run's CA certificate (--ca FILE)")
        conf["transport"]["link"]["tls"] = {"root_ca_certificate": endpoint.ca}
    return zenoh.Config.from_json5(json.dumps(conf))


def router_config(endpoint: Endpoint, credentials_file: str, router_password: str,
                  access_control: dict, tls: tuple[str, str] | None = None,
                  mesh: tuple[str, ...] = ()) -> zenoh.Config:
    """The router: listens on ``endpoint``, checks user/password, applies ``access_control``;
    on a TLS endpoint it presents ``tls`` = (private key file, certificate file); it connects
    to the routers ``mesh`` (logging in as ``router``), so that clients of either reach each other."""
    conf = _common()
    conf["mode"] = "router"
    conf["listen"] = {"endpoints": [endpoint.locator]}
    conf["connect"] = {"endpoints": list(mesh)}
    conf["transport"]["auth"] = {"usrpwd": {"user": "router", "password": router_password,
                                            "dictionary_file": credentials_file}}
    conf["access_control"] = access_control
    if endpoint.tls:
        key, certificate = tls
        conf["transport"]["link"]["tls"] = {"listen_private_key": key, "listen_certificate": certificate}
    return zenoh.Config.from_json5(json.dumps(conf))
