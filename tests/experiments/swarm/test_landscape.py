"""The fixed-chromosome landscape (what figure 4's GA has to tell apart), with the kernel and no network."""

import numpy as np

from evomas.agents.swarm.swarm_ops import is_optimal
from evomas.agents.swarm.tables import Action
from evomas.experiments.swarm.landscape import (
    OPTIMUM,
    OTHER_OPTIMUM,
    differences,
    every_chromosome,
    fixed_runs,
    landscape_rows,
    margin,
    near_optima,
    neighbours,
)
from evomas.world.swarm.swarm_world import SwarmSettings


def test_the_optimum_has_fifteen_neighbours_one_word_away():
    chroms = neighbours(OPTIMUM)
    assert len({tuple(c) for c in chroms}) == 16
    np.testing.assert_array_equal(chroms[0], OPTIMUM)
    assert ((chroms[1:] != OPTIMUM).sum(axis=1) == 1).all()


def test_near_optima_are_both_optima_and_their_neighbours_once_each():
    chroms = near_optima()
    assert len({tuple(c) for c in chroms}) == len(chroms) == 28  # front -> forward or backward is next to both
    to_nearest = np.minimum((chroms != OPTIMUM).sum(axis=1), (chroms != OTHER_OPTIMUM).sum(axis=1))
    assert sorted(set(to_nearest)) == [0, 1] and is_optimal(chroms).sum() == 2
    always_right = np.array([Action.FORWARD.value, *[Action.TURN_RIGHT.value] * 3, Action.BACKWARD.value])
    assert (chroms == always_right).all(axis=1).any()


def test_every_chromosome_is_listed_once():
    every = every_chromosome()
    assert len({tuple(c) for c in every}) == len(every) == 4**5 and is_optimal(every).sum() == 2


def test_fixed_chromosomes_stay_fixed_and_are_scored_by_eq1():
    spin = np.full(5, Action.TURN_LEFT.value)
    run = np.full(5, Action.FORWARD.value)
    fitness, share = fixed_runs(SwarmSettings(), np.array([spin, run, OPTIMUM]), 3, np.arange(2), 800)
    assert (fitness[0] == 0).all()  # turning in place never moves forward
    assert (fitness[1] > 0).all() and (fitness[2] > 0.5).all()
    np.testing.assert_allclose(share.sum(axis=1), 1.0)
    assert share[0, 0] > 0.4  # a spinning robot sees nothing most of the time (and misses 60 % of echoes)


def test_rows_are_sorted_and_name_the_words_that_differ():
    rows = landscape_rows(SwarmSettings(), neighbours(OPTIMUM), 2, np.arange(2), 300)
    assert [r["fitness"] for r in rows] == sorted((r["fitness"] for r in rows), reverse=True)
    assert sum(r["optimal"] for r in rows) == 2
    assert {r["differs_in"] for r in rows} == {"", "no_obstacle", "left_obstacle", "right_obstacle",
                                               "front_obstacle", "jammed"}
    assert differences(np.array([0, 2, 1, 2, 3])) == "left_obstacle+right_obstacle"


def test_the_margin_is_measured_against_the_best_non_optimal_row():
    rows = [{"chromosome": "a", "optimal": True, "fitness": 0.8}, {"chromosome": "b", "optimal": False, "fitness": 0.6},
            {"chromosome": "c", "optimal": True, "fitness": 0.9}, {"chromosome": "d", "optimal": False, "fitness": 0.7}]
    assert margin(rows) == "the optimum (0.9000) stands 22.2 % above the best non-optimal chromosome (d: 0.7000)"
