"""Choosing the run's gait: the lowest-cost candidate that replays up and straight from every
perturbed start (real MuJoCo replays)."""

import math

import numpy as np
import pytest

from conftest import compose_config
from evogen_dist import signals
from evogen_dist.creatures import build_creature
from evogen_dist.evaluate import Evaluator, build_simulator
from evogen_dist.gait_choice import GaitChoice, choose_gait, ranked


def test_ranked_orders_by_cost_skips_the_diverged_and_keeps_ties_in_log_order():
    costs = np.array([[0.5, 0.2, 0.9], [0.2, 0.1, 0.7]])
    diverged = np.array([[False, False, False], [False, True, False]])
    assert ranked(costs, diverged, 3) == [(0, 1), (1, 0), (0, 0)]
    assert ranked(costs, diverged, 10) == [(0, 1), (1, 0), (0, 0), (1, 2), (0, 2)]
    assert ranked(costs, np.ones_like(diverged), 3) == []


def evaluator(*overrides):
    cfg = compose_config("creature=quadruped", "sharing=mirrored", "validation.seconds=6",
                         *overrides)
    return Evaluator(cfg, build_creature(cfg.creature, timestep=cfg.sim.timestep))


def logged_run(ev, seed=4, shape=(2, 4)):
    """Genomes (G, P, D) near the middle of the box, so that some walk; random costs."""
    rng = np.random.default_rng(seed)
    genomes = np.clip(0.5 + 0.1 * rng.standard_normal((*shape, ev.genome_map.size)), 0, 1)
    return genomes, rng.random(shape), np.zeros(shape, bool)


def replays_stable(ev, genome, v, starts=None):
    """The rule, computed apart from gait_choice.py: no fall, forward, drift and yaw in limits,
    for seconds from every one of starts (the perturbed starts by default)."""
    c = ev.creature
    sim = build_simulator(ev.cfg, ev.model, root_qposadr=c.root_qposadr,
                          standing_height=c.standing_height, early_stop=False, work=False)
    dt = ev.model.opt.timestep
    times = np.arange(round(v.seconds / dt)) * dt
    ctrl = signals.targets(ev.signal_params(genome), times, ev.cfg.signal, center=c.center,
                           lower=c.joint_range[:, 0], upper=c.joint_range[:, 1])
    np.testing.assert_array_equal(ev.targets(genome, len(times)), ctrl)  # beyond 4 s too
    for start in ev.perturbed_starts if starts is None else starts:
        ep = sim.run(start, ctrl)
        if (ep.fell or ep.distance <= 0 or abs(ep.drift) / ep.distance > v.max_drift_ratio
                or math.degrees(ep.max_yaw) > v.max_yaw_deg):
            return False
    return True


@pytest.mark.parametrize("limits, validated", [
    ({"max_drift_ratio": 100.0, "max_yaw_deg": 180.0}, True),  # forward without a fall
    ({"max_drift_ratio": 1e-6}, False),  # no gait is that straight
])
def test_the_gait_is_the_cheapest_candidate_that_replays_stable(limits, validated):
    ev = evaluator(*(f"validation.{k}={v}" for k, v in limits.items()), "validation.candidates=5")
    genomes, costs, diverged = logged_run(ev)
    gait = choose_gait(ev, genomes, costs, diverged)
    order = ranked(costs, diverged, 5)
    v = ev.cfg.validation
    passing = [k for k, (g, i) in enumerate(order) if replays_stable(ev, genomes[g, i], v)]
    assert bool(passing) == validated
    if validated:
        assert passing[0] > 0, "the cheapest passes: the order would not be tested"
        assert gait == GaitChoice(*order[passing[0]], validated=True, tried=passing[0] + 1)
    else:
        assert gait == GaitChoice(*order[0], validated=False, tried=5)


def test_no_validation_or_no_candidate():
    ev = evaluator("validation.candidates=0")
    genomes, costs, diverged = logged_run(ev)
    g, i = np.unravel_index(np.argmin(costs), costs.shape)
    assert choose_gait(ev, genomes, costs, diverged) == GaitChoice(int(g), int(i), False, 0)
    assert choose_gait(ev, genomes, costs, np.ones_like(diverged)) is None


def test_without_perturbed_starts_the_nominal_start_is_replayed():
    ev = evaluator("sim.perturbations=0", "validation.candidates=3",
                   "validation.max_drift_ratio=100", "validation.max_yaw_deg=180")
    assert ev.perturbed_starts == []
    genomes, costs, diverged = logged_run(ev)
    gait = choose_gait(ev, genomes, costs, diverged)
    nominal = [ev.episodes[0].initial_state]  # what the rule replays instead
    order = ranked(costs, diverged, 3)
    passing = [k for k, (g, i) in enumerate(order)
               if replays_stable(ev, genomes[g, i], ev.cfg.validation, nominal)]
    expected = (GaitChoice(*order[passing[0]], True, passing[0] + 1) if passing
                else GaitChoice(*order[0], False, 3))
    assert gait == expected
