"""Against what a user would pick instead on one node: pycma's EvalParallel2 vs mpirun -n 2.

Both arms solve the same problem with the same budget and cores: the defaults (quadruped,
per_joint, popsize 24, 4 s episodes) for G generations, CMA-ES on the driver's schedule
(schedule.make_es, same seed and options, per_joint's prior switch at the same generation),
our Evaluator as the cost function, 2 evaluating processes. Arm "ours" is
`mpirun -n 2 evogen-dist optimizer.max_generations=G validation.candidates=0` (it also logs
every generation to its HDF5 file, durably; the gait's 60 s validation, which the other arm
has no counterpart of, is off); arm "pycma" is bench/evalparallel_run.py: a plain ask/tell
loop with `cma.optimization_tools.EvalParallel2(fitness, number_of_processes=2)` (two pool
workers; its master waits). Runs are interleaved
ours, pycma, ours, pycma ...; both arms get one BLAS thread per process (OMP_NUM_THREADS=1
etc.), as evogen-dist sets for itself: a plain pycma script would otherwise run a 2-thread
OpenBLAS in its master, on the cores its workers use.

Same problem: the first populations must be equal bitwise, and so must every cost and every
population of every pair (checked; the benchmark stops otherwise). Figures: median over
pairs of the ratio of wall times, pycma / ours (> 1: ours is faster), end to end (process
start to exit, as a user waits for it) and in the steady state, generations 2..G (no
start-up, no first generation, where pycma's workers build their Evaluator).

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

GOAL = 1.1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--pairs", type=int, default=3)
    parser.add_argument("--generations", type=int, default=20)
    parser.add_argument("--processes", type=int, default=2)
    args = parser.parse_args()
    from evogen_dist.runlog import open_run

    machine = benchlib.machine_info()
    overrides = [f"optimizer.max_generations={args.generations}"]
    ours_only = ["validation.candidates=0"]
    script = Path(__file__).with_name("evalparallel_run.py")
    arms: dict[str, list[dict]] = {"ours": [], "pycma": []}
    with tempfile.TemporaryDirectory(prefix="evogen-bench-") as tmp:
        scratch = Path(tmp)
        for i in range(args.pairs):
            path = scratch / f"ours-{i}.h5"
            wall, _ = benchlib.run_timed(benchlib.evogen_dist_command(
                args.processes, [*overrides, *ours_only, f"run.path={path}"]), cwd=scratch)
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

    pairs = list(zip(arms["ours"], arms["pycma"], strict=True))
    same_first = all(np.array_equal(a["genomes"][0], b["genomes"][0]) for a, b in pairs)
    same_all_costs = all(np.array_equal(a["costs"], b["costs"]) for a, b in pairs)
    same_all_genomes = all(np.array_equal(a["genomes"], b["genomes"]) for a, b in pairs)
    print(f"same first population: {same_first}, same costs throughout: {same_all_costs}, "
          f"same populations throughout: {same_all_genomes}", file=sys.stderr)
    if not (same_first and same_all_costs and same_all_genomes):
        raise SystemExit("the two arms did not solve the same problem: no figure")
    for runs in arms.values():
        for r in runs:
            del r["genomes"], r["costs"]
    e2e = benchlib.paired_ratio([r["wall_s"] for r in arms["pycma"]],
                                [r["wall_s"] for r in arms["ours"]])
    steady = benchlib.paired_ratio([r["steady_s"] for r in arms["pycma"]],
                                   [r["steady_s"] for r in arms["ours"]])
    same = (f"same first population: {same_first}, same costs and populations throughout: "
            f"{same_all_costs}")
    figures = [
        benchlib.figure(
            "ours vs pycma EvalParallel2, like for like, 2 processes, end to end",
            e2e["median"], unit="x (pycma wall time / ours)", at_least=GOAL,
            how=(f"defaults, {args.generations} generations of 24, {args.pairs} interleaved "
                 f"pairs, process start to exit (ours: mpirun, Hydra, the run file; "
                 f"validation.candidates=0); {same}")),
        benchlib.figure(
            "ours vs pycma EvalParallel2, like for like, 2 processes, steady state",
            steady["median"], unit="x (pycma wall time / ours)", at_least=GOAL,
            how=(f"the same runs, generations 2..{args.generations} (ours: the run file's "
                 "elapsed_s; pycma: its loop's clock)")),
    ]
    details = {"overrides": overrides, "ours_only": ours_only, "processes": args.processes,
               "pairs": args.pairs,
               "arms": arms, "ratio_end_to_end": e2e, "ratio_steady_state": steady,
               "same_first_population": same_first, "same_costs_all_generations":
               same_all_costs, "same_populations_all_generations": same_all_genomes,
               "method": benchlib.method(__doc__)}
    benchlib.finish("vs_evalparallel", "Against pycma EvalParallel2", machine,
                                 figures, details)


if __name__ == "__main__":
    main()
