"""Genome batch -> costs and cost terms: sharing -> signals -> rollout -> cost.

Evaluation is a pure function of the genome: every episode starts from the same state (or
one of a fixed set of perturbed states drawn once from `sim.perturbation_seed`), MjData is
reset before each episode, and nothing depends on the batch, the order or the process.
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from evogen_dist import signals
from evogen_dist.config import Config
from evogen_dist.cost import aggregate, episode_terms, term_names
from evogen_dist.creatures import Creature
from evogen_dist.feedback import (EpisodeLaw, Reflex, StreamLaw, control_tick, episode_kicks,
                                  padded_steps, push_kicks, reference_headings,
                                  run_closed_loop)
from evogen_dist.rollout import Episode, EpisodeSpec, FallRule, Simulator
from evogen_dist.sharing import GenomeMap, build_genome_map
from evogen_dist.stance import FootfallTarget, footfall_target

TARGETS_BATCH = 16  # candidates whose targets are computed together (memory: 16 T nu floats)
# Floats of the states a closed-loop batch keeps (its episodes' every step, 64 MB): as many
# candidates as fit are stepped together, the law's numpy work per control tick shared.
CLOSED_BATCH_FLOATS = 2**23
STREAM_EPISODES = 24  # closed-loop episodes a rank steps together (CandidateStream)
REFLEX_CHUNK = 4  # closed-loop candidates stepped together per thread, with sim.threads > 1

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
    terms: NDArray  # (P, K), Evaluator.term_names order; each row sums to the cost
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
    """One scored episode per candidate: its length, start state and commanded heading."""

    n_steps: int
    duration: float  # s
    initial_state: NDArray  # (nstate,)
    heading: float = 0.0  # rad from the start heading; a turn only under feedback.law=reflex
    push: float = 0.0  # m/s sideways (+: left) at push_at
    push_at: float = 0.0  # s


def random_starts(model: mujoco.MjModel, start: NDArray, *, count: int, scale: float,
                  seed: int) -> list[NDArray]:
    """`count` (nstate,) states: start (nstate,) with each actuated hinge's velocity plus a
    normal draw of std `scale` rad/s, drawn in turn from `seed`."""
    rng = np.random.default_rng(seed)
    dofs = model.jnt_dofadr[model.actuator_trnid[:, 0]]
    qvel = 1 + model.nq + dofs  # state columns (column 0 is time)
    states = []
    for _ in range(count):
        state = start.copy()
        state[qvel] += rng.normal(0.0, scale, size=dofs.size)
        states.append(state)
    return states


def build_simulator(cfg: Config, model: mujoco.MjModel, *, root_qposadr: int,
                    standing_height: float, early_stop: bool | None = None,
                    work: bool | None = None, yaw_limit: float | None = None,
                    feet: FootfallTarget | None = None) -> Simulator:
    """The learning episode's Simulator on `model`: cfg's fall rule and check interval; early
    stop as sim.early_stop and the work summed only if the cost needs it, unless given;
    yaw_limit (rad) and feet as Simulator's."""
    fall = FallRule(min_height=cfg.cost.fall_height * standing_height,
                    min_up=math.cos(math.radians(cfg.cost.fall_tilt_deg)))
    return Simulator(model, root_qposadr=root_qposadr, fall=fall,
                     check_steps=max(1, round(cfg.sim.check_interval / model.opt.timestep)),
                     early_stop=cfg.sim.early_stop if early_stop is None else early_stop,
                     work=cfg.cost.w_energy != 0 if work is None else work,
                     yaw_limit=yaw_limit, feet=feet)


class Evaluator:
    """Built once per rank: compiled model, one Simulator per thread, the episode plan."""

    def __init__(self, cfg: Config, creature: Creature) -> None:
        self.cfg = cfg
        self.creature = creature
        self.genome_map: GenomeMap = build_genome_map(creature, cfg.sharing, cfg.feedback)
        self.model = creature.model()  # also the validation replays', which read no sensors
        # With a style's footfall term the learning simulators' models have contact sensors on
        # the feet (stance.py); they leave the physics bitwise the same.
        self.feet: FootfallTarget | None = None
        learning = self.model
        if cfg.style.name != "none" and cfg.cost.w_footfall != 0:
            learning, self.feet = footfall_target(creature, self.model, cfg.style.name)
        self.reflex = (Reflex.of(creature, self.model, cfg.feedback)
                       if self.genome_map.has_feedback else None)
        dt = self.model.opt.timestep
        self.simulators = [
            build_simulator(cfg, learning if i == 0 else copy.copy(learning),
                            root_qposadr=creature.root_qposadr,
                            standing_height=creature.standing_height, feet=self.feet)
            for i in range(cfg.sim.threads)
        ]
        self.n_steps = max(1, round(cfg.sim.duration / dt))
        self.episodes = self._plan_episodes(dt)
        # reflex: the learning episodes' pushes, the same for every candidate
        self.training_kicks = self.pushes(self.episodes) if self.reflex is not None else None
        self.max_steps = max(e.n_steps for e in self.episodes)
        self._states = [np.empty((self.max_steps, s.nstate)) for s in self.simulators]
        self._pool = ThreadPoolExecutor(cfg.sim.threads) if cfg.sim.threads > 1 else None
        self._stream: CandidateStream | None = None  # population_work's

    def _plan_episodes(self, dt: float) -> list[EpisodePlan]:
        sim, creature = self.cfg.sim, self.creature
        nominal = self.simulators[0].initial_state(creature.init_qpos, creature.init_qvel)
        plans = [EpisodePlan(self.n_steps, self.n_steps * dt, nominal)]
        for duration in sim.extra_durations:
            n = max(1, round(duration / dt))
            plans.append(EpisodePlan(n, n * dt, nominal))
        # Under the reflex law the perturbed episodes are commanded to turn and pushed,
        # alternately left and right, so that the gains learn to steer and to recover.
        fb, closed = self.cfg.feedback, self.genome_map.has_feedback
        turn = math.radians(fb.train_turn_deg) if closed else 0.0
        push = fb.train_push_speed if closed and fb.train_push_at < sim.duration else 0.0
        starts = random_starts(self.model, nominal, count=sim.perturbations,
                               scale=sim.perturbation_scale, seed=sim.perturbation_seed)
        for k, state in enumerate(starts):
            side = 1.0 if k % 2 == 0 else -1.0
            plans.append(EpisodePlan(self.n_steps, self.n_steps * dt, state,
                                     heading=side * turn, push=side * push,
                                     push_at=fb.train_push_at))
        return plans

    @property
    def perturbed_starts(self) -> list[NDArray]:
        """(nstate,) start states of the perturbed episodes, the last sim.perturbations plans."""
        return [plan.initial_state
                for plan in self.episodes[len(self.episodes) - self.cfg.sim.perturbations:]]

    @property
    def _needs_periods(self) -> bool:
        """Whether the cost reads gait periods (turn rate, steady speed, footfall)."""
        return (bool(self.cfg.cost.w_turn) or self.cfg.cost.distance == "steady"
                or self.feet is not None)

    @property
    def streams(self) -> bool:
        """Whether a rank evaluates through a CandidateStream (the reflex law on one thread):
        its candidates' episodes stepped together, joining as others end."""
        return self.reflex is not None and self.cfg.sim.threads == 1

    @property
    def chunk(self) -> int:
        """Candidates a rank takes at a time from a generation's work queue: one per thread,
        and one into a stream; under the reflex law on several threads, REFLEX_CHUNK per
        thread, stepped together."""
        threads = self.cfg.sim.threads
        return threads * (REFLEX_CHUNK if self.reflex is not None and threads > 1 else 1)

    @property
    def term_names(self) -> tuple[str, ...]:
        return term_names(self.feet is not None)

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

    def signal_values(self, genomes: NDArray, n_steps: int) -> NDArray:
        """(n, T, J) open-loop signal values f_j(k dt) (rad, Eq. 1) of genomes (n, D), for
        n_steps rounded up to whole control ticks: what the reflex law scales and offsets."""
        return self._signal_of(self.signal_params(genomes), n_steps)

    def _signal_of(self, params: NDArray, n_steps: int) -> NDArray:
        """signal_values of joint parameters params (n, J, 4)."""
        t = np.arange(padded_steps(n_steps, self.reflex.tick)) * self.model.opt.timestep
        return np.ascontiguousarray(np.swapaxes(
            signals.joint_major(params, t, self.cfg.signal), -1, -2))

    def closed_loop(self, sim: Simulator, genomes: NDArray, plans: list[EpisodePlan], *,
                    states: NDArray | None = None, **options) -> list[list[Episode]]:
        """Episodes [candidate][plan] of genomes (n, D) under the reflex law on `sim`;
        options: schedules, kicks (the learning episodes' are `training_kicks`), progress of
        feedback.run_closed_loop."""
        signal, gains, periods = self._law_inputs(genomes, max(p.n_steps for p in plans))
        return run_closed_loop(
            sim, self.reflex, signal, gains, np.stack([p.initial_state for p in plans]),
            np.array([p.n_steps for p in plans]), np.array([p.heading for p in plans]),
            periods=periods, states=states, **options)

    def _law_inputs(self, genomes: NDArray, n_steps: int
                    ) -> tuple[NDArray, NDArray, NDArray | None]:
        """What the reflex law needs of genomes (n, D): the open-loop signal values (n,
        n_steps, J) rad, the gains (n, J, G), and the gaits' periods (n,) s if the cost
        needs them (else None)."""
        params = self.signal_params(genomes)
        periods = signals.gait_period(params) if self._needs_periods else None
        return self._signal_of(params, n_steps), self.genome_map.to_gains(genomes), periods

    def pushes(self, plans: list[EpisodePlan]) -> dict[int, NDArray] | None:
        """{step: (E, nv)} the qvel changes of the plans' pushes (feedback.push_kicks, on the
        reflex law's control ticks), or None if none is pushed."""
        tick = control_tick(self.cfg.feedback.rate, self.model.opt.timestep)
        kicks: dict[int, NDArray] = {}
        for e, plan in enumerate(plans):
            if plan.push:
                for step, kick in push_kicks(
                        self.model, at=plan.push_at, speed=abs(plan.push), tick=tick,
                        root_qveladr=self.creature.root_qveladr,
                        direction=math.copysign(1.0, plan.push)).items():
                    kicks.setdefault(step, np.zeros((len(plans), self.model.nv)))[e] += kick
        return kicks or None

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
        if self.reflex is not None:
            return self._evaluate_closed(slot, genomes, first)
        sim, states = self.simulators[slot], self._states[slot]
        n = len(genomes)
        costs, terms = np.empty(n), np.empty((n, len(self.term_names)))
        diverged, fell = np.zeros(n, bool), np.zeros(n, bool)
        distance, seconds = np.empty(n), np.empty(n)
        ctrls = None
        # (n,) s, over whose multiples the turn rate is measured, when the cost weighs it
        periods = (signals.gait_period(self.signal_params(genomes)) if self._needs_periods
                   else [None] * n)
        for i, genome in enumerate(genomes):
            start = time.perf_counter()
            try:
                if i % TARGETS_BATCH == 0:  # one numpy pass per batch, not per candidate
                    ctrls = self.targets(genomes[i:i + TARGETS_BATCH])
                ctrl = ctrls[i % TARGETS_BATCH]
                per_episode = np.empty((len(self.episodes), len(self.term_names)))
                for e, plan in enumerate(self.episodes):
                    episode = sim.run(plan.initial_state, ctrl[:plan.n_steps],
                                      states=states[:plan.n_steps], period=periods[i])
                    per_episode[e] = self._terms(episode, plan)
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

    def _evaluate_closed(self, slot: int, genomes: NDArray, first: int) -> Evaluation:
        """Evaluate genomes on simulator `slot` under the reflex law: their episodes through
        one CandidateStream, as many stepped together as CLOSED_BATCH_FLOATS allows."""
        stream = self.stream(slot, capacity=len(genomes) * len(self.episodes))
        stream.add(first, genomes)
        while stream.busy:
            if done := stream.step():
                return done[0][1]
        raise AssertionError("the stream ended without its chunk")  # unreachable

    def population_work(self, ranks: int) -> Callable[[NDArray], Evaluation] | CandidateStream:
        """What a rank of `ranks` evaluates a generation's chunks with (cluster.Cluster.evaluate):
        its CandidateStream (one, kept) if it `streams`, else `evaluate`; alone, `evaluate`
        too, which steps the whole population together (as far as CLOSED_BATCH_FLOATS allows):
        with no other rank to balance against, the widest batch is the cheapest."""
        if not self.streams or ranks == 1:
            return self.evaluate
        if self._stream is None:
            self._stream = self.stream()
        return self._stream

    def stream(self, slot: int = 0, capacity: int | None = None) -> CandidateStream:
        """A CandidateStream on simulator `slot` (reflex law only), stepping at most
        `capacity` episodes together (STREAM_EPISODES by default), and fewer where their states
        would exceed CLOSED_BATCH_FLOATS."""
        per_episode = self.max_steps * self.simulators[slot].nstate
        fits = max(1, CLOSED_BATCH_FLOATS // per_episode)
        return CandidateStream(self, slot, min(fits, capacity or STREAM_EPISODES))

    def _terms(self, episode: Episode, plan: EpisodePlan) -> NDArray:
        """(K,) cost terms of the episode of `plan`."""
        c = self.creature
        return episode_terms(episode, duration=plan.duration, standing_height=c.standing_height,
                             mass=c.mass, body_length=c.body_length, cost=self.cfg.cost,
                             footfall=self.feet is not None)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()


@dataclass
class _Chunk:
    """The episodes of a chunk's n candidates x E plans, as their summaries come in."""

    terms: NDArray  # (n, E, K)
    diverged: NDArray  # (n,) bool
    fell: NDArray  # (n,) bool
    distance: NDArray  # (n,) m, of the nominal plan's episode
    seconds: NDArray  # (n,) s
    left: int  # episodes not ended


class CandidateStream:
    """Chunks of a rank's candidates under the reflex law, their episodes in one
    rollout.EpisodeStream: a chunk's episodes start as slots free up, also while earlier
    chunks still step (continuous batching), so a rank keeps its batch full and never drains
    one chunk alone. Each candidate's costs are the same bits as Evaluator.evaluate's.

    cluster.RowStream's interface: add, step, hungry, busy, clear."""

    def __init__(self, evaluator: Evaluator, slot: int, capacity: int) -> None:
        self.evaluator = evaluator
        reflex, dt = evaluator.reflex, evaluator.model.opt.timestep
        self._n_ticks = padded_steps(evaluator.max_steps, reflex.tick) // reflex.tick
        self._references = [reference_headings(((0.0, plan.heading),), self._n_ticks,
                                               reflex.tick * dt, reflex.turn_rate)
                            for plan in evaluator.episodes]
        self._kicks = [episode_kicks(evaluator.training_kicks, e)
                       for e in range(len(evaluator.episodes))]
        self.capacity = capacity
        # chunks (of one candidate) a worker holds: those stepping, and the next; each starts
        # once a slot frees, so none is left for another rank to take over
        self.width = max(1, capacity // len(evaluator.episodes))  # candidates stepped at once
        self.prefetch = self.width + 1
        self.takeover = False
        self._episodes = evaluator.simulators[slot].stream(
            StreamLaw(reflex, capacity, self._n_ticks), reflex.tick, capacity,
            evaluator.max_steps)
        self._chunks: dict[int, _Chunk] = {}

    def add(self, first: int, genomes: NDArray) -> None:
        """Queue candidates first, first + 1, ... (genomes (n, D)) as one chunk."""
        ev, clock = self.evaluator, time.perf_counter()
        genomes = np.asarray(genomes, dtype=np.float64).reshape(-1, ev.genome_map.size)
        try:
            signal, gains, periods = ev._law_inputs(genomes, ev.max_steps)
        except Exception as exc:
            raise CandidateError(first) from exc
        n, plans = len(genomes), ev.episodes
        for i in range(n):
            for e, plan in enumerate(plans):
                self._episodes.add(EpisodeSpec(
                    key=(first, i, e), start=plan.initial_state, n_steps=plan.n_steps,
                    law=EpisodeLaw(signal[i], gains[i], plan.initial_state,
                                   self._references[e]),
                    period=None if periods is None else float(periods[i]),
                    heading_cmd=plan.heading, kicks=self._kicks[e]))
        seconds = np.full(n, (time.perf_counter() - clock) / n)
        self._chunks[first] = _Chunk(np.empty((n, len(plans), len(ev.term_names))),
                                     np.zeros(n, bool), np.zeros(n, bool), np.empty(n),
                                     seconds, n * len(plans))

    @property
    def hungry(self) -> bool:
        """Whether a candidate's episodes would all start at the next step: time to add a
        chunk (of one; a stream that took more than it can step would hold work another rank
        could do)."""
        taken = self._episodes.queued + self._episodes.stepping
        return taken + len(self.evaluator.episodes) <= self.capacity

    @property
    def busy(self) -> bool:
        """Whether a chunk added has not been returned by step."""
        return bool(self._chunks)

    def step(self) -> list[tuple[int, Evaluation]]:
        """One control tick of every episode stepping; (first, Evaluation) of each chunk whose
        episodes have all ended, in the order they ended."""
        ev = self.evaluator
        try:
            ended = self._episodes.step()
        except Exception as exc:
            raise CandidateError(min(self._chunks)) from exc
        done = []
        for (first, i, e), episode, seconds in ended:
            chunk = self._chunks[first]
            chunk.terms[i, e] = ev._terms(episode, ev.episodes[e])
            chunk.diverged[i] |= episode.diverged
            chunk.fell[i] |= episode.fell
            if e == 0:
                chunk.distance[i] = episode.distance
            chunk.seconds[i] += seconds
            chunk.left -= 1
            if not chunk.left:
                del self._chunks[first]
                terms = np.array([aggregate(t, ev.cfg.sim.aggregate) for t in chunk.terms])
                costs = np.array([row.sum() for row in terms])  # as Evaluator.evaluate sums
                done.append((first, Evaluation(costs, terms, chunk.diverged,
                                               chunk.fell, chunk.distance, chunk.seconds)))
        return done

    def clear(self) -> list[int]:
        """Drop every chunk (after a failure); returns their first candidates."""
        dropped = sorted(self._chunks)
        self._chunks.clear()
        self._episodes.clear()
        return dropped
