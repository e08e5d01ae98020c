"""What the humanoid world records (the views: evomas/world/blueprints.py), through the process's :class:`Recorder`.

Static: the footprint (hull of both soles) on the floor, and the blueprint
(:func:`evomas.world.blueprints.body`). Every ``every`` ticks: the body as 3D line strips (each joint
to its parent, the hand), its joints as points (red while braked: dead or failed), the target
(magenta), the hand's trajectory so far, the COM and its projection on the floor, and the
series distance to target, gamma, COM margin and energy of the step (eq. 7). Events (kills,
braked joints, reached) as a text log.
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from evomas.bus.recorder import Recorder
from evomas.world import blueprints
from evomas.world.humanoid.reach import Measures

BODY_COLOUR, HAND_COLOUR, TARGET_COLOUR, COM_COLOUR = (180, 180, 200), (250, 200, 0), (220, 80, 220), (60, 160, 250)
JOINT_COLOUR, HELD_COLOUR = (200, 200, 220), (235, 40, 40)  # a dead or failed joint is red


class BodyRecording:
    """``parents (J,)``: the joint each drawn joint hangs from (-1: none); ``hand_from``: the joint
    the hand hangs from; ``footprint (P, 2)`` (empty: none); ``planar``: the 3R arm of figure 9,
    seen from above; ``agents``: the names of the joints whose commands are plotted."""

    def __init__(self, recorder: Recorder, parents: np.ndarray, hand_from: int, footprint: np.ndarray,
                 every: int = 5, planar: bool = False, agents: tuple[str, ...] = ()) -> None:
        self.rec, self.parents, self.hand_from, self.footprint = recorder, parents, hand_from, footprint
        self.planar, self.agents = planar, agents
        self.every = every
        self._hand: list[np.ndarray] = []

    def static(self) -> None:
        self.rec.blueprint(blueprints.body(self.planar))
        if self.agents:
            self.rec.log(0, "commands", rr.SeriesLines(names=list(self.agents)), static=True)
        if len(self.footprint):
            ring = np.vstack([self.footprint, self.footprint[:1]])
            floor = np.column_stack([ring, np.zeros(len(ring))])
            self.rec.log(0, "body/footprint", rr.LineStrips3D([floor], colors=[(120, 220, 120)]), static=True)

    def event(self, tick: int, text: str, level: str = "INFO") -> None:
        self.rec.text(tick, "events", text, level)

    def _segments(self, m: Measures) -> np.ndarray:
        joints = m.joints[0]
        segs = [[joints[k], joints[p]] for k, p in enumerate(self.parents) if p >= 0]
        segs.append([joints[self.hand_from], m.hand[0]])
        return np.array(segs)

    def tick(self, tick: int, m: Measures, target: np.ndarray, gamma: float, energy: float,
             held: np.ndarray = (), commands: np.ndarray | None = None) -> None:
        """``held``: indices of the drawn joints that are braked this tick (dead or failed), drawn red;
        ``commands (A,)``: every agent's speed command (rad/s), one line each."""
        if not self.rec.enabled:
            return
        self._hand.append(m.hand[0].copy())
        if tick % self.every:
            return
        log = self.rec.log
        log(tick, "body/links", rr.LineStrips3D(self._segments(m), colors=[BODY_COLOUR]))
        colours = np.tile(np.array(JOINT_COLOUR, np.uint8), (m.joints.shape[1], 1))
        colours[np.asarray(held, int)] = HELD_COLOUR
        log(tick, "body/joints", rr.Points3D(m.joints[0].copy(), colors=colours, radii=[0.015]))
        log(tick, "body/target", rr.Points3D([target], colors=[TARGET_COLOUR], radii=[0.02]))
        log(tick, "body/hand_path", rr.LineStrips3D([np.array(self._hand)], colors=[HAND_COLOUR]))
        if np.isfinite(m.margin[0]):
            com = m.com[0]
            log(tick, "body/com", rr.Points3D([com, [com[0], com[1], 0.0]], colors=[COM_COLOUR], radii=[0.015]))
            log(tick, "series/com_margin", rr.Scalars(float(m.margin[0])))
            log(tick, "series/gamma", rr.Scalars(float(gamma)))
            log(tick, "series/energy", rr.Scalars(float(energy)))
        log(tick, "series/distance", rr.Scalars(float(np.linalg.norm(m.hand[0] - target))))
        if commands is not None:
            log(tick, "commands", rr.Scalars(np.asarray(commands, float).copy()))
