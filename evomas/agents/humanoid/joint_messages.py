"""Message types of the humanoid's joint agents (chapter figure 7).

``joint_sense`` (world -> joint): the encoder angle ``q`` (rad); the root agent also gets the
target (m, root frame): that is where the target enters the body. ``joint_act`` (joint ->
world): the speed command ``dq`` (rad/s). ``joint_up`` (node -> parent, read also by the
grandparent): the subtree's mass moment and the hand point (homogeneous, the translation
column of ``i-1T_n``) in the parent's frame, and the subtree's sums that a rule declares
(:data:`UP_SUMS`). ``joint_down``
(node -> children, read also by the grandchildren): ``0T_i`` and the root's sums (target, hand,
COM, gamma, reached). Both waves carry the sender's local transform ``i-1T_i``, which the
neighbours keep to bridge over the node if its agent dies. ``node`` names the tree node (a
left-leg agent also speaks for the right-leg joint that copies it).
"""

from typing import NamedTuple

from evomas.bus.codec import Field, Schema, register


class Summed(NamedTuple):
    """A sum over a node's subtree that the up wave carries besides the chapter's: ``width``
    floats, each node adding its own part (:func:`evomas.agents.humanoid.joint_core.own_sums`)
    to its children's, and what it is (``doc``); each node's gradient may read its subtree's
    (:func:`evomas.agents.humanoid.joint_core.sums_gradient`)."""

    width: int
    doc: str


# The up wave's sums, declared once: ``joint_up`` carries each as a field of its width, the
# waves and the kernel sum them by name. The chapter's rule declares none, so its ups are the
# bytes they were.
UP_SUMS: dict[str, Summed] = {}
SUMS_WIDTH = sum(summed.width for summed in UP_SUMS.values())

NODE = Field("str", max_len=32)
MATRIX = Field("array", "float64", (4, 4))
POINT = Field("array", "float64", (3,))
VECTOR = Field("array", "float64", (4,))

SENSE = register(Schema("joint_sense", {"q": Field("float"), "target": Field("array", "float64", (3,),
                                                                              required=False)}))
# with lossy links (``JointSettings.link_loss``): the tick's lost messages, and whether the
# command was held at 0 because a value it used was older than ``max_age`` ticks
ACT = register(Schema("joint_act", {"dq": Field("float"), "lost": Field("int", required=False, lo=0, hi=1 << 16),
                                    "stale": Field("bool", required=False)}))
UP = register(Schema("joint_up", {
    "node": NODE, "moment": Field("array", "float64", (4,)), "hand": VECTOR, "local": MATRIX,
    **{name: Field("array", "float64", (summed.width,)) for name, summed in UP_SUMS.items()}}))
DOWN = register(Schema("joint_down", {"node": NODE, "frame": MATRIX, "local": MATRIX, "target": POINT,
                                      "hand": POINT, "com": POINT, "gamma": Field("float"),
                                      "reached": Field("bool")}))
