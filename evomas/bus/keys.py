"""Every Zenoh key of a run, built in one place.

All keys live under ``evo/<run>/``. An actor is named ``kind/id`` (``robot/3``,
``joint/LARM_JOINT0``) or by a single word (``world``, ``launcher``); its *area* is
``evo/<run>/<name>/**`` and the access-control list lets it write only there. No other
module formats a key string.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import lru_cache

ROOT = "evo"
_RUN_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
_NAME_PART = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


def check_run_id(run: str) -> str:
    """Return ``run`` if it is a valid run id (letters, digits, ``_.-``), else raise ValueError."""
    if not _RUN_ID.match(run):
        raise ValueError(f"invalid run id {run!r}: use letters, digits, '_', '.', '-' (max 64)")
    return run


def check_actor_name(name: str) -> str:
    """Return ``name`` if it is ``word`` or ``kind/id`` made of safe parts, else raise ValueError."""
    parts = name.split("/")
    if not 1 <= len(parts) <= 2 or not all(_NAME_PART.match(p) for p in parts):
        raise ValueError(f"invalid actor name {name!r}: expected 'kind/id' or 'word'")
    return name


def user_of(name: str) -> str:
    """The Zenoh user name of an actor: ``robot/3`` -> ``robot-3``."""
    return check_actor_name(name).replace("/", "-")


def robot_name(robot_id: int) -> str:
    """The actor name of swarm robot ``robot_id``."""
    return f"robot/{int(robot_id)}"


def joint_name(agent: str) -> str:
    """The actor name of a joint agent: ``LARM_JOINT0`` -> ``joint/LARM_JOINT0``."""
    return check_actor_name(f"joint/{agent}")


@dataclass(frozen=True)
class Keys:
    """Key builder for one run: ``Keys("demo-1").sense("robot/3") == "evo/demo-1/robot/3/sense"``."""

    run: str

    def __post_init__(self) -> None:
        check_run_id(self.run)

    @property
    def prefix(self) -> str:
        """``evo/<run>``: the run's whole key space."""
        return f"{ROOT}/{self.run}"

    def everything(self) -> str:
        """``evo/<run>/**``: the area of the world and the launcher."""
        return f"{self.prefix}/**"

    def area(self, name: str) -> str:
        """``evo/<run>/<name>/**``: where actor ``name`` may write."""
        return f"{self.prefix}/{check_actor_name(name)}/**"

    def _leaf(self, name: str, leaf: str) -> str:
        return _leaf_key(self.run, name, leaf)

    # Written by the world, read by the actor.
    def sense(self, name: str) -> str:
        """World -> actor: the tick's sensing (robot) or encoder (joint)."""
        return self._leaf(name, "sense")

    # Written by the actor.
    def act(self, name: str) -> str:
        """Actor -> world: the tick's action (wheels) or speed command (joint)."""
        return self._leaf(name, "act")

    def telemetry(self, name: str) -> str:
        """Actor -> observer: internal state for displays and stop rules only."""
        return self._leaf(name, "telemetry")

    def alive(self, name: str) -> str:
        """The actor's liveliness token."""
        return self._leaf(name, "alive")

    def heartbeat(self, name: str) -> str:
        """The actor's event-loop heartbeat (a frozen or hung loop stops it)."""
        return self._leaf(name, "heartbeat")

    # One key per tree node, not per agent: an agent hosting two nodes (a left-leg joint and
    # its right-leg copy) would otherwise wake every reader of one node with the other's too.
    def down(self, name: str, node: str) -> str:
        """Joint -> children: node ``node``'s frame 0T_i and the target (humanoid frame wave)."""
        return self._leaf(name, f"down.{node}")

    def up(self, name: str, node: str) -> str:
        """Joint -> parent: node ``node``'s i-1T_n and subtree mass moment (humanoid return wave)."""
        return self._leaf(name, f"up.{node}")

    def control(self, name: str) -> str:
        """Launcher -> actor: lifecycle requests (for example a clean stop)."""
        return self._leaf(name, "control")

    def progress(self) -> str:
        """World -> launcher: the tick reached, for progress bars and kill schedules."""
        return self._leaf("world", "progress")

    # Wildcards, for the world and the launcher only (the ACL refuses them to actors).
    def all_alive(self) -> str:
        """Every liveliness token of the run."""
        return f"{self.prefix}/**/alive"

    def all_heartbeats(self) -> str:
        """Every heartbeat of the run."""
        return f"{self.prefix}/**/heartbeat"

    def kind_area(self, kind: str) -> str:
        """``evo/<run>/<kind>/**``: every key of every actor of a kind."""
        return f"{self.prefix}/{kind}/**"

    def leaf_of(self, key: str) -> str:
        """The last chunk of a key: ``evo/r/robot/3/act`` -> ``act``."""
        return key.rsplit("/", 1)[-1]

    def all_leaves(self, kind: str, leaf: str) -> str:
        """``evo/<run>/<kind>/*/<leaf>``: one leaf of every actor of a kind."""
        return f"{self.prefix}/{kind}/*/{leaf}"

    def name_of(self, key: str) -> str:
        """The actor name a key belongs to: ``evo/r/robot/3/act`` -> ``robot/3``."""
        return _name_of(self.run, key)


# Keys are built and read on every message of the tick path, always the same few per process:
# cached, a key costs a dictionary lookup instead of two regular expressions and a format.
# The caches are bounded; a run has a few hundred keys.
@lru_cache(maxsize=4096)
def _leaf_key(run: str, name: str, leaf: str) -> str:
    return f"{ROOT}/{run}/{check_actor_name(name)}/{leaf}"


@lru_cache(maxsize=4096)
def _name_of(run: str, key: str) -> str:
    head = f"{ROOT}/{run}/"
    if not key.startswith(head):
        raise ValueError(f"key {key!r} is outside run {run!r}")
    return "/".join(key[len(head) :].split("/")[:-1])
