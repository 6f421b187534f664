"""The MPI layer, and the only module that imports mpi4py.

Rank 0 (the master) drives; every rank, the master included, evaluates each population. The
genomes go out to every rank as float64, sent without blocking (so that the master's wait
for a rank that stopped, even before it took them, is bounded like the rest); then the
master hands out chunks of candidate indices as ranks finish (workqueue.py: the work
balances itself whatever early stop makes a candidate cost), each worker holding the chunks
it evaluates and the next. A rank evaluates through a RowStream: one chunk at a time, or
(evaluate.CandidateStream, under the reflex law) several at once, a chunk's episodes
starting as others end, so that the rank's batch stays full. A worker answers for each
chunk with its rows [cost, terms..., diverged, fell, distance, seconds] (float64), or with
its error's text (then it skips the others it holds), or with "skipped" for a chunk another
rank took over. The master's main thread does its MPI (hands out, takes in, releases) while
a second thread evaluates the master's own chunks. Control messages (start a job, evaluate
generation g, stop) are small broadcasts. The gait choice's validation replays are spread
the same way (`map_rows`), a candidate at a time.

A failure while evaluating on any rank is caught there, reported, and raised on the master as
EvaluationFailed naming the rank, generation, candidate and exception; the master then tells
every rank to stop, so the job ends within seconds instead of hanging. A rank that does not
answer within the master's `timeout` (stopped, on a stalled node or file system) is named in
RankUnresponsive; the master then aborts the job.
"""

from __future__ import annotations

import socket
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np
from mpi4py import MPI
from numpy.typing import NDArray

from evogen_dist.evaluate import CandidateError, Evaluation
from evogen_dist.workqueue import WorkQueue


class EvaluationFailed(RuntimeError):
    """An exception while evaluating a candidate, on some rank."""


class RankUnresponsive(RuntimeError):
    """A rank did not answer for the chunks it holds within the master's timeout."""


_RESULT, _ERROR, _CONTROL, _POPULATION, _LEAVING = 17, 18, 19, 20, 21  # message tags: a chunk's
# answer; its error; master's control; the genomes; a worker leaves the job
_ASSIGN, _SKIP, _RELEASE = 0, 1, 2  # control: evaluate [lo, hi); skip it; the population is done
_EVALUATED, _FAILED, _SKIPPED = 0, 1, 2  # what a worker's answer for a chunk says
# The master's MPI thread polls for answers (MPI's blocking calls spin): seldom while the
# master's own thread evaluates and every worker still evaluates when it answers
# (WorkQueue.stocked), since each poll takes the GIL from that thread's Python (at 0.5 ms
# throughout, the master's own candidates took 15 % longer than a worker's; at 5 ms, 3 %);
# often otherwise,
# when an answer taken in late would leave a rank idle; most often once the master's own
# work is done, when it only waits (each poll a few us of its otherwise idle core).
_POLL_S, _POLL_STOCKED_S, _POLL_DONE_S = 0.0005, 0.005, 0.0001
_ABORT_PAUSE_S = 0.5  # s before MPI_Abort, for mpirun to forward the last line printed


@dataclass(frozen=True)
class Gathered:
    """A population's evaluation on the master: Evaluation plus the rank of each candidate."""

    evaluation: Evaluation
    rank: NDArray  # (P,) int32


class Cluster:
    """MPI.COMM_WORLD seen from this rank."""

    def __init__(self) -> None:
        self.comm = MPI.COMM_WORLD
        self.rank = self.comm.Get_rank()
        self.size = self.comm.Get_size()
        self.hosts = tuple(self.comm.allgather(socket.gethostname()))  # every rank's host
        # CPU s the master's MPI thread spent handing out (not polling), summed over populations
        self.dispatch_busy_s = 0.0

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
        """End every rank of the job with exit code `code` (MPI_Abort), after a pause that lets
        mpirun pass on what this rank printed last (the abort can cut it off)."""
        time.sleep(_ABORT_PAUSE_S)
        self.comm.Abort(code)

    def leave(self, timeout: float = 0.0) -> list[int]:
        """Collective, the job's last message: every worker tells the master it leaves. On
        the master, the ranks that did not within `timeout` s (stopped, say: MPI_Finalize
        would wait for them for ever); [] elsewhere."""
        if not self.is_master:
            self.comm.Send(np.zeros(1), dest=0, tag=_LEAVING)
            return []
        buffers = {worker: np.empty(1) for worker in range(1, self.size)}
        pending = {worker: self.comm.Irecv(buffer, source=worker, tag=_LEAVING)
                   for worker, buffer in buffers.items()}
        deadline = time.monotonic() + timeout
        while pending:
            pending = {worker: r for worker, r in pending.items() if not r.Test()}
            if not pending or time.monotonic() > deadline:
                break
            time.sleep(0.01)
        return sorted(pending)  # the job ends by abort then: the receives go with it

    # -- populations -------------------------------------------------------------------------
    def evaluate(self, evaluate: Callable[[NDArray], Evaluation] | EvaluationStream,
                 genomes: NDArray | None, generation: int, n_candidates: int, n_genes: int,
                 n_terms: int, *, chunk: int = 1, timeout: float | None = None,
                 meanwhile: Callable[[], None] | None = None) -> Gathered | None:
        """Collective: evaluate (P, D) genomes of the master on every rank (`map_rows`), in
        chunks of `chunk` candidates, each rank through `evaluate` (a function of a chunk, or
        a stream that keeps several chunks in flight). Returns Gathered on the master, None
        elsewhere. `generation` (0-based, as in the run file) only labels error messages;
        `meanwhile` as map_rows'."""
        work = (_EvaluationRows(evaluate) if not callable(evaluate)
                else lambda genomes: _rows(evaluate(genomes)))
        mapped = self.map_rows(work, genomes, n_candidates, n_genes, 5 + n_terms,
                               chunk=chunk, timeout=timeout, label=f"generation {generation}",
                               meanwhile=meanwhile)
        if mapped is None:
            return None
        rows, rank = mapped
        return Gathered(Evaluation(
            costs=rows[:, 0], terms=rows[:, 1:1 + n_terms],
            diverged=rows[:, 1 + n_terms].astype(bool), fell=rows[:, 2 + n_terms].astype(bool),
            distance=rows[:, 3 + n_terms], eval_time_s=rows[:, 4 + n_terms]), rank)

    def map_rows(self, function: Callable[[NDArray], NDArray] | RowStream,
                 items: NDArray | None, n_items: int, item_width: int, width: int, *,
                 chunk: int = 1, timeout: float | None = None, label: str = "",
                 meanwhile: Callable[[], None] | None = None) -> tuple[NDArray, NDArray] | None:
        """Collective: send items (n, item_width) float64 from the master to every rank,
        apply function ((k, item_width) -> (k, width) float64, or a RowStream) to chunks of
        `chunk` of them handed out as ranks finish (workqueue.py), gather the rows (with one
        rank, all of them as one chunk). Returns rows (n, width) and each item's rank (n,) on
        the master, None elsewhere. `label` ("generation 3") begins error messages. On the
        master, `timeout` (s from the call) bounds the wait for every rank's answers, and
        `meanwhile()` runs on this thread once every rank has work (with one rank, before
        its own): the master's other business, off the ranks' path. Its exception is raised
        once the ranks have answered, so that the exchange ends as usual (after a silent
        rank's RankUnresponsive, though, which aborts the job)."""
        started = time.monotonic()
        work = _OneAtATime(function) if callable(function) else function
        items = (np.ascontiguousarray(items, dtype=np.float64) if self.is_master
                 else np.empty((n_items, item_width)))
        if not self.is_master:
            self.comm.Recv(items, source=0, tag=_POPULATION)
            self._serve(work, items, label, chunk, width)
            return None
        # Not a Bcast: a message this size goes by rendezvous, and a blocking send to a
        # stopped rank would wait forever, before the timeout below begins to count.
        sent = [self.comm.Isend(items, dest=worker, tag=_POPULATION)
                for worker in range(1, self.size)]
        rows = np.empty((n_items, width))
        rank = np.zeros(n_items, dtype=np.int32)
        if self.size == 1:
            failed = _attempt(meanwhile)
            queue = WorkQueue(len(items), max(1, len(items)), 0)  # all of them at once
            outcome = _Outcome()
            _evaluate_own(work, items, label, queue, rows, rank, outcome)
            if outcome.crashed is not None:
                raise outcome.crashed
            error = outcome.failures.get(0)
            if failed is not None:
                raise failed
            if error is not None:
                raise EvaluationFailed(f"rank 0: {error}")
        else:
            deadline = None if timeout is None else started + timeout
            self._share(work, items, label, chunk, rows, rank, deadline, started, meanwhile)
            MPI.Request.Waitall(sent)  # complete: every worker answered, so it took them
        return rows, rank

    def _share(self, work: RowStream, items: NDArray, label: str,
               chunk: int, rows: NDArray, rank: NDArray,
               deadline: float | None, started: float,
               meanwhile: Callable[[], None] | None) -> None:
        """Master: hand the chunks of the queue out to the workers (this thread, the only one
        that calls MPI: MPI_THREAD_FUNNELED is enough) while a second thread evaluates chunks
        of the same queue; fill rows (n, width) and rank (n,); run meanwhile() once every
        rank has work. Raises RankUnresponsive for a rank silent past `deadline`, then
        meanwhile's exception, then EvaluationFailed for the lowest failing rank."""
        queue = WorkQueue(len(items), chunk, self.size - 1, prefetch=work.prefetch,
                          takeover=work.takeover, width=work.width)
        outcome = _Outcome()
        released: set[int] = set()
        handing_out = time.thread_time()
        for worker in range(1, self.size):  # before rank 0's own thread competes for the GIL
            self._give(queue, worker, released)
        self.dispatch_busy_s += time.thread_time() - handing_out
        own = threading.Thread(target=_evaluate_own, daemon=True,
                               args=(work, items, label, queue, rows, rank, outcome))
        own.start()
        try:
            failed = _attempt(meanwhile)
            self._hand_out(queue, rows, rank, outcome, deadline, chunk, released, own)
        finally:
            queue.stop()  # nothing is left to hand out, unless a rank fell silent
            own.join()
        if outcome.crashed is not None:
            raise outcome.crashed
        if outcome.silent is not None:
            raise RankUnresponsive(
                f"rank {outcome.silent} on host {self.hosts[outcome.silent]} has not "
                f"answered for {time.monotonic() - started:.0f} s")
        if failed is not None:
            raise failed
        if outcome.failures:
            first = min(outcome.failures)
            raise EvaluationFailed(f"rank {first}: {outcome.failures[first]}")

    def _give(self, queue: WorkQueue, worker: int, released: set[int]) -> None:
        """Master: hand `worker` what the queue has for it (its next chunks, or one taken over
        from another worker), or release it (into `released`) once it has nothing left."""
        while (piece := queue.take(worker)) is not None:
            self._control(worker, _ASSIGN, piece)
        if (piece := queue.steal(worker)) is not None:
            self._control(worker, _ASSIGN, piece)
        if worker not in released and queue.idle(worker):
            self._control(worker, _RELEASE)
            released.add(worker)

    def _hand_out(self, queue: WorkQueue, rows: NDArray, rank: NDArray, outcome: _Outcome,
                  deadline: float | None, chunk: int, released: set[int],
                  own: threading.Thread) -> None:
        """Master: keep every worker supplied from `queue`, take in their results, tell them
        to skip what another rank took over, and release each (into `released`) once it has
        nothing left; `own` is the master's evaluating thread."""
        started, idle = time.thread_time(), 0.0
        try:
            workers = range(1, self.size)
            width = rows.shape[1]
            buffer = np.empty(3 + chunk * width)
            status = MPI.Status()
            request = None
            while len(released) < len(workers):
                polled = time.thread_time()
                for worker, piece in queue.cancels():
                    self._control(worker, _SKIP, piece)
                for worker in queue.refused():  # another rank has taken as many since
                    self._give(queue, worker, released)
                if request is None:
                    request = self.comm.Irecv(buffer, source=MPI.ANY_SOURCE, tag=_RESULT)
                if not request.Test(status):
                    if deadline is not None and time.monotonic() > deadline:
                        outcome.silent = min(w for w in workers if w not in released)
                        queue.stop()
                        return  # the master aborts the job: the pending receive goes with it
                    busy = own.is_alive()
                    time.sleep(_POLL_DONE_S if not busy else
                               _POLL_STOCKED_S if queue.stocked else _POLL_S)
                    idle += time.thread_time() - polled
                    continue
                request = None
                worker = status.Get_source()
                lo, hi, kind = (int(v) for v in buffer[:3])
                if kind == _FAILED:
                    outcome.failures.setdefault(worker, self.comm.recv(source=worker,
                                                                        tag=_ERROR))
                    queue.stop()
                elif kind == _EVALUATED and queue.fill((lo, hi)):
                    rows[lo:hi] = buffer[3:3 + (hi - lo) * width].reshape(hi - lo, width)
                    rank[lo:hi] = worker
                queue.replied(worker, (lo, hi))
                self._give(queue, worker, released)
        except Exception as exc:  # raised once the master's evaluating thread is done
            outcome.crashed = exc
            queue.stop()
        finally:
            self.dispatch_busy_s += time.thread_time() - started - idle

    def _control(self, worker: int, kind: int, piece: tuple[int, int] = (0, 0)) -> None:
        self.comm.Send(np.array([kind, *piece], dtype=np.int64), dest=worker, tag=_CONTROL)

    def _serve(self, work: RowStream, items: NDArray, label: str, chunk: int,
               width: int) -> None:
        """Worker: evaluate the chunks the master assigns, in order, through `work` (several
        at once if it takes them), answering for each (its rows, its error, or that it was
        skipped), until released."""
        held: deque[tuple[int, int]] = deque()  # assigned, not started
        started: dict[int, int] = {}  # lo -> hi of the chunks in `work`
        control = np.empty(3, dtype=np.int64)
        out = np.empty(3 + chunk * width)

        def answer(lo: int, hi: int, kind: int, rows: NDArray | None = None) -> None:
            out[:3] = lo, hi, kind
            size = 3
            if rows is not None:
                size += rows.size
                out[3:size] = rows.ravel()
            self.comm.Send(out[:size], dest=0, tag=_RESULT)

        while True:
            if (not held and not work.busy) or self.comm.Iprobe(source=0, tag=_CONTROL):
                self.comm.Recv(control, source=0, tag=_CONTROL)
                kind, lo, hi = (int(v) for v in control)
                if kind == _RELEASE:
                    return
                if kind == _ASSIGN:
                    held.append((lo, hi))
                elif (lo, hi) in held:  # _SKIP of a chunk not started
                    held.remove((lo, hi))
                    answer(lo, hi, _SKIPPED)
                continue
            finished: list[tuple[int, NDArray]] = []
            try:
                while held and (work.hungry or not work.busy):
                    lo, hi = held.popleft()
                    started[lo] = hi
                    work.add(lo, items[lo:hi])
                finished = work.step()
                error = None
            except Exception as exc:
                error = exc
            if error is not None:  # this chunk fails, the others it holds are skipped
                failed = error.index if isinstance(error, CandidateError) else min(started)
                first = max(lo for lo in started if lo <= failed)
                answer(first, started.pop(first), _FAILED)
                self.comm.send(_describe(error, label), dest=0, tag=_ERROR)
                work.clear()
                for lo, hi in [*started.items(), *held]:
                    answer(lo, hi, _SKIPPED)
                started.clear()
                held.clear()
                continue
            for lo, rows in finished:
                answer(lo, started.pop(lo), _EVALUATED, rows)


@dataclass
class _Outcome:
    """What the master's threads found while a population was evaluated."""

    failures: dict[int, str] = field(default_factory=dict)  # rank -> its first error
    silent: int | None = None  # a rank that did not answer in time
    crashed: BaseException | None = None  # a failure of the master's own code, not a rank's


def _evaluate_own(work: RowStream, items: NDArray, label: str, queue: WorkQueue,
                  rows: NDArray, rank: NDArray, outcome: _Outcome) -> None:
    """The master's evaluating thread: chunks from `queue` through `work` into rows and rank
    (a chunk taken over from a worker only once `work` holds none), until none is left."""
    try:
        started: dict[int, tuple[int, int]] = {}
        while True:
            try:
                while work.hungry or not work.busy:
                    piece = queue.take(idle=not work.busy) or (None if work.busy
                                                                else queue.steal())
                    if piece is None:
                        break
                    started[piece[0]] = piece
                    work.add(piece[0], items[piece[0]:piece[1]])
                if not work.busy:
                    return
                finished = work.step()
            except Exception as exc:
                raise _Failed(exc) from exc
            for lo, out in finished:
                piece = started.pop(lo)
                if queue.fill(piece):
                    rows[lo:piece[1]] = out
                    rank[lo:piece[1]] = 0
    except _Failed as failed:
        outcome.failures.setdefault(0, _describe(failed.error, label))
        work.clear()
        queue.stop()
    except BaseException as exc:  # raised again by the master's MPI thread
        outcome.crashed = exc
        queue.stop()


class _Failed(Exception):
    """An exception of the evaluation itself (not of this module), carried out of a loop."""

    def __init__(self, error: Exception) -> None:
        self.error = error


class RowStream(Protocol):
    """A rank's work on chunks of items, several in flight if it likes: chunks go in with
    `add`, each `step` advances them and returns the rows of those done. A failure raises
    (evaluate.CandidateError names the item, in the numbering of add's `first`)."""

    prefetch: int  # chunks a worker holds from the work queue: those in flight, and the next
    takeover: bool  # whether an idle rank may take over a chunk a worker holds (workqueue.py)
    width: int  # chunks it steps at once (workqueue.py's tail)

    def add(self, first: int, items: NDArray) -> None:
        """Take items first, first + 1, ... (k, item_width) as one chunk."""

    def step(self) -> list[tuple[int, NDArray]]:
        """Advance the chunks held; (first, rows (k, width)) of each one done."""

    @property
    def hungry(self) -> bool:
        """Whether another chunk would start now."""

    @property
    def busy(self) -> bool:
        """Whether a chunk added is not done."""

    def clear(self) -> list[int]:
        """Drop every chunk (after a failure); their firsts."""


class _OneAtATime:
    """A RowStream over a function of a chunk's items: a step applies it to the oldest chunk."""

    prefetch, takeover, width = 2, True, 1

    def __init__(self, function: Callable[[NDArray], NDArray]) -> None:
        self.function = function
        self._chunks: deque[tuple[int, NDArray]] = deque()

    def add(self, first: int, items: NDArray) -> None:
        self._chunks.append((first, items))

    def step(self) -> list[tuple[int, NDArray]]:
        first, items = self._chunks.popleft()
        try:
            return [(first, np.asarray(self.function(items), dtype=np.float64))]
        except CandidateError as exc:
            raise CandidateError(first + exc.index) from exc.__cause__

    @property
    def hungry(self) -> bool:
        return not self._chunks

    @property
    def busy(self) -> bool:
        return bool(self._chunks)

    def clear(self) -> list[int]:
        dropped = [first for first, _ in self._chunks]
        self._chunks.clear()
        return dropped


class EvaluationStream(Protocol):
    """A RowStream whose chunks' results are Evaluations (evaluate.CandidateStream)."""

    prefetch: int
    takeover: bool
    width: int
    hungry: bool
    busy: bool

    def add(self, first: int, genomes: NDArray) -> None: ...

    def step(self) -> list[tuple[int, Evaluation]]: ...

    def clear(self) -> list[int]: ...


class _EvaluationRows:
    """The RowStream of an EvaluationStream: its Evaluations as rows (`_rows`)."""

    def __init__(self, stream: EvaluationStream) -> None:
        self.stream = stream
        self.prefetch, self.takeover, self.width = stream.prefetch, stream.takeover, stream.width

    def add(self, first: int, items: NDArray) -> None:
        self.stream.add(first, items)

    def step(self) -> list[tuple[int, NDArray]]:
        return [(first, _rows(result)) for first, result in self.stream.step()]

    @property
    def hungry(self) -> bool:
        return self.stream.hungry

    @property
    def busy(self) -> bool:
        return self.stream.busy

    def clear(self) -> list[int]:
        return self.stream.clear()


def _rows(result: Evaluation) -> NDArray:
    """(k, 5 + K) rows [cost, terms..., diverged, fell, distance, seconds] of an Evaluation."""
    return np.column_stack([result.costs, result.terms, result.diverged, result.fell,
                            result.distance, result.eval_time_s])


def _describe(error: Exception, label: str) -> str:
    """An evaluation's error as the text reported to the master: label, the candidate (for a
    CandidateError, whose cause is described), the exception."""
    if isinstance(error, CandidateError):
        cause = error.__cause__
        return f"{label}, candidate {error.index}: {type(cause).__name__}: {cause}"
    return f"{label}: {type(error).__name__}: {error}"


def _attempt(action: Callable[[], None] | None) -> Exception | None:
    """Run action() if given; its exception, returned instead of raised, or None."""
    try:
        if action is not None:
            action()
    except Exception as exc:
        return exc
    return None
