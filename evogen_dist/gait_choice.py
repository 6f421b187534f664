"""The run's gait, chosen at its end: the lowest-cost of its best candidates that stays up and
keeps its heading over long episodes (beyond the paper).

A 4 s learning episode cannot tell a straight gait from one that turns slowly or swerves after
20 s, and neighbouring candidates of similar cost differ there. So the `validation.candidates`
lowest-cost candidates of the whole run are replayed, in order of cost, for
`validation.seconds` from every perturbed start of the learning episodes (the nominal start is
the one the 60 s test replays, so it is left out); the first that never falls, drifts at most
`max_drift_ratio` of its distance sideways and turns at most `max_yaw_deg` from every start
(judge.py, the 60 s test's own judgement, speed aside) is the gait. If none does, the gait
is the lowest-cost candidate, marked not validated. A pure function of the logged costs and
genomes and the config.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from evogen_dist.evaluate import EpisodePlan, Evaluator, build_simulator
from evogen_dist.judge import Limits, judge


@dataclass(frozen=True)
class GaitChoice:
    """Which logged candidate is the run's gait, and how it was chosen."""

    generation: int
    index: int  # in that generation's population
    validated: bool  # it passed the long validation episodes (else: the lowest cost)
    tried: int  # candidates replayed to choose it


def ranked(costs: NDArray, diverged: NDArray, k: int) -> list[tuple[int, int]]:
    """(generation, index) of the k lowest of costs (G, P), skipping diverged (G, P);
    ties in the order logged."""
    order = np.argsort(np.where(diverged, np.inf, costs), axis=None, kind="stable")
    n_ok = int((~np.asarray(diverged, bool)).sum())
    return [divmod(int(flat), costs.shape[1]) for flat in order[:min(k, n_ok)]]


def validation_starts(evaluator: Evaluator) -> list[NDArray]:
    """(nstate,) states the validation replays start from: the perturbed starts of the
    learning episodes, or the nominal start if there are none."""
    return evaluator.perturbed_starts or [evaluator.episodes[0].initial_state]


def choose_gait(evaluator: Evaluator, genomes: NDArray, costs: NDArray,
                diverged: NDArray) -> GaitChoice | None:
    """The run's gait among its logged candidates: genomes (G, P, D), costs and diverged
    (G, P); None if every candidate diverged."""
    cfg, creature = evaluator.cfg, evaluator.creature
    v = cfg.validation
    candidates = ranked(costs, diverged, max(1, v.candidates))
    if not candidates:
        return None
    if v.candidates == 0:
        return GaitChoice(*candidates[0], validated=False, tried=0)
    sim = build_simulator(cfg, evaluator.model, root_qposadr=creature.root_qposadr,
                          standing_height=creature.standing_height, early_stop=True,
                          work=False)
    n_steps = max(1, round(v.seconds / evaluator.model.opt.timestep))
    starts = validation_starts(evaluator)
    states = np.empty((n_steps, sim.nstate))
    limits = Limits.of(v, min_speed_bl=0.0)  # forward at any speed: the cost order ranks speed
    plans = [EpisodePlan(n_steps, v.seconds, start) for start in starts]
    for tried, (g, i) in enumerate(candidates, start=1):
        if all(judge(episode, body_length=creature.body_length, mass=creature.mass,
                     limits=limits).passed
               for episode in _long_episodes(evaluator, sim, genomes[g, i], plans, states)):
            return GaitChoice(g, i, validated=True, tried=tried)
    return GaitChoice(*candidates[0], validated=False, tried=len(candidates))


def _long_episodes(evaluator: Evaluator, sim, genome: NDArray, plans: list[EpisodePlan],
                   states: NDArray) -> Iterable:
    """The Episodes of genome (D,) from every plan's start, open loop or under the reflex law
    (straight ahead), the episodes stepped lazily in open loop (the first failure decides)."""
    if evaluator.reflex is not None:
        return evaluator.closed_loop(sim, genome[None], plans)[0]
    ctrl = evaluator.targets(genome, plans[0].n_steps)
    return (sim.run(plan.initial_state, ctrl, states=states) for plan in plans)
