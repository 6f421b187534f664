"""What a user would write instead of evogen-dist on one node: pycma + EvalParallel2.

The same problem as `evogen-dist OVERRIDES`: the config composed from conf/ with the same
overrides, CMA-ES made by schedule.make_es (same seed, popsize, bounds, options),
and as cost function our Evaluator on one genome, built once per worker process on its first
call. `cma.optimization_tools.EvalParallel2` (a multiprocessing Pool, one apply_async per
candidate) evaluates each population. No run file is written. Writes the populations, costs
and the time since the loop's start after each generation to OUT.json.

    python bench/evalparallel_run.py OUT.json --processes 2 [OVERRIDES ...]
"""

from __future__ import annotations

import benchlib  # first: one BLAS/OpenMP thread, set before numpy loads

# isort: split
import argparse
import json
import time

import numpy as np

_EVALUATOR = None
_OVERRIDES: list[str] = []


def fitness(x: np.ndarray) -> float:
    """Cost of one genome (D,), with this process's Evaluator."""
    global _EVALUATOR
    if _EVALUATOR is None:
        _EVALUATOR = benchlib.evaluator(*_OVERRIDES)
    return float(_EVALUATOR.evaluate(np.asarray(x)[None]).costs[0])


def main() -> None:
    global _OVERRIDES
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("out")
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("overrides", nargs="*")
    args = parser.parse_intermixed_args()
    _OVERRIDES = list(args.overrides)  # inherited by the forked workers

    from cma.optimization_tools import EvalParallel2

    from evogen_dist.creatures import build_creature
    from evogen_dist.schedule import make_es
    from evogen_dist.sharing import build_genome_map

    cfg = benchlib.compose_config(*_OVERRIDES)
    creature = build_creature(cfg.creature, timestep=cfg.sim.timestep)
    es = make_es(cfg, build_genome_map(creature, cfg.sharing), 0)
    genomes, costs, elapsed = [], [], []
    start = time.perf_counter()
    with EvalParallel2(fitness, number_of_processes=args.processes) as eval_all:
        for _ in range(cfg.optimizer.max_generations):
            asked = es.ask()
            f = eval_all(asked)
            es.tell(asked, f)
            genomes.append(np.array(asked).tolist())
            costs.append(list(f))
            elapsed.append(time.perf_counter() - start)
    loop_s = time.perf_counter() - start
    with open(args.out, "w") as out:
        json.dump({"loop_s": loop_s, "elapsed_s": elapsed, "genomes": genomes, "costs": costs,
                   "processes": args.processes}, out)


if __name__ == "__main__":
    main()
