"""The figure 4 sweep: its runs do not depend on how the work is shared among processes."""

import pytest

from evomas.experiments.pool import Dispatch
from evomas.experiments.swarm.swarm_kernel import KernelResult, RunQueue
from evomas.experiments.swarm.sweep import _plan, merge_cheap, run_sweep
from evomas.world.swarm.swarm_world import SwarmSettings


def test_the_plan_deals_every_run_once_by_bands_largest_groups_first():
    plan = _plan([1, 2, 5, 6], runs=3, seed=10, workers=2)
    items = sorted(i for share in plan for band in share for i in band)
    assert items == sorted((n, 10 + k) for k, n in enumerate([1, 1, 1, 2, 2, 2, 5, 5, 5, 6, 6, 6]))
    for share in plan:
        assert [sorted({n for n, _ in band}) for band in share] == [[1, 2], [5, 6]]
        for band in share:
            assert [n for n, _ in band] == sorted((n for n, _ in band), reverse=True)
    assert abs(sum(map(len, plan[0])) - sum(map(len, plan[1]))) <= 1


@pytest.mark.processes
def test_one_or_two_workers_give_the_same_runs():
    args = (SwarmSettings(), [1, 3, 4], 2, 700, 5)
    one = run_sweep(*args, Dispatch(workers=1, progress=False))
    two = run_sweep(*args, Dispatch(workers=2, progress=False))
    assert one == two
    assert sorted(r["seed"] for r in one) == list(range(5, 11))
    assert sum(r["crossovers"] + r["mutations"] for r in one) > 0  # the runs did something to compare


def test_thin_queues_are_merged_and_full_ones_kept_apart():
    out = KernelResult.empty(154, 30)
    thin = [RunQueue(SwarmSettings(), [1], n, 100, out=out, index=[k]) for k, n in enumerate((2, 3))]
    merged = merge_cheap(thin)
    assert len(merged) == 1 and merged[0].left == 2 and merged[0].batch.width == 3
    big = RunQueue(SwarmSettings(), range(100), 30, 100, out=out, index=range(2, 102))
    small = RunQueue(SwarmSettings(), range(50), 2, 100, out=out, index=range(102, 152))
    assert merge_cheap([big, small]) == [big, small]  # 150 runs padded to 30 slots cost more than a call
