"""The swarm arena (chapter section 3): physics and sensing as pure functions over a batch axis.

The model is described here; its loops are compiled (:mod:`evomas.world.swarm.arena_core`), and the
functions below are their thin numpy-facing shells.

Arrays carry a leading batch axis ``B`` (independent runs) and a robot axis ``N``: positions
``pos (B, N, 2)`` in metres, headings ``heading (B, N)`` in radians, masks ``(B, N)``. One
arena (obstacle circles) is shared by the batch, as in the chapter's figure 4 ("in the same
arena"). Every function returns new arrays; none mutates its inputs.

Actions are table 2's (:class:`evomas.agents.swarm.tables.Action`, ``STOPPED`` = -1 for none), states table
1's (:class:`evomas.agents.swarm.tables.State`). Sensing geometry: seven IR rays (``SENSOR_BEARINGS``: 0 and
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

from evomas.agents import rng
from evomas.agents.swarm.tables import Action
from evomas.world.swarm.arena_core import (
    ArenaArrays,
    Bodies,
    Geometry,
    explored_core,
    links_core,
    move_core,
    neighbours_core,
    sense_core,
    tick_core,
)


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
    inner_wheel: float = -1.0            # a turn's inner wheel speed / the outer's: -1 spins in place, 0 pivots
    reverse_turn: float = 0.0            # "go backward" may turn at this fraction of the spin rate
    dt: float = 0.015                    # the 15 ms sensorimotor cycle
    sense_range: float = 0.10            # obstacle sensing of the front rays, from the robot's edge
    side_range: float = 0.10             # obstacle sensing of the side rays
    robot_sense_range: float = 0.10      # how far another robot is seen (a smaller, moving reflector)
    jam_gap: float = 0.006               # more than one cycle's travel (4.5 mm)
    jam_half_angle: float = np.pi / 4    # a contact within this bearing of the heading jams
    ir_range: float = 0.5                # robot-to-robot IR, centre to centre, line of sight
    sense_noise: float = 0.0             # probability that a state reading is replaced at random
    miss_rate: float = 0.6               # probability that the IR misses every echo in a cycle (see below)
    ir_loss: float = 0.0                 # probability that one IR message is lost on its link (a lossy radio)
    ir_delay: int = 0                    # cycles an IR message takes beyond the next one (a slow relay)
    map_cell: float = 0.05               # explored-area map resolution

    def __post_init__(self) -> None:
        lengths = ("width", "height", "robot_radius", "speed", "wheel_base", "dt", "sense_range", "side_range",
                   "robot_sense_range", "jam_gap", "ir_range", "map_cell")
        bad = [f"{name} must be positive" for name in lengths if not getattr(self, name) > 0]
        bad += [f"{name} must be in [0, 1)" for name in ("sense_noise", "miss_rate", "ir_loss")
                if not 0 <= getattr(self, name) < 1]
        if self.n_obstacles < 0 or self.ir_delay < 0:
            bad.append("n_obstacles and ir_delay must be 0 or more")
        if not -1 <= self.inner_wheel < 1:
            bad.append("inner_wheel must be in [-1, 1) (-1 spins in place, 0 pivots, above 0 an arc)")
        if bad:
            raise ValueError(f"bad arena: {'; '.join(bad)}")

    @property
    def step(self) -> float:
        """Distance of one forward cycle (R_max of the mutation rule): 4.5 mm by default."""
        return self.speed * self.dt

    @property
    def turn_step(self) -> float:
        """Rotation of one turning cycle, radians: (1 - inner_wheel) v / wheel_base x dt."""
        return (1 - self.inner_wheel) * self.speed / self.wheel_base * self.dt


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
def _velocities(params: ArenaParams) -> tuple[np.ndarray, np.ndarray]:
    """Per table 2 action, its forward speed (m/s) and its turn rate (rad/s); index STOPPED
    (-1), the last entry, is zero.

    A turn drives the outer wheel at ``speed`` and the inner one at ``inner_wheel x speed``:
    the centre advances at their mean and turns at their difference over the wheel base
    (-1, the default, spins in place at 2 v / wheel_base; 0 pivots about the inner wheel,
    advancing at v / 2 while it turns at v / wheel_base)."""
    v, turn = np.zeros(len(Action) + 1), np.zeros(len(Action) + 1)
    v[Action.FORWARD.value], v[Action.BACKWARD.value] = params.speed, -params.speed
    v[Action.TURN_RIGHT.value] = v[Action.TURN_LEFT.value] = params.speed * (1 + params.inner_wheel) / 2
    spin = 1 - params.inner_wheel
    turn[Action.TURN_RIGHT.value], turn[Action.TURN_LEFT.value], turn[Action.BACKWARD.value] = \
        -spin, spin, -2 * params.reverse_turn
    return v, turn * params.speed / params.wheel_base


def closing_distance(params: ArenaParams) -> float:
    """(m) the most two robots' centres can approach each other in one cycle (both move a step;
    with a margin for rounding)."""
    return 2 * params.step + 1e-9


def collision_radius(params: ArenaParams) -> float:
    """(m) the centre distance within which two robots can touch after one cycle's moves."""
    return 2 * params.robot_radius + closing_distance(params)


# The IR receivers' bearings (rad): three facing front, two on each front side.
_BEARINGS_DEG = np.array([-75.0, -45.0, -15.0, 0.0, 15.0, 45.0, 75.0])
SENSOR_BEARINGS = np.radians(_BEARINGS_DEG)
_COS_BEARINGS, _SIN_BEARINGS = np.cos(SENSOR_BEARINGS), np.sin(SENSOR_BEARINGS)
_FRONT = np.abs(_BEARINGS_DEG) <= 20  # the core reads rays 0-1 as right, 2-4 as front, 5-6 as left


@lru_cache(maxsize=16)
def ray_caps(params: ArenaParams) -> np.ndarray:
    """(S,) range of each ray: ``sense_range`` in front, ``side_range`` on the sides."""
    return np.where(_FRONT, params.sense_range, params.side_range)


@lru_cache(maxsize=16)
def geometry(params: ArenaParams) -> Geometry:
    """The constants of the compiled cores, each limit squared here as the model defines it."""
    r = params.robot_radius
    near = max(params.robot_sense_range, params.jam_gap)
    collide = collision_radius(params)
    return Geometry(params.width, params.height, r, params.dt, params.jam_gap, float(np.cos(params.jam_half_angle)),
                    float(r + ray_caps(params).max()), (2 * r) ** 2, collide * collide,
                    (2 * r + near) ** 2, params.robot_sense_range, params.ir_range**2, params.miss_rate,
                    params.sense_noise)


def move(params: ArenaParams, arena: Arena, pos: np.ndarray, heading: np.ndarray, solid: np.ndarray,
         action: np.ndarray, jammed: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One cycle of differential-drive motion with collisions.

    A translation is applied only if the new disc overlaps no wall, obstacle, or other solid
    robot (at its old or its new place), so no two bodies ever overlap. Rotation applies
    unless the robot is ``jammed`` (pressed against something ahead of it, its skirt
    cannot slide) and does not actually move: only backing away frees it. "Go backward"
    reverses straight by default; ``reverse_turn`` > 0 makes it an arc (a setting: measured
    here, an arc lets "side -> forward" chromosomes escape their collisions almost for free,
    which flattens the top of the fitness landscape, so the default stays straight).
    Returns ``pos'``, ``heading'`` and the encoders' forward distance of the cycle ``(B, N)``
    in metres (negative when going backward, 0 when blocked or turning).
    """
    return move_core(arena_arrays(params, arena), pos, heading, solid, np.asarray(action, np.int64), jammed)


def arena_arrays(params: ArenaParams, arena: Arena) -> ArenaArrays:
    """The compiled cores' view of one arena: the geometry, the actions' velocities, the rays,
    and each obstacle's squared limits (m^2) as the model defines them."""
    speed_of, rate_of = _velocities(params)
    reach = params.robot_radius + max(params.sense_range, params.side_range)
    return ArenaArrays(geometry(params), speed_of, rate_of, ray_caps(params), _COS_BEARINGS, _SIN_BEARINGS,
                       arena.centers, arena.radii, (arena.radii + params.robot_radius) ** 2,
                       (arena.radii + reach) ** 2, arena.radii**2)


def sense(params: ArenaParams, arena: Arena, pos: np.ndarray, heading: np.ndarray, solid: np.ndarray,
          keys: tuple = (0, 0, 0), present: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The five-state reading of table 1 for every robot, ``(B, N)`` int64, the true
    (noise-free) jammed mask ``(B, N)`` that the next :func:`move` needs, and the free distance
    each ray reads ``(B, N, 7)`` m (``SENSOR_BEARINGS``' order, at most the ray's range; noise-free:
    the missed echoes and the noise are the table 1 reading's).

    Every slot senses the walls and obstacles; solid robots also see each other. ``keys``:
    (seed, ids, tick), each broadcast to ``(B, N)``. With ``sense_noise > 0`` a reading is
    replaced by a uniformly random state with that probability, the draw keyed by (seed,
    robot id, tick); a missed echo (``miss_rate``) reads "no obstacle" unless jammed.
    ``present (B, N)``: the slots to sense (default all); the others read "no obstacle".
    """
    lanes = (rng.lanes(x, t, solid.shape) for x, t in zip(keys, (np.uint64, np.int64, np.int64), strict=True))
    present = np.ones(solid.shape, bool) if present is None else present
    return sense_core(arena_arrays(params, arena), pos, heading, solid, present, *lanes)


@dataclass(frozen=True)
class Links:
    """IR links as a sparse list: run ``b``, ``receiver`` and ``sender`` robots (L,), each
    linked pair listed in both directions."""

    b: np.ndarray
    receiver: np.ndarray
    sender: np.ndarray


def ir_links(params: ArenaParams, arena: Arena, pos: np.ndarray, talking: np.ndarray) -> Links:
    """The (receiver, sender) pairs between which an IR message gets through.

    Both robots must be talking (alive brains), distinct, within ``ir_range`` centre to
    centre, and the segment between them must not cross an obstacle.
    """
    return Links(*links_core(arena_arrays(params, arena), pos, talking))


def neighbours(links: Links, runs: int, n: int) -> np.ndarray:
    """``(runs, n)`` int64: how many robots each one has an IR link with."""
    return neighbours_core(links.b, links.receiver, runs, n)


def map_shape(params: ArenaParams) -> tuple[int, int]:
    """(rows along y, columns along x) of the explored-area map."""
    return int(np.ceil(params.height / params.map_cell)), int(np.ceil(params.width / params.map_cell))


def mark_explored(params: ArenaParams, explored: np.ndarray, pos: np.ndarray, present: np.ndarray) -> np.ndarray:
    """A copy of the ``(rows, cols)`` boolean map with the cells under present robots set."""
    return explored_core(explored, pos, present, float(params.map_cell))


def step_bodies(params: ArenaParams, arena: Arena, bodies: Bodies, actions: np.ndarray, keep_last: bool,
                kinds: np.ndarray, seed: np.ndarray, tick: np.ndarray) -> tuple:
    """:func:`move`, :func:`sense` at ``tick + 1`` and :func:`ir_links`, then the messages of
    ``kinds (B, N)`` delivered over the links (each lost with probability ``ir_loss``), in one compiled
    call (:func:`evomas.world.swarm.arena_core.tick_core`, which documents the arguments and the
    result); ``seed, tick (B,)``."""
    return tick_core(arena_arrays(params, arena), bodies, actions, keep_last, kinds, seed, tick,
                     float(params.ir_loss))
