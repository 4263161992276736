"""Algorithm 1 on hand-made populations: fronts, tie-breaks, ages, evaluation counts, the best."""

import numpy as np
import pytest

from vsr_mj.config import ConfigError
from vsr_mj.search.evolution import AFPO, Population, mutate, pareto_fronts, rank


def test_pareto_fronts_on_a_hand_made_population():
    #                 A    B    C    D    E    F(=A)
    fitness = np.array([10.0, 8.0, 8.0, 12.0, 5.0, 10.0])
    age = np.array([5, 2, 3, 7, 0, 5])
    # B (8, 2) dominates C (8, 3); A and F are equal, so neither dominates the other.
    assert pareto_fronts(fitness, age).tolist() == [0, 0, 1, 0, 0, 0]
    # A chain: each dominated by the previous one.
    assert pareto_fronts(np.array([3.0, 2.0, 1.0]), np.array([0, 1, 2])).tolist() == [0, 1, 2]
    # -inf (diverged) individuals are dominated by anyone no older.
    assert pareto_fronts(np.array([-np.inf, 1.0]), np.array([3, 3])).tolist() == [1, 0]


def test_rank_fills_by_fronts_then_fitness_then_random():
    fitness = np.array([10.0, 8.0, 8.0, 12.0, 5.0, 10.0, 1.0])
    age = np.array([5, 2, 3, 7, 0, 5, 9])
    firsts = set()
    for seed in range(40):
        order = rank(fitness, age, np.random.default_rng(seed))
        # front 0 (D, A, F, B, E) by fitness, A/F tie in random order; then C; then the rest.
        assert order[0] == 3 and set(order[1:3]) == {0, 5} and order[3] == 1 and order[4] == 4
        assert order[5] == 2 and order[6] == 6
        firsts.add(int(order[1]))
    assert firsts == {0, 5}  # the tie really is broken at random


def _afpo(n_pop=5, n_params=3, evaluate=None, seen=None):
    def random(rng, size):
        return rng.uniform(-1, 1, (size, n_params))

    def default_eval(theta):
        if seen is not None:
            seen.append(theta.copy())
        return -np.abs(theta).sum(axis=1), np.zeros(len(theta), dtype=bool)

    lo, hi = np.full(n_params, -1.0), np.full(n_params, 1.0)
    return AFPO(n_params, n_pop, None, 1.0, (lo, hi), random, evaluate or default_eval)


def test_generation_ages_counts_and_no_reevaluation():
    seen = []
    ea = _afpo(seen=seen)
    rng = np.random.default_rng(0)
    pop, stats = ea.initialise(rng)
    assert stats.evaluations == 5 and pop.age.tolist() == [0] * 5
    for gen in range(1, 30):
        parents = pop.theta.copy()
        pop, stats = ea.step(pop, gen, rng)
        assert stats.evaluations == 5 + gen * 6  # n_pop + g (n_pop + 1)
        evaluated = seen[-1]
        assert 1 <= len(evaluated) <= 6
        for row in evaluated:  # parents are never re-simulated, nor children equal to them
            assert not (row == parents).all(axis=1).any()
        assert pop.age.min() >= 0 and pop.age.max() <= gen
    assert ea.simulations == sum(len(s) for s in seen) < ea.evaluations


def test_survivor_ages_follow_algorithm_1():
    """Parents and their children come out at the parent's age + 1, the newcomer at 0."""
    ea = _afpo(n_pop=3, n_params=10)
    values, ages = [0.1, 0.2, 0.3], [4, 2, 0]
    for seed in range(10):
        rng = np.random.default_rng(seed)
        pop = Population(np.repeat(np.array(values)[:, None], 10, axis=1), np.array([-1.0, -2.0, -3.0]), np.array(ages))
        nxt, _ = ea.step(pop, 1, rng)
        for row, age in zip(nxt.theta, nxt.age):
            kin = [int(np.sum(row == v)) for v in values]  # coordinates inherited from each parent
            if max(kin) >= 5:  # a parent, or a child (about 1 of 10 coordinates mutated)
                assert age == ages[int(np.argmax(kin))] + 1
            else:  # the random newcomer
                assert age == 0


def test_best_is_the_fittest_then_the_youngest():
    ea = _afpo()
    pop = Population(np.eye(5, 3), np.array([1.0, 3.0, 3.0, 2.0, 3.0]), np.array([0, 4, 2, 0, 2]))
    picks = {ea.best(pop, np.random.default_rng(s)) for s in range(30)}
    assert picks == {2, 4}  # fitness 3 at age 2 dominates fitness 3 at age 4; 2 and 4 tie


def test_best_fitness_never_decreases_over_generations():
    ea = _afpo(n_pop=6, n_params=4)
    rng = np.random.default_rng(3)
    pop, s = ea.initialise(rng)
    best = [s.best_fitness_mm]
    for g in range(1, 60):
        pop, s = ea.step(pop, g, rng)
        best.append(s.best_fitness_mm)
    assert np.all(np.diff(best) >= 0) and best[-1] > best[0]


def test_mutation_rate_and_bounds():
    rng = np.random.default_rng(0)
    theta = np.zeros((2000, 10))
    lo, hi = np.full(10, -0.5), np.full(10, 0.5)
    children, changed = mutate(theta, rng, 0.1, 1.0, lo, hi)
    frac = (children != 0).mean()
    assert 0.09 < frac < 0.11  # p_mut of the parameters changed
    assert children.min() >= -0.5 and children.max() <= 0.5
    assert changed.tolist() == (children != 0).any(axis=1).tolist()


@pytest.mark.parametrize("kw, key", [({"n_pop": 0}, "ea.n_pop"), ({"p_mut": 1.5}, "ea.p_mut"), ({"sigma_mut": -1.0}, "ea.sigma_mut")])
def test_bad_ea_parameters_name_the_key(kw, key):
    args = dict(n_params=3, n_pop=5, p_mut=None, sigma_mut=1.0, bounds=(np.zeros(3), np.ones(3)), random=None, evaluate=None)
    args.update(kw)
    with pytest.raises(ConfigError, match=key):
        AFPO(**args)
