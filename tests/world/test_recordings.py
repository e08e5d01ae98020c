"""What the world processes record, read back from real rerun files (no viewer, no network)."""

import numpy as np
from rerun.chunk import RrdReader

from evomas.bus.recorder import Recorder, summarise
from evomas.world.humanoid.humanoid_record import HELD_COLOUR, JOINT_COLOUR, BodyRecording
from evomas.world.humanoid.reach import planar_measure
from evomas.world.swarm.swarm_record import DEAD_COLOUR, NEAR_COLOURS, OPTIMUM_COLOURS, policy_colour


def test_policy_colours_tell_the_two_optima_and_the_distance_to_them_apart():
    assert policy_colour(np.array([0, 1, 2, 2, 3])) == OPTIMUM_COLOURS[0]  # front -> left
    assert policy_colour(np.array([0, 1, 2, 1, 3])) == OPTIMUM_COLOURS[1]  # front -> right
    assert policy_colour(np.array([0, 2, 2, 2, 3])) == NEAR_COLOURS[0]  # "always turn left": one word away
    assert policy_colour(np.array([0, 2, 1, 2, 3])) == NEAR_COLOURS[1]
    assert policy_colour(np.array([3, 3, 3, 3, 0])) == NEAR_COLOURS[2]
    assert len({*OPTIMUM_COLOURS, *NEAR_COLOURS, DEAD_COLOUR}) == 6


def colours_of(path, entity):
    """The colours column of ``entity``'s rows, one list per row."""
    for chunk in RrdReader(str(path)).store().stream():
        if chunk.entity_path == entity:
            batch = chunk.to_record_batch()
            return batch.column([c for c in batch.schema.names if c.endswith(":colors")][0]).to_pylist()
    raise AssertionError(f"no {entity}")


def rgb(packed):
    return ((packed >> 24) & 255, (packed >> 16) & 255, (packed >> 8) & 255)


def test_a_braked_joint_is_drawn_red_and_the_blueprint_is_recorded(tmp_path):
    rec = Recorder("r1", "world", tmp_path)
    body = BodyRecording(rec, np.array([-1, 0, 1]), 2, np.zeros((0, 2)), every=1)
    body.static()
    m = planar_measure(np.ones(3), np.array([[0.1, 0.2, 0.3]]))
    body.tick(0, m, np.array([2.0, 1.0, 0.0]), 1.0, 0.0, held=np.array([1]))
    rec.close()
    (row,) = colours_of(rec.path, "/body/joints")
    assert [rgb(c) for c in row] == [JOINT_COLOUR, HELD_COLOUR, JOINT_COLOUR]
    assert ("3D", "body") in summarise(rec.path).views
