"""The humanoid's fitnesses (:mod:`evomas.world.humanoid.fitness`): the chapter's three with their penalties, a
package's own named as ``module:NAME`` and used by the GA's evaluation. No network."""

import numpy as np
import pytest

from evomas.experiments.humanoid.evolve import evaluate
from evomas.experiments.humanoid.humanoid_kernel import Humanoid
from evomas.world.humanoid.fitness import CHAPTER, DISTANCE, ENERGY, TIME, ReachFitness, fitness_named
from evomas.world.humanoid.reach import Totals


def tracking(out: Totals, budget: int) -> np.ndarray:
    """The hand's mean distance to its target over the cycles, m: a fitness of a package's own."""
    return out.tracking / max(out.steps, 1)


TRACKING = ReachFitness("tracking", tracking, 1.0, "m")


def totals(reached_at, distance, margin) -> Totals:
    """Three reaches: reached at cycle 40; missed 0.2 m away; reached at 10 but fell."""
    three = np.array([1.0, 2.0, 3.0])
    return Totals(np.array(reached_at), np.array(distance), three * 0.1, three * 5.0, np.array(margin), three,
                  three, three, np.zeros((3, 3)), steps=50)


def test_the_chapters_fitnesses_add_their_penalties_in_their_own_units():
    out = totals([40, -1, 10], [0.01, 0.2, 0.0], [0.02, 0.01, -0.01])
    np.testing.assert_allclose(TIME.of(out, 50), [40.0, 50.0 + 500 * 3, 10.0 + 500])
    np.testing.assert_allclose(DISTANCE.of(out, 50), [0.1, 0.2 + 2 * 3, 0.3 + 2])
    np.testing.assert_allclose(ENERGY.of(out, 50), [5.0, 10.0 + 500 * 3, 15.0 + 500])
    assert list(CHAPTER) == ["time", "distance", "energy"]


def test_a_fitness_is_named_by_the_chapter_or_as_module_name():
    assert fitness_named("energy") is ENERGY
    assert fitness_named("tests.world.humanoid.test_fitness:TRACKING") is TRACKING
    for bad, says in [("speed", "expected one of time, distance, energy"), ("tests.world.nowhere:X", "no fitness"),
                      ("tests.world.humanoid.test_fitness:tracking", "not a ReachFitness")]:
        with pytest.raises(ValueError, match=says):
            fitness_named(bad)


def test_the_evaluation_minimises_a_packages_fitness_as_it_does_the_chapters():
    h, points = Humanoid(), np.array([[0.3, 0.2, 0.9], [0.4, 0.3, 0.8]])
    population = np.random.default_rng(0).uniform(-1, 1, (3, 44))
    mine = evaluate(h, population, points, "tests.world.humanoid.test_fitness:TRACKING", 40)
    theirs = evaluate(h, population, points, "distance", 40)
    out = theirs.rollout.totals
    np.testing.assert_allclose(mine.fitness, TRACKING.of(out, 40).reshape(3, 2).mean(axis=1))
    np.testing.assert_array_equal(mine.reached, theirs.reached)
