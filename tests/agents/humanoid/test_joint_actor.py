"""The joint actor's handling of wave messages, without a bus: which keys it reads, and what
it drops. (Its runs over a real router are in tests/experiments/humanoid/test_humanoid_actors.py.)"""

import msgspec
import numpy as np
import pytest

from evomas.agents.humanoid.joint_actor import JointActor, links_within
from evomas.agents.humanoid.joint_messages import UP
from evomas.agents.humanoid.joint_mode import takes_compiled_path
from evomas.agents.humanoid.joint_tree import hrp2_tree
from evomas.agents.humanoid.joint_wave import HAVE_UP
from evomas.bus.actor import DATA
from evomas.bus.codec import Message, encode
from evomas.bus.keys import joint_name
from evomas.bus.routing.config import Endpoint
from evomas.bus.session import ProcessContext
from tests.unchecked import unchecked_bytes

TREE = hrp2_tree()


def joint(agent: str, compiled: bool = False) -> JointActor:
    """A joint actor (no session); its waves from the codec's messages unless ``compiled``."""
    actor = JointActor(ProcessContext("r", joint_name(agent), Endpoint("unixsock-stream//nowhere"), "pw",
                                      params={"compiled": compiled}))
    assert actor.from_bytes == compiled
    return actor


def up(node: str, tick: int = 0) -> Message:
    return Message("joint_up", "r", tick, UP(node=node, moment=np.zeros(4), hand=np.zeros(4), local=np.eye(4)))


def readers(link: tuple[str, str]) -> set[str]:
    """The agents that read node ``link[1]``'s ``link[0]`` message every tick."""
    wanted = (link[0], TREE.nodes.index(link[1]))
    return {TREE.agents[a] for a in range(len(TREE.agents)) if wanted in links_within(TREE, a)}


def test_a_wave_key_carries_one_node_and_is_read_by_the_agents_that_need_it():
    keys = joint("LARM_JOINT2").wave_keys
    assert keys["joint_down", TREE.nodes.index("RLEG_JOINT0")] == "evo/r/joint/LLEG_JOINT0/down.RLEG_JOINT0"
    # LLEG_JOINT0 hosts its own node and RLEG_JOINT0's copy: each node's frame goes to its own
    # children's hosts only (with one key per agent, each reader also got the other node's)
    assert readers(("joint_down", "LLEG_JOINT0")) == {"CHEST_JOINT0"}
    assert readers(("joint_down", "RLEG_JOINT0")) == {"LLEG_JOINT1"}
    assert readers(("joint_up", "RLEG_JOINT0")) == set()  # its parent is its own host's other node


def test_one_hop_links_are_within_the_two_hop_ones():
    for a in range(len(TREE.agents)):
        near, far = links_within(TREE, a), links_within(TREE, a, hops=2)
        assert near <= far
        assert not any(TREE.host[k] == a for _, k in far)


@pytest.mark.parametrize(("key_of", "node"), [
    (("joint_up", "LARM_JOINT3"), "LARM_JOINT4"),   # another node's name on a node's key
    (("joint_down", "LARM_JOINT3"), "LARM_JOINT3"),  # an up message on the node's down key
])
def test_a_message_on_another_nodes_key_is_dropped_and_counted(key_of, node):
    actor = joint("LARM_JOINT2")
    key = actor.wave_keys[key_of[0], TREE.nodes.index(key_of[1])]
    actor.on_message(key, up(node))
    assert actor.decode.dropped["bad node"] == 1 and not actor.wire.wave.heard.any()
    assert (actor.wire.wave.tick_of == -1).all()


@pytest.mark.timeout(300)
@pytest.mark.usefixtures("compiled_joints")
@pytest.mark.parametrize(("key_of", "node"), [
    (("joint_up", "LARM_JOINT3"), "LARM_JOINT4"),
    (("joint_down", "LARM_JOINT3"), "LARM_JOINT3"),
])
def test_the_compiled_path_drops_and_counts_them_too(key_of, node):
    actor = joint("LARM_JOINT2", compiled=True)
    key = actor.wave_keys[key_of[0], TREE.nodes.index(key_of[1])]
    actor._handle(DATA, key, encode("r", 0, up(node).body))
    assert actor.decode.dropped["bad node"] == 1 and not actor.wire.wave.heard.any()


@pytest.mark.timeout(300)
@pytest.mark.usefixtures("compiled_joints")
def test_the_compiled_path_takes_another_layout_that_the_codec_accepts():
    """A child's up with its fields in another order (the codec accepts any): filed for its tick."""
    actor, child = joint("LARM_JOINT2", compiled=True), TREE.nodes.index("LARM_JOINT3")
    body = dict(reversed(msgspec.structs.asdict(up("LARM_JOINT3").body).items()))
    actor._handle(DATA, actor.wave_keys["joint_up", child], unchecked_bytes("r", 4, "joint_up", **body))
    wave = actor.wire.wave
    assert wave.heard[child] and wave.tick_of[4] == 4 and wave.flags[4, child, HAVE_UP] and not actor.decode.dropped


def test_a_childs_up_is_filed_for_its_tick():
    actor = joint("LARM_JOINT2")
    child = TREE.nodes.index("LARM_JOINT3")
    actor.on_message(actor.wave_keys["joint_up", child], up("LARM_JOINT3", tick=4))
    wave = actor.wire.wave
    assert wave.tick_of[4] == 4 and wave.flags[4, child, HAVE_UP] and wave.heard[child] and not actor.decode.dropped


@pytest.mark.parametrize(("params", "compiled"), [
    ({}, False),
    ({"compiled": True}, True),
    ({"compiled": True, "clock": "realtime"}, False),
    ({"compiled": True, "link_loss": 0.1}, False),
    ({"compiled": True, "link_delay": 2}, False),
])
def test_a_joint_plays_its_waves_compiled_only_when_asked_under_lockstep_without_link_faults(params, compiled):
    assert takes_compiled_path(params) is compiled
