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
def test_seeded_groups_of_4_and_7_mostly_converge_to_an_optimum():
    """Seeds 0-7 with 4 and with 7 robots, 200 000 cycles (50 min of robot time).

    Measured with the defaults: 12 of the 16 runs converge (4 robots: 35 967 to 193 445 cycles;
    7 robots: 29 484 to 145 951); the other 4 were still searching. The chapter claims every run
    converges; this holds us to what we measured, not to that claim yet.
    """
    seeds = np.concatenate([np.arange(8), np.arange(8)])
    sizes = np.repeat([4, 7], 8)
    out = simulate(SETTINGS, seeds, sizes, 200_000)
    done = out.converged > 0
    assert done.sum() >= 11, f"only {done.sum()} of 16 runs converged: {out.converged.tolist()}"
    for run in np.flatnonzero(done):
        assert is_optimal(out.chrom[run, :sizes[run]]).all()
