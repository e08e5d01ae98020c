"""Liveliness, supervision and clean-up over real processes and a real router."""

import os
import signal
import subprocess
import sys
import time

import pytest

from evomas.bus.actor import ROUTER_LOST_S
from evomas.bus.keys import user_of
from evomas.bus.launcher import ActorSpec, Launcher
from evomas.bus.recorder import summarise
from evomas.bus.routing.config import ONE_THREAD_RUNTIME, RUNTIME_ENV
from evomas.bus.session import PASSWORD_ENV
from evomas.bus.supervision import RestartPolicy
from evomas.bus.warm.warm_spawn import FreshSpawner
from evomas.world.clock import ClockSettings
from evomas.world.demo_world import DemoWorldSettings
from tests.conftest import process_gone

pytestmark = [pytest.mark.processes, pytest.mark.timeout(90)]
TOPOLOGY = {"demo/0": [], "demo/1": []}


def first_event(launcher, name, kinds, timeout):
    found = []
    launcher.wait_for(lambda: found or found.extend(
        e for e in launcher.events if e.name == name and e.kind in kinds), timeout, step=0.001)
    return found[0] if found else None


def test_sigkilled_actor_is_reported_dead_within_100ms(run_id, recordings):
    with Launcher(run_id, TOPOLOGY, recordings, record=False) as launcher:
        launcher.spawn(ActorSpec("demo/0", "evomas.agents.echo"))
        launcher.wait_alive(["demo/0"])
        killed_at = time.monotonic()
        launcher.kill("demo/0")
        event = first_event(launcher, "demo/0", {"dead"}, 5)
        assert event is not None
        assert event.time - killed_at < 0.1


def test_frozen_actor_is_reported_within_1_5s(run_id, recordings):
    with Launcher(run_id, TOPOLOGY, recordings, record=False) as launcher:
        launcher.spawn(ActorSpec("demo/0", "evomas.agents.echo"))
        launcher.spawn(ActorSpec("demo/1", "evomas.agents.echo"))
        launcher.wait_alive(["demo/0", "demo/1"])
        time.sleep(0.3)  # heartbeats flowing
        frozen_at = time.monotonic()
        launcher.kill("demo/0", signal.SIGSTOP)
        event = first_event(launcher, "demo/0", {"dead", "hung"}, 5)
        assert event is not None
        assert event.time - frozen_at < 1.5
        # The other actor lives on. (A "hung" of it is not asserted away: on this 2-core
        # machine a load spike can delay any process's heartbeats by a second.)
        assert not [e for e in launcher.events if e.name == "demo/1" and e.kind in ("dead", "exited")]
        assert launcher.alive["demo/1"]


def test_dead_actor_is_restarted_until_its_intensity_is_spent(run_id, recordings):
    """on-crash, at most 1 restart in 60 s: the first kill is restarted as incarnation 1, the
    second is not (OTP's restart intensity), and the first process is reaped at close."""
    with Launcher(run_id, TOPOLOGY, recordings, record=False) as launcher:
        launcher.spawn(ActorSpec("demo/0", "evomas.agents.echo", restart=RestartPolicy("on-crash", 1, 60)))
        launcher.wait_alive(["demo/0"])
        old = launcher.pid("demo/0")
        launcher.kill("demo/0")
        assert first_event(launcher, "demo/0", {"restarted"}, 10) is not None
        new = launcher.pid("demo/0")
        assert new != old and "--incarnation\x001" in open(f"/proc/{new}/cmdline").read()
        assert launcher.wait_for(lambda: launcher.alive["demo/0"], 20)
        launcher.kill("demo/0")
        assert first_event(launcher, "demo/0", {"gave up"}, 10) is not None
        assert launcher.wait_for(lambda: launcher.procs["demo/0"].poll() is not None, 5)
        assert sum(e.kind == "restarted" for e in launcher.events) == 1
    assert process_gone(old) and process_gone(new)


def run_demo(launcher, ticks):
    clock = ClockSettings(tuple(TOPOLOGY), max_ticks=ticks)
    launcher.spawn(ActorSpec("world", "evomas.world.demo_world", DemoWorldSettings(clock)))
    for name in TOPOLOGY:
        launcher.spawn(ActorSpec(name, "evomas.agents.echo"))
    launcher.wait_alive(["world", *TOPOLOGY])


def all_pids(launcher):
    return [p.pid for p in launcher.procs.values()]


def test_normal_run_leaves_nothing_and_a_verified_recording(run_id, recordings):
    with Launcher(run_id, TOPOLOGY, recordings) as launcher:
        run_demo(launcher, 50)
        assert launcher.wait_exit("world", 60) == 0
        pids = all_pids(launcher) + [launcher._router.pid]
    assert all(process_gone(p) for p in pids)
    assert not (recordings / run_id).exists()
    summary = summarise(launcher.merged)
    assert summary.recording_id == run_id
    assert summary.tick_range == (0, 49)
    assert summary.entities["/demo/0/total"] == 50


def test_exception_inside_the_run_still_cleans_up(run_id, recordings):
    pids = []
    with pytest.raises(RuntimeError, match="boom"), Launcher(run_id, TOPOLOGY, recordings) as launcher:
        run_demo(launcher, 10**6)
        pids = all_pids(launcher) + [launcher._router.pid]
        assert launcher.wait_for(lambda: launcher.tick > 200, 30)
        time.sleep(0.5)  # rerun flushes its batches every few hundred ms
        launcher.kill("demo/1")  # a killed part must still merge
        time.sleep(0.3)
        raise RuntimeError("boom")
    assert pids and all(process_gone(p) for p in pids)
    assert not (recordings / run_id).exists()
    assert summarise(launcher.merged).entities["/demo/1/total"] > 0


def test_sigint_to_the_cli_stops_every_process(recordings):
    cmd = [sys.executable, "-m", "evomas.experiments.cli", "demo", "--ticks", "1000000", "--no-progress",
           "--recordings", str(recordings)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 30
        pids_file = None
        while time.monotonic() < deadline and pids_file is None:
            found = list(recordings.glob("*/pids.json"))
            pids_file = found[0] if found else None
            time.sleep(0.05)
        assert pids_file is not None
        # Interrupt a run that is going: once the world records (a busy machine may take
        # seconds to start it; interrupted before any part exists, there is nothing to merge).
        part = pids_file.parent / "world.rrd"
        while time.monotonic() < deadline + 30 and not (part.exists() and part.stat().st_size > 0):
            time.sleep(0.05)
        time.sleep(0.5)
        children = [int(p) for p in __import__("json").loads(pids_file.read_text()).values()]
        proc.send_signal(signal.SIGINT)
        try:
            out, err = proc.communicate(timeout=60)  # the clean-clone CI's busy minutes took more than 30 s
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate()
            raise AssertionError(f"the CLI did not exit 60 s after SIGINT; its stderr ended: {err[-2000:]}") from None
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err
    assert all(process_gone(p) for p in children)
    run = pids_file.parent.name  # merged, with its resolved file: an interrupted run can be repeated
    assert sorted(p.name for p in recordings.iterdir()) == [f"{run}.rrd", f"{run}.toml"]
    leftovers = subprocess.run(["pgrep", "-f", pids_file.parent.name], capture_output=True, text=True)
    assert leftovers.stdout.strip() == "", leftovers.stdout
    assert os.path.getsize(recordings / f"{pids_file.parent.name}.rrd") > 0


def test_an_actor_drops_bad_messages_logs_each_reason_once_and_keeps_working(run_id, recordings):
    import threading

    import msgpack
    import zenoh

    from evomas.bus.codec import encode
    from evomas.bus.messages import DEMO_TICK
    from evomas.bus.routing.config import client_config

    with Launcher(run_id, TOPOLOGY, recordings, record=False) as launcher:
        launcher.spawn(ActorSpec("demo/0", "evomas.agents.echo"))
        launcher.wait_alive(["demo/0"])
        keys, answers = launcher.keys, threading.Event()
        with zenoh.open(client_config(launcher.endpoint, "world", launcher.passwords["world"])) as world:
            world.declare_subscriber(keys.act("demo/0"), lambda s: answers.set())
            time.sleep(0.2)
            garbage = [b"\xc1" * 5, b"", msgpack.packb({"v": 1}), encode("other-run", 0, DEMO_TICK(value=1.0)),
                       msgpack.packb({"v": 1, "run": run_id, "tick": 0, "type": "demo_tick",
                                      "body": {"value": float("nan")}})]
            for payload in garbage * 3:
                world.put(keys.sense("demo/0"), payload)
            world.put(keys.sense("demo/0"), encode(run_id, 1, DEMO_TICK(value=2.0)))
            assert answers.wait(5), "the actor must still answer a good message"
        assert launcher.procs["demo/0"].poll() is None
        log = launcher.log_tail("demo/0", 50)
    for reason in ("not msgpack", "bad envelope", "wrong run", "not finite"):
        assert log.count(reason) == 1, log


def start_by_hand(launcher, run_id, name):
    """An actor started as on another host: no parent pid, its password in the environment."""
    return subprocess.Popen(
        [sys.executable, "-m", "evomas.agents.echo", "--run", run_id, "--name", name,
         "--connect", launcher.endpoint.locator],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, PASSWORD_ENV: launcher.passwords[user_of(name)]})


def ended_alone(proc, timeout):
    """(exit code, stderr lines) of ``proc`` once it has ended by itself within ``timeout`` s."""
    try:
        _, err = proc.communicate(timeout=timeout)
    finally:
        proc.kill()
        proc.wait(10)
    return proc.returncode, err.strip().splitlines()


@pytest.mark.parametrize("ending", ["the world ends", "the router dies"])
def test_an_actor_started_by_hand_ends_with_the_run(run_id, recordings, ending):
    """A remote actor has no parent to watch: the world's end of the run, or the router gone for
    a lease, stops it with exit code 0 and one line saying why."""
    with Launcher(run_id, TOPOLOGY, recordings, record=False) as launcher:
        ticks = 400 if ending == "the world ends" else 10**6
        # the world waits for both: a hand-started actor that joins after the world's end is told
        # by nobody and ends only when the router goes (ROUTER_LOST_S), a slow start here under load
        clock = ClockSettings(("demo/0", "demo/1"), max_ticks=ticks)
        launcher.spawn(ActorSpec("world", "evomas.world.demo_world", DemoWorldSettings(clock)))
        launcher.spawn(ActorSpec("demo/0", "evomas.agents.echo"))
        by_hand = start_by_hand(launcher, run_id, "demo/1")
        try:
            launcher.wait_alive(["world", "demo/0", "demo/1"])
            if ending == "the world ends":
                assert launcher.wait_exit("world", 60) == 0
            else:
                launcher._router.kill()
        finally:
            code, lines = ended_alone(by_hand, ROUTER_LOST_S + 10)
    assert code == 0 and len(lines) == 1, lines
    assert ("the run has ended" if ending == "the world ends" else "no router") in lines[0], lines


def test_the_router_runs_zenohs_own_threads_whatever_the_launchers_environment(run_id, recordings, monkeypatch):
    """A launcher whose process has opened a session carries the actors' one-thread runtime in its
    environment; the router must not inherit it (on one thread it stalled when a far link died).
    Fresh processes, whose /proc environ is theirs (a warm parent's child shows the parent's
    there; that its own environment is the one asked for is tests/bus/warm's to hold)."""
    monkeypatch.setenv(RUNTIME_ENV, ONE_THREAD_RUNTIME)
    with Launcher(run_id, TOPOLOGY, recordings, record=False, spawner=FreshSpawner()) as launcher:
        environ = open(f"/proc/{launcher.pid('router')}/environ", "rb").read().split(b"\0")
        spawned = launcher.spawn(ActorSpec("demo/0", "evomas.agents.echo"))
        actor_environ = open(f"/proc/{spawned.pid}/environ", "rb").read().split(b"\0")
    assert not any(item.startswith(RUNTIME_ENV.encode() + b"=") for item in environ)
    assert f"{RUNTIME_ENV}={ONE_THREAD_RUNTIME}".encode() in actor_environ  # the actors keep theirs
