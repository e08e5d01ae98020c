"""The joint agents' view of a body: a tree of *nodes* rooted at the ground (chapter section 4.2).

Each node has a local transform ``T(q) = pre . Rot(axis, sign q) . post`` from its parent
node's frame to its own, driven by the angle of one agent (its *host*), and carries the
homogeneous mass moment ``[m c; m]`` of the link fixed to its own frame. The hand point sits
in the frame of ``hand_node``. Nodes are in topological order (a parent before its children).

For the HRP-2-like body of :mod:`evomas.agents.humanoid.body` the tree is rooted at the left sole, so the
left leg is walked backwards: the node of LLEG_JOINTk goes from the frame of LLEG_JOINTk to
that of its table parent, ``Rot(axis, -q) . Trans(-origin)``, and carries the parent's link
(the waist for LLEG_JOINT0). The left foot is a constant of the root. The head, held at
zero, is lumped into the chest link. The right leg, which copies the left leg's angles,
becomes six *shadow* nodes RLEG_JOINT0..5 hanging from the waist, each hosted by the agent
of the left-leg joint it copies: that agent adds the shadow's share to its own derivative,
and the shadow's messages travel between the left-leg agents. A left-leg agent's limits are
the intersection of both legs' limits, so the copy never leaves the right leg's range.

The footprint is the convex hull of both soles in the initial posture, in the root frame
(the feet do not move in the chapter's hypothesis; the right sole's drift is reported).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from evomas.agents.humanoid import body as hm
from evomas.agents.humanoid.geometry import convex_hull, moment, trans
from evomas.agents.humanoid.joint_core import TreeCore


@dataclass(frozen=True)
class JointTree:
    """A body as agents see it. Node arrays have length N, agent arrays length A.

    ``pre``/``post (N, 4, 4)``, ``axis``/``sign``/``parent``/``host (N,)``, ``link (N, 4)``
    (kg m, kg m, kg m, kg), ``root_moment (4,)`` the root's constant link, ``hand_point (4,)``
    homogeneous, in the hand node's frame; ``lower``/``upper (A,)`` rad; ``footprint (P, 2)``
    counter-clockwise vertices in m (empty when there is no stability term).
    """

    nodes: tuple[str, ...]
    agents: tuple[str, ...]
    parent: np.ndarray
    host: np.ndarray
    axis: np.ndarray
    sign: np.ndarray
    pre: np.ndarray
    post: np.ndarray
    link: np.ndarray
    root_moment: np.ndarray
    hand_node: int
    hand_point: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    footprint: np.ndarray

    # Derived tables, computed once (the rule asks for them for every node at every tick).
    @cached_property
    def total_mass(self) -> float:
        return float(self.link[:, 3].sum() + self.root_moment[3])

    @property
    def stability(self) -> bool:
        return len(self.footprint) > 0

    @cached_property
    def _children(self) -> tuple[list[int], ...]:
        return tuple([int(c) for c in np.flatnonzero(self.parent == k)] for k in range(len(self.nodes)))

    @cached_property
    def _on_path(self) -> np.ndarray:
        mask, node = np.zeros(len(self.nodes), bool), self.hand_node
        while node >= 0:
            mask[node], node = True, int(self.parent[node])
        return mask

    def children(self, k: int) -> list[int]:
        return self._children[k]

    def parent_of(self, k: int) -> list[int]:
        """Node ``k``'s parent as a list (empty at the root), the up-the-tree step of :func:`within`."""
        return [int(self.parent[k])] if self.parent[k] >= 0 else []

    @cached_property
    def core(self) -> TreeCore:
        """The tree as the compiled node steps read it (:mod:`evomas.agents.humanoid.joint_core`)."""
        n = len(self.nodes)
        path_child = [next((c for c in self._children[k] if self._on_path[c]), -1) for k in range(n)]
        child_start = np.cumsum([0] + [len(self._children[k]) for k in range(n)])
        child_index = np.array([c for k in range(n) for c in self._children[k]], np.int64)
        return TreeCore(self.parent.astype(np.int64), self.host.astype(np.int64), np.array(path_child, np.int64),
                        child_start.astype(np.int64), child_index, self._on_path.copy(), self.axis.astype(np.int64),
                        self.sign.astype(float), _translation(self.pre), _translation(self.post),
                        self.link.astype(float), self.root_moment.astype(float), self.hand_point.astype(float),
                        self.footprint.astype(float), np.asarray(self.footprint_centre, float), self.total_mass,
                        int(self.hand_node), self.stability, len(self.agents))

    def on_path(self, k: int) -> bool:
        """True if node ``k`` lies between the root and the hand (its angle moves the hand)."""
        return bool(self._on_path[k])

    def hosted(self, agent: int) -> list[int]:
        return [int(k) for k in np.flatnonzero(self.host == agent)]

    @cached_property
    def footprint_centre(self) -> np.ndarray:
        """(2,) m: the footprint's mean vertex (the eq. 6 D2 reference)."""
        return self.footprint.mean(axis=0) if self.stability else np.zeros(2)


def _translation(frames: np.ndarray) -> np.ndarray:
    """(N, 3) m: the offsets of pure translations ``(N, 4, 4)``, which the compiled rule assumes."""
    if not np.array_equal(frames[:, :3, :3], np.broadcast_to(np.eye(3), (len(frames), 3, 3))):
        raise ValueError("a joint tree's pre and post transforms must be pure translations")
    return np.ascontiguousarray(frames[:, :3, 3], float)


def _sole_corners(frame: np.ndarray) -> np.ndarray:
    lx, ly = hm.SOLE_SIZE[0] / 2, hm.SOLE_SIZE[1] / 2
    local = np.array([[sx * lx, sy * ly, hm.SOLE[2], 1.0] for sx in (-1, 1) for sy in (-1, 1)])
    return (frame @ local.T).T[:, :2]


def _footprint(body: hm.Body, q30: np.ndarray) -> np.ndarray:
    """Hull of both soles (rectangles centred under the ankles) in the left-sole frame."""
    frames = hm.waist_frames(body, q30)[0]
    w = hm.sole_frame(body, q30)[0]
    corners = [_sole_corners(w @ frames[body.index(f"{leg}_JOINT5")]) for leg in ("LLEG", "RLEG")]
    return convex_hull(np.vstack(corners))


def _reversed_leg_nodes(body: hm.Body) -> list[dict]:
    nodes = []
    for i in range(5, -1, -1):
        j = body.index(f"LLEG_JOINT{i}")
        carried = ("WAIST", hm.WAIST_MASS, hm.WAIST_COM) if i == 0 else \
            (f"LLEG_JOINT{i - 1}", body.mass[j - 1], body.com[j - 1])
        pre = trans(-np.asarray(hm.SOLE)) if i == 5 else np.eye(4)
        nodes.append({"name": f"LLEG_JOINT{i}", "parent": len(nodes) - 1, "joint": j, "sign": -1.0,
                      "pre": pre, "post": trans(-body.origin[j]), "link": moment(*carried[1:])})
    return nodes


def _chest_link(body: hm.Body) -> np.ndarray:
    """The chest link with the head (held at zero) lumped into it, in the CHEST_JOINT1 frame."""
    link = moment(body.mass[body.index("CHEST_JOINT1")], body.com[body.index("CHEST_JOINT1")])
    for head in ("HEAD_JOINT0", "HEAD_JOINT1"):
        h = body.index(head)
        link += moment(body.mass[h], body.origin[body.index("HEAD_JOINT0")] + body.com[h])
    return link


def _forward_node(body: hm.Body, name: str, parent: int, host: str | None = None) -> dict:
    j = body.index(name)
    link = _chest_link(body) if name == "CHEST_JOINT1" else moment(body.mass[j], body.com[j])
    return {"name": name, "parent": parent, "joint": j, "sign": 1.0, "pre": trans(body.origin[j]),
            "post": np.eye(4), "link": link, "host": host or name}


def _hrp2_nodes(body: hm.Body) -> list[dict]:
    nodes = _reversed_leg_nodes(body)
    waist = len(nodes) - 1

    def chain(names: list[str], parent: int, host=lambda n: n) -> None:
        for name in names:
            nodes.append(_forward_node(body, name, parent, host(name)))
            parent = len(nodes) - 1

    chain(["CHEST_JOINT0", "CHEST_JOINT1"], waist)
    chest = len(nodes) - 1
    chain([f"LARM_JOINT{i}" for i in range(7)], chest)
    chain([f"RARM_JOINT{i}" for i in range(7)], chest)
    chain([f"RLEG_JOINT{i}" for i in range(6)], waist, lambda n: n.replace("RLEG", "LLEG"))
    return nodes


def hrp2_tree(body: hm.Body | None = None) -> JointTree:
    """The 22 agents of the chapter over the HRP-2-like body, footprint from half-sitting."""
    body = body or hm.hrp2()
    nodes = _hrp2_nodes(body)
    agents = hm.AGENTS
    host = np.array([agents.index(n.get("host", n["name"])) for n in nodes])
    lower = np.array([body.lower[body.index(a)] for a in agents])
    upper = np.array([body.upper[body.index(a)] for a in agents])
    for i in range(6):  # the copied right leg must stay within its own limits too
        a, r = agents.index(f"LLEG_JOINT{i}"), body.index(f"RLEG_JOINT{i}")
        lower[a], upper[a] = max(lower[a], body.lower[r]), min(upper[a], body.upper[r])
    foot = body.index("LLEG_JOINT5")
    return JointTree(
        nodes=tuple(n["name"] for n in nodes), agents=agents, parent=np.array([n["parent"] for n in nodes]),
        host=host, axis=np.array([body.axis[n["joint"]] for n in nodes]),
        sign=np.array([n["sign"] for n in nodes]), pre=np.array([n["pre"] for n in nodes]),
        post=np.array([n["post"] for n in nodes]), link=np.array([n["link"] for n in nodes]),
        root_moment=moment(body.mass[foot], body.com[foot] - np.asarray(hm.SOLE)),
        hand_node=[n["name"] for n in nodes].index("LARM_JOINT5"), hand_point=np.array([*hm.LEFT_HAND, 1.0]),
        lower=lower, upper=upper, footprint=_footprint(body, hm.half_sitting(body)))


def planar_tree(lengths=(1.0, 1.0, 1.0)) -> JointTree:
    """The 3R planar robot of the chapter's figure 9: ``T_i = Rot_z(q_i) Trans_x(l_i)``, no masses."""
    n = len(lengths)
    return JointTree(
        nodes=tuple(f"A{i + 1}" for i in range(n)), agents=tuple(f"A{i + 1}" for i in range(n)),
        parent=np.arange(n) - 1, host=np.arange(n), axis=np.full(n, 2), sign=np.ones(n),
        pre=np.tile(np.eye(4), (n, 1, 1)), post=np.array([trans((length, 0, 0)) for length in lengths]),
        link=np.zeros((n, 4)), root_moment=np.zeros(4), hand_node=n - 1, hand_point=np.array([0, 0, 0, 1.0]),
        lower=np.full(n, -np.inf), upper=np.full(n, np.inf), footprint=np.zeros((0, 2)))


def agent_posture(tree: JointTree, body: hm.Body, q30: np.ndarray) -> np.ndarray:
    """(B, A) the agents' angles of a full posture ``q30 (B, 30)``."""
    q30 = np.atleast_2d(q30)
    return q30[:, [body.index(a) for a in tree.agents]]


BODIES = ("hrp2", "planar")


@dataclass(frozen=True)
class BodySpec:
    """Which body a run drives: the HRP-2-like humanoid, or the 3R planar arm of figure 9 with
    its link ``lengths`` (m)."""

    body: str = "hrp2"
    lengths: tuple[float, ...] = (1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        if self.body not in BODIES:
            raise ValueError(f"body {self.body!r}: expected one of {', '.join(BODIES)}")

    @property
    def planar(self) -> bool:
        return self.body == "planar"


def make_tree(spec: BodySpec) -> JointTree:
    """The agents' tree of the body ``spec`` names."""
    return planar_tree(spec.lengths) if spec.planar else hrp2_tree()


def within(nodes: list[int], step: Callable[[int], list[int]], hops: int) -> set[int]:
    """The nodes one or two (``hops``) ``step``s (:meth:`JointTree.children` or
    :meth:`JointTree.parent_of`) away from ``nodes``."""
    one = {m for k in nodes for m in step(k)}
    return one if hops == 1 else one | {m for k in one for m in step(k)}


def neighbours(tree: JointTree, agent: int, hops: int = 2) -> tuple[set[int], set[int]]:
    """The agents within ``hops`` (1 or 2) of ``agent``'s nodes: (parents and grandparents,
    whose ``down`` it reads; children and grandchildren, whose ``up`` it reads), itself
    excluded. Two hops is what healing needs; one is the wave alone."""
    nodes = tree.hosted(agent)
    above, below = within(nodes, tree.parent_of, hops), within(nodes, tree.children, hops)
    return ({int(tree.host[k]) for k in above} - {agent}, {int(tree.host[k]) for k in below} - {agent})


def wave_depth(tree: JointTree) -> int:
    """Hops of one lockstep tick along its critical path: encoder, up wave to the root, down
    wave to the deepest leaf, command (``2 * depth + 2``)."""
    depth = np.zeros(len(tree.nodes), int)
    for k in range(len(tree.nodes)):
        depth[k] = 0 if tree.parent[k] < 0 else depth[tree.parent[k]] + 1
    return 2 * int(depth.max()) + 2
