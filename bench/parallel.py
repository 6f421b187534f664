"""Parallel: evals/s of real `mpirun -n 1` vs `-n 2` runs, the master's share, dispatch overhead.

1. Scaling. Real runs of `evogen-dist` at the defaults with optimizer.max_generations=20,
   interleaved n1, n2, n1, n2 ... (each in a scratch directory), pair i at the i-th of
   `--seeds` (0, 11, 12: the defaults' seed and two that nothing was tuned on). Both runs of
   a pair run the same populations (checked: the logged costs are bitwise equal). Evals/s
   counts the generation loop, the run file's elapsed_s at the last generation (start-up,
   Hydra, imports and model compilation excluded; the end-to-end figure, from the process's
   wall time, is in the JSON). Figure: efficiency = median over pairs of (evals/s at n2 /
   evals/s at n1) / 2.

   Beside it, the machine's own ceiling: two independent single-process evaluators (no MPI)
   at once vs one, measured after each pair, and a candidate's mean evaluation time at n2
   vs n1 (two busy vCPUs of a shared VM need not give twice the throughput of one).

2. Master's share, from the -n 2 run files: per generation, period = the step between
   consecutive elapsed_s entries (ask, hand out, evaluate, take in, tell, log); the busiest
   rank's summed eval_time_s is the critical path of the evaluation itself; the remainder is
   serial work no rank evaluates in: the master's ask/tell, what of the HDF5 commit the next
   generation does not hide, and the MPI traffic. Master share = sum(remainder) /
   sum(period). Load imbalance (busiest rank minus the mean rank, over the period) is idle
   time of the other ranks, not the master's; with early stop on (the default).

3. Dispatch. bench/dispatch_worker.py under mpirun -n 1 2 3 4 6 8 (oversubscribed beyond 2
   on this machine) drives Cluster.evaluate as the driver does (control broadcast, sends of
   the genomes, the work queue's chunks handed out and answered, the workers released):
   (a) popsize 24 with an evaluator that returns zeros at once; (b) one candidate per rank
   (popsize N) with an evaluator that sleeps 20 ms, so that every worker gets its candidate
   and the master's dispatch has the core: D(N) = the generation's median time beyond the
   20 ms, and the CPU time the master's MPI thread spent handing out
   (Cluster.dispatch_busy_s).

4. The master's own work per generation, as a function of popsize P: the driver's ask ->
   tell -> RunWriter.append in one process on the real Master, with random costs (no
   evaluation). As the driver makes it, the append (wait=False) and the progress line come
   once the next generation is handed out, while the ranks evaluate, so only ask and tell
   count (the append is timed, after a 50 ms pause that stands for the evaluation, and
   reported beside); for comparison, a durable append on the master's path (wait=True, as
   before the writer thread) counts with them.

From 3 and 4, on paper: with one candidate per rank (P = N) and synchronous generations,
a generation takes t_eval + S(P) + D(N); N ranks are kept >= 90 % busy while
S(N) + D(N) <= t_eval / 9 (for N < 24, P = 24 and ceil(24 / N) candidates per rank). S is
fitted linear in P (4: CMA-ES in CPU time, the append in wall time); D is modelled from the
uncontended one-candidate-per-rank medians (3b) two ways: linear, D(1) + (D(2) - D(1))
(N - 1), every extra rank costing what the first worker did (its generation's thread, its
polling latency: conservative); and D(2) + b (N - 2), every further rank costing the
master's measured dispatch work for one worker, b = its CPU time at -n 2 (the master answers
the workers one after the other, so linear; the polling latency paid once). The
oversubscribed medians (3b) measure the scheduler, not MPI, and give a pessimistic bound.

    python bench/parallel.py [--pairs 3] [--seeds 0,11,12] [--generations 20]
"""

from __future__ import annotations

import benchlib  # first: one BLAS/OpenMP thread, set before numpy loads

# isort: split
import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

CEILING_GOAL = 0.97  # of the machine's own 2-process ceiling
MASTER_SHARE_GOAL = 0.01
IMBALANCE_GOAL = 0.02
RANKS_GOAL = 64  # kept >= 90 % busy at 0.05 s per candidate, on paper
SLEEP_EVAL_S = 0.02  # 3b's stand-in evaluation
PAUSE_S = 0.05  # 4's stand-in for the next generation's evaluation
DISPATCH_RANKS = (1, 2, 3, 4, 6, 8)
EVAL_TIMES_S = (0.05, 0.1, 1.0)
POPSIZES = (24, 96, 384, 1536)


# -- 1 and 2: real runs ------------------------------------------------------------------------

def run_metrics(path: Path) -> dict:
    from evogen_dist.runlog import open_run

    with open_run(path) as run:
        elapsed = np.asarray(run.elapsed_s)
        period = np.diff(np.concatenate([[0.0], elapsed]))
        eval_time, rank = np.asarray(run.eval_time_s), np.asarray(run.rank)
        n_ranks = run.header.n_ranks
        per_rank = np.stack([np.where(rank == r, eval_time, 0.0).sum(axis=1)
                             for r in range(n_ranks)], axis=1)  # (G, ranks)
        busiest = per_rank.max(axis=1)
        serial = period - busiest
        imbalance = busiest - per_rank.mean(axis=1)
        return {
            "ranks": n_ranks, "generations": run.n_generations,
            "evaluations": int(run.costs.size), "loop_s": float(elapsed[-1]),
            "evals_per_s": float(run.costs.size / elapsed[-1]),
            "mean_eval_time_s": float(eval_time.mean()),
            "master_share": float(serial.sum() / period.sum()),
            "imbalance_share": float(imbalance.sum() / period.sum()),
            "serial_s_per_generation": serial.tolist(),
            "period_s": period.tolist(),
            "costs": np.asarray(run.costs),
        }


def scaling(pairs: int, seeds: list[int], generations: int, scratch: Path,
            ceiling_seconds: float) -> dict:
    overrides = [f"optimizer.max_generations={generations}"]
    runs: dict[int, list[dict]] = {1: [], 2: []}
    ceiling: list[dict] = []
    for i in range(pairs):
        seed = seeds[i % len(seeds)]
        for n in (1, 2):
            path = scratch / f"scaling-n{n}-{i}.h5"
            wall, _ = benchlib.run_timed(benchlib.evogen_dist_command(
                n, [*overrides, f"seed={seed}", f"run.path={path}"]), cwd=scratch)
            m = run_metrics(path)
            m["seed"] = seed
            m["process_wall_s"] = wall
            m["end_to_end_evals_per_s"] = m["evaluations"] / wall
            runs[n].append(m)
            print(f"  seed {seed} -n {n}: {m['evals_per_s']:.1f} evals/s in the loop, "
                  f"{m['end_to_end_evals_per_s']:.1f} end to end; master share "
                  f"{m['master_share']:.1%}, imbalance {m['imbalance_share']:.1%}",
                  file=sys.stderr)
        print("  the machine's ceiling:", file=sys.stderr)
        ceiling.append(hardware_ceiling(1, ceiling_seconds))
    same = all(np.array_equal(a["costs"], b["costs"])
               for a, b in zip(runs[1], runs[2], strict=True))
    for ms in runs.values():
        for m in ms:
            del m["costs"]
    loop = benchlib.paired_ratio([m["evals_per_s"] for m in runs[2]],
                                 [m["evals_per_s"] for m in runs[1]])
    e2e = benchlib.paired_ratio([m["end_to_end_evals_per_s"] for m in runs[2]],
                                [m["end_to_end_evals_per_s"] for m in runs[1]])
    pair_speedups = [b["evals_per_s"] / a["evals_per_s"]
                     for a, b in zip(runs[1], runs[2], strict=True)]
    ceilings = [c["ratio"]["median"] for c in ceiling]
    return {"runs": runs, "same_costs_n1_n2": same, "speedup_loop": loop,
            "ceiling_per_pair": ceiling, "ceiling_ratio": benchlib.median(ceilings),
            "relative_to_ceiling": benchlib.median([s / c for s, c in
                                                    zip(pair_speedups, ceilings, strict=True)]),
            "speedup_end_to_end": e2e, "overrides": overrides,
            "seeds": [seeds[i % len(seeds)] for i in range(pairs)],
            "master_share_n2": benchlib.median([m["master_share"] for m in runs[2]]),
            "imbalance_share_n2": benchlib.median([m["imbalance_share"] for m in runs[2]]),
            "master_share_n1": benchlib.median([m["master_share"] for m in runs[1]])}


# -- the machine's own ceiling -----------------------------------------------------------------

def cpu_worker(start_at: float, seconds: float) -> None:
    """Evaluate the first default population over and over from wall-clock time `start_at`
    for `seconds`; print {"evals", "seconds"} as JSON. No MPI: independent processes."""
    from evogen_dist.schedule import make_es

    ev = benchlib.evaluator()
    population = np.array(make_es(ev.cfg, ev.genome_map, 0).ask())
    while time.time() < start_at:
        time.sleep(0.005)
    evals, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for genome in population:
            ev.evaluate(genome[None])
            evals += 1
    print(json.dumps({"evals": evals, "seconds": time.perf_counter() - start}))


def hardware_ceiling(rounds: int, seconds: float = 4.0) -> dict:
    """Throughput of 2 independent single-process evaluators at once over that of 1, rounds
    interleaved 1, 2, 1, 2: what any 2-process scheme can get from this machine."""
    import subprocess

    rates: dict[int, list[float]] = {1: [], 2: []}
    for _ in range(rounds):
        for copies in (1, 2):
            start_at = time.time() + 4.0  # after every copy has built its Evaluator
            procs = [subprocess.Popen([sys.executable, __file__, "--cpu-worker",
                                       repr(start_at), repr(seconds)],
                                      stdout=subprocess.PIPE, text=True,
                                      env={**os.environ, **benchlib.SINGLE_THREAD})
                     for _ in range(copies)]
            outs = [json.loads(p.communicate(timeout=120)[0]) for p in procs]
            rates[copies].append(sum(o["evals"] / o["seconds"] for o in outs))
    ratio = benchlib.paired_ratio(rates[2], rates[1])
    print(f"  2 independent copies vs 1: {ratio['median']:.2f}x throughput", file=sys.stderr)
    return {"evals_per_s": rates, "ratio": ratio, "seconds": seconds}


# -- 3: dispatch -------------------------------------------------------------------------------

def dispatch(scratch: Path, rounds: int) -> dict:
    """3: per rank count n, (a) popsize 24, zero-cost; (b) popsize n, SLEEP_EVAL_S each."""
    worker = Path(__file__).with_name("dispatch_worker.py")
    cases = {"zero_cost_p24": ["--popsize", "24"],
             "one_per_rank": ["--eval-ms", f"{SLEEP_EVAL_S * 1e3:g}"]}
    samples: dict[tuple[str, int], list[dict]] = {(c, n): [] for c in cases
                                                   for n in DISPATCH_RANKS}
    for _ in range(rounds):
        for n in DISPATCH_RANKS:
            for case, extra in cases.items():
                out = scratch / f"dispatch-{case}-{n}.json"
                if case == "one_per_rank":
                    extra = [*extra, "--popsize", str(n), "--block-generations", "20"]
                else:
                    extra = [*extra, "--block-generations", "60"]
                benchlib.run_timed(benchlib.mpirun(n, [sys.executable, str(worker), str(out),
                                                       "--blocks", "4", *extra]), cwd=scratch)
                samples[case, n].append(json.loads(out.read_text()))
    result: dict[str, dict[int, dict]] = {c: {} for c in cases}
    for (case, n), s in samples.items():
        r = {key: benchlib.median([x[key] for x in s]) for key in
             ("seconds_per_generation_median", "seconds_per_generation_mean",
              "seconds_per_generation_p10", "seconds_per_generation_p90",
              "dispatch_busy_s_per_generation", "worker_candidates_per_generation")}
        r["popsize"] = s[0]["popsize"]
        if case == "one_per_rank":
            r["overhead_s"] = max(r["seconds_per_generation_median"] - SLEEP_EVAL_S, 0.0)
        result[case][n] = r
        print(f"  dispatch {case} -n {n}: median "
              f"{r['seconds_per_generation_median'] * 1e6:.0f} us/generation, master's MPI "
              f"work {r['dispatch_busy_s_per_generation'] * 1e6:.0f} us CPU", file=sys.stderr)
    return result


# -- 4: the master's own work ------------------------------------------------------------------

class _NoCluster:
    """What Master.header needs of a Cluster, for a master that evaluates nothing."""

    size = 1
    hosts = ("localhost",)

    @staticmethod
    def library_version() -> str:
        return "none"


def master_work(scratch: Path, *, overlapped: bool, generations: int = 12
                ) -> dict[int, dict[str, float]]:
    """Median seconds per generation of the master's own work on the generations' path, per
    popsize: CMA-ES ask + tell, and RunWriter.append (durable; the best so far is derived from
    the rows, so every append writes the same) only `on_path` (wait=True); overlapped as the
    driver makes it, the append (wait=False, PAUSE_S after it for the next generation's
    evaluation) runs while the ranks evaluate: timed, not counted."""
    from evogen_dist.driver import Master
    from evogen_dist.stopping import StopRequest
    from evogen_dist.schedule import make_es
    from evogen_dist.runlog import Generation, RunWriter

    result = {}
    for p in POPSIZES:
        cfg = benchlib.compose_config(f"optimizer.popsize={p}")
        master = Master(cfg, _NoCluster(), StopRequest(), "bench")
        es = make_es(cfg, master.evaluator.genome_map, 0)
        rng = np.random.default_rng(p)
        path = scratch / f"master-{p}.h5"
        writer = RunWriter.create(path, master.header(), overwrite=True)
        t: dict[str, list[float]] = {k: [] for k in ("cma", "cma_cpu", "append", "total")}
        started = time.perf_counter()
        for g in range(generations + 2):
            t0, c0 = time.perf_counter(), time.thread_time()
            asked = es.ask()
            x = np.array(asked)
            costs = rng.random(p) + (10.0 if g % 4 else 1.0 / (g + 1))
            es.tell(asked, costs.tolist())
            t1, c1 = time.perf_counter(), time.thread_time()
            writer.append(Generation(
                genomes=x, costs=costs, terms=np.zeros((p, master.n_terms)),
                diverged=np.zeros(p, bool), fell=np.zeros(p, bool), distance=np.zeros(p),
                eval_time_s=np.zeros(p), rank=np.zeros(p, np.int32),
                mean=np.asarray(es.mean, dtype=np.float64), sigma=float(es.sigma),
                wall_time_s=0.0, elapsed_s=time.perf_counter() - started),
                wait=not overlapped)
            t2 = time.perf_counter()
            if overlapped:
                time.sleep(PAUSE_S)
            if g < 2:
                continue  # warm-up
            t["cma"].append(t1 - t0)
            t["cma_cpu"].append(c1 - c0)
            t["append"].append(t2 - t1)
            t["total"].append(t2 - t0)
        writer.set_status("finished", "bench")
        writer.close()
        master.evaluator.close()
        result[p] = {f"{k}_s": benchlib.median(v) for k, v in t.items()}
        # CMA-ES in CPU time (its wall time here includes other tenants' use of the core),
        # the append in wall time (it waits for the disk, or for the previous commit).
        result[p]["typical_s"] = result[p]["cma_cpu_s"] + (0.0 if overlapped
                                                           else result[p]["append_s"])
        print(f"  master work, overlapped={overlapped}, popsize {p}: cma "
              f"{result[p]['cma_cpu_s'] * 1e3:.1f} ms CPU, append "
              f"{result[p]['append_s'] * 1e3:.2f} ms", file=sys.stderr)
    return result


# -- on paper ----------------------------------------------------------------------------------

def ranks_kept_busy(masters: dict[str, dict[int, dict[str, float]]], disp: dict[str, dict],
                    default_popsize: int) -> dict:
    """N_max(t_eval): the most ranks kept >= 90 % busy, and with a master share <= 2 %.

    P = max(default_popsize, N) candidates per generation, ceil(P / N) on the busiest rank:
    T_gen = ceil(P / N) t_eval + S(P) + D(N), busy fraction = (P / N) t_eval / T_gen,
    S fitted linear in P. D from the one-candidate-per-rank dispatch (3b): linear, every
    extra rank costing what the first worker did (conservative), or every further rank
    costing the master's measured MPI work for one worker."""
    one = disp["one_per_rank"]
    d1, d2 = one[1]["overhead_s"], one[2]["overhead_s"]
    per_worker_work = one[2]["dispatch_busy_s_per_generation"]
    over = sorted(n for n in one if n >= 3)
    slope_over = float(np.polyfit(over, [one[n]["overhead_s"] for n in over], 1)[0]) \
        if len(over) >= 2 else None
    fits = {}
    for label, master in masters.items():
        p = np.array(sorted(master), dtype=float)
        s1, s0 = np.polyfit(p, [master[int(k)]["typical_s"] for k in p], 1)
        fits[label] = (float(max(s0, 0.0)), float(max(s1, 0.0)))
    n = np.arange(1, 100001, dtype=float)
    pop = np.maximum(default_popsize, n)
    k = np.ceil(pop / n)
    increment = max(d2 - d1, 0.0)
    linear = d1 + increment * (n - 1)
    by_work = np.where(n < 2, d1, d2 + per_worker_work * (n - 2))
    cases = {"as_is": (fits["overlapped"], linear),
             "as_is_by_work": (fits["overlapped"], by_work),
             "log_on_path": (fits["on_path"], linear)}
    if slope_over is not None:
        cases["this_box_oversubscribed"] = (fits["overlapped"], d1 + slope_over * (n - 1))
    table = []
    for t_eval in EVAL_TIMES_S:
        row: dict = {"eval_time_s": t_eval}
        for label, ((s0, s1), dispatch_s) in cases.items():
            overhead = s0 + s1 * pop + dispatch_s
            total = k * t_eval + overhead
            busy = (pop / n) * t_eval / total
            ok_busy = n[busy >= 0.9]
            ok_share = n[overhead / total <= 0.02]
            row[label] = {"ranks_90pct_busy": int(ok_busy.max()) if ok_busy.size else 0,
                          "ranks_master_share_2pct": int(ok_share.max()) if ok_share.size
                          else 0}
        table.append(row)
    return {"master_s_per_generation": {label: {"s0": s0, "s1_per_candidate": s1}
                                        for label, (s0, s1) in fits.items()},
            "dispatch_s_per_generation": {"one_rank": d1, "two_ranks": d2,
                                          "per_extra_rank": increment,
                                          "per_worker_master_work": per_worker_work,
                                          "per_extra_rank_oversubscribed": slope_over},
            "default_popsize": default_popsize, "table": table}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--pairs", type=int, default=3, help="n1/n2 run pairs")
    parser.add_argument("--seeds", default="0,11,12",
                        help="comma-separated: pair i runs at the i-th (cycled)")
    parser.add_argument("--generations", type=int, default=20)  # as README's figures
    parser.add_argument("--dispatch-rounds", type=int, default=2)
    parser.add_argument("--ceiling-seconds", type=float, default=4.0,
                        help="length of each machine-ceiling measurement")
    parser.add_argument("--cpu-worker", nargs=2, type=float, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.cpu_worker:
        cpu_worker(*args.cpu_worker)
        return
    machine = benchlib.machine_info()
    with tempfile.TemporaryDirectory(prefix="evogen-bench-") as tmp:
        scratch = Path(tmp)
        print("scaling runs:", file=sys.stderr)
        seeds = [int(s) for s in args.seeds.split(",")]
        scale = scaling(args.pairs, seeds, args.generations, scratch, args.ceiling_seconds)
        print("dispatch:", file=sys.stderr)
        disp = dispatch(scratch, args.dispatch_rounds)
        print("master work:", file=sys.stderr)
        masters = {"overlapped": master_work(scratch, overlapped=True),
                   "on_path": master_work(scratch, overlapped=False)}
    paper = ranks_kept_busy(masters, disp, benchlib.compose_config().optimizer.popsize)

    efficiency = scale["speedup_loop"]["median"] / 2
    hw = scale["ceiling_ratio"]
    relative = scale["relative_to_ceiling"]
    slowdown = benchlib.median([m["mean_eval_time_s"] for m in scale["runs"][2]]) / \
        benchlib.median([m["mean_eval_time_s"] for m in scale["runs"][1]])
    e2e = scale["speedup_end_to_end"]["median"] / 2
    share, imbalance = scale["master_share_n2"], scale["imbalance_share_n2"]
    zero, one = disp["zero_cost_p24"], disp["one_per_rank"]
    d2 = zero[2]["seconds_per_generation_median"]
    figures = [
        benchlib.figure(
            "parallel efficiency, -n 2 vs -n 1", efficiency, unit="(evals/s ratio / 2)",
            how=(f"{args.pairs} interleaved pairs of real mpirun runs at the defaults (early "
                 f"stop on), seeds {', '.join(map(str, scale['seeds']))}, "
                 f"{args.generations} generations; generation loop from the run file "
                 f"(end to end incl. start-up: {e2e:.2f}); same costs at n1 and n2: "
                 f"{scale['same_costs_n1_n2']}; a candidate's mean evaluation time at n2 is "
                 f"{slowdown:.2f}x that at n1")),
        benchlib.figure(
            "this machine's 2-process ceiling", hw / 2, unit="(throughput ratio / 2)",
            how=("2 independent single-process evaluators at once vs 1 (no MPI), measured "
                 "after each n1/n2 pair")),
        benchlib.figure(
            "-n 2 efficiency relative to the ceiling", relative, unit="(median over pairs)",
            at_least=CEILING_GOAL,
            how="each pair's -n 2 / -n 1 speed-up over the ceiling measured right after it"),
        benchlib.figure(
            "master's share of generation time, -n 2", share, unit="fraction",
            at_most=MASTER_SHARE_GOAL,
            how=("per generation: step of elapsed_s minus the busiest rank's summed "
                 "eval_time_s, summed over generations (ask, tell, the MPI traffic; the "
                 "run log's append and the progress line wait for the next generation to be "
                 "handed out)")),
        benchlib.figure(
            "load imbalance, -n 2, early stop on", imbalance, unit="fraction",
            at_most=IMBALANCE_GOAL,
            how=("per generation: the busiest rank's summed eval_time_s minus the mean "
                 "rank's, over the generation's period, summed (the work queue: single "
                 "candidates handed out as ranks finish; under the reflex law each rank "
                 "steps up to evaluate.STREAM_EPISODES episodes together, a candidate "
                 "starting as soon as its episodes fit; at the tail, when the chunks left "
                 "fit in one pass of both ranks, a rank that still steps gets one only if it "
                 "has not taken more than the other, workqueue.py; median over the pairs' "
                 "seeds)")),
        benchlib.figure(
            "dispatch overhead per candidate, -n 2", d2 / zero[2]["popsize"] * 1e6,
            unit="us (zero-cost evaluator)",
            how=(f"median generation {d2 * 1e6:.0f} us for {zero[2]['popsize']} candidates "
                 "(control broadcast, the genomes sent, chunks handed out and answered); "
                 "one candidate per rank, 20 ms each: "
                 + ", ".join(f"n{n} +{one[n]['overhead_s'] * 1e3:.2f} ms" for n in one)
                 + " (beyond 2: oversubscribed)")),
    ]
    for row in paper["table"]:
        as_is, by_work = row["as_is"], row["as_is_by_work"]
        at_goal = row["eval_time_s"] == 0.05
        figures.append(benchlib.figure(
            f"ranks one master keeps >= 90 % busy, {row['eval_time_s']:g} s per candidate",
            as_is["ranks_90pct_busy"], unit="ranks (on paper)",
            at_least=RANKS_GOAL if at_goal else None,
            how=(f"popsize max(24, N), measured master work and dispatch, every extra rank "
                 f"costing the first worker's dispatch (conservative); each costing the "
                 f"master's measured work for one worker: {by_work['ranks_90pct_busy']:,}; "
                 "see the table below")))
    machine_gave = ("the machine gave both cores" if hw >= 1.8 else
                    "the shared machine did not give us a second full core")
    from evogen_dist.evaluate import STREAM_EPISODES

    note = (f"Parallel: at -n 2 a candidate took {slowdown:.2f}x as long to evaluate as at "
            f"-n 1 (the same candidates; -n 1 evaluates a population in one call, which "
            f"under the reflex law steps all of its episodes in one batch, -n 2 through each "
            f"rank's stream of {STREAM_EPISODES} episodes, whose slots take a new candidate's "
            f"episodes as others end), and 2 independent processes got "
            f"{hw:.2f}x the "
            f"throughput of one: {machine_gave} (load average "
            f"{machine['load_average_at_start'][0]:.1f} at the start). Our own losses: load "
            f"imbalance {imbalance:.1%} of generation time (with early stop a candidate "
            f"simulates anywhere from one check interval to its full episodes; the work queue "
            f"hands them out as ranks finish) and the master's serial work ({share:.1%}).")
    details = {"readme_note": note, "scaling": scale, "n2_eval_time_slowdown": slowdown,
               "dispatch": disp, "master_work": masters, "on_paper": paper,
               "method": benchlib.method(__doc__)}
    benchlib.finish("parallel", "Parallel", machine, figures, details)


if __name__ == "__main__":
    main()
