"""The MPI layer, and the only module that imports mpi4py.

Rank 0 (the master) drives; every rank, the master included, evaluates a contiguous share of
each population. The data travel as float64 arrays: genomes go out with Scatterv, results
come back with Gatherv as rows [cost, terms..., diverged, fell, distance, seconds]. Between
the two, each rank reports one byte (its share failed or not; then the error's text if it
did). Control messages (start a job, evaluate generation g, stop) are small broadcasts.

A failure while evaluating on any rank is caught there, reported, and raised on the master as
EvaluationFailed naming the rank, generation, candidate and exception; the master then tells
every rank to stop, so the job ends within seconds instead of hanging. A rank that does not
report within the master's `timeout` (stopped, on a stalled node or file system) is named in
RankUnresponsive; the master then aborts the job.
"""

from __future__ import annotations

import socket
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
from mpi4py import MPI
from numpy.typing import NDArray

from evogen_dist.evaluate import CandidateError, Evaluation


class EvaluationFailed(RuntimeError):
    """An exception while evaluating a candidate, on some rank."""


class RankUnresponsive(RuntimeError):
    """A rank did not report its share of a population within the master's timeout."""


_REPORT, _ERROR = 17, 18  # message tags: whether a rank's share failed; the error's message


@dataclass(frozen=True)
class Gathered:
    """A population's evaluation on the master: Evaluation plus the rank of each candidate."""

    evaluation: Evaluation
    rank: NDArray  # (P,) int32


def split_counts(n: int, parts: int) -> NDArray:
    """Sizes of `parts` contiguous shares of n items, as even as possible: (parts,) int."""
    return np.diff(np.linspace(0, n, parts + 1).round().astype(np.int64))


class Cluster:
    """MPI.COMM_WORLD seen from this rank."""

    def __init__(self) -> None:
        self.comm = MPI.COMM_WORLD
        self.rank = self.comm.Get_rank()
        self.size = self.comm.Get_size()
        self.hosts = tuple(self.comm.allgather(socket.gethostname()))  # every rank's host

    @property
    def is_master(self) -> bool:
        return self.rank == 0

    @staticmethod
    def library_version() -> str:
        return MPI.Get_library_version().splitlines()[0].strip()

    # -- control messages --------------------------------------------------------------------
    def broadcast(self, message: tuple | None = None) -> tuple:
        """Master sends a control message; the other ranks receive it."""
        return self.comm.bcast(message, root=0)

    def check_all(self, error: str | None) -> None:
        """Collective: raise on the master if any rank reports an error (rank, message)."""
        errors = self.comm.gather(error, root=0)
        if self.is_master:
            failed = [(r, e) for r, e in enumerate(errors) if e is not None]
            if failed:
                rank, message = failed[0]
                raise EvaluationFailed(f"rank {rank}: {message}")

    def abort(self, code: int) -> None:
        self.comm.Abort(code)

    def _reports(self, error: str | None, deadline: float | None, started: float) -> None:
        """Collective: every rank reports to the master whether its share failed (one byte,
        then the message if it did); the master raises EvaluationFailed for the first error,
        or RankUnresponsive when a rank has not reported by `deadline` (time.monotonic()).
        The master polls, as MPI's own blocking calls do, so that it can keep time."""
        failed = np.array([error is not None], dtype=np.int8)
        if not self.is_master:
            self.comm.Send(failed, dest=0, tag=_REPORT)
            if error is not None:
                self.comm.send(error, dest=0, tag=_ERROR)
            return
        flags = np.zeros((self.size, 1), dtype=np.int8)
        flags[0] = failed
        requests = [self.comm.Irecv(flags[rank], source=rank, tag=_REPORT)
                    for rank in range(1, self.size)]
        while not MPI.Request.Testall(requests):
            if deadline is not None and time.monotonic() > deadline:
                rank = next(r for r, request in enumerate(requests, 1) if not request.Test())
                raise RankUnresponsive(
                    f"rank {rank} on host {self.hosts[rank]} has not answered for "
                    f"{time.monotonic() - started:.0f} s")
            time.sleep(0)
        errors = {rank: self.comm.recv(source=rank, tag=_ERROR)
                  for rank in range(1, self.size) if flags[rank, 0]}
        if error is not None:
            errors[0] = error
        if errors:
            rank = min(errors)
            raise EvaluationFailed(f"rank {rank}: {errors[rank]}")

    # -- populations -------------------------------------------------------------------------
    def evaluate(self, evaluate: Callable[[NDArray], Evaluation], genomes: NDArray | None,
                 generation: int, n_candidates: int, n_genes: int, n_terms: int,
                 timeout: float | None = None) -> Gathered | None:
        """Collective: scatter (P, D) genomes from the master, evaluate each share with
        `evaluate`, gather the results. Returns Gathered on the master, None elsewhere.
        `generation` (0-based, as in the run file) only labels error messages. On the master,
        `timeout` (s from the call) bounds the wait for every rank's report."""
        started = time.monotonic()
        counts = split_counts(n_candidates, self.size)
        offsets = np.concatenate([[0], np.cumsum(counts)[:-1]])
        local = np.empty((counts[self.rank], n_genes))
        send = None
        if self.is_master:
            send = [np.ascontiguousarray(genomes, dtype=np.float64),
                    (counts * n_genes, offsets * n_genes), MPI.DOUBLE]
        self.comm.Scatterv(send, local, root=0)

        width = 5 + n_terms
        rows = np.zeros((counts[self.rank], width))
        error = None
        try:
            result = evaluate(local)
            rows[:] = np.column_stack([result.costs, result.terms, result.diverged, result.fell,
                                       result.distance, result.eval_time_s])
        except CandidateError as exc:  # reported to the master, which stops the whole job
            cause = exc.__cause__
            error = (f"generation {generation}, candidate {int(offsets[self.rank]) + exc.index}: "
                     f"{type(cause).__name__}: {cause}")
        except Exception as exc:
            error = f"generation {generation}: {type(exc).__name__}: {exc}"
        self._reports(error, None if timeout is None else started + timeout, started)

        gathered = np.empty((n_candidates, width)) if self.is_master else None
        receive = [gathered, (counts * width, offsets * width), MPI.DOUBLE] if self.is_master \
            else None
        self.comm.Gatherv(rows, receive, root=0)
        if not self.is_master:
            return None
        evaluation = Evaluation(
            costs=gathered[:, 0], terms=gathered[:, 1:1 + n_terms],
            diverged=gathered[:, 1 + n_terms].astype(bool),
            fell=gathered[:, 2 + n_terms].astype(bool), distance=gathered[:, 3 + n_terms],
            eval_time_s=gathered[:, 4 + n_terms])
        rank = np.repeat(np.arange(self.size, dtype=np.int32), counts)
        return Gathered(evaluation, rank)
