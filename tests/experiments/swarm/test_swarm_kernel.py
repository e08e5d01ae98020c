"""The batch kernel: batch layout does not change a run; seeded evolutions reach table 3."""

import numpy as np
import pytest

from evomas.agents.swarm.swarm_ops import is_optimal
from evomas.experiments.swarm.swarm_kernel import KernelOptions, KernelResult, RunQueue, SwarmBatch, simulate
from evomas.world.swarm.swarm_world import SwarmSettings

SETTINGS = SwarmSettings()


def test_a_run_does_not_depend_on_the_batch_it_is_in():
    alone = simulate(SETTINGS, [7], 5, 1500, KernelOptions(trace=True))
    together = simulate(SETTINGS, [3, 7, 9], [6, 5, 2], 1500)
    batched = simulate(SETTINGS, [7, 3], [5, 6], 1500, KernelOptions(trace=True))
    np.testing.assert_array_equal(np.array(alone.trace["pos"]), np.array(batched.trace["pos"])[:, :5])
    np.testing.assert_array_equal(alone.chrom[0], together.chrom[1][:5])
    assert alone.mutations[0] == together.mutations[1]


def _stepped(batch: SwarmBatch, first: int, last: int) -> None:
    for tick in range(first, last):
        batch.step(tick)


def test_a_run_that_joins_a_going_batch_runs_on_its_own_clock():
    """Run B (5 robots) joins run A (3 robots) at tick 400, which widens the slots; A leaves
    at tick 900, which cuts them back: both end exactly as when run alone."""
    seeds = np.array([11, 12], dtype=np.uint64)
    a_alone, b_alone = SwarmBatch(SETTINGS, seeds[:1], np.array([3])), SwarmBatch(SETTINGS, seeds[1:], np.array([5]))
    _stepped(a_alone, 0, 900)
    _stepped(b_alone, 0, 1100)
    mixed = SwarmBatch(SETTINGS, seeds[:1], np.array([3]))
    _stepped(mixed, 0, 400)
    mixed.admit(np.array([1]), seeds[1:], np.array([5]), 400)
    assert mixed.world.solid.shape == (2, 5)
    _stepped(mixed, 400, 900)
    np.testing.assert_array_equal(mixed.world.pos[0, :3], a_alone.world.pos[0])
    np.testing.assert_array_equal(mixed.brain.chrom[0, :3], a_alone.brain.chrom[0])
    mixed.drop(np.array([False, True]))
    _stepped(mixed, 900, 1500)
    np.testing.assert_array_equal(mixed.world.pos, b_alone.world.pos)
    np.testing.assert_array_equal(mixed.brain.chrom, b_alone.brain.chrom)
    np.testing.assert_array_equal(mixed.brain.fitness, b_alone.brain.fitness)


def test_queued_runs_give_what_they_give_all_at_once():
    together = simulate(SETTINGS, [4, 5, 6], [2, 6, 3], 600)
    queued = simulate(SETTINGS, [4, 5, 6], [2, 6, 3], 600, KernelOptions(width=1))
    for field in ("converged", "crossovers", "mutations", "chrom"):
        np.testing.assert_array_equal(getattr(together, field), getattr(queued, field))
    assert (together.crossovers + together.mutations).sum() > 0  # something happened to compare


def test_queues_merged_on_the_way_give_what_they_give_apart():
    """Two queues writing into one result; at tick 300 one takes over the other's runs
    (2-robot runs join 6-robot ones: slots widened, inboxes padded): every run ends as alone."""
    seeds, sizes = [4, 5, 6, 8], [2, 6, 3, 2]
    alone = simulate(SETTINGS, seeds, sizes, 900)
    out = KernelResult.empty(4, 6)
    wide = RunQueue(SETTINGS, seeds[1:3], sizes[1:3], 900, out=out, index=[1, 2])
    small = RunQueue(SETTINGS, seeds[::3], sizes[::3], 900, out=out, index=[0, 3])
    for tick in range(300):
        wide.advance(tick)
        small.advance(tick)
    wide.absorb(small)
    assert small.left == 0 and wide.left == 4 and wide.batch.width == 6
    tick = 300
    while wide.left:
        wide.advance(tick)
        tick += 1
    for field in ("converged", "crossovers", "mutations", "chrom"):
        np.testing.assert_array_equal(getattr(alone, field), getattr(out, field))
    assert (alone.crossovers + alone.mutations).sum() > 0


def test_a_queue_with_runs_waiting_is_not_merged():
    out = KernelResult.empty(3, 2)
    a = RunQueue(SETTINGS, [1, 2], 2, 100, KernelOptions(width=1), out=out, index=[0, 1])
    b = RunQueue(SETTINGS, [3], 2, 100, out=out, index=[2])
    with pytest.raises(ValueError, match="nothing waiting"):
        b.absorb(a)


@pytest.mark.processes  # the two group sizes in two worker processes
@pytest.mark.timeout(900)
def test_seeded_groups_of_4_and_7_every_run_converges_to_an_optimum():
    """Seeds 0-7 with 4 and with 7 robots, budget 200 000 cycles (50 min of robot time).

    Measured with the defaults: all 16 converge (4 robots: 22 280 to 106 114 cycles; 7 robots:
    22 443 to 154 746). Seeds 8-15 need up to 547 829 cycles.
    """
    from evomas.experiments.pool import Pool

    with Pool(None, 2) as pool:
        groups = pool.map(simulate, [(SETTINGS, np.arange(8), n, 200_000) for n in (4, 7)])
    for n, out in zip((4, 7), groups, strict=True):
        done = out.converged > 0
        assert done.all(), f"{n} robots: only {done.sum()} of 8 runs converged: {out.converged.tolist()}"
        assert all(is_optimal(out.chrom[run, :n]).all() for run in range(8))


def test_the_two_readings_of_the_stop_rule():
    """together: every live robot optimal at one tick; each: every live robot has been optimal
    in its present life (a restarted robot starts again)."""
    from evomas.world.swarm.swarm_world import carried, converged, stop_mask

    talking = np.array([[True, True, False]])
    seen = np.zeros((1, 3), bool)
    for optimal in ([True, False, False], [False, True, False]):  # robot 0 then robot 1, never both
        now = np.array([optimal])
        seen = carried(seen, now, talking)
        assert not converged(stop_mask("together", now, seen), talking)[0]
    assert converged(stop_mask("each", now, seen), talking)[0]
    assert not converged(np.ones((1, 3), bool), np.zeros((1, 3), bool))[0]  # nobody alive: not converged


def test_the_each_reading_ends_a_run_the_together_reading_does_not():
    from dataclasses import replace

    settings = replace(SETTINGS, robot=replace(SETTINGS.robot, p_min=0.003))
    together = simulate(settings, [348], 3, 12_000).converged[0]
    each = simulate(replace(settings, stop_rule="each"), [348], 3, 12_000).converged[0]
    assert together == -1 and 0 < each < 12_000
    assert simulate(replace(SETTINGS, stop_rule="each"), [340], 4, 6000).converged[0] == \
        simulate(SETTINGS, [340], 4, 6000).converged[0] == 2027  # no optimum lost on the way: the same tick
