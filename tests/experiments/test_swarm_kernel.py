"""The batch kernel: batch layout does not change a run; seeded evolutions reach table 3."""

import numpy as np
import pytest

from agents.swarm_ops import is_optimal
from experiments.swarm_kernel import SwarmSettings, simulate

SETTINGS = SwarmSettings()


def test_a_run_does_not_depend_on_the_batch_it_is_in():
    alone = simulate(SETTINGS, [7], 5, 1500, trace=True)
    together = simulate(SETTINGS, [3, 7, 9], [6, 5, 2], 1500)
    batched = simulate(SETTINGS, [7, 3], [5, 6], 1500, trace=True)
    np.testing.assert_array_equal(np.array(alone.trace["pos"]), np.array(batched.trace["pos"])[:, :5])
    np.testing.assert_array_equal(alone.chrom[0], together.chrom[1][:5])
    assert alone.mutations[0] == together.mutations[1]


@pytest.mark.timeout(900)
def test_seeded_groups_of_4_and_7_every_run_converges_to_an_optimum():
    """Seeds 0-7 with 4 and with 7 robots, budget 200 000 cycles (50 min of robot time).

    Measured with the defaults: all 16 converge (4 robots: 22 280 to 106 114 cycles; 7 robots:
    22 443 to 154 746). Seeds 8-15 need up to 547 829 cycles (README).
    """
    seeds = np.concatenate([np.arange(8), np.arange(8)])
    sizes = np.repeat([4, 7], 8)
    out = simulate(SETTINGS, seeds, sizes, 200_000)
    done = out.converged > 0
    assert done.all(), f"only {done.sum()} of 16 runs converged: {out.converged.tolist()}"
    for run in np.flatnonzero(done):
        assert is_optimal(out.chrom[run, :sizes[run]]).all()
