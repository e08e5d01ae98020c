"""Runs that leave the machine: TLS with a CA of the run's own, and least-privilege credentials."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import zenoh

from evomas.bus.launcher import ActorSpec, Launcher
from evomas.bus.routing.acl import read_password
from evomas.bus.routing.config import Endpoint, client_config
from evomas.bus.session import PASSWORD_ENV
from evomas.experiments import cli
from evomas.world.clock import ClockSettings
from evomas.world.demo_world import DemoWorldSettings

pytestmark = [pytest.mark.processes, pytest.mark.timeout(120)]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def tls_bus(run_id, recordings):
    listen = Endpoint.parse(f"tls/127.0.0.1:{free_port()}")
    with Launcher(run_id, {"robot/3": [], "robot/4": []}, recordings, record=False, listen=listen) as launcher:
        opened = []

        def open_as(user: str, endpoint: Endpoint | None = None, password: str | None = None):
            pw = launcher.passwords[user] if password is None else password
            opened.append(zenoh.open(client_config(endpoint or launcher.endpoint, user, pw, 2000)))
            return opened[-1]

        yield launcher, open_as
        for s in opened:
            s.close()


def test_the_run_makes_its_own_ca_and_keeps_no_ca_key(tls_bus):
    launcher, _ = tls_bus
    folder = launcher.run_dir / "tls"
    assert sorted(p.name for p in folder.iterdir()) == ["ca.pem", "router.key", "router.pem"]
    assert stat.S_IMODE(os.stat(folder / "router.key").st_mode) == 0o600
    assert launcher.endpoint.ca == str(folder / "ca.pem")


def test_a_client_verifies_the_router_against_the_runs_ca(tls_bus, tmp_path):
    launcher, open_as = tls_bus
    got, event = [], threading.Event()
    world, robot = open_as("world"), open_as("robot-4")
    world.declare_subscriber(launcher.keys.act("robot/4"), lambda s: (got.append(s), event.set()))
    time.sleep(0.3)
    robot.put(launcher.keys.act("robot/4"), b"x")
    assert event.wait(5), "a put over TLS must arrive"
    # the router's own certificate is not a CA: verified against it, the router is refused
    stranger = Endpoint(launcher.endpoint.locator, str(launcher.run_dir / "tls" / "router.pem"))
    with pytest.raises(zenoh.ZError):
        open_as("robot-3", stranger)
    with pytest.raises(ValueError, match="needs the run's CA"):
        client_config(Endpoint(launcher.endpoint.locator), "robot-3", "x")


def test_the_password_check_and_the_acl_hold_over_tls(tls_bus):
    launcher, open_as = tls_bus
    with pytest.raises(zenoh.ZError):
        open_as("robot-3", password="wrong")
    keys = launcher.keys
    r3, r4, world = open_as("robot-3"), open_as("robot-4"), open_as("world")
    spy, control, event = [], [], threading.Event()
    r3.declare_subscriber(keys.area("robot/4"), spy.append)
    r3.declare_subscriber(keys.area("world"), spy.append)
    world.declare_subscriber(keys.act("robot/4"), lambda s: (control.append(s), event.set()))
    time.sleep(0.3)
    world.put(keys.telemetry("world"), b"w")
    r4.put(keys.act("robot/4"), b"x")
    assert event.wait(5)
    time.sleep(0.2)
    assert spy == [], "a robot's credentials must read neither another robot's area nor the world's"


def test_credentials_gives_only_the_named_actors_and_never_a_supervisor(tls_bus, capsys, tmp_path):
    launcher, _ = tls_bus
    args = ["credentials", "--recordings", str(launcher.recordings), "--run", launcher.run]
    out = tmp_path / "robot3.cred"
    assert cli.main([*args, "robot/3", "--out", str(out)]) == 0
    assert stat.S_IMODE(os.stat(out).st_mode) == 0o600
    assert out.read_text() == f"robot-3:{launcher.passwords['robot-3']}\n"
    assert read_password(out, "robot-3") == launcher.passwords["robot-3"]
    capsys.readouterr()
    assert cli.main([*args, "robot/3", "robot/4"]) == 0
    assert capsys.readouterr().out.splitlines() == [f"robot-{i}:{launcher.passwords[f'robot-{i}']}" for i in (3, 4)]
    for forbidden in ("world", "launcher", "robot/9"):
        with pytest.raises(SystemExit) as exit_:
            cli.main([*args, forbidden])
        assert exit_.value.code == 2
        assert "no actor user" in capsys.readouterr().err


@contextlib.contextmanager
def _by_hand(run_id, recordings, tmp_path, max_ticks):
    """A lockstep demo run over TLS: demo/0 started by the launcher, demo/1 by hand with its own
    credentials and the CA, as on another host; yields (the launcher, the `evomas actor` process)
    once every actor is alive."""
    listen = Endpoint.parse(f"tls/127.0.0.1:{free_port()}")
    topology = {"demo/0": [], "demo/1": []}
    with Launcher(run_id, topology, recordings, record=False, listen=listen) as launcher:
        own = tmp_path / "demo1.cred"
        assert cli.main(["credentials", "demo/1", "--run", run_id, "--recordings", str(recordings),
                         "--out", str(own)]) == 0
        clock = ClockSettings(("demo/0", "demo/1"), max_ticks=max_ticks)
        launcher.spawn(ActorSpec("world", "evomas.world.demo_world", DemoWorldSettings(clock)))
        launcher.spawn(ActorSpec("demo/0", "evomas.agents.echo"))
        env = {k: v for k, v in os.environ.items() if k != PASSWORD_ENV}
        by_hand = subprocess.Popen(
            [sys.executable, "-m", "evomas.experiments.cli", "actor", "demo", "--id", "1", "--run", run_id,
             "--connect", launcher.endpoint.locator, "--credentials", str(own), "--ca", launcher.endpoint.ca],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        try:
            launcher.wait_alive(["world", "demo/0", "demo/1"])
            yield launcher, by_hand
        finally:
            by_hand.kill()
            by_hand.wait(10)


def test_an_actor_started_by_hand_over_tls_needs_only_its_credentials_and_the_ca(run_id, recordings, tmp_path):
    """As on another host: `evomas credentials` gives its one line, the run's ca.pem verifies the
    router; the actor joins the lockstep world and ends with the run (exit 0, one line)."""
    with _by_hand(run_id, recordings, tmp_path, 300) as (launcher, by_hand):
        assert launcher.wait_exit("world", 60) == 0
        _, err = by_hand.communicate(timeout=30)
    assert by_hand.returncode == 0 and "the run has ended" in err, err


def _actor_of(run_id: str, name: str) -> list[int]:
    """The pids of the actor process ``name`` of run ``run_id``."""
    return [int(p.name) for p in Path("/proc").iterdir() if p.name.isdigit() and run_id in _cmdline(p)
            and f"--name {name} " in _cmdline(p)]


def _cmdline(proc: Path) -> str:
    try:
        return (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT, signal.SIGKILL])
def test_a_signal_to_an_actor_started_by_hand_ends_it_and_the_run_sees_it_dead(run_id, recordings, tmp_path, sig):
    with _by_hand(run_id, recordings, tmp_path, 100_000) as (launcher, by_hand):
        by_hand.send_signal(sig)
        assert launcher.wait_for(lambda: not launcher.alive.get("demo/1"), 3.0), "the run did not see it go"
        _, err = by_hand.communicate(timeout=30)
        deadline = time.monotonic() + 5
        while _actor_of(run_id, "demo/1") and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _actor_of(run_id, "demo/1"), "the actor's own process is left"
    if sig == signal.SIGKILL:
        assert by_hand.returncode == -9
    else:
        assert by_hand.returncode == 130
        assert err.strip().splitlines()[-1] == "evomas: interrupted; demo/1 stopped and left the run"
