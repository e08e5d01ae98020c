"""The rerun blueprints: what a recording shows when it is opened (``evomas replay``).

The world process sends its experiment's blueprint with its recording part (the robots and
joints record nothing); the merged recording carries it, so the viewer opens on these views
instead of its automatic grid.
"""

from __future__ import annotations

import rerun.blueprint as rrb

ARENA_MARGIN = 0.1  # m shown around the walls


def arena_beside(width: float, height: float, right: list, name: str = "arena") -> rrb.Blueprint:
    """The arena (``width`` x ``height`` m) large on the left, framed on its walls (walls,
    obstacles, robots coloured by chromosome with their headings, trails and crossover flashes),
    and the views ``right`` stacked on the right (3 : 2 : 3 for three)."""
    bounds = rrb.VisualBounds2D(x_range=[-ARENA_MARGIN, width + ARENA_MARGIN],
                                y_range=[-ARENA_MARGIN, height + ARENA_MARGIN])
    shares = [3, 2, 3] if len(right) == 3 else None
    return rrb.Blueprint(rrb.Horizontal(rrb.Spatial2DView(name=name, origin="/arena", visual_bounds=bounds),
                                        rrb.Vertical(*right, row_shares=shares), column_shares=[3, 2]),
                         collapse_panels=True)


def swarm(width: float, height: float) -> rrb.Blueprint:
    """:func:`arena_beside` with, on the right, the normalised fitness R / R_max of every robot
    with the fraction of optimal robots in one plot, the explored map (figure 3) and the events."""
    return arena_beside(width, height, [
        rrb.TimeSeriesView(name="fitness R / R_max, fraction optimal", origin="/",
                           contents=["/fitness/**", "/fraction_optimal"]),
        rrb.Spatial2DView(name="explored (white: visited)", origin="/explored"),
        rrb.TextLogView(name="events", origin="/events")])


# Where the 3D view looks from (m, the left-sole frame: x forward, y left, z up): the humanoid
# from its front left, whole and standing; the planar arm of figure 9 from above its plane.
HUMANOID_EYE = rrb.EyeControls3D(position=[1.5, 1.25, 1.15], look_target=[0.1, 0.05, 0.55], eye_up=[0, 0, 1])
PLANAR_EYE = rrb.EyeControls3D(position=[1.2, 0.7, 3.6], look_target=[1.2, 0.7, 0.0], eye_up=[0, 1, 0])


def body(planar: bool = False) -> rrb.Blueprint:
    """The body in 3D (links, failed joints in red, target, hand path, COM and its floor
    projection, footprint) beside the distance to the target, the COM margin, gamma, the
    energy of each step, every joint's command and the events; the planar arm is seen from
    above."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="body", origin="/body", eye_controls=PLANAR_EYE if planar else HUMANOID_EYE),
            rrb.Vertical(
                rrb.TimeSeriesView(name="distance to target (m)", origin="/series/distance"),
                rrb.TimeSeriesView(name="COM margin (m) and gamma", origin="/series",
                                   contents=["/series/com_margin", "/series/gamma"]),
                rrb.TimeSeriesView(name="energy of the step (eq. 7)", origin="/series/energy"),
                rrb.TimeSeriesView(name="joint commands (rad/s)", origin="/commands"),
                rrb.TextLogView(name="events", origin="/events"),
                row_shares=[2, 2, 1, 2, 2]),
            column_shares=[3, 2]),
        collapse_panels=True)
