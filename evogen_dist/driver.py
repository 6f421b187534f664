"""The evolution loop: ask -> evaluate on all ranks -> tell -> log, with stopping and resume.

Master (rank 0):

    es = CMA-ES(seed)                          # pycma, seeded; restarts reseed deterministically
    while not stopped:
        X = es.ask()                           # (P, D) genomes in [0, 1]
        costs, terms = cluster.evaluate(X)     # every rank simulates chunks as it finishes
        es.tell(X, costs)                      # logged while X+1 evaluates (below)

A generation's rows go to the run log, and its progress line to the log, once the next
generation is handed out (Cluster.map_rows' `meanwhile`), so that the ranks do not wait for
them: the master's serial work between two generations is CMA-ES's tell and ask.

Resume replays the logged generations through the same loop: CMA-ES is recreated from config
and seed, each asked population is checked against the logged one, and the logged costs are
told instead of simulating. Nothing but numbers is read from the file.

Other ranks run protocol.serve: they build the same Evaluator from the config the master
sends and evaluate the chunks of every population that rank 0 hands them until told to stop.
The ES schedule is in schedule.py, resume's checks in resume.py, the lines a run prints in
progress.py.
"""

from __future__ import annotations

import logging
import math
import sys
import time
from collections.abc import Callable
from datetime import datetime, timezone

import cma
import numpy as np
from numpy.typing import NDArray

from evogen_dist import __version__, config as config_module, protocol
from evogen_dist.cluster import Cluster, EvaluationFailed, Gathered, RankUnresponsive
from evogen_dist.config import Config
from evogen_dist.creatures import build_creature
from evogen_dist.evaluate import Evaluation, Evaluator
from evogen_dist.gait_choice import GaitChoice, Validation, choose_gait, steer_time
from evogen_dist.progress import Progress, describe_legs
from evogen_dist.resume import check_replayed, check_resumable
from evogen_dist.runlog import (
    OPEN_LOOP,
    BodyRecord,
    Gait,
    Generation,
    LegRecord,
    Run,
    RunHeader,
    RunWriter,
)
from evogen_dist.schedule import make_es, prior_switch, pycma_seed
from evogen_dist.stopping import StopRequest

log = logging.getLogger("evogen_dist")

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 75  # EX_TEMPFAIL: stopped by a signal, resumable with resume=PATH


def versions(cluster: Cluster) -> dict[str, str]:
    import h5py
    import mpi4py
    import mujoco

    return {"evogen-dist": __version__, "mujoco": mujoco.__version__, "numpy": np.__version__,
            "cma": cma.__version__.split()[0], "h5py": h5py.__version__,
            "hdf5": h5py.version.hdf5_version, "mpi4py": mpi4py.__version__,
            "mpi": cluster.library_version(), "python": sys.version.split()[0]}


class Master:
    """Rank 0's side of one run."""

    def __init__(self, cfg: Config, cluster: Cluster, stop: StopRequest, command: str) -> None:
        self.cfg, self.cluster, self.stop, self.command = cfg, cluster, stop, command
        self.creature = build_creature(cfg.creature, timestep=cfg.sim.timestep)
        self.evaluator = Evaluator(cfg, self.creature)
        self.n_genes = self.evaluator.genome_map.size
        self.n_terms = len(self.evaluator.term_names)
        self.slowest_generation = 0.0  # s, wall time of the slowest generation so far

    def header(self) -> RunHeader:
        c, ev = self.creature, self.evaluator
        return RunHeader(
            config_yaml=config_module.to_yaml(self.cfg), model_xml=c.xml, assets=c.assets,
            genome_names=ev.genome_map.names, term_names=ev.term_names,
            popsize=self.cfg.optimizer.popsize, joint_names=c.joint_names,
            actuator_joints=c.joint_names, init_qpos=c.init_qpos, init_qvel=c.init_qvel,
            regulator=str(self.cfg.signal.regulator), timestep=self.cfg.sim.timestep,
            duration=ev.n_steps * self.cfg.sim.timestep, n_ctrl_steps=ev.n_steps,
            command=self.command, n_ranks=self.cluster.size, hosts=self.cluster.hosts,
            versions=versions(self.cluster),
            start_time=datetime.now(timezone.utc).isoformat(timespec="seconds"),
            body=BodyRecord(
                legs=tuple(LegRecord(leg.name, tuple(c.joint_names[j] for j in leg.joints),
                                     leg.side) for leg in c.legs),
                joint_axes=c.joint_axes, center=c.center, joint_range=c.joint_range,
                root_qposadr=c.root_qposadr, standing_height=c.standing_height,
                body_length=c.body_length, mass=c.mass,
                held=tuple(c.joint_names[j] for j in c.held_joints)),
            controller_law=self.controller_law,
            controller_shapes={name: value.shape for name, value in
                               self.controller(np.full(ev.genome_map.size, 0.5)).items()})

    def gait_record(self, choice: GaitChoice, genome: NDArray) -> Gait:
        """The gait as the run file records it: choice, genome (D,) and what replays it."""
        params = self.evaluator.signal_params(genome)
        return Gait(generation=choice.generation, index=choice.index,
                    validated=choice.validated, tried=choice.tried, genome=genome.copy(),
                    joint_params=np.column_stack([params, self.creature.center]),
                    targets=self.evaluator.targets(genome, self.evaluator.n_steps),
                    init_qpos=self.creature.init_qpos, init_qvel=self.creature.init_qvel,
                    actuator_joints=self.creature.joint_names,
                    controller_law=self.controller_law, controller=self.controller(genome))

    @property
    def controller_law(self) -> str:
        return str(self.cfg.feedback.law) if self.evaluator.reflex is not None else OPEN_LOOP

    def controller(self, genome: NDArray) -> dict[str, NDArray]:
        """The gait record's controller arrays of genome (D,): none in open loop."""
        reflex = self.evaluator.reflex
        return {} if reflex is None else reflex.record(self.evaluator.genome_map.to_gains(genome))

    def evaluate(self, genomes: NDArray, generation: int,
                 meanwhile: Callable[[], None] | None = None) -> Gathered:
        """Collective: every rank evaluates chunks of genomes (P, D) as it finishes the last,
        within the watchdog's bound (cluster.watchdog_*: the floor, or the factor times the slowest
        generation so far); meanwhile() runs on the master once every rank has work."""
        chunk = self.evaluator.chunk
        protocol.request_evaluation(self.cluster, generation, len(genomes), chunk)
        return self.cluster.evaluate(self.evaluator.population_work(self.cluster.size),
                                     genomes, generation, len(genomes), self.n_genes,
                                     self.n_terms, chunk=chunk, timeout=self.watchdog(),
                                     meanwhile=meanwhile)

    def watchdog(self, work: float = 1.0) -> float:
        """s, how long the master waits for the ranks' answers to a collective that is
        `work` times a generation's simulation per rank (cluster.watchdog_*: the floor, or
        the factor times the slowest generation so far, scaled by `work`)."""
        c = self.cfg.cluster
        return max(c.watchdog_floor, c.watchdog_factor * self.slowest_generation * work)

    def run(self, writer: RunWriter, logged: Run | None) -> int:
        cfg = self.cfg
        o = cfg.optimizer
        progress = Progress(cfg)
        n_logged = logged.n_generations if logged is not None else 0
        if logged is not None and n_logged:
            progress.elapsed_before = float(logged.elapsed_s[-1])
            self.slowest_generation = float(logged.wall_time_s.max())
        genome_map = self.evaluator.genome_map
        # The switch belongs to the run as started (the header keeps that config), so a resume
        # with more generations replays the logged ones unchanged.
        started = cfg if logged is None else config_module.from_yaml(logged.config_yaml)
        switch = prior_switch(started, genome_map)
        for line in describe_legs(cfg, self.creature, genome_map, switch):
            log.info(line)
        restart, es = 0, make_es(cfg, genome_map, 0, held=switch > 0)
        generation, evaluations = 0, 0
        reason = "max_generations"
        history: list[Generation] = []  # every generation so far, for choosing the gait
        # the last generation's logging, done while the next one evaluates, or by _now
        unlogged: Callable[[], None] | None = None
        while generation < o.max_generations:
            if generation == switch > 0:
                es = make_es(cfg, genome_map, restart, after=es)
                unlogged = _now(unlogged)  # the lines in order
                log.info("generation %d: the joints' own deviations from the mirrored gait "
                         "are searched from here (sharing.prior=mirrored)", generation)
            if es.stop():
                if restart >= o.restarts:
                    reason = "cma: " + ", ".join(es.stop())
                    break
                restart += 1
                es = make_es(cfg, genome_map, restart, held=generation < switch)
                unlogged = _now(unlogged)
                log.info("restart %d (seed %d)", restart, pycma_seed(cfg.seed, restart))
            asked = es.ask()
            candidates = np.array(asked)
            if generation < n_logged:  # replay: the log is the checkpoint
                record = logged.generation(generation)
                check_replayed(candidates, record.genomes, generation, writer.path)
                es.tell(asked, record.costs.tolist())
                history.append(record)
                generation += 1
                evaluations += len(candidates)
                continue
            started = time.perf_counter()
            gathered = self.evaluate(candidates, generation, meanwhile=unlogged)
            unlogged = None
            ev = gathered.evaluation
            es.tell(asked, ev.costs.tolist())
            wall = time.perf_counter() - started
            self.slowest_generation = max(self.slowest_generation, wall)
            record = Generation(
                genomes=candidates, costs=ev.costs, terms=ev.terms, diverged=ev.diverged,
                fell=ev.fell, distance=ev.distance, eval_time_s=ev.eval_time_s,
                rank=gathered.rank, mean=np.asarray(es.gp.pheno(es.mean), dtype=np.float64),
                sigma=float(es.sigma), wall_time_s=wall, elapsed_s=progress.elapsed())
            history.append(record)
            unlogged = self._logging(writer, progress, record, generation,
                                     evaluations + len(candidates), ev)
            generation += 1
            evaluations += len(candidates)
            if self.stop.signal_name:
                unlogged = _now(unlogged)
                writer.set_status("interrupted", f"{self.stop.signal_name} after generation "
                                  f"{generation - 1}; continue with resume={writer.path}")
                log.warning("%s: stopped after generation %d; continue with: evogen-dist "
                            "resume=%s", self.stop.signal_name, generation - 1, writer.path)
                return EXIT_INTERRUPTED
            if o.max_evaluations and evaluations >= o.max_evaluations:
                reason = "max_evaluations"
                break
            if o.max_wall_time and progress.elapsed() >= o.max_wall_time:
                reason = "max_wall_time"
                break
        _now(unlogged)
        choice = self.choose_gait(history)
        if choice is not None:
            writer.set_gait(self.gait_record(choice,
                                             history[choice.generation].genomes[choice.index]))
        writer.set_status("finished", reason)
        self.summary(writer, reason, choice)
        return EXIT_OK

    @staticmethod
    def _logging(writer: RunWriter, progress: Progress, record: Generation, generation: int,
                 evaluations: int, ev: Evaluation) -> Callable[[], None]:
        """What logs generation `generation` (`record`, after `evaluations` in all): its rows
        appended (committed on the writer's thread, see docs/runlog.md) and its progress line."""
        def log_it() -> None:
            writer.append(record, wait=False)
            best_cost = writer.best.cost if writer.best is not None else math.inf
            log.info(progress.line(generation, evaluations, ev, record.sigma, best_cost,
                                   record.wall_time_s))
        return log_it

    def choose_gait(self, history: list[Generation]) -> GaitChoice | None:
        """The run's gait (evogen_dist/gait_choice.py), its validation replays spread over
        the ranks a candidate each."""
        if not history:
            return None
        genomes = np.stack([h.genomes for h in history])
        costs, diverged = np.stack([h.costs for h in history]), np.stack([h.diverged
                                                                          for h in history])
        v = self.cfg.validation
        if not v.candidates:
            return choose_gait(self.evaluator, genomes, costs, diverged)
        validation = Validation(self.evaluator)
        plans = validation.plans
        steer = (f", and turns of +-{v.steer_deg:g} deg at {steer_time(v):g} s"
                 if validation.schedules else "")
        log.info("validating up to %d of the best candidates: %g s from %d start%s (%d "
                 "pushed)%s, %d at a time", v.candidates, v.seconds, len(plans),
                 "s" if len(plans) > 1 else "", sum(bool(p.push) for p in plans), steer,
                 self.cluster.size)
        # a wave (a candidate per rank) against a generation (P / N candidates per rank)
        learning = sum(p.duration for p in self.evaluator.episodes)
        work = (self.cluster.size * validation.replays * v.seconds
                / (learning * genomes.shape[1]))

        def tallies(wave: NDArray, best: tuple[int, int]) -> NDArray:
            protocol.request_validation(self.cluster, len(wave), best)
            return protocol.validate(self.cluster, validation, wave, len(wave), best,
                                     timeout=self.watchdog(max(1.0, work)))

        return choose_gait(self.evaluator, genomes, costs, diverged, validation=validation,
                           tallies=tallies, wave=self.cluster.size)

    def summary(self, writer: RunWriter, reason: str, gait: GaitChoice | None) -> None:
        best = writer.best
        if best is None or gait is None:
            log.info("finished (%s); no candidate without divergence", reason)
            return
        terms = " + ".join(f"{n} term {v:.4g}"
                           for n, v in zip(self.evaluator.term_names, best.terms) if v)
        log.info("finished (%s): best cost %.4f = %s, at generation %d, candidate %d", reason,
                 best.cost, terms, best.generation, best.index)
        v = self.cfg.validation
        steers = " and steers" if v.steer_deg and self.evaluator.reflex is not None else ""
        if gait.validated:
            log.info("gait: generation %d, candidate %d: the cheapest that stays up, straight "
                     "and at speed for %g s%s (%d tried in order of cost)", gait.generation,
                     gait.index, v.seconds, steers, gait.tried)
        elif v.candidates:
            log.info("gait: generation %d, candidate %d: none of the %d best candidates "
                     "stayed up, straight and at speed for %g s from every start; this one "
                     "did from the most, %d of %d", gait.generation, gait.index, gait.tried,
                     v.seconds, gait.passed, gait.replays)
        log.info("run file: %s", writer.path)
        log.info("analyse:  evogen-analyze summary %s", writer.path)


def _now(unlogged: Callable[[], None] | None) -> None:
    """Log a generation whose logging waits for the next one (Master._logging) at once."""
    if unlogged is not None:
        unlogged()


def run_master(cfg: Config, cluster: Cluster, command: str, stop: StopRequest) -> int:
    """Run one job on the master; the other ranks must be in `serve`. Returns an exit code."""
    if stop.signal_name:  # e.g. the next job of a multirun after a stop signal
        log.warning("%s: not starting %s", stop.signal_name, cfg.run.path)
        return EXIT_INTERRUPTED
    protocol.announce_job(cluster, cfg)
    writer = None
    try:
        error = None
        try:
            master = Master(cfg, cluster, stop, command)
        except Exception as exc:
            error = exc
        try:
            cluster.check_all(None)  # workers report their own set-up errors
        except EvaluationFailed:
            if error is None:
                raise
        if error is not None:
            raise error
        logged = None
        if cfg.resume:
            finished = check_resumable(cfg.resume, master.header(),
                                       cfg.run.allow_other_versions, cfg.optimizer)
            if finished is not None:
                log.info("%s: %s; nothing to do (raise its budget to continue it, e.g. "
                         "optimizer.max_generations=%d)", cfg.resume, finished,
                         2 * cfg.optimizer.max_generations)
                return EXIT_OK
            writer, logged = RunWriter.resume(cfg.resume)
            log.info("resuming %s: %d generation(s) logged, replayed through CMA-ES; "
                     "simulating from generation %d of %d", writer.path, logged.n_generations,
                     logged.n_generations, cfg.optimizer.max_generations)
        else:
            writer = RunWriter.create(cfg.run.path, master.header(), overwrite=cfg.run.overwrite)
        log.info("%s, %s sharing: %d genome entries, popsize %d, %d rank(s); logging to %s",
                 config_module.creature_label(cfg.creature.name, cfg.creature.path),
                 cfg.sharing.mode, master.n_genes, cfg.optimizer.popsize,
                 cluster.size, writer.path)
        return master.run(writer, logged)
    except EvaluationFailed as exc:
        log.error("evaluation failed on %s", exc)
        if writer is not None:
            writer.set_status("failed", str(exc))
        return EXIT_FAILED
    except RankUnresponsive as exc:  # only while generations run: the writer exists
        resume = f"continue with: evogen-dist resume={writer.path}"
        writer.set_status("interrupted", f"{exc}; {resume}")
        raise RankUnresponsive(
            f"{exc} (watchdog: cluster.watchdog_floor {cfg.cluster.watchdog_floor:g} s, "
            f"watchdog_factor {cfg.cluster.watchdog_factor:g}); {writer.path} keeps its "
            f"{writer.n_generations} complete generation(s); {resume}") from None
    finally:
        if writer is not None:
            writer.close()
        protocol.end_job(cluster)
