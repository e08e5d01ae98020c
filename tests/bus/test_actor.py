"""The actor base's choice of event loop (pure: no process, no network)."""

import asyncio

import uvloop

from bus import actor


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
