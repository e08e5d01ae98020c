"""The robot rule and the swarm GA operators, pure and without any network."""

import numpy as np
import pytest

from evomas.agents import rng
from evomas.agents.swarm import robot_rule as R
from evomas.agents.swarm import swarm_ops as O
from evomas.agents.swarm.rule import Sensed
from evomas.agents.swarm.tables import Event

P = R.RobotParams(refractory=0, handshake_timeout=4)
OPT_L, OPT_R = np.array([0, 1, 2, 2, 3]), np.array([0, 1, 2, 1, 3])


def test_eq1_is_the_running_mean_of_the_rewards():
    rewards = np.array([0.004, 0.0, 0.0045, -0.001, 0.003])
    fitness, steps = np.zeros(1), np.zeros(1, np.int64)
    for k, f in enumerate(rewards):
        fitness, steps = O.update_fitness(fitness, steps, np.array([f]))
        assert fitness[0] == pytest.approx(rewards[: k + 1].mean())


def test_the_two_optima_and_the_bit_string():
    chrom = np.array([OPT_L, OPT_R, [0, 1, 2, 0, 3], [1, 1, 2, 2, 3]])
    np.testing.assert_array_equal(O.is_optimal(chrom), [True, True, False, False])
    assert "".join(map(str, O.as_bits(OPT_L))) == "10000100001000100001"


def test_keep_probability_of_eq2():
    np.testing.assert_allclose(O.keep_probability(np.array([3.0, 0.0, -1.0, 1.0]), np.array([1.0, 0.0, 2.0, -5.0])),
                               [0.75, 0.5, 0.0, 1.0])


def test_crossover_takes_words_in_proportion_and_does_not_mutate_inputs():
    n = 20000
    own, other = np.zeros((n, 5), np.int64), np.ones((n, 5), np.int64)
    r_own, r_other = np.full(n, 3.0), np.full(n, 1.0)
    before = own.copy(), other.copy()
    child = O.crossover(own, other, r_own, r_other, 5, np.arange(n), 10)
    assert np.isin(child, [0, 1]).all()
    assert (child == 0).mean() == pytest.approx(0.75, abs=0.01)
    np.testing.assert_array_equal(own, before[0])
    np.testing.assert_array_equal(other, before[1])
    whole = O.crossover(own, other, r_own, r_other, 5, np.arange(n), 10, mode="copy")
    assert ((whole == 0).all(1) | (whole == 1).all(1)).all()


def test_mutation_changes_exactly_one_word_to_another_action():
    chrom = np.tile(OPT_L, (5000, 1))
    out = O.mutate(chrom, 3, np.arange(5000), 77)
    changed = out != chrom
    assert (changed.sum(axis=1) == 1).all()
    assert np.isin(out, range(4)).all()
    np.testing.assert_array_equal(chrom, np.tile(OPT_L, (5000, 1)))


def test_mutation_probability_falls_with_fitness():
    r = np.linspace(-0.001, 0.006, 8)
    p = O.mutation_probability(r, 0.0045, 0.02, 3.0)
    assert p[0] == 1.0 and p[-1] == pytest.approx(0.02)
    assert (np.diff(p) <= 0).all()


def brains(chroms, fitness):
    b = R.new_brains(P, 1, np.arange(len(chroms)))
    return b._replace(chrom=np.array(chroms, np.int64), fitness=np.array(fitness, float),
                      steps=np.full(len(chroms), 100), since=np.full(len(chroms), 1000),
                      since_cross=np.full(len(chroms), 1000))


def exchange(outbox, links):
    """Deliver robot outboxes to every linked robot (links[receiver, sender])."""
    from evomas.world.swarm.arena import Links
    from evomas.world.swarm.swarm_world import deliver
    box = R.Messages(*(getattr(outbox, f)[None] for f in ("kind", "src", "dst", "fitness", "chrom")))
    receiver, sender = np.nonzero(links)
    inbox = deliver(box, Links(np.zeros_like(receiver), receiver, sender))
    return R.Messages(*(np.ascontiguousarray(getattr(inbox, f)[0]) for f in ("kind", "src", "dst", "fitness", "chrom")))


def run_pair(b, ticks, links, drop_from=None, params=P):
    """Step robots with inboxes from the previous tick's outboxes; returns brains and events."""
    n = len(b.ids)
    inbox, events = R.Messages.empty((n, 1)), []
    for t in range(ticks):
        b, _, out, ev = R.robot_step(params, b, Sensed(np.zeros(n, np.int64), np.full(n, 0.004), inbox, t))
        events.append(ev)
        if drop_from is not None and t >= drop_from:
            links = np.zeros_like(links)
        inbox = exchange(out, links)
    return b, np.array(events)


def test_a_handshake_changes_both_robots_once():
    b = brains([OPT_L, [1, 0, 0, 0, 0]], [0.004, 0.0001])
    linked = ~np.eye(2, dtype=bool)
    b, events = run_pair(b, 4, linked)
    assert b.crossovers.tolist() == [1, 1]
    assert sorted(events[events != 0].tolist()) == [Event.ACCEPTED, Event.CROSSED]
    assert (b.partner == -1).all()
    # robot 1 had the poor fitness: it took (almost) every word from robot 0
    assert (b.chrom[1] == OPT_L).sum() >= 4


def test_a_lost_accept_aborts_the_proposer_unchanged():
    b0 = brains([OPT_L, [1, 0, 0, 0, 0]], [0.004, 0.0001])
    # tick 0: beacons; tick 1: robot 0 proposes; tick 2: robot 1 accepts, but the link is lost
    b, events = run_pair(b0, 8, ~np.eye(2, dtype=bool), drop_from=2)
    assert b.crossovers.tolist() == [0, 1]
    np.testing.assert_array_equal(b.chrom[0], OPT_L)
    assert Event.ABORTED in events[:, 0] and (b.partner == -1).all()


def test_a_robot_is_never_engaged_with_two_partners():
    b = brains([OPT_L, OPT_R, [3, 3, 3, 3, 3]], [0.004, 0.004, 0.0])
    links = ~np.eye(3, dtype=bool)
    b, events = run_pair(b, 8, links, params=R.RobotParams(refractory=100))
    # robot 0 proposes to 1 (the lowest higher beacon) while 1 proposes to 2: 1 is busy and
    # ignores 0, which times out; 2 accepts 1. Nobody changes twice, nobody is left engaged.
    changes = (events == Event.ACCEPTED) | (events == Event.CROSSED)
    assert changes.sum(axis=0).tolist() == [0, 1, 1]
    assert Event.ABORTED in events[:, 0]
    assert (b.partner == -1).all()


def test_mutation_needs_the_period_and_low_fitness():
    p = R.RobotParams(mutation_period=50, evaluation=10, p_min=0.0, k=1.0)
    b = R.new_brains(p, 2, np.arange(400))
    empty = R.Messages.empty((400, 1))
    stuck = 0
    for t in range(60):
        b, _, _, ev = R.robot_step(p, b, Sensed(np.zeros(400, np.int64), np.zeros(400), empty, t))
        stuck += (ev == Event.MUTATED).sum() if t < 49 else 0
    assert stuck == 0  # nobody mutates before the period
    for t in range(60, 400):
        b, _, _, ev = R.robot_step(p, b, Sensed(np.zeros(400, np.int64), np.zeros(400), empty, t))
    assert b.mutations.sum() > 200  # zero fitness: mutation hazard 1 / period after the period
    good = R.new_brains(p, 2, np.arange(400))
    for t in range(400):
        good, _, _, _ = R.robot_step(p, good, Sensed(np.zeros(400, np.int64), np.full(400, 0.0045), empty, t))
    assert good.mutations.sum() == 0  # full speed: p = p_min = 0


def test_actions_follow_the_chromosome_and_draws_are_keyed():
    b = R.new_brains(P, 9, np.arange(6))
    again = R.new_brains(P, 9, np.arange(6))
    np.testing.assert_array_equal(b.chrom, again.chrom)
    state = np.array([0, 1, 2, 3, 4, 0])
    _, action, _, _ = R.robot_step(R.RobotParams(refractory=10**6), b, Sensed(state, np.zeros(6),
                                                                              R.Messages.empty((6, 1)), 0))
    np.testing.assert_array_equal(action, b.chrom[np.arange(6), state])
    assert rng.uniform(1, 2, 3, rng.Purpose.GA) == rng.uniform(1, 2, 3, rng.Purpose.GA)
