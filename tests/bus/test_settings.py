"""Typed settings: rebuilt strictly from their wire form, bad ones refused with the field's path."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass, field

import pytest

from evomas.bus.settings import SettingsError, from_params, round_trip, to_params
from evomas.experiments import registry
from evomas.world.clock import ClockSettings
from evomas.world.swarm.arena import ArenaParams


@dataclass(frozen=True)
class Example:
    actors: tuple[str, ...]
    hold: dict[int, tuple[str, ...]] = field(default_factory=dict)
    arena: ArenaParams = field(default_factory=ArenaParams)
    q0: tuple[float, ...] | None = None
    rate: float = 1.0


def test_every_registered_kind_survives_the_wire():
    kinds = [cls() for _, cls in registry.actors().values()]
    worlds = [cls(ClockSettings(("robot/0",), hold={5: ("robot/0",)}), **({"slots": 1} if "slots" in
              cls.__dataclass_fields__ else {})) for cls in registry.worlds()]
    for settings in kinds + worlds:
        assert round_trip(settings) == settings


def test_json_keys_ints_and_tuples_come_back_typed():
    back = from_params(Example, to_params(Example(("a",), {3: ("a",)}, q0=(1.0, 2.0), rate=2)))
    assert back.hold == {3: ("a",)} and back.q0 == (1.0, 2.0) and isinstance(back.rate, float)


@pytest.mark.parametrize("params, message", [
    ({"actors": ["a"], "arena": {"widht": 3.0}}, "arena.widht: unknown setting of ArenaParams"),
    ({"hold": {}}, "actors: required setting of Example missing"),
    ({"actors": ["a"], "arena": {"width": "x"}}, "arena.width: expected float"),
    ({"actors": [1]}, r"actors\[0\]: expected str"),
    ({"actors": ["a"], "hold": {"x": []}}, "hold: key 'x' is not an int"),
    ({"actors": ["a"], "rate": True}, "rate: expected float"),
])
def test_a_bad_setting_is_refused_with_its_path(params, message):
    with pytest.raises(SettingsError, match=message):
        from_params(Example, params)


@pytest.mark.processes
def test_a_hand_started_actor_with_a_misspelt_setting_exits_2_in_one_line(tmp_path):
    out = subprocess.run([sys.executable, "-m", "evomas.agents.swarm.robot_actor", "--run", "r1", "--name", "robot/1",
                          "--connect", f"unixsock-stream/{tmp_path}/none.sock", "--params", '{"sed": 3}'],
                         capture_output=True, text=True, timeout=60, env={"EVOMAS_PASSWORD": "x", "PATH": ""})
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == ["ERROR robot/1: bad settings: sed: unknown setting of RobotSettings "
                                               "(known: seed, params, telemetry_every)"]


def test_the_launcher_refuses_settings_that_would_not_come_back_equal():
    from evomas.bus.launcher import ActorSpec

    with pytest.raises(SettingsError, match="does not survive the wire"):
        ActorSpec("world", "evomas.world.demo_world", Example(["a"]))  # a list where the type says tuple
