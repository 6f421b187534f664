"""The run's gait, chosen at its end: the lowest-cost of its best candidates that stays up and
keeps its heading over long episodes, from starts and pushes it never learned on (beyond the
paper).

A 4 s learning episode cannot tell a straight gait from one that turns slowly or swerves after
20 s, nor a robust gait from one that holds only from the starts it learned on, and
neighbouring candidates of similar cost differ there. So the `validation.candidates`
lowest-cost candidates of the whole run are replayed, in order of cost, for
`validation.seconds` from every perturbed start of the learning episodes and from
`validation.starts` new perturbed starts (seed `validation.seed`), each of those pushed
sideways at `validation.push_at`, alternately left and right (the nominal start is the one the
60 s test replays, so it is left out). The first that passes the 60 s test's own judgement
(judge.py) from every start, its speed floor included, is the gait, validated: it never falls,
keeps `validation.min_speed_bl` (or 90 % of the speed asked for), drifts at most
`max_drift_ratio` of its distance sideways and turns at most `max_yaw_deg`. If none does, the
gait is the one that passed from the most starts; among those, the one that held (the test
but its speed) from the most, then the lower cost; not validated. The learning episodes' 4 s
cannot see a gait that starts fast and settles slow, so the floor is checked here. Under
feedback.law=reflex with `validation.steer_deg`, two more replays from the nominal start are
commanded to turn by +-steer_deg at `steer_at` s, and pass when each turn is reached and held
(judge.steering, as `evogen-analyze test --heading` judges it). A straight replay stops once
it falls or its heading has turned past `max_yaw_deg` (checked every sim.check_interval): its
verdict is decided there, so the tallies are those of whole replays, in fewer steps. A pure
function of the logged costs and genomes and the config.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from evogen_dist import signals
from evogen_dist.config import ValidationConfig
from evogen_dist.evaluate import EpisodePlan, Evaluator, build_simulator, random_starts
from evogen_dist.judge import Limits, judge, steering


@dataclass(frozen=True)
class GaitChoice:
    """Which logged candidate is the run's gait, and how it was chosen."""

    generation: int
    index: int  # in that generation's population
    validated: bool  # it passed every validation replay (else: the most of them)
    tried: int  # candidates replayed to choose it
    passed: int = 0  # of its validation replays, how many it passed
    replays: int = 0  # validation replays per candidate


def ranked(costs: NDArray, diverged: NDArray, k: int) -> list[tuple[int, int]]:
    """(generation, index) of the k lowest of costs (G, P), skipping diverged (G, P);
    ties in the order logged."""
    order = np.argsort(np.where(diverged, np.inf, costs), axis=None, kind="stable")
    n_ok = int((~np.asarray(diverged, bool)).sum())
    return [divmod(int(flat), costs.shape[1]) for flat in order[:min(k, n_ok)]]


def validation_plans(evaluator: Evaluator) -> list[EpisodePlan]:
    """The validation replays: validation.seconds from each perturbed start of the learning
    episodes (the nominal start if there are none), then from validation.starts new ones,
    pushed alternately left and right."""
    cfg = evaluator.cfg
    v = cfg.validation
    n_steps = max(1, round(v.seconds / evaluator.model.opt.timestep))
    learned = evaluator.perturbed_starts or [evaluator.episodes[0].initial_state]
    plans = [EpisodePlan(n_steps, v.seconds, start) for start in learned]
    new = random_starts(evaluator.model, evaluator.episodes[0].initial_state, count=v.starts,
                        scale=cfg.sim.perturbation_scale, seed=v.seed)
    push = v.push_speed if v.push_at < v.seconds else 0.0
    for k, start in enumerate(new):
        plans.append(EpisodePlan(n_steps, v.seconds, start, push=push if k % 2 == 0 else -push,
                                 push_at=v.push_at))
    return plans


def steer_schedules(evaluator: Evaluator) -> list[tuple[tuple[float, float], ...]]:
    """The steering replays' commanded headings ((t s, psi rad),): +validation.steer_deg and
    then -steer_deg at steer_at (a third of validation.seconds if unset), under the reflex law
    with steer_deg > 0; else none."""
    v = evaluator.cfg.validation
    if evaluator.reflex is None or not v.steer_deg:
        return []
    at, turn = steer_time(v), math.radians(v.steer_deg)
    return [((at, turn),), ((at, -turn),)]


def steer_time(v: ValidationConfig) -> float:
    """s, when the steering replays are commanded to turn."""
    return v.seconds / 3 if v.steer_at is None else v.steer_at


Tallies = Callable[[NDArray, tuple[int, int]], NDArray]


class Validation:
    """A run's validation replays, built once per rank: what a candidate is replayed from
    and judged by."""

    def __init__(self, evaluator: Evaluator) -> None:
        cfg, creature = evaluator.cfg, evaluator.creature
        self.evaluator = evaluator
        self.limits = Limits.of(cfg, creature.body_length)
        # The straight replays stop at the heading limit (module docstring); the steering
        # replays turn on purpose, so their simulator has none.
        options = dict(root_qposadr=creature.root_qposadr,
                       standing_height=creature.standing_height, early_stop=True, work=False)
        self.sim = build_simulator(cfg, evaluator.model,
                                   yaw_limit=math.radians(self.limits.max_yaw_deg), **options)
        self.steer_sim = build_simulator(cfg, evaluator.model, **options)
        self.plans = validation_plans(evaluator)
        self.kicks = evaluator.pushes(self.plans)
        self.schedules = steer_schedules(evaluator)
        self.replays = len(self.plans) + len(self.schedules)

    def tally(self, genome: NDArray, best: tuple[int, int] = (-1, -1)) -> tuple[int, int]:
        """(passed, held): of genome (D,)'s replays, how many pass the 60 s test's judgement
        (a steering replay: its turn's) and how many pass all but its speed floor; cut short,
        with what was counted so far, once it cannot beat `best` (passed, held) compared in
        that order."""
        passed = held = 0
        for left, (passes, holds) in enumerate(self._verdicts(genome), start=1):
            passed += passes
            held += holds
            to_go = self.replays - left
            if (passed + to_go, held + to_go) <= best:
                break
        return passed, held

    def _verdicts(self, genome: NDArray) -> Iterable[tuple[bool, bool]]:
        """(passed, held) of each of genome (D,)'s replays, in order, as they are asked for."""
        creature = self.evaluator.creature
        for episode in _long_episodes(self.evaluator, self.sim, genome, self.plans, self.kicks):
            verdict = judge(episode, body_length=creature.body_length, mass=creature.mass,
                            limits=self.limits)
            yield verdict.passed, verdict.held
        if not self.schedules:
            return
        start = self.evaluator.episodes[0].initial_state  # the nominal start
        plan = EpisodePlan(self.plans[0].n_steps, self.plans[0].duration, start)
        states = np.empty((len(self.schedules), plan.n_steps + 1, self.steer_sim.nstate))
        states[:, 0] = start
        episodes = self.evaluator.closed_loop(self.steer_sim, genome[None],
                                              [plan] * len(self.schedules),
                                              schedules=self.schedules, states=states[:, 1:])[0]
        period = float(signals.gait_period(self.evaluator.signal_params(genome)))
        for episode, replay, schedule in zip(episodes, states, self.schedules):
            done = round(episode.simulated / self.evaluator.model.opt.timestep)
            turns = steering(replay[:done + 1], creature.root_qposadr,
                             self.evaluator.model.opt.timestep, period, schedule)
            ok = not (episode.fell or episode.diverged) and all(c["passed"] for c in turns)
            yield ok, ok

    def tallies(self, genomes: NDArray, best: tuple[int, int]) -> NDArray:
        """(n, 2) float64 [passed, held] of genomes (n, D), each cut against `best`."""
        return np.array([self.tally(genome, best) for genome in genomes],
                        dtype=np.float64).reshape(-1, 2)


def choose_gait(evaluator: Evaluator, genomes: NDArray, costs: NDArray, diverged: NDArray,
                *, validation: Validation | None = None, tallies: Tallies | None = None,
                wave: int = 1) -> GaitChoice | None:
    """The run's gait among its logged candidates: genomes (G, P, D), costs and diverged (G,
    P); None if every candidate diverged. The candidates are replayed `wave` at a time, in
    order of cost, by tallies(genomes (n, D), best (passed, held) so far) -> (n, 2) [passed,
    held] (`validation`'s own, built here if not given, on this rank by default; the driver
    spreads a wave over the ranks). Whatever `wave`, the choice is the same: the first to
    pass every replay, else the first with the most (passed, held); a candidate cut short
    against the best of earlier waves could not have beaten it."""
    v = evaluator.cfg.validation
    candidates = ranked(costs, diverged, max(1, v.candidates))
    if not candidates:
        return None
    if v.candidates == 0:
        return GaitChoice(*candidates[0], validated=False, tried=0)
    validation = validation or Validation(evaluator)
    replays, tallies = validation.replays, tallies or validation.tallies
    best, chosen = (-1, -1), candidates[0]  # the most (passed, held) so far, and by whom
    for first in range(0, len(candidates), wave):
        group = candidates[first:first + wave]
        counts = tallies(np.stack([genomes[g, i] for g, i in group]), best)
        for tried, ((g, i), (passed, held)) in enumerate(zip(group, counts.astype(int)),
                                                         start=first + 1):
            if passed == replays:
                return GaitChoice(g, i, validated=True, tried=tried, passed=replays,
                                  replays=replays)
            if (passed, held) > best:
                best, chosen = (int(passed), int(held)), (g, i)
    return GaitChoice(*chosen, validated=False, tried=len(candidates), passed=best[0],
                      replays=replays)


def _long_episodes(evaluator: Evaluator, sim, genome: NDArray, plans: list[EpisodePlan],
                   kicks: dict[int, NDArray] | None) -> Iterable:
    """The Episodes of genome (D,) from every plan's start, with the pushes kicks {step:
    (E, nv)}, under the reflex law (straight ahead, all at once) or open loop (one at a time,
    as they are asked for)."""
    if evaluator.reflex is not None:
        return evaluator.closed_loop(sim, genome[None], plans, kicks=kicks)[0]
    ctrl = evaluator.targets(genome, plans[0].n_steps)
    states = np.empty((plans[0].n_steps, sim.nstate))
    return (sim.run(plan.initial_state, ctrl, states=states,
                    kicks={step: kick[e] for step, kick in kicks.items()} if plan.push else None)
            for e, plan in enumerate(plans))
