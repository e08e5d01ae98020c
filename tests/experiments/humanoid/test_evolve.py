"""The humanoid GA over the batch kernel: a small seeded evolution improves and repeats exactly."""

from dataclasses import replace

import numpy as np
import pytest

from evomas.experiments.humanoid.evolve import GRID, EvolveSettings, evolve, targets

pytestmark = pytest.mark.timeout(300)


SMALL = EvolveSettings("distance", population=16, generations=8, cycles=150, targets="random7", elite=1, seed=3,
                       workers=1)


@pytest.mark.processes
def test_a_small_seeded_evolution_improves_and_repeats():
    """Called without a command line, as a library user would."""
    history, best, best_f = evolve(SMALL)
    bests = [r["best"] for r in history]
    assert bests[-1] < bests[0] and all(b <= a for a, b in zip(bests, bests[1:], strict=False))  # elitism: never worse
    again, best_again, _ = evolve(replace(SMALL, workers=2))
    assert [r["best"] for r in again] == bests and np.array_equal(best, best_again)
    assert best.shape == (44,) and np.abs(best).max() <= 1 and best_f == min(bests)


def test_the_18_targets_are_in_front_of_the_left_shoulder():
    assert GRID.shape == (18, 3) and len(np.unique(GRID, axis=0)) == 18
    assert (GRID[:, 0] > 0.2).all() and (GRID[:, 1] > 0).all()
    seven = targets("random7", 1)
    assert seven.shape == (7, 3) and (seven >= GRID.min(0)).all() and (seven <= GRID.max(0)).all()


@pytest.mark.parametrize("bad, named", [({"elite": 16}, "--elite"), ({"mutation": 1.5}, "--mutation"),
                                        ({"fail": "NOSE_JOINT"}, "NOSE_JOINT"), ({"fitness": "speed"}, "speed"),
                                        ({"population": 0}, "positive")])
def test_refused_settings_raise_a_value_error_naming_them(bad, named):
    with pytest.raises(ValueError, match=named):
        replace(SMALL, **bad)
