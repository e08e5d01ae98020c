"""What the swarm world records (the views: evomas/world/blueprints.py), through the process's :class:`Recorder`.

Static: the arena walls and obstacles, and the blueprint (:func:`evomas.world.blueprints.swarm`).
Per tick: robots as discs with their heading, coloured by chromosome (:func:`policy_colour`),
sent in batches of ``batch`` ticks with ``send_columns`` (one ``rr.log`` per tick and entity
would cost more than the tick); crossover links between partners, crossover and mutation events as a
text log. Every ``series_every`` ticks: each robot's fitness normalised by R_max (eq. 1's R
over the distance of a forward cycle, so 1 is a robot that never turns or stops), the fraction
of live robots that carry an optimum, and each robot's trail over the last ``trail`` ticks.
Every ``map_every`` ticks and at the end: the explored-area map of the chapter's figure 3
(white: visited).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import rerun as rr

from evomas.agents.swarm.tables import Event
from evomas.bus.recorder import Recorder
from evomas.world import blueprints
from evomas.world.swarm.arena import Arena, ArenaParams

# The optimum turning left in front of an obstacle, the one turning right, then by the number
# of words away from the nearer optimum (1, 2, 3 or more); dead robots grey.
OPTIMA = np.array([[0, 1, 2, 2, 3], [0, 1, 2, 1, 3]])
OPTIMUM_COLOURS = ((40, 200, 80), (40, 140, 250))
NEAR_COLOURS = ((240, 220, 40), (245, 140, 30), (220, 50, 50))
DEAD_COLOUR = (90, 90, 90)
OBSTACLE_COLOUR = (150, 150, 150)  # outlines, light enough to read on the viewer's dark background


def policy_colour(chrom: np.ndarray) -> tuple[int, int, int]:
    """Green or blue for the two optima of table 3 (front -> left, front -> right); yellow,
    orange, red for a chromosome 1, 2, 3 or more words away from the nearer optimum."""
    words_away = (chrom != OPTIMA).sum(axis=1)
    nearer = int(np.argmin(words_away))
    return OPTIMUM_COLOURS[nearer] if words_away[nearer] == 0 else NEAR_COLOURS[min(int(words_away[nearer]), 3) - 1]


@dataclass(frozen=True)
class RecordingCadence:
    """How often the recording logs, in ticks: the series (``series_every``), the explored map
    (``map_every``), the positions in batches of ``batch`` ticks, and trails ``trail`` long."""

    series_every: int = 10
    map_every: int = 500
    batch: int = 50
    trail: int = 200


class SwarmRecording:
    def __init__(self, recorder: Recorder, params: ArenaParams, arena: Arena, r_max: float,
                 cadence: RecordingCadence = RecordingCadence(),
                 blueprint: Callable[[float, float], Any] | None = None) -> None:
        self.rec, self.params, self.arena, self.r_max = recorder, params, arena, r_max
        self.make_blueprint = blueprint or blueprints.swarm
        self.series_every, self.map_every, self.batch = cadence.series_every, cadence.map_every, cadence.batch
        self._rows: list[tuple[int, np.ndarray, np.ndarray, list, list]] = []
        kept = cadence.trail // cadence.series_every
        self._trail: deque[tuple[np.ndarray, np.ndarray]] = deque(maxlen=kept)

    def static(self) -> None:
        p = self.params
        self.rec.blueprint(self.make_blueprint(p.width, p.height))
        walls = [[0, 0], [p.width, 0], [p.width, p.height], [0, p.height], [0, 0]]
        self.rec.log(0, "arena/walls", rr.LineStrips2D([walls], colors=[(200, 200, 200)]), static=True)
        if len(self.arena.radii):
            self.rec.log(0, "arena/obstacles", rr.Ellipses2D(centers=self.arena.centers.copy(),
                                                            half_sizes=np.repeat(self.arena.radii[:, None], 2, 1),
                                                            colors=[OBSTACLE_COLOUR], line_radii=[0.012]), static=True)

    def event(self, tick: int, text: str, level: str = "INFO") -> None:
        self.rec.text(tick, "events", text, level)

    def _events(self, tick: int, event: np.ndarray, partner: np.ndarray, pos: np.ndarray) -> None:
        links = []
        for i in np.flatnonzero(event):
            if event[i] in (Event.ACCEPTED, Event.CROSSED):
                self.event(tick, f"robot/{i} crossover with robot/{partner[i]}")
                if 0 <= partner[i] < len(pos):
                    links.append([pos[i], pos[partner[i]]])
            elif event[i] == Event.MUTATED:
                self.event(tick, f"robot/{i} mutation")
            elif event[i] == Event.ABORTED:
                self.event(tick, f"robot/{i} handshake aborted", "WARN")
            elif event[i] == Event.ADOPTED:
                self.event(tick, f"robot/{i} took a genome it heard")
            elif event[i] == Event.IDLE:
                self.event(tick, f"robot/{i} has no genome: it stands still and listens", "WARN")
        if links:
            self.rec.log(tick, "arena/crossovers", rr.LineStrips2D(np.array(links), colors=[(250, 200, 0)]))

    def tick(self, tick: int, state, chrom: np.ndarray, fitness: np.ndarray, event: np.ndarray,
             partner: np.ndarray, optimal: np.ndarray, explored: np.ndarray) -> None:
        if not self.rec.enabled:
            return
        solid, live = state.solid[0], state.talking[0]
        pos, heading = state.pos[0][solid], state.heading[0][solid]
        colours = [policy_colour(chrom[i]) if live[i] else DEAD_COLOUR for i in np.flatnonzero(solid)]
        labels = [f"robot/{i}" if live[i] else f"robot/{i} (dead)" for i in np.flatnonzero(solid)]
        self._rows.append((tick, pos.copy(), np.array([np.cos(heading), np.sin(heading)]).T.copy(), colours, labels))
        if len(self._rows) >= self.batch:
            self.flush()
        self._events(tick, event, partner, state.pos[0])
        if tick % self.series_every == 0:
            for i in np.flatnonzero(live):
                self.rec.log(tick, f"fitness/robot/{i}", rr.Scalars(float(fitness[i] / self.r_max)))
            self.rec.log(tick, "fraction_optimal", rr.Scalars(float(optimal[live].mean()) if live.any() else 0.0))
            carrying = chrom[live, 0] >= 0
            self.rec.log(tick, "fraction_with_genome", rr.Scalars(float(carrying.mean()) if live.any() else 0.0))
            self._trails(tick, state.pos[0], solid, live, chrom)
        if tick % self.map_every == 0:
            self.explored_map(tick, explored)

    def _trails(self, tick: int, pos: np.ndarray, solid: np.ndarray, live: np.ndarray, chrom: np.ndarray) -> None:
        """Each live robot's path over the last ``trail`` ticks (while it was in the arena), in its colour."""
        self._trail.append((pos.copy(), solid.copy()))
        path, present = np.array([p for p, _ in self._trail]), np.array([m for _, m in self._trail])  # (T, N, ...)
        robots = [i for i in np.flatnonzero(live) if present[:, i].sum() > 1]
        if robots:
            self.rec.log(tick, "arena/trails", rr.LineStrips2D(
                [path[present[:, i], i] for i in robots], colors=[policy_colour(chrom[i]) for i in robots],
                radii=[0.004]))

    def flush(self) -> None:
        """Send the buffered robot poses as columns, one row per tick."""
        if not self._rows:
            return
        ticks = np.array([r[0] for r in self._rows])
        lengths = [len(r[1]) for r in self._rows]
        pos = np.concatenate([r[1] for r in self._rows]).reshape(-1, 2)
        heads = np.concatenate([r[2] for r in self._rows]).reshape(-1, 2) * 2 * self.params.robot_radius
        colours = np.array([c for r in self._rows for c in r[3]], dtype=np.uint8).reshape(-1, 3)
        radii = np.full(len(pos), self.params.robot_radius)
        labels = [label for r in self._rows for label in r[4]]
        self.rec.send_columns("arena/robots", ticks, rr.Points2D.columns(
            positions=pos, colors=colours, radii=radii, labels=labels).partition(lengths))
        self.rec.send_columns("arena/headings", ticks, rr.Arrows2D.columns(
            origins=pos, vectors=heads, colors=colours).partition(lengths))
        self._rows = []

    def explored_map(self, tick: int, explored: np.ndarray) -> None:
        """The figure 3 map: white where a robot has been, dark elsewhere (row 0 at y = 0)."""
        image = np.where(explored[::-1], 255, 40).astype(np.uint8)
        self.rec.log(tick, "explored", rr.Image(image))

    def close(self, tick: int, explored: np.ndarray) -> None:
        if self.rec.enabled:
            self.flush()
            self.explored_map(tick, explored)
