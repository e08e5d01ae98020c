"""The humanoid GA's operators: shapes, bounds, purity, proportional selection (no network)."""

import numpy as np

from evomas.agents import ga_ops


def test_initial_population_is_seeded_bounded_and_spread():
    pop = ga_ops.initial_population(3, 40)
    assert pop.shape == (40, 44) and pop.min() >= -1 and pop.max() <= 1
    assert np.array_equal(pop, ga_ops.initial_population(3, 40))
    assert not np.array_equal(pop, ga_ops.initial_population(4, 40))
    assert pop.min() < -0.9 and pop.max() > 0.9 and abs(pop.mean()) < 0.1


def test_roulette_picks_in_proportion_to_the_score():
    fitness = np.array([0.0, 1.0, 3.0, 9.0])
    score = ga_ops.selection_score(fitness)  # 1, 1/2, 1/4, 1/10
    picks = ga_ops.roulette(7, 0, score, 20_000).ravel()
    share = np.bincount(picks, minlength=4) / picks.size
    np.testing.assert_allclose(share, score / score.sum(), atol=0.01)


def test_crossover_takes_each_gene_from_one_parent():
    pop = ga_ops.initial_population(1, 2)
    before = pop.copy()
    child = ga_ops.uniform_crossover(1, 0, pop[:1].repeat(200, 0), pop[1:].repeat(200, 0))
    assert child.shape == (200, 44)
    from_mother = child == pop[0]
    assert np.all(from_mother | (child == pop[1]))
    assert 0.45 < from_mother.mean() < 0.55
    assert np.array_equal(pop, before)


def test_mutation_changes_one_gene_of_ten_percent_and_leaves_the_input_alone():
    pop = ga_ops.initial_population(2, 40)
    before = pop.copy()
    out = ga_ops.mutate(2, 5, pop, 0.1)
    assert np.array_equal(pop, before)
    changed = (out != pop).sum(axis=1)
    assert sorted(changed[changed > 0]) == [1, 1, 1, 1] and out.min() >= -1 and out.max() <= 1


def test_next_generation_keeps_elites_and_is_repeatable():
    pop = ga_ops.initial_population(5, 20)
    fitness = np.arange(20.0)[::-1]
    new = ga_ops.next_generation(5, 0, pop, fitness, elite=2)
    assert new.shape == pop.shape
    assert np.array_equal(new[:2], pop[[19, 18]])
    assert np.array_equal(new, ga_ops.next_generation(5, 0, pop, fitness, elite=2))
