"""Which rank evaluates which candidates of a generation: the master's bookkeeping, no MPI.

With early stop a candidate costs anything from one check interval to its full episodes, so
equal counts per rank are not equal work. Instead the P candidates are cut into chunks of
consecutive indices [lo, hi), handed out in order as ranks ask:

- every worker holds at most `prefetch` chunks (those it evaluates, one at a time or several
  at once, and the next; never more than an equal share of the population's chunks among
  the ranks), so it never waits for the master between two chunks; once no more
  chunks are left than ranks, a worker gets its next chunk only when it holds fewer than
  prefetch - 1 (for one at a time: none), so that the last chunks go to whoever finishes
  first;
- the master (rank 0) takes chunks from the same queue between its own evaluations;
- once the queue is empty, a rank that runs out (the master, or a worker that holds nothing)
  takes over ("steals") a chunk that another worker holds but has not started, so that no
  rank starts a chunk after another ran out of work (with `takeover`: not for workers that
  step several chunks at once, which start a chunk they hold as soon as a slot frees, so
  that a chunk taken over would mostly be evaluated twice). The worker is told to skip it; if it
  has started it already, both evaluate it, and the results are the same bitwise (an
  evaluation is a pure function of the genome), so either is kept.

Results are placed by index, so the schedule changes who evaluated a candidate (the run
file's `rank`) and nothing else. Thread-safe: the master's evaluating thread and its
dispatching thread share one WorkQueue.
"""

from __future__ import annotations

import threading

Chunk = tuple[int, int]  # candidate indices [lo, hi)


def chunks(n: int, chunk: int) -> list[Chunk]:
    """The chunks [lo, hi) of n candidates, `chunk` at a time, in order."""
    return [(lo, min(lo + chunk, n)) for lo in range(0, n, chunk)]


class WorkQueue:
    """One generation's chunks of `n` candidates, `chunk` at a time, for ranks 1..workers."""

    def __init__(self, n: int, chunk: int, workers: int, prefetch: int = 2,
                 takeover: bool = True) -> None:
        if chunk < 1 or prefetch < 1:
            raise ValueError(f"chunk {chunk} and prefetch {prefetch} must be >= 1")
        self._todo = chunks(n, chunk)
        self._todo.reverse()  # pop() hands out the lowest indices first
        self.n_chunks = len(self._todo)
        self.prefetch = min(prefetch, -(-self.n_chunks // (workers + 1)))  # a fair share
        self.takeover = takeover
        self.held: dict[int, list[Chunk]] = {w: [] for w in range(1, workers + 1)}
        self._filled: set[Chunk] = set()
        self._stolen: set[Chunk] = set()
        self._cancels: list[tuple[int, Chunk]] = []  # (worker, chunk) to tell to skip it
        self._stopped = False
        self._lock = threading.Lock()

    def take(self, worker: int = 0) -> Chunk | None:
        """The next chunk for `worker` (0: the master), or None: none left, the worker
        holds `prefetch` already (or prefetch - 1, once no more are left than ranks), or the
        queue is stopped."""
        with self._lock:
            if self._stopped or not self._todo:
                return None
            held = self.held.get(worker, ())
            last = len(self._todo) <= len(self.held) + 1
            if len(held) >= (self.prefetch - 1 if last else self.prefetch) and held:
                return None
            piece = self._todo.pop()
            if worker:
                held.append(piece)
            return piece

    def steal(self, thief: int = 0) -> Chunk | None:
        """For a rank that take() gave nothing and that holds nothing (0: the master): a
        chunk another worker holds behind the one it evaluates (the latest handed out); that
        worker is to be told to skip it (cancels). None if there is none."""
        with self._lock:
            if self._stopped or not self.takeover or (thief and self.held[thief]):
                return None
            queued = [(piece, w) for w, pieces in self.held.items() if w != thief
                      for piece in pieces[1:]
                      if piece not in self._stolen and piece not in self._filled]
            if not queued:
                return None
            piece, worker = max(queued)
            self._stolen.add(piece)
            self._cancels.append((worker, piece))
            if thief:
                self.held[thief].append(piece)
            return piece

    def cancels(self) -> list[tuple[int, Chunk]]:
        """(worker, chunk) pairs stolen since the last call: tell each worker to skip it."""
        with self._lock:
            out, self._cancels = self._cancels, []
            return out

    def fill(self, piece: Chunk) -> bool:
        """Record that `piece`'s results are in; False if they were already (a stolen chunk
        that both evaluated): keep the first."""
        with self._lock:
            if piece in self._filled:
                return False
            self._filled.add(piece)
            return True

    def replied(self, worker: int, piece: Chunk) -> None:
        """`worker` answered for `piece` (its results, or that it skipped it)."""
        with self._lock:
            self.held[worker].remove(piece)

    def idle(self, worker: int) -> bool:
        """`worker` holds nothing and will get nothing more: it may be released."""
        with self._lock:
            return not self.held[worker] and (self._stopped or not self._todo)

    @property
    def stocked(self) -> bool:
        """Every worker holds `prefetch` chunks: each has its next one when it answers for the
        one it evaluates, so the master may be slow to take the answer in."""
        with self._lock:
            return all(len(pieces) >= self.prefetch for pieces in self.held.values())

    def stop(self) -> None:
        """Hand out nothing more (a failure); the chunks held are still answered for."""
        with self._lock:
            self._stopped = True

    @property
    def complete(self) -> bool:
        """Every chunk's results are in."""
        with self._lock:
            return len(self._filled) == self.n_chunks
