"""The swarm arena (chapter section 3): physics and sensing as pure numpy over a batch axis.

Arrays carry a leading batch axis ``B`` (independent runs) and a robot axis ``N``: positions
``pos (B, N, 2)`` in metres, headings ``heading (B, N)`` in radians, masks ``(B, N)``. One
arena (obstacle circles) is shared by the batch, as in the chapter's figure 4 ("in the same
arena"). Every function returns new arrays; none mutates its inputs.

Actions are table 2's (:class:`agents.tables.Action`, ``STOPPED`` = -1 for none), states table
1's (:class:`agents.tables.State`). Sensing geometry: seven IR rays (``SENSOR_BEARINGS``: 0 and
+-15 degrees in front, +-45 and +-75 on the sides) measure the free distance from the robot's
edge to the first wall, obstacle or other robot (other robots are obstacles too). A robot is
*jammed* when something touches it (gap below ``jam_gap``) within ``jam_half_angle`` (45
degrees) of its heading; otherwise *front* when a front ray sees something within
``sense_range``, or both sides do (a passage too narrow to pass); otherwise *left*/*right* for
the side whose rays see something; otherwise *no obstacle*. Rays, not nearest points, so that a
corner straight ahead reads "front" (nearest points put its two walls on the sides and the
robot dithers).

Why the IR misses echoes by default (``miss_rate = 0.6``): with perfect sensing a robot that
turns away from what it sees never touches anything, so the "jammed" word of the chromosome
is never used, never selected, and the population drifts instead of converging on table 3.
With unreliable echoes good robots still run into things now and then (0.7 % of their cycles
jammed here), a jammed robot that does not back away stays stuck (a head-on contact blocks
both translation and rotation), and the jam word is selected like the others. Measured with
fixed chromosomes (4 robots, 8 seeds, 5000 cycles, mean R / R_max): optimum 0.94, "always turn
left" 0.91, jammed -> forward 0.43, side -> forward 0.06.

Why the jam cone is 45 degrees, not the whole front half: a robot sliding along a wall touches
it at a bearing just under 90 degrees; read as "jammed" (it cannot rotate) with the other wall
of a corner behind it, only "jammed -> forward" frees it, so robots carrying the optimum were
trapped in corners for good. With +-90 degrees 4 of 16 seeded runs (4 and 7 robots) had not
converged after 800 000 cycles; with +-45 all 32 runs of seeds 0-15 converged within 550 000.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from agents import rng
from agents.tables import Action, State


@dataclass(frozen=True)
class ArenaParams:
    """The arena of the real experiment (section 3.6) and the robots' geometry; SI units."""

    width: float = 4.80
    height: float = 3.60
    n_obstacles: int = 8
    obstacle_gap: float = 0.45           # free space between obstacles and to the walls
    obstacle_radius_min: float = 0.10
    obstacle_radius_max: float = 0.25
    robot_radius: float = 0.065          # 13 cm diameter (section 3.2)
    speed: float = 0.3                   # m/s, limited as on the real robots (section 3.6)
    wheel_base: float = 0.10             # turning in place at 2 v / wheel_base rad/s
    reverse_turn: float = 0.0            # "go backward" may turn at this fraction of that rate
    dt: float = 0.015                    # the 15 ms sensorimotor cycle
    sense_range: float = 0.10            # obstacle sensing of the front rays, from the robot's edge
    side_range: float = 0.10             # obstacle sensing of the side rays
    robot_sense_range: float = 0.10      # how far another robot is seen (a smaller, moving reflector)
    jam_gap: float = 0.006               # more than one cycle's travel (4.5 mm)
    jam_half_angle: float = np.pi / 4    # a contact within this bearing of the heading jams
    ir_range: float = 0.5                # robot-to-robot IR, centre to centre, line of sight
    sense_noise: float = 0.0             # probability that a state reading is replaced at random
    miss_rate: float = 0.6               # probability that the IR misses every echo in a cycle (see below)
    map_cell: float = 0.05               # explored-area map resolution

    @property
    def step(self) -> float:
        """Distance of one forward cycle (R_max of the mutation rule): 4.5 mm by default."""
        return self.speed * self.dt

    @property
    def turn_step(self) -> float:
        """Rotation of one turning cycle, radians."""
        return 2 * self.speed / self.wheel_base * self.dt


@dataclass(frozen=True)
class Arena:
    """Obstacle circles: ``centers (K, 2)`` and ``radii (K,)`` in metres."""

    centers: np.ndarray
    radii: np.ndarray


def _fits(p: np.ndarray, r: float, params: ArenaParams, centers: list, radii: list, margin: float) -> bool:
    if not (r <= p[0] <= params.width - r and r <= p[1] <= params.height - r):
        return False
    return all(np.hypot(*(p - c)) >= r + rc + margin for c, rc in zip(centers, radii, strict=True))


def make_arena(params: ArenaParams, seed: int) -> Arena:
    """K non-overlapping obstacles, seeded, at least ``obstacle_gap`` apart and from the walls.

    The gap is wider than a robot plus twice the sensing range, so that no passage reads an
    obstacle on both sides at once.
    """
    centers: list[np.ndarray] = []
    radii: list[float] = []
    gap = params.obstacle_gap
    for attempt in range(10_000):
        if len(centers) == params.n_obstacles:
            break
        u = rng.uniform(seed, len(centers), attempt, rng.Purpose.OBSTACLE, np.arange(3))
        r = params.obstacle_radius_min + u[2] * (params.obstacle_radius_max - params.obstacle_radius_min)
        p = np.array([u[0] * params.width, u[1] * params.height])
        if _fits(p, r + gap, params, centers, radii, 0.0):
            centers.append(p)
            radii.append(r)
    return Arena(np.array(centers, dtype=np.float64).reshape(-1, 2), np.array(radii, dtype=np.float64))


def _first_fit(params: ArenaParams, cand: np.ndarray, centers: np.ndarray, radii: np.ndarray) -> int:
    """Index of the first candidate centre ``cand (A, 2)`` where a robot fits, or -1."""
    r = params.robot_radius
    x, y = cand[:, 0], cand[:, 1]
    inside = (x >= r) & (x <= params.width - r) & (y >= r) & (y <= params.height - r)
    d2 = (cand[:, None, 0] - centers[:, 0]) ** 2 + (cand[:, None, 1] - centers[:, 1]) ** 2
    ok = inside & (d2 >= (radii + r + params.jam_gap) ** 2).all(axis=1)
    return int(np.argmax(ok)) if ok.any() else -1


def place_robots(params: ArenaParams, arena: Arena, seed: int, ids, taken=()) -> tuple[np.ndarray, np.ndarray]:
    """Free, non-overlapping poses for robots ``ids`` (in order), away from ``taken`` positions.

    Returns ``pos (n, 2)`` and ``heading (n,)``. Robot ``rid`` takes the first of its keyed
    draws (seed, rid, attempt) that fits; attempts are tried 64 at a time.
    """
    centers = np.concatenate([arena.centers, np.asarray(taken, float).reshape(-1, 2)])
    radii = np.concatenate([arena.radii, np.full(len(centers) - len(arena.radii), params.robot_radius)])
    pos, heading = [], []
    for rid in ids:
        for first in range(0, 100_000, 64):
            u = rng.uniform(seed, rid, np.arange(first, first + 64)[:, None], rng.Purpose.PLACE, np.arange(3))
            k = _first_fit(params, u[:, :2] * [params.width, params.height], centers, radii)
            if k >= 0:
                break
        else:
            raise ValueError("no free place left in the arena for another robot")
        p = u[k, :2] * [params.width, params.height]
        centers = np.concatenate([centers, p[None]])
        radii = np.append(radii, params.robot_radius)
        pos.append(p)
        heading.append((u[k, 2] * 2 - 1) * np.pi)
    return np.array(pos).reshape(-1, 2), np.array(heading)


@lru_cache(maxsize=16)
def _action_table(params: ArenaParams) -> tuple[np.ndarray, np.ndarray]:
    """Per table 2 action, its forward speed (m/s) and its turn direction (turn rate in units of
    ``2 v / wheel_base``); index STOPPED (-1), the last entry, is zero."""
    v, turn = np.zeros(len(Action) + 1), np.zeros(len(Action) + 1)
    v[Action.FORWARD.value], v[Action.BACKWARD.value] = params.speed, -params.speed
    turn[Action.TURN_RIGHT.value], turn[Action.TURN_LEFT.value], turn[Action.BACKWARD.value] = \
        -1.0, 1.0, -params.reverse_turn
    return v, turn


def _velocities(params: ArenaParams, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward speed (m/s) and turn rate (rad/s) of each action ``(B, N)``."""
    v, turn = _action_table(params)
    return v[action], turn[action] * 2 * params.speed / params.wheel_base


@dataclass(frozen=True)
class Pairs:
    """Sparse ordered pairs of distinct solid robots of one run: run ``b``, robots ``i`` and
    ``j`` (each pair twice, in both orders) and their squared centre distance ``d2`` (P,) m^2."""

    b: np.ndarray
    i: np.ndarray
    j: np.ndarray
    d2: np.ndarray

    def closer(self, limit_d2: float, strict: bool = True) -> np.ndarray:
        """(P,) mask of the pairs with ``d2 < limit_d2`` (``<=`` if not ``strict``)."""
        return self.d2 < limit_d2 if strict else self.d2 <= limit_d2

    def moved(self, pos: np.ndarray, radius: float) -> Pairs:
        """These pairs at the new places ``pos (B, N, 2)``, those within ``radius`` (m) kept: the
        pairs :func:`robot_pairs` would find there, in the same order, when this list was taken
        within ``radius`` plus the largest distance two robots can close in between."""
        dx = pos[self.b, self.i, 0] - pos[self.b, self.j, 0]
        dy = pos[self.b, self.i, 1] - pos[self.b, self.j, 1]
        return Pairs(self.b, self.i, self.j, dx * dx + dy * dy).within(radius)

    def within(self, radius: float) -> Pairs:
        """The pairs whose centres lie within ``radius`` (m), as :func:`robot_pairs` keeps them."""
        keep = self.closer(radius * radius, strict=False)
        return Pairs(self.b[keep], self.i[keep], self.j[keep], self.d2[keep])


@lru_cache(maxsize=64)
def _triangle(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.triu_indices(n, 1)


def robot_pairs(pos: np.ndarray, solid: np.ndarray, radius: float) -> Pairs:
    """The pairs of solid robots whose centres lie within ``radius`` (m) of each other.

    Each unordered pair's distance is computed once (the upper triangle), and only pairs that
    are close enough survive: the sensing, collisions and IR links all work on this short
    list instead of (B, N, N) matrices."""
    upper_i, upper_j = _triangle(pos.shape[1])
    dx = pos[:, upper_i, 0] - pos[:, upper_j, 0]
    dy = pos[:, upper_i, 1] - pos[:, upper_j, 1]
    d2 = dx * dx + dy * dy
    b, p = np.nonzero(d2 <= radius * radius)
    i, j, d2 = upper_i[p], upper_j[p], d2[b, p]
    keep = solid[b, i] & solid[b, j]
    b, i, j, d2 = b[keep], i[keep], j[keep], d2[keep]
    return Pairs(np.concatenate([b, b]), np.concatenate([i, j]), np.concatenate([j, i]), np.concatenate([d2, d2]))


def sensing_radius(params: ArenaParams) -> float:
    """(m) the farthest centre distance at which two robots sense or hear each other."""
    near = max(params.robot_sense_range, params.jam_gap)
    return max(2 * params.robot_radius + near, params.ir_range)


def _obstacle_d2(arena: Arena, pos: np.ndarray) -> np.ndarray:
    """(B, N, K) squared distances from robot centres to obstacle centres."""
    dx = pos[:, :, None, 0] - arena.centers[:, 0]
    dy = pos[:, :, None, 1] - arena.centers[:, 1]
    return dx * dx + dy * dy


def move(params: ArenaParams, arena: Arena, pos: np.ndarray, heading: np.ndarray, solid: np.ndarray,
         action: np.ndarray, jammed: np.ndarray, pairs: Pairs | None = None
         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One cycle of differential-drive motion with collisions.

    A translation is applied only if the new disc overlaps no wall, obstacle, or other solid
    robot (at its old or its new place), so no two bodies ever overlap. Rotation applies
    unless the robot is ``jammed`` (pressed against something ahead of it, its skirt
    cannot slide) and does not actually move: only backing away frees it. "Go backward"
    reverses straight by default; ``reverse_turn`` > 0 makes it an arc (a setting: measured
    here, an arc lets "side -> forward" chromosomes escape their collisions almost for free,
    which flattens the top of the fitness landscape, so the default stays straight).
    Returns ``pos'``, ``heading'`` and the encoders' forward distance of the cycle ``(B, N)``
    in metres (negative when going backward, 0 when blocked or turning). ``pairs``: the
    :func:`robot_pairs` of ``pos`` within at least :func:`collision_radius`, if the caller has them.
    """
    v, w = _velocities(params, action)
    dist = v * params.dt
    prop = pos + np.stack([dist * np.cos(heading), dist * np.sin(heading)], axis=-1)
    r = params.robot_radius
    px, py = prop[..., 0], prop[..., 1]
    ok = solid & (v != 0) & (px >= r) & (px <= params.width - r) & (py >= r) & (py <= params.height - r)
    if len(arena.radii):
        ok &= (_obstacle_d2(arena, prop) >= (arena.radii + r) ** 2).all(axis=-1)
    moved = ok & _robots_clear(params, pos, prop, solid, pairs)
    turned = np.where(~jammed | moved, w, 0.0)  # pressed against something, only a real move turns
    new_heading = heading + turned * params.dt  # one cycle turns far less than a full turn:
    new_heading = np.where(new_heading > np.pi, new_heading - 2 * np.pi,  # one wrap keeps it in [-pi, pi]
                           np.where(new_heading < -np.pi, new_heading + 2 * np.pi, new_heading))
    return np.where(moved[..., None], prop, pos), new_heading, np.where(moved, dist, 0.0)


def closing_distance(params: ArenaParams) -> float:
    """(m) the most two robots' centres can approach each other in one cycle (both move a step;
    with a margin for rounding)."""
    return 2 * params.step + 1e-9


def collision_radius(params: ArenaParams) -> float:
    """(m) the centre distance within which two robots can touch after one cycle's moves."""
    return 2 * params.robot_radius + closing_distance(params)


def _robots_clear(params: ArenaParams, pos: np.ndarray, prop: np.ndarray, solid: np.ndarray,
                  pairs: Pairs | None) -> np.ndarray:
    """(B, N) robot i's proposed disc overlaps no other solid robot's old or proposed disc.

    Only pairs closer than two radii plus two steps can meet within a cycle, so the exact test
    runs on those sparse pairs alone.
    """
    radius = collision_radius(params)
    pairs = robot_pairs(pos, solid, radius) if pairs is None else pairs.within(radius)
    b, i, j = pairs.b, pairs.i, pairs.j
    limit = (2 * params.robot_radius) ** 2
    hit = (_pair_d2(prop[b, i], pos[b, j]) < limit) | (_pair_d2(prop[b, i], prop[b, j]) < limit)
    clear = np.ones(solid.shape, dtype=bool)
    clear[b[hit], i[hit]] = False
    return clear


def _pair_d2(a: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(P,) squared distances between matching rows of ``a (P, 2)`` and ``c (P, 2)``."""
    return (a[:, 0] - c[:, 0]) ** 2 + (a[:, 1] - c[:, 1]) ** 2


def _near_pairs(params: ArenaParams, arena: Arena, pos: np.ndarray, pairs: Pairs):
    """Sparse (robot, thing) pairs whose surfaces lie within sensing range of a robot's edge.

    Returns ``b, i`` (the robot), ``centre (P, 2)``, ``radius (P,)`` and the IR range ``(P,)``
    at which the thing is seen, for obstacles and other solid robots alike: everything
    farther cannot be sensed and is skipped.
    """
    r, reach = params.robot_radius, max(params.sense_range, params.side_range)
    bo, io, ko = np.nonzero(_obstacle_d2(arena, pos) < (arena.radii + r + reach) ** 2)
    near = max(params.robot_sense_range, params.jam_gap)
    close = pairs.closer((2 * r + near) ** 2)
    br, ir, jr = pairs.b[close], pairs.i[close], pairs.j[close]
    b = np.concatenate([bo, br])
    i = np.concatenate([io, ir])
    centre = np.concatenate([arena.centers[ko], pos[br, jr]])
    radius = np.concatenate([arena.radii[ko], np.full(len(jr), r)])
    seen_at = np.concatenate([np.full(len(ko), np.inf), np.full(len(jr), params.robot_sense_range)])
    return b, i, centre, radius, seen_at


_WALL_DIRECTIONS = np.array([np.pi, 0.0, -np.pi / 2, np.pi / 2])


def _jammed(params: ArenaParams, pos: np.ndarray, heading: np.ndarray, pairs) -> np.ndarray:
    """(B, N) True where a wall, obstacle or robot touches the robot (gap < ``jam_gap``)
    at a bearing within ``jam_half_angle`` of its heading."""
    x, y, r = pos[..., 0], pos[..., 1], params.robot_radius
    walls = np.stack([x - r, params.width - x - r, y - r, params.height - y - r], axis=-1)
    cone = np.cos(params.jam_half_angle)
    jam = np.zeros(heading.shape, dtype=bool)
    wb, wi = np.nonzero((walls < params.jam_gap).any(axis=-1))  # few robots touch a wall: the bearings of those only
    facing = np.cos(_WALL_DIRECTIONS - heading[wb, wi, None]) > cone
    jam[wb, wi] = ((walls[wb, wi] < params.jam_gap) & facing).any(axis=-1)
    b, i, centre, radius, _ = pairs
    rel = centre - pos[b, i]
    gap = np.sqrt(rel[:, 0] ** 2 + rel[:, 1] ** 2) - radius - r
    along = rel[:, 0] * np.cos(heading[b, i]) + rel[:, 1] * np.sin(heading[b, i])
    ahead = along > cone * np.sqrt(rel[:, 0] ** 2 + rel[:, 1] ** 2)
    touch = (gap < params.jam_gap) & ahead
    jam[b[touch], i[touch]] = True
    return jam


def _ray_directions(heading: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(P, S) unit vectors of the rays of robots with headings ``heading (P,)``."""
    ch, sh = np.cos(heading)[:, None], np.sin(heading)[:, None]
    return ch * _COS_BEARINGS - sh * _SIN_BEARINGS, sh * _COS_BEARINGS + ch * _SIN_BEARINGS


def _ray_ranges(params: ArenaParams, pos: np.ndarray, heading: np.ndarray, pairs
                ) -> tuple[tuple[np.ndarray, np.ndarray], np.ndarray]:
    """The IR rays of the robots that have anything within reach: their indices ``(b, i)``
    (R,) each, and their rays ``(R, S)``, the free distance from the robot's edge along each
    ray (``SENSOR_BEARINGS``), capped at each ray's range (:func:`ray_caps`): walls, obstacles
    and other robots reflect. Every other robot's rays all read their cap (nothing seen)."""
    r, cap = params.robot_radius, ray_caps(params)
    x, y = pos[..., 0], pos[..., 1]
    margin = r + cap.max()
    by_wall = (x < margin) | (x > params.width - margin) | (y < margin) | (y > params.height - margin)
    b, i, centre, radius, seen_at = pairs
    involved = by_wall.copy()
    involved[b, i] = True
    rows = np.nonzero(involved)
    row_of = np.zeros(involved.shape, dtype=np.int64)
    row_of[rows] = np.arange(len(rows[0]))
    ranges = np.broadcast_to(cap, (len(rows[0]), len(cap))).copy()
    wb, wi = np.nonzero(by_wall)
    if len(wb):  # only robots near a wall can see it
        ux, uy = _ray_directions(heading[wb, wi])
        px, py = x[wb, wi][:, None], y[wb, wi][:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            tx = np.where(ux > 0, (params.width - px) / ux, np.where(ux < 0, -px / ux, np.inf))
            ty = np.where(uy > 0, (params.height - py) / uy, np.where(uy < 0, -py / uy, np.inf))
        ranges[row_of[wb, wi]] = np.minimum(np.minimum(tx, ty) - r, cap)
    if len(b):
        ux, uy = _ray_directions(heading[b, i])
        wx = (centre[:, 0] - pos[b, i, 0])[:, None]
        wy = (centre[:, 1] - pos[b, i, 1])[:, None]
        proj = wx * ux + wy * uy
        disc = proj**2 - (wx**2 + wy**2 - radius[:, None] ** 2)
        t = np.where((disc >= 0) & (proj > 0), proj - np.sqrt(np.maximum(disc, 0.0)), np.inf)
        gap = t - r
        np.minimum.at(ranges, row_of[b, i], np.where(gap < np.minimum(seen_at[:, None], cap), gap, cap))
    return rows, ranges


# The IR receivers' bearings (rad): three facing front, two on each front side.
_BEARINGS_DEG = np.array([-75.0, -45.0, -15.0, 0.0, 15.0, 45.0, 75.0])
SENSOR_BEARINGS = np.radians(_BEARINGS_DEG)
_COS_BEARINGS, _SIN_BEARINGS = np.cos(SENSOR_BEARINGS), np.sin(SENSOR_BEARINGS)
_FRONT = np.abs(_BEARINGS_DEG) <= 20
_LEFT = _BEARINGS_DEG > 20
_RIGHT = _BEARINGS_DEG < -20


def ray_caps(params: ArenaParams) -> np.ndarray:
    """(S,) range of each ray: ``sense_range`` in front, ``side_range`` on the sides."""
    return np.where(_FRONT, params.sense_range, params.side_range)


def classify(params: ArenaParams, ranges: np.ndarray, jammed: np.ndarray) -> np.ndarray:
    """Table 1 state from the rays ``(B, N, S)`` and the contact mask ``(B, N)``."""
    seen = ranges < ray_caps(params)
    left = (seen & _LEFT).any(axis=-1)
    right = (seen & _RIGHT).any(axis=-1)
    state = np.where(left, State.LEFT_OBSTACLE.value,
                     np.where(right, State.RIGHT_OBSTACLE.value, State.NO_OBSTACLE.value))
    state = np.where((seen & _FRONT).any(axis=-1) | (left & right), State.FRONT_OBSTACLE.value, state)
    return np.where(jammed, State.JAMMED.value, state).astype(np.int64)


def sense(params: ArenaParams, arena: Arena, pos: np.ndarray, heading: np.ndarray, solid: np.ndarray,
          seed=0, ids=0, tick=0, pairs: Pairs | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The five-state reading of table 1 for every robot, ``(B, N)`` int64, and the true
    (noise-free) jammed mask ``(B, N)`` that the next :func:`move` needs.

    ``pairs`` may pass in :func:`robot_pairs` (at least :func:`sensing_radius`) when the caller
    has them already; ``tick`` is an int or per run (broadcast against ``seed``). With
    ``sense_noise > 0`` a reading is replaced by a uniformly random state with that
    probability, the draw keyed by (seed, robot id, tick).
    """
    pairs = robot_pairs(pos, solid, sensing_radius(params)) if pairs is None else pairs
    near = _near_pairs(params, arena, pos, pairs)
    jammed = _jammed(params, pos, heading, near)
    rows, ranges = _ray_ranges(params, pos, heading, near)
    state = np.full(jammed.shape, State.NO_OBSTACLE.value, dtype=np.int64)
    state[rows] = classify(params, ranges, jammed[rows])
    # Also where a wall jams beyond the rays' reach (jam_gap > the ranges).
    state = np.where(jammed, State.JAMMED.value, state)
    if params.miss_rate > 0:  # a missed echo: the IR sees nothing this cycle (contact still jams)
        miss = rng.uniform(seed, ids, tick, rng.Purpose.SENSE_MISS) < params.miss_rate
        state = np.where(miss & ~jammed, State.NO_OBSTACLE.value, state)
    if params.sense_noise > 0:
        flip = rng.uniform(seed, ids, tick, rng.Purpose.SENSE_NOISE) < params.sense_noise
        state = np.where(flip, rng.integers(len(State), seed, ids, tick, rng.Purpose.SENSE_STATE), state)
    return state, jammed


def line_of_sight(arena: Arena, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(P,) True where the segment a[p] -> b[p] (each (P, 2)) crosses no obstacle circle."""
    if not len(arena.radii):
        return np.ones(len(a), dtype=bool)
    abx, aby = (b[:, 0] - a[:, 0])[:, None], (b[:, 1] - a[:, 1])[:, None]
    cx, cy = arena.centers[:, 0] - a[:, 0:1], arena.centers[:, 1] - a[:, 1:2]
    t = np.clip((cx * abx + cy * aby) / np.maximum(abx**2 + aby**2, 1e-18), 0.0, 1.0)
    return (((t * abx - cx) ** 2 + (t * aby - cy) ** 2) > arena.radii**2).all(axis=-1)


@dataclass(frozen=True)
class Links:
    """IR links as a sparse list: run ``b``, ``receiver`` and ``sender`` robots (L,), each
    linked pair listed in both directions."""

    b: np.ndarray
    receiver: np.ndarray
    sender: np.ndarray


def ir_links(params: ArenaParams, arena: Arena, pos: np.ndarray, talking: np.ndarray,
             pairs: Pairs | None = None) -> Links:
    """The (receiver, sender) pairs between which an IR message gets through.

    Both robots must be talking (alive brains), distinct, within ``ir_range`` centre to
    centre, and the segment between them must not cross an obstacle. ``pairs``: as in
    :func:`sense`.
    """
    pairs = robot_pairs(pos, talking, sensing_radius(params)) if pairs is None else pairs
    # Line of sight is symmetric: test each unordered pair once (i < j) and link both ways.
    close = pairs.closer(params.ir_range**2, strict=False) & talking[pairs.b, pairs.i] & talking[pairs.b, pairs.j] \
        & (pairs.i < pairs.j)
    bi, ri, si = pairs.b[close], pairs.i[close], pairs.j[close]
    clear = line_of_sight(arena, pos[bi, ri], pos[bi, si])
    b, i, j = bi[clear], ri[clear], si[clear]
    return Links(np.concatenate([b, b]), np.concatenate([i, j]), np.concatenate([j, i]))


def map_shape(params: ArenaParams) -> tuple[int, int]:
    """(rows along y, columns along x) of the explored-area map."""
    return int(np.ceil(params.height / params.map_cell)), int(np.ceil(params.width / params.map_cell))


def mark_explored(params: ArenaParams, explored: np.ndarray, pos: np.ndarray, present: np.ndarray) -> np.ndarray:
    """A copy of the ``(rows, cols)`` boolean map with the cells under present robots set."""
    rows, cols = explored.shape
    p = pos[present]
    col = np.clip((p[:, 0] / params.map_cell).astype(int), 0, cols - 1)
    row = np.clip((p[:, 1] / params.map_cell).astype(int), 0, rows - 1)
    out = explored.copy()
    out[row, col] = True
    return out
