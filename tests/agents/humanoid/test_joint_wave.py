"""A joint's compiled lockstep waves (:mod:`evomas.agents.humanoid.joint_wave`,
:mod:`evomas.agents.humanoid.joint_wire`): the 22
agents of HRP-2 played in one process, every message routed to the agents that read it, against
the batch kernel's cycle; the bytes against the codec. No network."""

import numpy as np
import pytest

from evomas.agents.humanoid import joint_messages as jm
from evomas.agents.humanoid.joint_actor import links_within
from evomas.agents.humanoid.joint_rule import ReachParams, body_cycle
from evomas.agents.humanoid.joint_tree import hrp2_tree
from evomas.agents.humanoid.joint_wave import SENSE, JointWire
from evomas.agents.humanoid.joint_wire import ACT_KEY, DOWN, UP
from evomas.bus.codec import decode, encode
from tests.unchecked import unchecked_bytes

pytestmark = [pytest.mark.timeout(300), pytest.mark.usefixtures("compiled_joints")]
RUN = "bench-humanoid-20261217-213255-f145"
TREE = hrp2_tree()
PARAMS = ReachParams()
TARGET = np.array([0.45, 0.2, 0.85])


def body(alpha: np.ndarray) -> list[JointWire]:
    return [JointWire(RUN, TREE, TREE.hosted(a), PARAMS, (float(alpha[0, a]), float(alpha[1, a])))
            for a in range(len(TREE.agents))]


def readers(hops: int = 1) -> dict[tuple[int, int], list[int]]:
    """(kind, node) -> the agents that read that node's up or down."""
    out: dict[tuple[int, int], list[int]] = {}
    for a in range(len(TREE.agents)):
        for type_, node in links_within(TREE, a, hops):
            out.setdefault((UP if type_ == "joint_up" else DOWN, node), []).append(a)
    return out


def play(wires: list[JointWire], tick: int, q: np.ndarray, alive: list[int], hops: int = 1,
         sent: list[bytes] | None = None) -> dict[int, float]:
    """One lockstep tick: each live agent's encoder (the root's with the target), then every
    message delivered until none is left; returns each agent's command (rad/s)."""
    route, root = readers(hops), int(TREE.host[0])
    queue = [(a, SENSE, -1, encode(RUN, tick, jm.SENSE(q=float(q[a]), target=TARGET if a == root else None)))
             for a in alive]
    acts = {}
    while queue:
        a, code, node, payload = queue.pop(0)
        out = wires[a].hop(payload, code, node)
        assert out is not None, (a, code, node)
        for key, message in out:
            if sent is not None:
                sent.append(message)
            if key == ACT_KEY:
                acts[a] = decode(message, RUN).body.dq
                continue
            kind, k = (UP if key % 2 == 0 else DOWN), key // 2
            queue += [(b, kind, k, message) for b in route.get((kind, k), []) if b in alive]
    return acts


def test_a_tick_of_the_22_compiled_agents_gives_the_kernels_commands():
    rng = np.random.default_rng(3)
    alpha = rng.uniform(-1, 1, (2, len(TREE.agents)))
    wires = body(alpha)
    for tick in range(3):
        q = rng.uniform(-0.3, 0.3, len(TREE.agents))
        acts = play(wires, tick, q, list(range(len(TREE.agents))))
        kernel = body_cycle(TREE, PARAMS, q[None], TARGET[None], alpha[0][None], alpha[1][None])
        assert np.array_equal([acts[a] for a in range(len(TREE.agents))], kernel.dq[0])


def test_every_message_is_written_as_the_codec_writes_it():
    wires, sent = body(np.ones((2, len(TREE.agents)))), []
    play(wires, 0, np.full(len(TREE.agents), 0.1), list(range(len(TREE.agents))), sent=sent)
    assert len(sent) > 50
    for message in sent:
        msg = decode(message, RUN)
        assert encode(RUN, msg.tick, msg.body) == message


def test_a_dead_agents_neighbours_bridge_it_exactly():
    """An agent dies after tick 0; its joint is braked. Its neighbours read one hop further and
    bridge it with its last local transform: the others' commands are the kernel's with its
    angle held."""
    rng = np.random.default_rng(5)
    alpha = rng.uniform(-1, 1, (2, len(TREE.agents)))
    wires = body(alpha)
    q = rng.uniform(-0.3, 0.3, len(TREE.agents))
    everyone = list(range(len(TREE.agents)))
    play(wires, 0, q, everyone)
    dead = TREE.agents.index("LARM_JOINT2")
    alive = [a for a in everyone if a != dead]
    q1 = q + rng.uniform(-0.05, 0.05, len(q))
    q1[dead] = q[dead]
    for a in alive:  # the death judged before tick 1: nothing is open
        assert wires[a].advance({dead}) == []
    acts = play(wires, 1, q1, alive, hops=2)
    kernel = body_cycle(TREE, PARAMS, q1[None], TARGET[None], alpha[0][None], alpha[1][None])
    assert np.array_equal([acts[a] for a in alive], kernel.dq[0][alive])


def test_a_tick_waiting_on_a_dead_neighbour_goes_on_once_the_death_is_judged():
    wires = body(np.ones((2, len(TREE.agents))))
    everyone = list(range(len(TREE.agents)))
    q = np.full(len(everyone), 0.2)
    play(wires, 0, q, everyone)
    dead = TREE.agents.index("LARM_JOINT2")
    alive = [a for a in everyone if a != dead]
    acts = play(wires, 1, q, alive, hops=2)
    waiting = [a for a in alive if a not in acts]
    assert waiting  # its neighbours (and, through them, the whole body) wait for it
    later = []
    for a in alive:
        later += wires[a].advance({dead})
    assert later  # they bridge it and go on


@pytest.mark.parametrize("change", ["nan", "node", "int q", "order", "run", "trailing"])
def test_a_message_the_reference_would_judge_is_not_taken(change):
    """Only the codec's own layout is taken, unchanged; anything else goes to the codec."""
    wire = body(np.ones((2, len(TREE.agents))))[int(TREE.host[1])]
    k = 0  # the root's node: node 1's parent
    frame = np.eye(4)
    fields = dict(node=TREE.nodes[k], frame=frame, local=frame, target=TARGET, hand=TARGET, com=TARGET, gamma=0.5,
                  reached=False)
    if change == "nan":
        fields["frame"] = np.full((4, 4), np.nan)
    elif change == "node":
        fields["node"] = TREE.nodes[2]
    elif change == "int q":
        fields["gamma"] = 1
    elif change == "order":
        fields = dict(reversed(fields.items()))
    run = "other" if change == "run" else RUN
    payload = unchecked_bytes(run, 0, "joint_down", **fields)
    payload += b"\x00" if change == "trailing" else b""
    assert wire.hop(payload, DOWN, k) is None
    assert wire.hop(encode(RUN, 0, jm.DOWN(node=TREE.nodes[k], frame=frame, local=frame, target=TARGET, hand=TARGET,
                                           com=TARGET, gamma=0.5, reached=False)), DOWN, k) is not None
