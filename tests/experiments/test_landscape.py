"""The fixed-chromosome landscape (issue 12's measurement), with the kernel and no network."""

import numpy as np

from agents.tables import Action
from experiments.landscape import OPTIMUM, fixed_runs, landscape_rows, neighbours
from world.swarm import SwarmSettings


def test_the_optimum_has_fifteen_neighbours_one_word_away():
    chroms = neighbours(OPTIMUM)
    assert len({tuple(c) for c in chroms}) == 16
    np.testing.assert_array_equal(chroms[0], OPTIMUM)
    assert ((chroms[1:] != OPTIMUM).sum(axis=1) == 1).all()


def test_fixed_chromosomes_stay_fixed_and_are_scored_by_eq1():
    spin = np.full(5, Action.TURN_LEFT.value)
    run = np.full(5, Action.FORWARD.value)
    fitness, share = fixed_runs(SwarmSettings(), np.array([spin, run, OPTIMUM]), 3, np.arange(2), 800)
    assert (fitness[0] == 0).all()  # turning in place never moves forward
    assert (fitness[1] > 0).all() and (fitness[2] > 0.5).all()
    np.testing.assert_allclose(share.sum(axis=1), 1.0)
    assert share[0, 0] > 0.4  # a spinning robot sees nothing most of the time (and misses 60 % of echoes)


def test_rows_are_sorted_and_name_the_changed_word():
    rows = landscape_rows(SwarmSettings(), 2, np.arange(2), 300)
    assert [r["fitness"] for r in rows] == sorted((r["fitness"] for r in rows), reverse=True)
    assert sum(r["optimal"] for r in rows) == 2
    assert {r["changed_word"] for r in rows} == {"", "no_obstacle", "left_obstacle", "right_obstacle",
                                                 "front_obstacle", "jammed"}
