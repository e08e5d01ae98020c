"""The actor base: its choice of event loop (pure), and inline handling over a real router."""

import asyncio
import json

import pytest
import uvloop
import zenoh

from evomas.bus import actor
from evomas.bus.codec import encode
from evomas.bus.launcher import ActorSpec, Launcher
from evomas.bus.messages import DEMO_TICK
from evomas.bus.routing.config import client_config
from evomas.bus.warm.warm_spawn import spawn_mode
from tests.bus.inline_probe import ProbeSettings


def test_actors_run_on_uvloop_unless_the_standard_loop_is_asked_for(monkeypatch):
    monkeypatch.delenv(actor.LOOP_ENV, raising=False)
    assert actor._runner() is uvloop.run
    monkeypatch.setenv(actor.LOOP_ENV, "asyncio")
    assert actor._runner() is asyncio.run


def test_the_default_runner_gives_a_uvloop_loop(monkeypatch):
    monkeypatch.delenv(actor.LOOP_ENV, raising=False)

    async def loop_type() -> type:
        return type(asyncio.get_running_loop())

    assert actor._runner()(loop_type()) is uvloop.Loop


@pytest.mark.processes
@pytest.mark.timeout(60)
def test_an_inline_actor_handles_each_message_on_zenohs_thread_one_at_a_time(run_id, recordings, tmp_path):
    """Two subscriptions to one key: 2 x 40 deliveries on zenoh-python's callback threads, never
    two at once, none on the event loop's thread; a timer of ``later`` runs on the loop, between
    messages."""
    out = tmp_path / "probe.json"
    with Launcher(run_id, {"demo/0": []}, recordings, record=False) as launcher:
        launcher.spawn(ActorSpec("demo/0", "tests.bus.inline_probe", ProbeSettings(str(out), expect=80)))
        launcher.wait_alive(["demo/0"])
        if spawn_mode() == "warm":  # the suite's default: forked from the warm parent, and it answers
            assert launcher.spawner.fresh is None
        with zenoh.open(client_config(launcher.endpoint, "world", launcher.passwords["world"])) as world:
            for tick in range(40):
                world.put(launcher.keys.sense("demo/0"), encode(run_id, tick, DEMO_TICK(value=1.0)))
            assert launcher.wait_exit("demo/0", 30) == 0
    seen = json.loads(out.read_text())
    assert seen["ticks"] == sorted(list(range(40)) * 2)
    # one thread per subscription (zenoh-python's indirect callbacks): the lock is what keeps them apart
    assert not seen["on_loop"] and seen["threads"] == 2 and seen["overlaps"] == 0, seen
    assert seen["timer"] == {"on_loop": True, "during_a_message": False}
