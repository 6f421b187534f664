"""Dispatch overhead: the driver's per-generation MPI traffic with an evaluator that costs nothing.

Run under mpirun (bench/parallel.py does): every rank builds evogen_dist.cluster.Cluster, and
rank 0 drives many generations exactly as driver.Master.evaluate does, the control broadcast
("evaluate", generation, P) followed by Cluster.evaluate (Scatterv of the (P, D) genomes, the
error check gather, Gatherv of the result rows), with an evaluator that returns zeros at once.
Rank 0 times every generation and writes their mean, median and percentiles (seconds)
to the JSON file given.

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


def zero_evaluator(genomes: NDArray) -> Evaluation:
    n = len(genomes)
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
    args = parser.parse_args()
    cluster = Cluster()
    p, d, k = args.popsize, args.genes, len(TERM_NAMES)
    if not cluster.is_master:
        while True:
            message = cluster.broadcast()
            if message[0] != "evaluate":
                return
            cluster.evaluate(zero_evaluator, None, message[1] + 1, message[2], d, k)
    rng = np.random.default_rng(0)
    genomes = rng.random((p, d))
    generation = 0

    def one() -> None:
        nonlocal generation
        cluster.broadcast(("evaluate", generation, p))
        gathered = cluster.evaluate(zero_evaluator, genomes, generation + 1, p, d, k)
        if gathered is None or len(gathered.evaluation.costs) != p:
            raise RuntimeError("dispatch: the master got no results")
        generation += 1

    for _ in range(20):  # warm-up
        one()
    blocks, each = [], []
    for _ in range(args.blocks):
        start = time.perf_counter()
        for _ in range(args.block_generations):
            t = time.perf_counter()
            one()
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
                   "mpi": cluster.library_version()}, f, indent=2)


if __name__ == "__main__":
    main()
