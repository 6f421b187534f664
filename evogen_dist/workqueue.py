"""Which rank evaluates which candidates of a generation: the master's bookkeeping, no MPI.

With early stop a candidate costs anything from one check interval to its full episodes, so
equal counts per rank are not equal work. Instead the P candidates are cut into chunks of
consecutive indices [lo, hi), handed out in order as ranks ask:

- every worker holds at most `prefetch` chunks (those it evaluates, one at a time or several
  at once, and the next; never more than an equal share of the population's chunks among
  the ranks), so it never waits for the master between two chunks;
- the master (rank 0) takes chunks from the same queue between its own evaluations;
- the tail: once the chunks left fit in one pass of every rank (ranks x `width`, the chunks a
  rank evaluates at once), a worker gets its next chunk only when it holds fewer than
  prefetch - 1 (for one at a time: none), so that the last chunks go to whoever finishes
  first; and a rank that still evaluates gets one only if it has not taken more chunks
  than another rank (`refused` lists the workers to offer it again). Ranks that step
  several chunks at once free their slots at once when their episodes end together (no
  candidate falls): without that rule the first to finish would take every chunk left and
  step them alone while the others wait;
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
                 takeover: bool = True, width: int = 1) -> None:
        if chunk < 1 or prefetch < 1 or width < 1:
            raise ValueError(f"chunk {chunk}, prefetch {prefetch} and width {width} must be "
                             ">= 1")
        self._todo = chunks(n, chunk)
        self._todo.reverse()  # pop() hands out the lowest indices first
        self.n_chunks = len(self._todo)
        self.prefetch = min(prefetch, -(-self.n_chunks // (workers + 1)))  # a fair share
        self.takeover = takeover
        self.width = width
        self.held: dict[int, list[Chunk]] = {w: [] for w in range(1, workers + 1)}
        self._taken = [0] * (workers + 1)  # chunks each rank took (0: the master)
        self._refused: set[int] = set()  # workers refused at the tail for taking more
        self._filled: set[Chunk] = set()
        self._stolen: set[Chunk] = set()
        self._cancels: list[tuple[int, Chunk]] = []  # (worker, chunk) to tell to skip it
        self._stopped = False
        self._lock = threading.Lock()

    def take(self, worker: int = 0, idle: bool = True) -> Chunk | None:
        """The next chunk for `worker` (0: the master, `idle` if it evaluates nothing), or
        None: none left, the worker holds `prefetch` already (prefetch - 1 at the tail), at
        the tail it still evaluates and took more chunks than another rank, or the queue is
        stopped."""
        with self._lock:
            if self._stopped or not self._todo:
                return None
            tail = self._tail()
            if worker:
                held = self.held[worker]
                if held and len(held) >= (self.prefetch - 1 if tail else self.prefetch):
                    return None
                idle = not held
            if tail and not idle and self._taken[worker] > min(
                    (n for rank, n in enumerate(self._taken) if rank != worker), default=0):
                if worker:
                    self._refused.add(worker)
                return None
            piece = self._todo.pop()
            self._taken[worker] += 1
            if worker:
                held.append(piece)
            return piece

    def _tail(self) -> bool:
        """Whether the chunks left fit in one pass of every rank (lock held)."""
        return len(self._todo) <= len(self._taken) * self.width

    def refused(self) -> list[int]:
        """Workers refused a chunk at the tail since the last call: offer them one again."""
        with self._lock:
            out = sorted(self._refused)
            self._refused.clear()
            return out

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
            self._taken[thief] += 1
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
        """Every worker holds its next chunk (one at a time: `prefetch` chunks) or, stepping
        several at once, a chunk besides the one it may answer for: each still evaluates when
        it answers, so the master may be slow to take the answer in."""
        with self._lock:
            full = self.prefetch if self.width == 1 else min(2, self.prefetch)
            return all(len(pieces) >= full for pieces in self.held.values())

    def stop(self) -> None:
        """Hand out nothing more (a failure); the chunks held are still answered for."""
        with self._lock:
            self._stopped = True

    @property
    def complete(self) -> bool:
        """Every chunk's results are in."""
        with self._lock:
            return len(self._filled) == self.n_chunks
