"""Dispatch overhead: the driver's per-generation MPI traffic with an evaluator that costs nothing.

Run under mpirun (bench/parallel.py does): every rank builds evogen_dist.cluster.Cluster, and
rank 0 drives many generations exactly as driver.Master.evaluate does, the control broadcast
("evaluate", generation, P, chunk) followed by Cluster.evaluate (the (P, D) genomes sent to
every rank, the work queue's chunks of one candidate handed out and answered, each worker
released; rank 0's own thread evaluating its share), with an evaluator that returns zeros,
at once or after sleeping --eval-ms per candidate (so that the workers get their share;
asleep, it leaves the core to the master's dispatch).
Rank 0 times every generation and writes their mean, median and percentiles (seconds), how
many candidates per generation the workers evaluated, and the time per generation its MPI
thread worked rather than waited (Cluster.dispatch_busy_s), to the JSON file given.

    mpirun -n 4 python bench/dispatch_worker.py OUT.json [--popsize 24] [--genes 37]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from numpy.typing import NDArray

from evogen_dist.cluster import Cluster
from evogen_dist.cost import TERM_NAMES
from evogen_dist.evaluate import Evaluation


def zero_evaluator(genomes: NDArray, seconds: float = 0.0) -> Evaluation:
    """Zeros for genomes (n, D), after `seconds` x n asleep (a stand-in evaluation that leaves
    the core to the master's dispatch)."""
    n = len(genomes)
    if seconds:
        time.sleep(seconds * n)
    return Evaluation(costs=np.zeros(n), terms=np.zeros((n, len(TERM_NAMES))),
                      diverged=np.zeros(n, bool), fell=np.zeros(n, bool),
                      distance=np.zeros(n), eval_time_s=np.zeros(n))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("out")
    parser.add_argument("--popsize", type=int, default=24)
    parser.add_argument("--genes", type=int, default=37)
    parser.add_argument("--blocks", type=int, default=15)
    parser.add_argument("--block-generations", type=int, default=100)
    parser.add_argument("--eval-ms", type=float, default=0.0,
                        help="each candidate's evaluation sleeps this long")
    args = parser.parse_args()
    cluster = Cluster()

    def evaluate(genomes: NDArray) -> Evaluation:
        return zero_evaluator(genomes, args.eval_ms / 1e3)

    p, d, k = args.popsize, args.genes, len(TERM_NAMES)
    if not cluster.is_master:
        while True:
            message = cluster.broadcast()
            if message[0] != "evaluate":
                return
            cluster.evaluate(evaluate, None, message[1] + 1, message[2], d, k,
                             chunk=message[3])
    rng = np.random.default_rng(0)
    genomes = rng.random((p, d))
    generation = 0

    def one() -> int:
        """One generation; returns how many candidates the workers evaluated."""
        nonlocal generation
        cluster.broadcast(("evaluate", generation, p, 1))
        gathered = cluster.evaluate(evaluate, genomes, generation + 1, p, d, k, chunk=1)
        if gathered is None or len(gathered.evaluation.costs) != p:
            raise RuntimeError("dispatch: the master got no results")
        generation += 1
        return int(np.count_nonzero(gathered.rank))

    for _ in range(20):  # warm-up
        one()
    cluster.dispatch_busy_s = 0.0
    blocks, each, to_workers = [], [], []
    for _ in range(args.blocks):
        start = time.perf_counter()
        for _ in range(args.block_generations):
            t = time.perf_counter()
            to_workers.append(one())
            each.append(time.perf_counter() - t)
        blocks.append((time.perf_counter() - start) / args.block_generations)
    cluster.broadcast(("stop",))
    each_s = np.array(each)
    with open(args.out, "w") as f:
        json.dump({"ranks": cluster.size, "popsize": p, "genes": d, "terms": k,
                   "generations": len(each),
                   "seconds_per_generation_blocks": blocks,
                   "seconds_per_generation_mean": float(each_s.mean()),
                   "seconds_per_generation_median": float(np.median(each_s)),
                   "seconds_per_generation_p10": float(np.percentile(each_s, 10)),
                   "seconds_per_generation_p90": float(np.percentile(each_s, 90)),
                   "worker_candidates_per_generation": float(np.mean(to_workers)),
                   "eval_s": args.eval_ms / 1e3,
                   "dispatch_busy_s_per_generation": cluster.dispatch_busy_s / len(each),
                   "mpi": cluster.library_version()}, f, indent=2)


if __name__ == "__main__":
    main()
