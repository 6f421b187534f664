"""The master's work queue (evogen_dist/workqueue.py), without MPI: who gets which chunk."""

from __future__ import annotations

import heapq
import random

import numpy as np
import pytest

from evogen_dist.workqueue import WorkQueue


def test_chunks_cover_the_population_in_order():
    queue = WorkQueue(7, 3, workers=1)
    assert [queue.take(), queue.take(), queue.take(), queue.take()] == \
        [(0, 3), (3, 6), (6, 7), None]


def test_a_worker_holds_two_chunks_and_only_one_near_the_end():
    queue = WorkQueue(8, 1, workers=2)
    assert [queue.take(1), queue.take(1), queue.take(1)] == [(0, 1), (1, 2), None]
    assert [queue.take(2), queue.take(2)] == [(2, 3), (3, 4)]
    queue.replied(1, (0, 1))
    assert queue.take(1) == (4, 5)  # 4 left > 3 ranks: prefetch
    assert queue.take(0) == (5, 6)
    queue.replied(1, (1, 2))
    assert queue.take(1) is None  # 2 left <= 3 ranks: only a worker that holds nothing
    queue.replied(1, (4, 5))
    assert queue.take(1) == (6, 7)


def test_a_worker_with_a_deeper_prefetch_holds_one_fewer_near_the_end():
    """A worker that evaluates several chunks at once (a CandidateStream stepping 3, prefetch
    4) holds up to 4; once the chunks left fit in one pass of both ranks, up to 3, the ones
    it steps."""
    queue = WorkQueue(12, 1, workers=1, prefetch=4, width=3)
    assert [queue.take(1) for _ in range(5)] == [(0, 1), (1, 2), (2, 3), (3, 4), None]
    assert [queue.take(0) for _ in range(4)] == [(4, 5), (5, 6), (6, 7), (7, 8)]
    queue.replied(1, (0, 1))
    assert queue.take(1) is None  # 4 left <= 2 ranks x 3, and it holds 3
    queue.replied(1, (1, 2))
    assert queue.take(1) == (8, 9)


def test_ranks_whose_episodes_end_together_share_the_tail():
    """Two ranks that step 4 candidates at once (prefetch 5) and free their slots at the
    same tick (no candidate falls): the worker answers first, yet the 16 candidates split
    8 and 8 instead of the worker taking every chunk left."""
    queue = WorkQueue(16, 1, workers=1, prefetch=5, width=4)
    first = [queue.take(1) for _ in range(6)]
    assert first[:5] == [(k, k + 1) for k in range(5)] and first[5] is None
    assert [queue.take(0, idle=k == 0) for k in range(4)] == [(k, k + 1) for k in range(5, 9)]
    for piece in first[:4]:  # 7 left, the tail; the worker's first 4 end, its fifth steps on
        queue.replied(1, piece)
        assert queue.take(1) is None  # it took 5, the master 4
    assert queue.refused() == [1] and queue.refused() == []
    taken = {0: 4, 1: 5}
    for rank in (0, 1, 0, 1):  # each takes until it is ahead, then waits for the other
        while queue.take(rank, idle=False) is not None:
            taken[rank] += 1
    assert queue.take(0) is None and taken == {0: 8, 1: 8}


def test_a_rank_ahead_is_refused_at_the_tail_unless_idle():
    queue = WorkQueue(6, 1, workers=1, prefetch=3, width=2)
    assert [queue.take(1), queue.take(1), queue.take(1)] == [(0, 1), (1, 2), None]
    assert [queue.take(0, idle=False) for _ in range(3)] == [(2, 3), (3, 4), (4, 5)]
    assert queue.take(0, idle=False) is None  # 3 taken against the worker's 2
    assert queue.take(0, idle=True) == (5, 6)  # but it has nothing to evaluate


def test_the_master_steals_a_queued_chunk_and_the_first_result_is_kept():
    queue = WorkQueue(5, 1, workers=1)
    assert [queue.take(1), queue.take(1), queue.take(0), queue.take(0), queue.take(0)] == \
        [(0, 1), (1, 2), (2, 3), (3, 4), (4, 5)]
    assert queue.take(0) is None
    assert queue.steal() == (1, 2)  # behind the one the worker evaluates
    assert queue.steal() is None and queue.cancels() == [(1, (1, 2))] and queue.cancels() == []
    assert queue.fill((1, 2)) and not queue.fill((1, 2))
    assert not queue.idle(1)
    queue.replied(1, (0, 1))
    queue.replied(1, (1, 2))  # it skipped it, or evaluated it too
    assert queue.idle(1)


def test_a_stopped_queue_hands_out_nothing():
    queue = WorkQueue(6, 1, workers=1)
    queue.take(1)
    queue.stop()
    assert queue.take(0) is None and queue.take(1) is None and queue.steal() is None
    assert not queue.idle(1)  # it still answers for the chunk it holds
    queue.replied(1, (0, 1))
    assert queue.idle(1)


def test_bad_chunk_is_refused():
    with pytest.raises(ValueError, match="chunk 0"):
        WorkQueue(6, 0, workers=1)


def test_a_worker_that_ran_out_takes_over_another_ones_queued_chunk():
    queue = WorkQueue(6, 1, workers=2)
    assert [queue.take(1), queue.take(1), queue.take(2), queue.take(0), queue.take(0),
            queue.take(0), queue.take(0)] == [(0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (5, 6),
                                              None]
    assert queue.steal(2) is None  # it holds a chunk still
    queue.replied(2, (2, 3))
    assert queue.steal(2) == (1, 2) and queue.held[2] == [(1, 2)]
    assert queue.cancels() == [(1, (1, 2))] and queue.steal(0) is None


def simulate(durations: list[float], workers: int, latency: float) -> tuple[float, float]:
    """Event simulation of one generation through WorkQueue, driven as cluster.py drives it:
    the master evaluates in its own thread; a worker evaluates the chunks it holds in order,
    and a chunk handed to a worker that holds none reaches it `latency` s later. Returns the
    ranks' finishing times (s) and their busy times (s)."""
    queue = WorkQueue(len(durations), 1, workers)
    ranks = range(workers + 1)
    waiting: dict[int, list[tuple[int, int]]] = {r: [] for r in ranks}  # held, not started
    busy = {r: 0.0 for r in ranks}
    finish = {r: 0.0 for r in ranks}
    events: list[tuple[float, int, tuple[int, int]]] = []

    def begin(rank: int, now: float) -> None:
        piece = waiting[rank].pop(0)
        busy[rank] += durations[piece[0]]
        heapq.heappush(events, (now + durations[piece[0]], rank, piece))

    def give(rank: int, now: float, running: bool) -> None:
        was_empty = not waiting[rank] and not running
        while (rank or was_empty) and (piece := queue.take(rank)) is not None:
            waiting[rank].append(piece)
            was_empty = was_empty and rank  # the master takes one at a time
        if not waiting[rank] and not running and (piece := queue.steal(rank)) is not None:
            waiting[rank].append(piece)
        for victim, piece in queue.cancels():
            if piece in waiting[victim]:  # not started: skipped
                waiting[victim].remove(piece)
                if victim:
                    queue.replied(victim, piece)
        if waiting[rank] and not running:
            begin(rank, now + (latency if rank and was_empty else 0.0))

    for rank in (*ranks[1:], 0):
        give(rank, 0.0, running=False)
    while events:
        now, rank, piece = heapq.heappop(events)
        finish[rank] = now
        queue.fill(piece)
        if rank:
            queue.replied(rank, piece)
        if waiting[rank]:
            begin(rank, now)
            give(rank, now, running=True)
        else:
            give(rank, now, running=False)
    assert queue.complete
    return finish, busy


@pytest.mark.parametrize("workers", [1, 2, 7])
def test_no_rank_starts_a_chunk_after_another_ran_out(workers):
    """Early stop: a candidate costs from 1 to 24 check intervals. Whatever the draw, the
    last rank ends within one candidate (plus an answer's latency) of the first to run out,
    nothing is evaluated twice, and over the draws the idle time is a fraction of what equal
    counts per rank (contiguous shares, the static split) leave."""
    rng = random.Random(workers)
    ours, static = [], []
    for _ in range(50):
        durations = [rng.choice([1.0, 2.0, 3.0, 24.0]) * 0.02 for _ in range(24)]
        finish, busy = simulate(durations, workers, latency=0.001)
        assert max(finish.values()) - min(finish.values()) <= max(durations) + 0.001 + 1e-9
        assert sum(busy.values()) == pytest.approx(sum(durations))
        ours.append(max(busy.values()) - sum(busy.values()) / len(busy))
        shares = [sum(part) for part in np.array_split(durations, workers + 1)]
        static.append(max(shares) - sum(shares) / len(shares))
    assert sum(ours) < 0.5 * sum(static)


def test_the_queue_is_stocked_while_every_worker_holds_its_next_chunk():
    queue = WorkQueue(12, 1, workers=2)
    assert not queue.stocked
    queue.take(1), queue.take(1), queue.take(2)
    assert not queue.stocked  # worker 2 holds only the one it evaluates
    queue.take(2)
    assert queue.stocked
    queue.replied(1, (0, 1))
    assert not queue.stocked
