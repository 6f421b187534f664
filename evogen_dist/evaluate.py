"""Genome batch -> costs and cost terms: sharing -> signals -> rollout -> cost.

Evaluation is a pure function of the genome: every episode starts from the same state (or
one of a fixed set of perturbed states drawn once from `sim.perturbation_seed`), MjData is
reset before each episode, and nothing depends on the batch, the order or the process.
"""

from __future__ import annotations

import math
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from evogen_dist import signals
from evogen_dist.config import Config
from evogen_dist.cost import TERM_NAMES, aggregate, episode_terms
from evogen_dist.creatures import Creature
from evogen_dist.rollout import FallRule, Simulator
from evogen_dist.sharing import GenomeMap, build_genome_map

TARGETS_BATCH = 16  # candidates whose targets are computed together (memory: 16 T nu floats)

# A diverged episode is data; MuJoCo's own printed warning would be stray output on every rank.
mujoco.set_mju_user_warning(lambda message: None)


class CandidateError(RuntimeError):
    """Evaluating candidate `index` of a batch raised; the original exception is __cause__."""

    def __init__(self, index: int) -> None:
        super().__init__(f"candidate {index}")
        self.index = index


@dataclass(frozen=True)
class Evaluation:
    """Results for P candidates, in the order given."""

    costs: NDArray  # (P,)
    terms: NDArray  # (P, K), TERM_NAMES order; each row sums to the cost
    diverged: NDArray  # (P,) bool, any episode diverged
    fell: NDArray  # (P,) bool, any episode fell
    distance: NDArray  # (P,) m, forward displacement in the nominal learning episode
    eval_time_s: NDArray  # (P,) s of wall time (not part of the deterministic result)

    @staticmethod
    def concatenate(parts: list["Evaluation"]) -> "Evaluation":
        return Evaluation(*(np.concatenate([getattr(p, f) for p in parts])
                            for f in Evaluation.__dataclass_fields__))


@dataclass(frozen=True)
class EpisodePlan:
    """One scored episode per candidate: its length and start state."""

    n_steps: int
    duration: float  # s
    initial_state: NDArray  # (nstate,)


def build_simulator(cfg: Config, model: mujoco.MjModel, *, root_qposadr: int,
                    standing_height: float, early_stop: bool | None = None,
                    work: bool | None = None) -> Simulator:
    """The learning episode's Simulator on `model`: cfg's fall rule and check interval; early
    stop as sim.early_stop and the work summed only if the cost needs it, unless given."""
    fall = FallRule(min_height=cfg.cost.fall_height * standing_height,
                    min_up=math.cos(math.radians(cfg.cost.fall_tilt_deg)))
    return Simulator(model, root_qposadr=root_qposadr, fall=fall,
                     check_steps=max(1, round(cfg.sim.check_interval / model.opt.timestep)),
                     early_stop=cfg.sim.early_stop if early_stop is None else early_stop,
                     work=cfg.cost.w_energy != 0 if work is None else work)


class Evaluator:
    """Built once per rank: compiled model, one Simulator per thread, the episode plan."""

    def __init__(self, cfg: Config, creature: Creature) -> None:
        self.cfg = cfg
        self.creature = creature
        self.genome_map: GenomeMap = build_genome_map(creature, cfg.sharing)
        self.model = creature.model()
        dt = self.model.opt.timestep
        self.simulators = [
            build_simulator(cfg, self.model if i == 0 else creature.model(),
                            root_qposadr=creature.root_qposadr,
                            standing_height=creature.standing_height)
            for i in range(cfg.sim.threads)
        ]
        self.n_steps = max(1, round(cfg.sim.duration / dt))
        self.episodes = self._plan_episodes(dt)
        self.max_steps = max(e.n_steps for e in self.episodes)
        self._states = [np.empty((self.max_steps, s.nstate)) for s in self.simulators]
        self._pool = ThreadPoolExecutor(cfg.sim.threads) if cfg.sim.threads > 1 else None

    def _plan_episodes(self, dt: float) -> list[EpisodePlan]:
        sim, creature = self.cfg.sim, self.creature
        nominal = self.simulators[0].initial_state(creature.init_qpos, creature.init_qvel)
        plans = [EpisodePlan(self.n_steps, self.n_steps * dt, nominal)]
        for duration in sim.extra_durations:
            n = max(1, round(duration / dt))
            plans.append(EpisodePlan(n, n * dt, nominal))
        rng = np.random.default_rng(sim.perturbation_seed)
        dofs = self.model.jnt_dofadr[self.model.actuator_trnid[:, 0]]
        for _ in range(sim.perturbations):
            qvel = creature.init_qvel.copy()
            qvel[dofs] += rng.normal(0.0, sim.perturbation_scale, size=dofs.size)
            state = self.simulators[0].initial_state(creature.init_qpos, qvel)
            plans.append(EpisodePlan(self.n_steps, self.n_steps * dt, state))
        return plans

    @property
    def perturbed_starts(self) -> list[NDArray]:
        """(nstate,) start states of the perturbed episodes, the last sim.perturbations plans."""
        return [plan.initial_state
                for plan in self.episodes[len(self.episodes) - self.cfg.sim.perturbations:]]

    @property
    def term_names(self) -> tuple[str, ...]:
        return TERM_NAMES

    def signal_params(self, genome: NDArray) -> NDArray:
        """(..., D) genomes -> (..., J, 4) signal parameters a, omega, theta, lambda (Eq. 1);
        the joint parameters of a run file add the center as a fifth column."""
        return self.genome_map.to_params(genome)

    def targets(self, genomes: NDArray, n_steps: int | None = None) -> NDArray:
        """(..., D) genomes -> (..., T, nu) actuator targets: center + f(t), clipped to the
        joint range, for n_steps physics steps (the longest episode's by default); the
        control of step k is set at t = k dt."""
        n = self.max_steps if n_steps is None else n_steps
        c = self.creature
        return signals.servo_targets(self.signal_params(genomes), n, self.model.opt.timestep,
                                     self.cfg.signal, center=c.center,
                                     joint_range=c.joint_range)

    def evaluate(self, genomes: NDArray) -> Evaluation:
        """(P, D) genomes -> Evaluation of P candidates."""
        genomes = np.asarray(genomes, dtype=np.float64).reshape(-1, self.genome_map.size)
        if self._pool is None:
            return self._evaluate_on(0, genomes, 0)
        groups = np.array_split(np.arange(len(genomes)), len(self.simulators))
        parts = self._pool.map(
            lambda slot: self._evaluate_on(slot, genomes[groups[slot]], int(groups[slot][0])
                                           if len(groups[slot]) else 0),
            range(len(groups)))
        return Evaluation.concatenate(list(parts))

    def _evaluate_on(self, slot: int, genomes: NDArray, first: int) -> Evaluation:
        """Evaluate genomes on simulator `slot`; `first` is the batch index of genomes[0]."""
        sim, states = self.simulators[slot], self._states[slot]
        n = len(genomes)
        costs, terms = np.empty(n), np.empty((n, len(TERM_NAMES)))
        diverged, fell = np.zeros(n, bool), np.zeros(n, bool)
        distance, seconds = np.empty(n), np.empty(n)
        c = self.creature
        ctrls = None
        # (n,) s, over whose multiples the turn rate is measured, when the cost weighs it
        periods = (signals.gait_period(self.signal_params(genomes)) if self.cfg.cost.w_turn
                   else [None] * n)
        for i, genome in enumerate(genomes):
            start = time.perf_counter()
            try:
                if i % TARGETS_BATCH == 0:  # one numpy pass per batch, not per candidate
                    ctrls = self.targets(genomes[i:i + TARGETS_BATCH])
                ctrl = ctrls[i % TARGETS_BATCH]
                per_episode = np.empty((len(self.episodes), len(TERM_NAMES)))
                for e, plan in enumerate(self.episodes):
                    episode = sim.run(plan.initial_state, ctrl[:plan.n_steps],
                                      states=states[:plan.n_steps], period=periods[i])
                    per_episode[e] = episode_terms(
                        episode, duration=plan.duration, standing_height=c.standing_height,
                        mass=c.mass, cost=self.cfg.cost)
                    diverged[i] |= episode.diverged
                    fell[i] |= episode.fell
                    if e == 0:
                        distance[i] = episode.distance
            except Exception as exc:
                raise CandidateError(first + i) from exc
            terms[i] = aggregate(per_episode, self.cfg.sim.aggregate)
            costs[i] = terms[i].sum()
            seconds[i] = time.perf_counter() - start
        return Evaluation(costs, terms, diverged, fell, distance, seconds)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
