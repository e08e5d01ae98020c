"""The swarm arena's physics and sensing, compiled: one robot at a time, over a batch axis.

Arrays are ``(B, N)`` (runs, robot slots) as in :mod:`evomas.world.swarm.arena`, which documents the
model and wraps these loops. The geometry arrives as a :class:`Geometry` tuple whose squared
limits are computed once in Python, so every comparison is the same float operation the
numpy model made (the compiled cores reproduce its results bit for bit, a test holds that).
Robot pairs are found by a plain loop over the other robots of the run: at the chapter's
group sizes (up to 30) that is cheaper in compiled code than any spatial index.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from evomas.agents import rng
from evomas.agents.jit import njit
from evomas.agents.swarm.tables import STOPPED, State

_NO, _LEFT, _RIGHT, _FRONT, _JAMMED = (s.value for s in State)
_MISS, _NOISE, _NOISY_STATE, _IR_LOSS = (int(p) for p in (rng.Purpose.SENSE_MISS, rng.Purpose.SENSE_NOISE,
                                                          rng.Purpose.SENSE_STATE, rng.Purpose.IR_LOSS))
N_STATES = len(State)


class Geometry(NamedTuple):
    """The arena's constants in SI units, squared limits in m^2 (see :func:`evomas.world.swarm.arena.geometry`)."""

    width: float
    height: float
    radius: float            # robot radius
    dt: float
    jam_gap: float
    jam_cone: float          # cos(jam_half_angle)
    wall_margin: float       # robot radius + the longest ray: nearer a wall, the rays see it
    touch2: float            # (2 r)^2: two robots overlap below it
    collide2: float          # collision radius^2: pairs that can touch within a cycle
    robot_near2: float       # (2 r + robot range)^2: another robot within sensing range
    robot_seen_at: float     # robot_sense_range
    ir2: float               # ir_range^2
    miss_rate: float
    sense_noise: float


class ArenaArrays(NamedTuple):
    """Everything a core needs of one arena (see :func:`evomas.world.swarm.arena.arena_arrays`):
    the :class:`Geometry`, per table 2 action (the last entry: STOPPED) ``speed_of`` m/s and
    ``rate_of`` rad/s (5,), each ray's range and bearing ``caps, cos_b, sin_b (7,)``, the
    obstacles ``centers (K, 2)`` and ``radii (K,)`` m, and per obstacle the squared centre
    distances (m^2, ``(K,)``) at which a robot touches it (``block2``) and within which a ray or
    a contact reaches it (``obstacle_near2``), and ``radii2``, its squared radius."""

    g: Geometry
    speed_of: np.ndarray
    rate_of: np.ndarray
    caps: np.ndarray
    cos_b: np.ndarray
    sin_b: np.ndarray
    centers: np.ndarray
    radii: np.ndarray
    block2: np.ndarray
    obstacle_near2: np.ndarray
    radii2: np.ndarray


class Bodies(NamedTuple):
    """The robots' bodies of a batch: ``pos (B, N, 2)`` m, ``heading (B, N)`` rad, and the
    masks and per-robot values ``(B, N)`` of :class:`evomas.world.swarm.swarm_world.SwarmState`."""

    pos: np.ndarray
    heading: np.ndarray
    solid: np.ndarray
    talking: np.ndarray
    last_action: np.ndarray
    jammed: np.ndarray


@njit(cache=True, inline="always")
def _d2(ax: float, ay: float, bx: float, by: float) -> float:
    dx, dy = ax - bx, ay - by
    return dx * dx + dy * dy


@njit(cache=True)
def move_core(a, pos, heading, solid, action, jammed):
    """Differential-drive motion with collisions (:func:`evomas.world.swarm.arena.move`) in the
    arena ``a`` (:class:`ArenaArrays`)."""
    g, speed_of, rate_of, centers, block2 = a.g, a.speed_of, a.rate_of, a.centers, a.block2
    runs, n = solid.shape
    new_pos, new_heading, forward = pos.copy(), heading.copy(), np.zeros((runs, n))
    prop = np.empty((n, 2))
    for b in range(runs):
        for i in range(n):
            dist = speed_of[action[b, i]] * g.dt
            if dist != 0:  # pos + 0 * cos(h) is pos: the trigonometry only for robots that translate
                prop[i, 0] = pos[b, i, 0] + dist * np.cos(heading[b, i])
                prop[i, 1] = pos[b, i, 1] + dist * np.sin(heading[b, i])
            else:
                prop[i, 0], prop[i, 1] = pos[b, i, 0], pos[b, i, 1]
        for i in range(n):
            moved = solid[b, i] and speed_of[action[b, i]] != 0 and _free(g, centers, block2, prop[i, 0], prop[i, 1]) \
                and _clear_of_robots(g, pos[b], prop, solid[b], i)
            turned = rate_of[action[b, i]] if not jammed[b, i] or moved else 0.0
            h = heading[b, i] + turned * g.dt  # one cycle turns far less than a full turn: one wrap suffices
            new_heading[b, i] = h - 2 * np.pi if h > np.pi else h + 2 * np.pi if h < -np.pi else h
            if moved:
                new_pos[b, i] = prop[i]
                forward[b, i] = speed_of[action[b, i]] * g.dt
    return new_pos, new_heading, forward


@njit(cache=True)
def _free(g, centers, block2, x: float, y: float) -> bool:
    """The disc at (x, y) is inside the walls and clear of every obstacle (``centers (K, 2)``,
    ``block2 (K,)``: :class:`ArenaArrays`)."""
    r = g.radius
    if not (x >= r and x <= g.width - r and y >= r and y <= g.height - r):
        return False
    for k in range(len(block2)):
        if _d2(x, y, centers[k, 0], centers[k, 1]) < block2[k]:
            return False
    return True


@njit(cache=True)
def _clear_of_robots(g, pos, prop, solid, i: int) -> bool:
    """Robot i's proposed disc overlaps no other solid robot's old or proposed disc (only
    pairs within the collision radius can meet in a cycle)."""
    for j in range(len(solid)):
        if j == i or not solid[j] or _d2(pos[i, 0], pos[i, 1], pos[j, 0], pos[j, 1]) > g.collide2:
            continue
        if _d2(prop[i, 0], prop[i, 1], pos[j, 0], pos[j, 1]) < g.touch2 \
                or _d2(prop[i, 0], prop[i, 1], prop[j, 0], prop[j, 1]) < g.touch2:
            return False
    return True


@njit(cache=True)
def sense_core(a, pos, heading, solid, present, seed, ids, tick):
    """Table 1 readings ``(B, N)``, the true contact mask and the rays' free distances ``(B, N,
    7)`` m (:func:`evomas.world.swarm.arena.sense`) in the arena ``a`` (:class:`ArenaArrays`),
    the draws keyed by ``seed, ids, tick (B, N)``. Slots not ``present`` are skipped (they read
    "no obstacle", unjammed, every ray free)."""
    runs, n = solid.shape
    state, jammed = np.zeros((runs, n), np.int64), np.zeros((runs, n), np.bool_)
    rays = np.empty((runs, n, len(a.caps)))
    for b in range(runs):
        for i in range(n):
            ranges = rays[b, i]
            ranges[:] = a.caps
            if present[b, i]:
                jammed[b, i] = _sense_one(a, pos[b], heading[b, i], solid[b], i, ranges)
                state[b, i] = _reading(a, ranges, jammed[b, i], seed[b, i], ids[b, i], tick[b, i])
    return state, jammed, rays


# The sensing's helpers are inlined into its loop (numba's ``inline="always"``): called per robot,
# obstacle and ray, as calls they cost the loop more than their work; the motion's and the
# links' helpers, called less often, are faster left as calls (docs/design/performance.md).
@njit(cache=True, inline="always")
def _sense_one(a, pos, h: float, solid, i: int, ranges) -> bool:
    """Robot i's rays ``ranges (7,)`` shortened to what they hit (walls, obstacles, and, when
    it is solid, the other solid robots of ``pos (N, 2)``); returns whether it is jammed."""
    g, x, y = a.g, pos[i, 0], pos[i, 1]
    me = (x, y, np.cos(h), np.sin(h))
    jam = _wall_contact(g, x, y, h)
    if x < g.wall_margin or x > g.width - g.wall_margin or y < g.wall_margin or y > g.height - g.wall_margin:
        _see_walls(a, me, ranges)
    for k in range(len(a.radii)):
        if _d2(x, y, a.centers[k, 0], a.centers[k, 1]) < a.obstacle_near2[k]:
            disc = (a.centers[k, 0], a.centers[k, 1], a.radii[k])
            jam |= _contact(g, me, disc)
            _see_disc(a, me, disc, np.inf, ranges)
    for j in range(len(solid)):
        if j != i and solid[i] and solid[j] and _d2(x, y, pos[j, 0], pos[j, 1]) < g.robot_near2:
            disc = (pos[j, 0], pos[j, 1], g.radius)
            jam |= _contact(g, me, disc)
            _see_disc(a, me, disc, g.robot_seen_at, ranges)
    return jam


@njit(cache=True, inline="always")
def _wall_contact(g, x: float, y: float, h: float) -> bool:
    """A wall touches the robot (gap below ``jam_gap``) within the jam cone of its heading."""
    r = g.radius
    gaps = (x - r, g.width - x - r, y - r, g.height - y - r)
    directions = (np.pi, 0.0, -np.pi / 2, np.pi / 2)
    jam = False
    for k in range(4):
        jam |= gaps[k] < g.jam_gap and np.cos(directions[k] - h) > g.jam_cone
    return jam


@njit(cache=True, inline="always")
def _contact(g, me, disc) -> bool:
    """The disc ``(cx, cy, cr)`` touches the robot ``me = (x, y, cos h, sin h)`` within the jam
    cone of its heading."""
    (x, y, ch, sh), (cx, cy, cr) = me, disc
    rx, ry = cx - x, cy - y
    dist = np.sqrt(rx * rx + ry * ry)
    return dist - cr - g.radius < g.jam_gap and rx * ch + ry * sh > g.jam_cone * dist


@njit(cache=True, inline="always")
def _see_walls(a, me, ranges) -> None:
    """Shorten each ray ``ranges (7,)`` of the robot ``me = (x, y, cos h, sin h)`` to the free
    distance from its edge to a wall."""
    g, caps, cos_b, sin_b = a.g, a.caps, a.cos_b, a.sin_b
    x, y, ch, sh = me
    for s in range(len(caps)):
        ux, uy = ch * cos_b[s] - sh * sin_b[s], sh * cos_b[s] + ch * sin_b[s]
        tx = (g.width - x) / ux if ux > 0 else -x / ux if ux < 0 else np.inf
        ty = (g.height - y) / uy if uy > 0 else -y / uy if uy < 0 else np.inf
        ranges[s] = min(min(ranges[s], min(tx, ty) - g.radius), caps[s])


@njit(cache=True, inline="always")
def _see_disc(a, me, disc, seen_at: float, ranges) -> None:
    """Shorten each ray of the robot ``me = (x, y, cos h, sin h)`` to the disc ``(cx, cy, cr)``
    where it hits it, if that is within ``seen_at`` and the ray's range."""
    g, caps, cos_b, sin_b = a.g, a.caps, a.cos_b, a.sin_b
    (x, y, ch, sh), (cx, cy, cr) = me, disc
    wx, wy = cx - x, cy - y
    for s in range(len(caps)):
        ux, uy = ch * cos_b[s] - sh * sin_b[s], sh * cos_b[s] + ch * sin_b[s]
        proj = wx * ux + wy * uy
        disc = proj * proj - (wx * wx + wy * wy - cr * cr)
        t = proj - np.sqrt(max(disc, 0.0)) if disc >= 0 and proj > 0 else np.inf
        gap = t - g.radius
        ranges[s] = min(ranges[s], gap if gap < min(seen_at, caps[s]) else caps[s])


@njit(cache=True, inline="always")
def _reading(a, ranges, jam: bool, seed, rid, tick) -> int:
    """Table 1 from the rays (front: a front ray, or both sides), then the missed echoes and
    the sense noise, keyed by (seed, robot, tick)."""
    g, caps = a.g, a.caps
    left = ranges[5] < caps[5] or ranges[6] < caps[6]
    right = ranges[0] < caps[0] or ranges[1] < caps[1]
    front = ranges[2] < caps[2] or ranges[3] < caps[3] or ranges[4] < caps[4]
    state = _LEFT if left else _RIGHT if right else _NO
    if front or (left and right):
        state = _FRONT
    if jam:
        state = _JAMMED
    if g.miss_rate > 0 and not jam and rng.draw_uniform(seed, rid, tick, _MISS, 0) < g.miss_rate:
        state = _NO
    if g.sense_noise > 0 and rng.draw_uniform(seed, rid, tick, _NOISE, 0) < g.sense_noise:
        state = rng.draw_integer(N_STATES, seed, rid, tick, _NOISY_STATE, 0)
    return state


@njit(cache=True)
def links_core(a, pos, talking):
    """IR links ``(b, receiver, sender)`` (:func:`evomas.world.swarm.arena.ir_links`): each unordered pair
    of talking robots within ``ir_range`` and in line of sight, listed i -> j, then j -> i."""
    g, centers, radii2 = a.g, a.centers, a.radii2
    runs, n = talking.shape
    found = []
    for b in range(runs):
        for i in range(n):
            for j in range(i + 1, n):
                if talking[b, i] and talking[b, j] and _d2(pos[b, i, 0], pos[b, i, 1], pos[b, j, 0], pos[b, j, 1]) \
                        <= g.ir2 and _in_sight(centers, radii2, pos[b, i], pos[b, j]):
                    found.append((b, i, j))
    links = np.empty((3, 2 * len(found)), np.int64)
    for k, (b, i, j) in enumerate(found):
        links[0, k], links[1, k], links[2, k] = b, i, j
        links[0, k + len(found)], links[1, k + len(found)], links[2, k + len(found)] = b, j, i
    return links


@njit(cache=True)
def _in_sight(centers, radii2, a, c) -> bool:
    """The segment a -> c crosses no obstacle circle."""
    abx, aby = c[0] - a[0], c[1] - a[1]
    for k in range(len(radii2)):
        cx, cy = centers[k, 0] - a[0], centers[k, 1] - a[1]
        t = min(max((cx * abx + cy * aby) / max(abx * abx + aby * aby, 1e-18), 0.0), 1.0)
        ex, ey = t * abx - cx, t * aby - cy
        if not ex * ex + ey * ey > radii2[k]:
            return False
    return True


@njit(cache=True)
def deliver_core(kinds, links, seed, tick, loss: float):
    """The messages of kinds ``kinds (B, N)`` (one per sender, 0 for none) sent over ``links (3,
    L)`` (run, receiver, sender), in link order per receiver
    (:func:`evomas.world.swarm.swarm_world.deliver`): ``(deliveries (4, K), m)``, each delivered
    message's run, receiver, slot in the receiver's inbox and sender, and the inbox's width (the
    most any receiver gets, at least 1). With ``loss`` > 0 each message is lost with that
    probability, the draw keyed by (run ``seed (B,)``, receiver, ``tick (B,)``, sender)."""
    b, receiver, sender = links[0], links[1], links[2]
    runs, n = kinds.shape
    sent = np.zeros(len(b), np.bool_)
    for k in range(len(b)):
        sent[k] = kinds[b[k], sender[k]] != 0 and (
            loss == 0 or rng.draw_uniform(seed[b[k]], receiver[k], tick[b[k]], _IR_LOSS, sender[k]) >= loss)
    count = np.zeros((runs, n), np.int64)
    deliveries = np.empty((4, np.count_nonzero(sent)), np.int64)
    j = 0
    for k in range(len(b)):
        if sent[k]:
            run, r = b[k], receiver[k]
            deliveries[0, j], deliveries[1, j], deliveries[2, j], deliveries[3, j] = run, r, count[run, r], sender[k]
            count[run, r] += 1
            j += 1
    return deliveries, max(1, count.max()) if count.size else 1


@njit(cache=True)
def gather_core(columns, deliveries, shape, empties):
    """Each delivered message's values, for columns ``columns[c] (B, N, W_c)`` of one dtype (one
    row of W_c values per sender): one flat buffer holding, one after the other, each column's
    inbox ``(B, N, M, W_c)`` (``shape = (B, N, M)``), filled with ``empties[c]`` and, at each of
    ``deliveries`` (:func:`deliver_core`), the sender's row. One buffer for all: allocating
    each inbox apart cost the kernel more than gathering it."""
    b, n, m = shape
    run, receiver, slot, sender = deliveries[0], deliveries[1], deliveries[2], deliveries[3]
    total = 0
    for c in range(len(columns)):
        total += b * n * m * columns[c].shape[2]
    out = np.empty(total, columns[0].dtype)
    at = 0
    for c in range(len(columns)):
        column = columns[c]
        width = column.shape[2]
        size = b * n * m * width
        out[at:at + size] = empties[c]
        inbox = out[at:at + size].reshape((b, n, m, width))
        for k in range(run.size):
            for w in range(width):  # values, not row views: a view costs more than its copy here
                inbox[run[k], receiver[k], slot[k], w] = column[run[k], sender[k], w]
        at += size
    return out


@njit(cache=True)
def explored_core(explored, pos, present, cell: float):
    """A copy of the ``(rows, cols)`` map with the cell under each present robot of
    ``pos (N, 2)`` set (:func:`evomas.world.swarm.arena.mark_explored`; cells clipped to the map)."""
    out = explored.copy()
    rows, cols = out.shape
    for i in range(len(pos)):
        if present[i]:
            col = min(max(int(pos[i, 0] / cell), 0), cols - 1)
            row = min(max(int(pos[i, 1] / cell), 0), rows - 1)
            out[row, col] = True
    return out


@njit(cache=True)
def tick_core(a, bodies, actions, keep_last: bool, kinds, seed, tick, loss: float):
    """One tick of the swarm world in one call (:func:`evomas.world.swarm.swarm_world.world_tick`): the bodies
    execute their actions (a talking robot its own, a silent solid one its last if
    ``keep_last``, else none), move (:func:`move_core`), sense at ``tick + 1``
    (:func:`sense_core`), and the messages of kinds ``kinds (B, N)`` (0 for none) go over the
    links between the moved robots (:func:`links_core`, :func:`deliver_core`). ``a``: :class:`ArenaArrays`;
    ``bodies``: :class:`Bodies`; ``seed, tick (B,)``.

    Returns ``pos', heading', last_action', jammed', forward, state, rays`` (:func:`sense_core`),
    ``neighbours (B, N)`` (the robots each one has an IR link with) and the delivered messages
    (:func:`deliver_core`).
    One call, not four: a world of a few robots spent most of its tick in the Python around the
    four cores."""
    pos, heading, solid, talking, last_action, jammed = bodies
    runs, n = solid.shape
    act, last = np.empty((runs, n), np.int64), np.empty((runs, n), np.int64)
    present = np.empty((runs, n), np.bool_)
    keys, ids, at = np.empty((runs, n), np.uint64), np.empty((runs, n), np.int64), np.empty((runs, n), np.int64)
    for b in range(runs):
        for i in range(n):
            silent = last_action[b, i] if solid[b, i] and keep_last else STOPPED
            act[b, i] = actions[b, i] if talking[b, i] else silent
            last[b, i] = actions[b, i] if talking[b, i] else last_action[b, i]
            present[b, i] = solid[b, i] or talking[b, i]
            keys[b, i], ids[b, i], at[b, i] = seed[b], i, tick[b] + 1
    new_pos, new_heading, forward = move_core(a, pos, heading, solid, act, jammed)
    state, new_jammed, rays = sense_core(a, new_pos, new_heading, solid, present, keys, ids, at)
    links = links_core(a, new_pos, talking)
    delivered = deliver_core(kinds, links, seed, tick + 1, loss)
    near = neighbours_core(links[0], links[1], runs, n)
    return new_pos, new_heading, last, new_jammed, forward, state, rays, near, delivered


@njit(cache=True)
def neighbours_core(b, receiver, runs: int, n: int):
    """``(B, N)``: how many IR links (:func:`links_core`'s runs ``b`` and ``receiver`` s) each
    robot receives on."""
    count = np.zeros((runs, n), np.int64)
    for k in range(len(b)):
        count[b[k], receiver[k]] += 1
    return count
