"""The joint actor: a thin asyncio shell around a joint's waves (:mod:`evomas.agents.humanoid.joint_wave`).

Each tick it gets its encoder (and, at the root, the target) on its own ``sense`` key. It
hosts one tree node (a left-leg agent two: its own and the right-leg joint copying it) and
plays the two waves of :mod:`evomas.agents.humanoid.joint_rule` with its neighbours: ``up`` messages from its
children, its own ``up`` to its parent, ``down`` from its parent, its own ``down`` to its
children, then the speed command on ``act``. Each node's ``up`` and ``down`` have a key of their
own in its host's area (``up.<node>``), so a reader gets only the nodes it needs
(:func:`links_within`). What a tick holds, what a message does to it and what it sends is the
waves' one state machine (:class:`evomas.agents.humanoid.joint_wave.JointWire`); this shell keeps the I/O, the
liveliness and the link faults. Messages of a tick may come before its encoder: they wait in
their tick's slot. With the realtime clock a joint computes once per encoder tick with the
newest message of every neighbour instead (waiting for a wave of 30 hops every 5 ms would never
complete; information then ages one tick per hop).

Lossy and slow links (``link_loss``, ``link_delay``, lab settings; :mod:`evomas.agents.humanoid.joint_links`):
under lockstep a lost message is waited for ``LOSS_WAIT_S``, then the last value heard before it
stands in; if that value is more than ``max_age`` ticks old it still plays the waves (the
neighbours must not stall) but the joint commands 0 for the tick. A delayed message of tick t
serves tick t + D. Under realtime the newest message is used anyway, so a lost one is simply not
there (a delay is refused). The count of the tick's losses of messages it needed (one hop, or two
while bridging) travels with the command.

Healing: it watches the liveliness tokens of the agents within two hops. When a neighbour's
agent dies its joint is braked by the world, so its last known local transform stays true; the
waves then compute the dead node's messages from the messages one hop further (its
grandparent's ``down``, its grandchildren's ``up``). The actor subscribes to those only once a
death is judged, and its own ``up`` and ``down`` keep their last ``KEPT`` messages (zenoh-ext's
advanced publisher and subscriber, :meth:`evomas.bus.actor.Actor.keep_recent`), so the late subscriber
first gets the messages of the ticks still open and the heal stays exact. Reading the two-hop
copies all along cost a run without deaths a sixth of its speed (docs/design/faults.md). The root
and two adjacent dead agents are beyond this bridge.

A joint started compiled (:mod:`evomas.agents.humanoid.joint_process`) takes each message's bytes to its waves in
one compiled call (:meth:`on_raw`); a message in another layout, and every message of any other
joint, comes checked by the codec to :meth:`on_message`, which files it in the same waves.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from evomas.agents import jit
from evomas.agents.humanoid.coefficients import load
from evomas.agents.humanoid.joint_links import Link, LinkFaults
from evomas.agents.humanoid.joint_mode import takes_compiled_path
from evomas.agents.humanoid.joint_rule import ReachParams
from evomas.agents.humanoid.joint_tree import BodySpec, JointTree, make_tree, neighbours, within
from evomas.agents.humanoid.joint_wave import HEAR, REALTIME, JointWire
from evomas.agents.humanoid.joint_wire import ACT_KEY, DOWN, SENSE, UP
from evomas.bus.actor import Actor
from evomas.bus.codec import Message
from evomas.bus.keys import Keys, joint_name

LOSS_WAIT_S = 0.002  # how long a lockstep receiver waits for a message before it counts it lost
KEPT = 32  # messages each node's up and down keys keep for late readers: more ticks than are ever open
WAVES = {"joint_up": UP, "joint_down": DOWN}


@dataclass(frozen=True)
class JointSettings:
    """A joint process: the body, the rule's settings, the agent's two coefficients (or, when
    ``params_file`` is given, its pair from that coefficients file of ``evomas humanoid
    evolve``), the world's clock (lockstep or realtime), which decides how it waits, and the
    lossy and slow links: ``link_loss`` per message and ``link_delay`` ticks, keyed by
    ``seed``, last values at most ``max_age`` ticks old (see the module's docstring); a
    neighbour whose token went counts as dead once it has stayed away ``death_grace_s`` (the
    world's ``ClockSettings.grace_s``). ``compiled``: the waves compiled, from the bytes
    (lockstep without link faults only), which costs the process numba's loading at launch."""

    tree: BodySpec = field(default_factory=BodySpec)
    reach: ReachParams = field(default_factory=ReachParams)
    alpha_target: float = 1.0
    alpha_com: float = 1.0
    params_file: str = ""
    clock: str = "lockstep"
    link_loss: float = 0.0
    link_delay: int = 0
    seed: int = 0
    max_age: int = 10
    death_grace_s: float = 0.1
    compiled: bool = False


def links_within(tree: JointTree, agent: int, hops: int = 1) -> set[Link]:
    """The wave messages, as (type, node), that ``agent`` reads from nodes it does not host:
    with ``hops=1`` those it needs every tick (its nodes' parents' downs and children's ups),
    with 2 also those a bridge of a dead neighbour reads (grandparents' downs, grandchildren's
    ups)."""
    nodes = tree.hosted(agent)
    downs = {("joint_down", k) for k in within(nodes, tree.parent_of, hops)}
    ups = {("joint_up", k) for k in within(nodes, tree.children, hops)}
    return {(t, k) for t, k in downs | ups if k not in nodes}


def wave_keys(keys: Keys, tree: JointTree) -> dict[Link, str]:
    """Every node's up and down key, in its host's area, built once (the tick path looks them up)."""
    hosts = [joint_name(tree.agents[int(h)]) for h in tree.host]
    return {(t, k): (keys.up if t == "joint_up" else keys.down)(hosts[k], node)
            for k, node in enumerate(tree.nodes) for t in ("joint_up", "joint_down")}


class JointActor(Actor):
    """One joint agent: its encoder in, its speed command out, transforms with neighbours only."""

    Settings = JointSettings
    inline = True  # its on_message touches no asyncio object; timers go through self.later

    def __init__(self, ctx) -> None:
        super().__init__(ctx)
        p = self.settings
        self.tree = make_tree(p.tree)
        self.agent = self.tree.agents.index(self.name.split("/", 1)[1])
        self.nodes = self.tree.hosted(self.agent)
        alpha = (p.alpha_target, p.alpha_com)
        if p.params_file:
            alpha = load(Path(p.params_file), self.tree.agents).of(self.tree.agents[self.agent])
        self.above, self.below = neighbours(self.tree, self.agent)
        self.near = links_within(self.tree, self.agent)
        self.dead: set[int] = set()
        self._vanished: set[int] = set()  # agents whose token went, not yet judged dead
        self.realtime = p.clock == "realtime"
        self.links = LinkFaults(self.agent, p.link_loss, p.link_delay, p.seed, keep=p.max_age + 2)
        self.far: list[str] = []  # the two-hop keys not yet read (until a death is judged)
        self.wave_keys = wave_keys(self.keys, self.tree)
        self.key_node = {key: node for (_, node), key in self.wave_keys.items()}
        self.parent, self.host = self.tree.parent.tolist(), self.tree.host.tolist()  # plain ints: read often
        self.wire = JointWire(ctx.run, self.tree, self.nodes, p.reach, (float(alpha[0]), float(alpha[1])),
                              counts=bool(p.link_loss))
        self.from_bytes = jit.COMPILED and takes_compiled_path(ctx.params)
        self.sense_key = self.keys.sense(self.name)
        self.link_of = {key: (WAVES[t], node) for (t, node), key in self.wave_keys.items()}
        self.link_of[self.sense_key] = (SENSE, -1)
        self.out_keys = {ACT_KEY: self.keys.act(self.name)}  # the waves' key codes: 2 k node k's up, 2 k + 1 its down
        mine = {2 * k + (t == "joint_down"): key for (t, k), key in self.wave_keys.items() if k in self.nodes}
        self.out_keys.update(mine)

    async def on_start(self) -> None:
        if self.from_bytes:
            self.wire.warm()  # loads the compiled code before this joint's token says it is ready
        self.subscribe(self.sense_key)
        for k in self.nodes:
            if self.parent[k] >= 0:
                self.keep_recent(self.wave_keys["joint_up", k], KEPT)
            if self.tree.children(k):
                self.keep_recent(self.wave_keys["joint_down", k], KEPT)
        for link in sorted(self.near):
            self.subscribe(self.wave_keys[link])
        self.far = [self.wave_keys[link] for link in sorted(links_within(self.tree, self.agent, hops=2) - self.near)]
        for a in sorted(self.above | self.below):
            self.watch_liveliness(self.keys.alive(joint_name(self.tree.agents[a])))

    # ---- liveliness ----------------------------------------------------------------------
    def on_liveliness(self, name: str, alive: bool) -> None:
        agent = self.tree.agents.index(name.split("/", 1)[1])
        if alive:
            self._vanished.discard(agent)
            self.dead.discard(agent)
            return self._send(self.wire.advance(self.dead))
        # judged ``death_grace_s`` later, as the world judges it: a router failing over drops
        # every token for a moment, and bridging a live neighbour would use a stale transform
        self._vanished.add(agent)
        self.later(self.settings.death_grace_s, self._judge, agent)

    def _judge(self, agent: int) -> None:
        if agent in self._vanished:
            self._vanished.discard(agent)
            self.dead.add(agent)
            while self.far:  # read the two-hop neighbours from now on, their kept messages first
                self.subscribe_recent(self.far.pop(), KEPT)
            self._send(self.wire.advance(self.dead))

    # ---- messages ------------------------------------------------------------------------
    def on_raw(self, key: str, payload: bytes) -> bool:
        """The message's bytes to the compiled waves; False if they did not take it."""
        link = self.link_of.get(key) if self.from_bytes else None
        sent = self.wire.hop(payload, *link) if link is not None else None
        if sent is None:
            return False
        self._send(sent)
        return True

    def _send(self, sent: list[tuple[int, bytes]]) -> None:
        for key, payload in sent:
            self.send_raw(self.out_keys[key], payload)

    def on_message(self, key: str, msg: Message) -> None:
        realtime = REALTIME if self.realtime else 0
        if msg.type == "joint_sense":
            return self._send(self.wire.file(SENSE, -1, msg.tick, msg.body, realtime))
        if msg.type not in WAVES or (node := self._node_of(key, msg.type, msg.body)) is None:
            return
        link, code = (msg.type, node), WAVES[msg.type]
        if self.links.lost(link, msg.tick):
            return None if self.realtime else self._lost(link, msg.tick)
        self.links.hear(link, msg.tick, msg.body)
        how = HEAR | realtime
        for tick in [msg.tick] if self.realtime else self.links.serves(msg.tick):
            self._send(self.wire.file(code, node, tick, msg.body, how))
            how = realtime  # its local transform kept once

    def _node_of(self, key: str, type_: str, body: Any) -> int | None:
        """The message's node, if it is the node whose ``type_`` key it came on (the key lies in
        the node's host's area, where only that host may write); else it is dropped."""
        node = self.key_node.get(key)
        if node is None or body.node != self.tree.nodes[node] or self.wave_keys[type_, node] != key:
            self.decode.dropped["bad node"] += 1
            return None
        return node

    # ---- lossy links (lockstep) ----------------------------------------------------------
    def _lost(self, link: Link, sent: int) -> None:
        """A lost message: counted where the receiver waits for it (a two-hop copy that heals
        no one may come after its tick is done, so counting it would depend on timing); its
        wait ends in :meth:`_fall_back`."""
        for tick in self.links.serves(sent):
            self.wire.mark(tick, int(self._needed(*link)), False)
        self.later(LOSS_WAIT_S, self._fall_back, sent, link)

    def _fall_back(self, sent: int, link: Link) -> None:
        """A lost message's wait is over: the last value heard before it stands in for it."""
        found = self.links.before(link, sent)
        then, body = found if found is not None else self.links.oldest(link)
        stale = self._needed(*link) and (found is None or sent - then > self.settings.max_age)
        for tick in self.links.serves(sent):
            self.wire.mark(tick, 0, stale)
            self._send(self.wire.file(WAVES[link[0]], link[1], tick, body, 0))

    def _needed(self, type_: str, node: int) -> bool:
        """Whether this joint needs node ``node``'s ``type_`` message now: a one-hop one, or a
        two-hop one while the node between is dead (bridging)."""
        if (type_, node) in self.near:
            return True
        if type_ == "joint_up":
            return self.host[self.parent[node]] in self.dead
        mine = {self.parent[k] for k in self.nodes}
        return any(self.host[c] in self.dead for c in self.tree.children(node) if c in mine)
