"""The genome -> cost pipeline on real creatures: pure, batch-independent, thread-independent."""

import numpy as np
import pytest

from conftest import compose_config
from evogen_dist.cost import TERM_NAMES
from evogen_dist.creatures import build_creature
from evogen_dist.evaluate import TARGETS_BATCH, Evaluator


def evaluator(creature="quadruped", sharing="per_joint", **sim):
    cfg = compose_config(f"creature={creature}", f"sharing={sharing}", "sim.duration=0.6",
                         *(f"sim.{k}={v}" for k, v in sim.items()))
    return Evaluator(cfg, build_creature(cfg.creature, timestep=cfg.sim.timestep))


@pytest.fixture(scope="module")
def quadruped():
    return evaluator()


def population(ev, n=6, seed=0):
    return np.random.default_rng(seed).random((n, ev.genome_map.size))


def test_costs_are_finite_and_terms_sum_to_the_cost(quadruped):
    result = quadruped.evaluate(population(quadruped))
    assert result.costs.shape == (6,) and result.terms.shape == (6, len(TERM_NAMES))
    assert np.all(np.isfinite(result.costs))
    np.testing.assert_array_equal(result.terms.sum(axis=1), result.costs)


def test_evaluation_is_pure_whatever_the_batch_or_order(quadruped):
    genomes = population(quadruped)
    whole = quadruped.evaluate(genomes)
    reversed_ = quadruped.evaluate(genomes[::-1])
    np.testing.assert_array_equal(reversed_.costs[::-1], whole.costs)
    for i in (0, 3, 5):
        alone = quadruped.evaluate(genomes[i:i + 1])
        np.testing.assert_array_equal(alone.costs[0], whole.costs[i])
        np.testing.assert_array_equal(alone.terms[0], whole.terms[i])
    fresh = evaluator()  # another Evaluator, as on another rank
    np.testing.assert_array_equal(fresh.evaluate(genomes).costs, whole.costs)


def test_batches_of_targets_change_nothing(quadruped):
    """Targets are computed for TARGETS_BATCH candidates at a time; more than one batch, each
    candidate alone, and the targets themselves agree bitwise."""
    genomes = population(quadruped, n=TARGETS_BATCH + 3, seed=1)
    whole = quadruped.evaluate(genomes)
    targets = quadruped.targets(genomes)
    for i in (0, TARGETS_BATCH - 1, TARGETS_BATCH, TARGETS_BATCH + 2):
        np.testing.assert_array_equal(quadruped.evaluate(genomes[i:i + 1]).terms[0],
                                      whole.terms[i])
        np.testing.assert_array_equal(quadruped.targets(genomes[i]), targets[i])


def test_threads_change_nothing(quadruped):
    genomes = population(quadruped, n=7)
    threaded = evaluator(threads=3)
    try:
        np.testing.assert_array_equal(threaded.evaluate(genomes).costs,
                                      quadruped.evaluate(genomes).costs)
    finally:
        threaded.close()


def test_targets_are_center_plus_signal_within_the_joint_range(quadruped):
    genome = population(quadruped, n=1)[0]
    targets = quadruped.targets(genome)
    c = quadruped.creature
    assert targets.shape == (quadruped.n_steps, len(c.joint_names))
    assert np.all(targets >= c.joint_range[:, 0]) and np.all(targets <= c.joint_range[:, 1])
    still = quadruped.targets(np.zeros(quadruped.genome_map.size))  # a = 0 everywhere
    np.testing.assert_allclose(still, np.broadcast_to(c.center, still.shape))


def test_robust_objective_is_at_least_as_bad_as_the_nominal_episode(quadruped):
    robust = evaluator(extra_durations=[0.3], perturbations=2)
    assert len(robust.episodes) == 4
    genomes = population(quadruped)
    assert np.all(robust.evaluate(genomes).costs >= quadruped.evaluate(genomes).costs)


@pytest.mark.parametrize("creature", ["quadruped", "hexapod", "biped_ball"])
@pytest.mark.parametrize("sharing", ["per_joint", "mirrored"])
def test_every_creature_and_sharing_mode_evaluates(creature, sharing):
    ev = evaluator(creature, sharing)
    result = ev.evaluate(population(ev, n=3))
    assert np.all(np.isfinite(result.costs)) and not result.diverged.any()
