"""The rerun blueprints: what a recording shows when it is opened (``evomas replay``).

The world process sends its experiment's blueprint with its recording part (the robots and
joints record nothing); the merged recording carries it, so the viewer opens on these views
instead of its automatic grid.
"""

from __future__ import annotations

import rerun.blueprint as rrb


def swarm() -> rrb.Blueprint:
    """The arena large on the left (walls, obstacles, robots coloured by chromosome with their
    headings, trails and crossover flashes); on the right the normalised fitness R / R_max of
    every robot with the fraction of optimal robots in one plot, the explored map (figure 3)
    and the events."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial2DView(name="arena", origin="/arena"),
            rrb.Vertical(
                rrb.TimeSeriesView(name="fitness R / R_max, fraction optimal", origin="/",
                                   contents=["/fitness/**", "/fraction_optimal"]),
                rrb.Spatial2DView(name="explored (white: visited)", origin="/explored"),
                rrb.TextLogView(name="events", origin="/events"),
                row_shares=[3, 2, 3]),
            column_shares=[3, 2]),
        collapse_panels=True)


def body() -> rrb.Blueprint:
    """The body in 3D (links, failed joints in red, target, hand path, COM and its floor
    projection, footprint) beside the distance to the target, the COM margin, gamma and the
    energy of each step, and the events."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="body", origin="/body"),
            rrb.Vertical(
                rrb.TimeSeriesView(name="distance to target (m)", origin="/series/distance"),
                rrb.TimeSeriesView(name="COM margin (m) and gamma", origin="/series",
                                   contents=["/series/com_margin", "/series/gamma"]),
                rrb.TimeSeriesView(name="energy of the step (eq. 7)", origin="/series/energy"),
                rrb.TextLogView(name="events", origin="/events"),
                row_shares=[2, 2, 1, 2]),
            column_shares=[3, 2]),
        collapse_panels=True)
