"""The MPI message protocol between rank 0 and the other ranks, over cluster.Cluster (the
only module that imports mpi4py). Each message is a broadcast from rank 0:

    rank 0                          message                  the other ranks (`serve`)
    announce_job(cluster, cfg)      ("job", config YAML)     build the same Evaluator; then
                                                             every rank reports its set-up
                                                             error, if any (check_all)
    request_evaluation(cluster, g, P, c)  ("evaluate", g,   evaluate the chunks of c of the P
                                       P, c)                 genomes of generation g that
                                                             rank 0 hands them
    request_validation(cluster, n, best)  ("validate", n,   replay the n candidates rank 0
                                       best)                 hands them, one at a time, and
                                                             tally them (gait_choice.py)
    end_job(cluster)                ("end_job",)             drop the Evaluator
    shutdown(cluster, code)         ("exit", code)           tell rank 0 they leave
                                                             (Cluster.leave); return code
"""

from __future__ import annotations

from numpy.typing import NDArray

from evogen_dist import config as config_module
from evogen_dist.cluster import Cluster
from evogen_dist.config import Config
from evogen_dist.creatures import build_creature
from evogen_dist.evaluate import Evaluation, Evaluator
from evogen_dist.gait_choice import Validation
from evogen_dist.stopping import ignore_stop_signals

_JOB, _EVALUATE, _VALIDATE, _END_JOB, _EXIT = "job", "evaluate", "validate", "end_job", "exit"


def announce_job(cluster: Cluster, cfg: Config) -> None:
    """Rank 0: every other rank sets up `cfg`'s Evaluator (then call cluster.check_all)."""
    cluster.broadcast((_JOB, config_module.to_yaml(cfg)))


def request_evaluation(cluster: Cluster, generation: int, n_candidates: int, chunk: int) -> None:
    """Rank 0: every other rank takes part in the next cluster.evaluate, in chunks of `chunk`
    candidates."""
    cluster.broadcast((_EVALUATE, generation, n_candidates, chunk))


def request_validation(cluster: Cluster, n_candidates: int, best: tuple[int, int]) -> None:
    """Rank 0: every other rank takes part in the next validation wave (`validate`)."""
    cluster.broadcast((_VALIDATE, n_candidates, best))


def validate(cluster: Cluster, validation: Validation, genomes: NDArray | None,
             n_candidates: int, best: tuple[int, int], timeout: float | None = None
             ) -> NDArray | None:
    """Collective: the (n, 2) [passed, held] tallies of genomes (n, D) (rank 0's), cut
    against `best`, a candidate per chunk over the ranks; None on the other ranks."""
    mapped = cluster.map_rows(lambda part: validation.tallies(part, best), genomes,
                              n_candidates, validation.evaluator.genome_map.size, 2,
                              timeout=timeout, label="validation")
    return None if mapped is None else mapped[0]


def end_job(cluster: Cluster) -> None:
    cluster.broadcast((_END_JOB,))


def serve(cluster: Cluster) -> int:
    """Other ranks: follow the master's messages until told to exit. Returns the exit code."""
    ignore_stop_signals()
    evaluator: Evaluator | None = None
    validation: Validation | None = None  # built at the job's first validation wave
    while True:
        message = cluster.broadcast()
        kind = message[0]
        if kind == _JOB:
            error = None
            try:
                cfg = config_module.from_yaml(message[1])
                evaluator = Evaluator(cfg, build_creature(cfg.creature,
                                                          timestep=cfg.sim.timestep))
            except Exception as exc:
                error = f"set-up: {type(exc).__name__}: {exc}"
            cluster.check_all(error)
        elif kind == _EVALUATE:
            _, generation, n_candidates, chunk = message
            evaluate = evaluator.population_work(cluster.size) if evaluator else _not_ready
            n_genes = evaluator.genome_map.size if evaluator else 0
            cluster.evaluate(evaluate, None, generation, n_candidates, n_genes,
                             len(evaluator.term_names) if evaluator else 0, chunk=chunk)
        elif kind == _VALIDATE:
            _, n_candidates, best = message
            validation = validation or Validation(evaluator)
            validate(cluster, validation, None, n_candidates, best)
        elif kind == _END_JOB:
            if evaluator is not None:
                evaluator.close()
            evaluator = validation = None
        elif kind == _EXIT:
            cluster.leave()
            return int(message[1])


def _not_ready(genomes: NDArray) -> Evaluation:
    raise RuntimeError("no job set up on this rank")


LEAVE_WITHIN_S = 30.0  # a rank that has its exit for this long without leaving is stuck


def shutdown(cluster: Cluster, code: int, timeout: float) -> list[int]:
    """Master: release the other ranks with the job's exit code. Returns the ranks that did
    not leave within `timeout` s (end the job with cluster.abort then)."""
    cluster.broadcast((_EXIT, code))
    return cluster.leave(timeout)
