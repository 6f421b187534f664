"""Against what a user would pick instead on one node: pycma's EvalParallel2 vs mpirun -n 2.

Both arms solve the same problem with the same budget and cores: the defaults (quadruped,
per_joint, popsize 24, 4 s episodes) for G generations, CMA-ES from schedule.make_es
(same seed and options), our Evaluator as the cost function, 2 processes. Arm "ours" is
`mpirun -n 2 evogen-dist optimizer.max_generations=G` (it also logs every generation to its
HDF5 file, durably); arm "pycma" is bench/evalparallel_run.py: a plain ask/tell loop with
`cma.optimization_tools.EvalParallel2(fitness, number_of_processes=2)`. Runs are interleaved
ours, pycma, ours, pycma ...; both arms get one BLAS thread per process (OMP_NUM_THREADS=1
etc.), as evogen-dist sets for itself: a plain pycma script would otherwise run a 2-thread
OpenBLAS in its master, on the cores its workers use.

Same problem: the first populations must be equal bitwise, and so must every cost (then
every later population is too). Figure: median over pairs of the ratio of wall times for the
whole budget, pycma / ours (> 1: ours is faster), end to end (process start to exit, as a
user waits for it); the steady-state ratio over generations 2..G (no start-up, no first
generation, where pycma's workers build their Evaluator) is beside it.

    python bench/vs_evalparallel.py [--pairs 3] [--generations 20]
"""

from __future__ import annotations

import benchlib  # first: one BLAS/OpenMP thread, set before numpy loads

# isort: split
import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

GOAL = 1.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--pairs", type=int, default=3)
    parser.add_argument("--generations", type=int, default=20)
    parser.add_argument("--processes", type=int, default=2)
    args = parser.parse_args()
    from evogen_dist.runlog import open_run

    machine = benchlib.machine_info()
    overrides = [f"optimizer.max_generations={args.generations}"]
    script = Path(__file__).with_name("evalparallel_run.py")
    arms: dict[str, list[dict]] = {"ours": [], "pycma": []}
    with tempfile.TemporaryDirectory(prefix="evogen-bench-") as tmp:
        scratch = Path(tmp)
        for i in range(args.pairs):
            path = scratch / f"ours-{i}.h5"
            wall, _ = benchlib.run_timed(benchlib.evogen_dist_command(
                args.processes, [*overrides, f"run.path={path}"]), cwd=scratch)
            with open_run(path) as run:
                elapsed = np.asarray(run.elapsed_s)
                arms["ours"].append({"wall_s": wall, "loop_s": float(elapsed[-1]),
                                     "steady_s": float(elapsed[-1] - elapsed[0]),
                                     "genomes": np.asarray(run.genomes),
                                     "costs": np.asarray(run.costs)})
            out = scratch / f"pycma-{i}.json"
            wall, _ = benchlib.run_timed(
                [sys.executable, str(script), str(out), "--processes", str(args.processes),
                 *overrides], cwd=scratch)
            theirs = json.loads(out.read_text())
            arms["pycma"].append({"wall_s": wall, "loop_s": theirs["loop_s"],
                                  "steady_s": theirs["elapsed_s"][-1] - theirs["elapsed_s"][0],
                                  "genomes": np.array(theirs["genomes"]),
                                  "costs": np.array(theirs["costs"])})
            print(f"pair {i + 1}: ours {arms['ours'][-1]['wall_s']:.1f} s, pycma "
                  f"{arms['pycma'][-1]['wall_s']:.1f} s end to end", file=sys.stderr)

    ours0, theirs0 = arms["ours"][0], arms["pycma"][0]
    same_first = bool(np.array_equal(ours0["genomes"][0], theirs0["genomes"][0]))
    same_all_costs = bool(np.array_equal(ours0["costs"], theirs0["costs"]))
    same_all_genomes = bool(np.array_equal(ours0["genomes"], theirs0["genomes"]))
    for runs in arms.values():
        for r in runs:
            del r["genomes"], r["costs"]
    e2e = benchlib.paired_ratio([r["wall_s"] for r in arms["pycma"]],
                                [r["wall_s"] for r in arms["ours"]])
    steady = benchlib.paired_ratio([r["steady_s"] for r in arms["pycma"]],
                                   [r["steady_s"] for r in arms["ours"]])
    value = e2e["median"]
    figures = [benchlib.figure(
        "ours vs pycma EvalParallel2, same budget, 2 processes", value,
        unit="x (pycma wall time / ours)", goal=f">= {GOAL}", met=value >= GOAL,
        how=(f"defaults, {args.generations} generations of 24, {args.pairs} interleaved pairs, "
             f"end to end; steady state (generations 2..{args.generations}): "
             f"{steady['median']:.2f}x; same first population: {same_first}, same costs "
             f"throughout: {same_all_costs}"))]
    details = {"overrides": overrides, "processes": args.processes, "pairs": args.pairs,
               "arms": arms, "ratio_end_to_end": e2e, "ratio_steady_state": steady,
               "same_first_population": same_first, "same_costs_all_generations":
               same_all_costs, "same_populations_all_generations": same_all_genomes,
               "method": benchlib.method(__doc__)}
    benchlib.finish("vs_evalparallel", "Against pycma EvalParallel2", machine,
                                 figures, details)


if __name__ == "__main__":
    main()
