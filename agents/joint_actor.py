"""The joint actor: a thin asyncio shell around :mod:`agents.joint_rule`, one per agent.

Each tick it gets its encoder (and, at the root, the target) on its own ``sense`` key. It
hosts one tree node (a left-leg agent two: its own and the right-leg joint copying it) and
plays the two waves of :mod:`agents.joint_rule` with its neighbours: ``up`` messages from
its children, its own ``up`` to its parent, ``down`` from its parent, its own ``down`` to its
children, then the speed command on ``act``. Each node's ``up`` and ``down`` have a key of
their own in its host's area (``up.<node>``), so a reader gets only the nodes it needs
(:func:`links_within`). Messages of a tick may come before its encoder;
they wait in a per-tick buffer. With the realtime clock it computes once per encoder tick
with the newest neighbour messages it has instead (see :meth:`JointActor._on_realtime`).

Lossy and slow links (``link_loss``, ``link_delay``, lab settings; :mod:`agents.joint_links`):
under lockstep a lost message is waited for ``LOSS_WAIT_S``, then the last value heard before
it stands in; if that value is more than ``max_age`` ticks old it still plays the waves (the
neighbours must not stall) but the joint commands 0 for the tick. A delayed message of tick t
serves tick t + D. Under realtime the newest message is used anyway, so a lost one is simply
not there (a delay is refused). The count of the tick's losses of messages it needed (one
hop, or two while bridging) travels with the command.

Healing: it watches the liveliness tokens of the agents within two hops (the ACL lets it
read them). When a neighbour's agent dies its joint is braked by the world, so its last
known local transform stays true; the actor then computes the dead node's messages itself,
with the same rule functions, from the messages one hop further: its grandparent's ``down``
and its grandchildren's ``up``. It subscribes to those only once a death is judged, and its
own ``up`` and ``down`` keep their last ``KEPT`` messages (zenoh-ext's advanced publisher and
subscriber, :meth:`bus.actor.Actor.keep_recent`), so the late subscriber first gets the
messages of the ticks still open and the heal stays exact. Reading the two-hop copies all
along cost a run without deaths a sixth of its speed (docs/design/faults.md). The root (it
receives the target and sums the body) and two adjacent dead agents are beyond this bridge.

Asked to (``JointSettings.compiled``, ``--compiled-joints``), a joint under the lockstep
clock without link faults takes its compiled path (:mod:`agents.joint_wave`): each message's
bytes go into one compiled call that reads it, plays the waves as far as it allows (bridging
included) and writes what goes out. The methods below then serve only the liveliness and a
message in another layout that the codec accepts. It gives more cycles per second in most runs,
and costs each joint numba's loading at launch (docs/design/performance.md). A process on the
Python path runs the node steps of :mod:`agents.joint_core` interpreted (``NUMBA_DISABLE_JIT``),
the same source the batch kernel runs compiled: at a batch of one that costs about what a
compiled call of one step does, and such a process does not load numba.
"""

from __future__ import annotations

import json
import os
import sys


def takes_compiled_path(params: dict) -> bool:
    """Whether a joint with the settings ``params`` (:class:`JointSettings` as a dict, as its
    ``--params`` JSON) plays its waves compiled: asked for, lockstep, no link faults."""
    return bool(params.get("compiled", False) and params.get("clock", "lockstep") == "lockstep"
                and not params.get("link_loss", 0.0) and not params.get("link_delay", 0))


if __name__ == "__main__":  # a joint process of its own: decided before numba is first imported
    _argv = sys.argv
    _params = json.loads(_argv[_argv.index("--params") + 1]) if "--params" in _argv else {}
    os.environ.setdefault("NUMBA_DISABLE_JIT", "0" if takes_compiled_path(_params) else "1")

from dataclasses import dataclass, field  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from agents import jit  # noqa: E402
from agents import joint_messages as jm  # noqa: E402  (registers the joint message types)
from agents.coefficients import load  # noqa: E402
from agents.joint_links import Link, LinkFaults  # noqa: E402
from agents.joint_rule import (  # noqa: E402
    Global,
    ReachParams,
    Up,
    command,
    local,
    node_down,
    node_gradients,
    node_up,
    root_global,
)
from agents.joint_tree import BodySpec, JointTree, make_tree, neighbours, within  # noqa: E402
from agents.joint_wave import JointWire  # noqa: E402
from agents.joint_wire import ACT_KEY, DOWN, SENSE, UP  # noqa: E402
from bus import stages  # noqa: E402
from bus.actor import DATA, Actor, run_actor  # noqa: E402
from bus.codec import Message, encode  # noqa: E402
from bus.keys import Keys, joint_name  # noqa: E402
from bus.session import parse_context  # noqa: E402

_EYE = np.eye(4)[None]
LOSS_WAIT_S = 0.002  # how long a lockstep receiver waits for a message before it counts it lost
KEPT = 32  # messages each node's up and down keys keep for late readers: more ticks than are ever open


@dataclass
class _Tick:
    """What one tick has brought so far (node-indexed)."""

    q: float | None = None
    target: np.ndarray | None = None
    glob: Global | None = None
    transforms: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)  # node -> (T, dT)
    ups: dict[int, Up] = field(default_factory=dict)
    downs: dict[int, tuple[np.ndarray, Global]] = field(default_factory=dict)
    mine: dict[int, tuple[np.ndarray, ...]] = field(default_factory=dict)  # T, dT, H, iT_n
    grads: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    lost: int = 0  # messages of this tick lost on their links
    stale: bool = False  # a value older than max_age was used in their place


@dataclass(frozen=True)
class JointSettings:
    """A joint process: the body, the rule's settings, the agent's two coefficients (or, when
    ``params_file`` is given, its pair from that coefficients file of ``evomas humanoid
    evolve``), the world's clock (lockstep or realtime), which decides how it waits, and the
    lossy and slow links: ``link_loss`` per message and ``link_delay`` ticks, keyed by
    ``seed``, last values at most ``max_age`` ticks old (see the module's docstring); a
    neighbour whose token went counts as dead once it has stayed away ``death_grace_s`` (the
    world's ``ClockSettings.grace_s``). ``compiled``: the compiled waves (:mod:`agents.joint_wave`;
    lockstep without link faults only), which cost the process numba's loading at launch."""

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
        self.params = p.reach
        alpha = (p.alpha_target, p.alpha_com)
        if p.params_file:
            alpha = load(Path(p.params_file), self.tree.agents).of(self.tree.agents[self.agent])
        self.alpha = np.array([alpha[0]]), np.array([alpha[1]])
        self.above, self.below = neighbours(self.tree, self.agent)
        self.near = links_within(self.tree, self.agent)
        self.dead: set[int] = set()
        self._vanished: set[int] = set()  # agents whose token went, not yet judged dead
        self.last_local: dict[int, np.ndarray] = {}
        self.ticks: dict[int, _Tick] = {}
        self.done = -1
        self.realtime = p.clock == "realtime"
        self.latest = _Tick()  # realtime: the newest up and down of every neighbour node
        self.links = LinkFaults(self.agent, p.link_loss, p.link_delay, p.seed, keep=p.max_age + 2)
        self.far: list[str] = []  # the two-hop keys not yet read (until a death is judged)
        self.wave_keys = wave_keys(self.keys, self.tree)
        self.key_node = {key: node for (_, node), key in self.wave_keys.items()}
        # plain ints: the tick path reads them often
        self.parent, self.host = self.tree.parent.tolist(), self.tree.host.tolist()
        compiled = jit.COMPILED and takes_compiled_path(self.ctx.params)
        self.wire = JointWire(self.ctx.run, self.tree, self.nodes, p.reach, (float(alpha[0]), float(alpha[1]))) \
            if compiled else None
        self.sense_key = self.keys.sense(self.name)
        self.link_of = {key: (UP if t == "joint_up" else DOWN, node) for (t, node), key in self.wave_keys.items()}
        self.link_of[self.sense_key] = (SENSE, -1)
        self.out_keys = {ACT_KEY: self.keys.act(self.name)}
        for k in self.nodes:
            self.out_keys[2 * k] = self.wave_keys["joint_up", k]
            self.out_keys[2 * k + 1] = self.wave_keys["joint_down", k]

    async def on_start(self) -> None:
        if self.wire is not None:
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

    def _read_far(self) -> None:
        """A death judged: read the two-hop neighbours from now on (for the rest of the run,
        also once the dead agent is back), their last ``KEPT`` messages first, which hold the
        ticks still open."""
        while self.far:
            self.subscribe_recent(self.far.pop(), KEPT)

    # ---- input -------------------------------------------------------------------------
    def on_liveliness(self, name: str, alive: bool) -> None:
        agent = self.tree.agents.index(name.split("/", 1)[1])
        if alive:
            self._vanished.discard(agent)
            self.dead.discard(agent)
            return self._advance_all()
        # judged ``death_grace_s`` later, as the world judges it: a router failing over drops
        # every token for a moment, and bridging a live neighbour would use a stale transform
        self._vanished.add(agent)
        self.later(self.settings.death_grace_s, self._judge, agent)

    def _judge(self, agent: int) -> None:
        if agent in self._vanished:
            self._vanished.discard(agent)
            self.dead.add(agent)
            self._read_far()
            self._advance_all()

    def _advance_all(self) -> None:
        if self.wire is not None:
            return self._send(self.wire.advance(self.dead))
        for tick in sorted(self.ticks):
            self._advance(tick)

    # ---- the compiled path -------------------------------------------------------------
    def _handle(self, kind: int, key: str, value, arrived: int = 0) -> None:
        if kind != DATA or self.wire is None or not self._compiled(key, value, arrived):
            super()._handle(kind, key, value, arrived)

    def _compiled(self, key: str, payload: bytes, arrived: int) -> bool:
        """The message by the compiled path; False if it did not take it (``arrived``: its
        arrival time when ``EVOMAS_STAGES`` is on, else 0)."""
        link = self.link_of.get(key)
        if link is None:
            return False
        start = stages.now() if arrived else 0
        sent = self.wire.hop(payload, *link)
        if sent is None:
            return False
        if arrived:
            self.stages.add("queue", start - arrived)
            self.stages.add("compiled", stages.now() - start)
        self._send(sent)
        if arrived:
            self.stages.add("handle", stages.now() - start)
        return True

    def _send(self, sent: list[tuple[int, bytes]]) -> None:
        for key, payload in sent:
            self._put(self.out_keys[key], payload)

    def _recoded(self, key: str, msg: Message) -> None:
        """The compiled path's message in another layout that the codec accepted: checked as
        the Python path checks it, then given to the compiled path in the codec's own layout."""
        if msg.type == "joint_sense":
            link, fields = (SENSE, -1), [f for f in jm.SENSE.fields if f in msg.body]
        elif msg.type in ("joint_up", "joint_down") and (node := self._node_of(key, msg.type, msg.body)) is not None:
            up = msg.type == "joint_up"
            link, fields = (UP if up else DOWN, node), list((jm.UP if up else jm.DOWN).fields)
        else:
            return
        body = {f: _canonical(msg.body[f]) for f in fields}
        sent = self.wire.hop(encode(self.ctx.run, msg.tick, msg.type, **body), *link)
        if sent is None:
            raise RuntimeError(f"the compiled wave refused a {msg.type} in the codec's layout")
        self._send(sent)

    def _node_of(self, key: str, type_: str, body: dict) -> int | None:
        """The message's node, if it is the node whose ``type_`` key it came on (the key lies in
        the node's host's area, where only that host may write); else it is dropped."""
        node = self.key_node.get(key)
        if node is None or body["node"] != self.tree.nodes[node] or self.wave_keys[type_, node] != key:
            self.decode.dropped["bad node"] += 1
            return None
        return node

    def on_message(self, key: str, msg: Message) -> None:
        if self.wire is not None:
            return self._recoded(key, msg)
        if self.realtime:
            return self._on_realtime(key, msg)
        if msg.type != "joint_sense":
            return self._on_wave(key, msg)  # a delayed message may serve a tick still to come
        if msg.tick <= self.done:
            return
        self._sensed(self._tick(msg.tick), msg.body)
        self._advance(msg.tick)

    def _sensed(self, st: _Tick, body: dict) -> None:
        """A tick's encoder: the angle, the target (at the root) and each hosted node's local
        transform, computed now, while the up wave is still on its way (off the wave's path)."""
        st.q, st.target = body["q"], body.get("target")
        st.transforms = {k: local(self.tree, k, np.array([st.q])) for k in self.nodes}

    def _on_realtime(self, key: str, msg: Message) -> None:
        """Realtime clock: one computation per encoder tick, with the newest message of every
        neighbour whatever its tick (information then ages one tick per hop); waiting for a
        wave of 30 hops every 5 ms would never complete."""
        if msg.type != "joint_sense":
            heard = self._heard(key, msg)
            if heard is not None and heard[1] is not None:
                self._file(self.latest, *heard)
            return
        if msg.tick <= self.done:
            return
        self.ticks = {msg.tick: _Tick(ups=dict(self.latest.ups), downs=dict(self.latest.downs))}
        self._sensed(self.ticks[msg.tick], msg.body)
        self._advance(msg.tick)

    def _heard(self, key: str, msg: Message) -> tuple[Link, Any] | None:
        """(link, value) of a wave message, the value None if it was lost on its link; None for
        a message that is not a wave message of the node whose key it came on."""
        b = msg.body
        if msg.type not in ("joint_up", "joint_down") or (node := self._node_of(key, msg.type, b)) is None:
            return None
        link = (msg.type, node)
        if self.links.lost(link, msg.tick):
            return link, None
        self.last_local[node] = b["local"][None]
        if msg.type == "joint_up":
            value = Up(b["moment"][None], b["hand"][None], b["local"][None])
        else:
            value = (b["frame"][None], Global(b["target"][None], b["hand"][None], b["com"][None],
                                              np.array([b["gamma"]]), np.array([b["reached"]])))
        self.links.hear(link, msg.tick, value)
        return link, value

    def _on_wave(self, key: str, msg: Message) -> None:
        """Lockstep: file the message under the ticks it serves, or wait for a lost one."""
        if (heard := self._heard(key, msg)) is None:
            return
        link, value = heard
        for tick in self._open(self.links.serves(msg.tick)):
            st = self._tick(tick)
            if value is None:
                # counted only where the receiver waits for the message: a two-hop copy that
                # heals no one may come after its tick is done, so counting it would depend on timing
                st.lost += self._needed(*link)
            else:
                self._file(st, link, value)
                self._advance(tick)
        if value is None:
            self.later(LOSS_WAIT_S, self._fall_back, msg.tick, link)

    def _tick(self, tick: int) -> _Tick:
        """What tick ``tick`` has brought so far (a new record the first time: ``setdefault``
        would build one, six dictionaries, for every message)."""
        st = self.ticks.get(tick)
        if st is None:
            st = self.ticks[tick] = _Tick()
        return st

    def _open(self, ticks: list[int]) -> list[int]:
        return [t for t in ticks if t > self.done]

    @staticmethod
    def _file(st: _Tick, link: Link, value: Any) -> None:
        (st.ups if link[0] == "joint_up" else st.downs)[link[1]] = value

    def _needed(self, type_: str, node: int) -> bool:
        """Whether this joint needs node ``node``'s ``type_`` message now: a one-hop one, or a
        two-hop one while the node between is dead (bridging)."""
        if (type_, node) in self.near:
            return True
        if type_ == "joint_up":
            return self._dead_node(self.parent[node])
        mine = {self.parent[k] for k in self.nodes}
        return any(self._dead_node(c) for c in self.tree.children(node) if c in mine)

    def _fall_back(self, sent: int, link: Link) -> None:
        """A lost message's wait is over: the last value heard before it stands in for it."""
        found = self.links.before(link, sent)
        then, value = found if found is not None else self.links.oldest(link)
        for tick in self._open(self.links.serves(sent)):
            st = self._tick(tick)
            st.stale |= self._needed(*link) and (found is None or sent - then > self.settings.max_age)
            self._file(st, link, value)
            self._advance(tick)

    # ---- the waves ---------------------------------------------------------------------
    def _dead_node(self, k: int) -> bool:
        return self.host[k] in self.dead

    def _up_of(self, c: int, st: _Tick) -> Up | None:
        """Child ``c``'s up message, bridged from its children's if its agent is dead."""
        if c in st.ups or not self._dead_node(c) or c not in self.last_local:
            return st.ups.get(c)
        grand = [st.ups.get(g) for g in self.tree.children(c)]
        if any(u is None for u in grand):
            return None
        st.ups[c] = node_up(self.tree, c, self.last_local[c], grand)[0]
        return st.ups[c]

    def _down_of(self, p: int, st: _Tick) -> tuple[np.ndarray, Global] | None:
        """Parent ``p``'s frame and the root's sums, bridged from the grandparent if ``p`` is dead."""
        if p in st.downs or not self._dead_node(p) or p not in self.last_local:
            return st.downs.get(p)
        grand = self.parent[p]
        if grand < 0 or grand not in st.downs:
            return None
        frame, glob = st.downs[grand]
        st.downs[p] = (node_down(self.tree, p, frame, self.last_local[p]), glob)
        return st.downs[p]

    def _try_up(self, k: int, tick: int, st: _Tick) -> bool:
        inputs = [self._up_of(c, st) for c in self.tree.children(k)]
        if any(u is None for u in inputs) or (self.parent[k] < 0 and st.target is None):
            return False
        t, dt = st.transforms[k]
        up, subtree, to_hand = node_up(self.tree, k, t, inputs)
        st.mine[k], st.ups[k] = (t, dt, subtree, to_hand), up
        if self.parent[k] >= 0:
            self.publish(self.wave_keys["joint_up", k], "joint_up", tick, node=self.tree.nodes[k], moment=up.moment[0],
                         hand=up.hand[0], local=t[0])
        else:
            st.glob = root_global(self.tree, self.params, up, st.target[None])
        return True

    def _try_down(self, k: int, tick: int, st: _Tick) -> bool:
        p = self.parent[k]
        given = (_EYE, st.glob) if p < 0 else self._down_of(p, st)
        if given is None or given[1] is None:
            return False
        (parent_frame, glob), (t, dt, subtree, to_hand) = given, st.mine[k]
        frame = node_down(self.tree, k, parent_frame, t)
        st.downs[k] = (frame, glob)
        if self.tree.children(k):
            self.publish(self.wave_keys["joint_down", k], "joint_down", tick, node=self.tree.nodes[k], frame=frame[0],
                         local=t[0], target=glob.target[0], hand=glob.hand[0], com=glob.com[0],
                         gamma=float(glob.gamma[0]), reached=bool(glob.reached[0]))
        st.grads[k] = node_gradients(self.tree, k, parent_frame, dt, subtree, to_hand, glob)
        return True

    def _advance(self, tick: int) -> None:
        st = self.ticks.get(tick)
        if st is None or st.q is None or tick <= self.done:
            return
        progress = True
        while progress:
            progress = False
            for k in self.nodes:
                if k not in st.mine:
                    progress |= self._try_up(k, tick, st)
                elif k not in st.grads:
                    progress |= self._try_down(k, tick, st)
        if len(st.grads) == len(self.nodes):
            self._act(tick, st)

    def _act(self, tick: int, st: _Tick) -> None:
        g_target, g_com = np.zeros(1), np.zeros(1)
        for k in self.nodes:  # node order, as the batch kernel sums them
            g_target = g_target + st.grads[k][0]
            g_com = g_com + st.grads[k][1]
        glob = st.downs[self.nodes[0]][1]
        dq = 0.0 if st.stale else float(command(self.params, *self.alpha, glob, g_target, g_com)[0])
        counts = {"lost": st.lost, "stale": st.stale} if self.settings.link_loss else {}
        self.publish(self.keys.act(self.name), "joint_act", tick, dq=dq, **counts)
        self.done = tick
        self.ticks = {t: s for t, s in self.ticks.items() if t > tick}


def _canonical(value: Any) -> Any:
    """A checked field's value as the joints write it (a float field may arrive as an int)."""
    if isinstance(value, bool | str):
        return value
    return np.asarray(value, float) if isinstance(value, np.ndarray) else float(value)


if __name__ == "__main__":
    sys.exit(run_actor(JointActor, parse_context()))
