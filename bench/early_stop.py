"""Early stop: evaluations/s with sim.early_stop=true vs false on early-generation populations.

The populations are the first generations of a real CMA-ES at the defaults (quadruped,
per_joint, popsize 24, x0 = 0.5, sigma0 = 0.25, seed 0, 4 s episodes), created with
`schedule.make_es` and told the costs of the default evaluator (early stop on), so they
are the populations `evogen-dist` evaluates in its first generations. Each population is then
evaluated by two Evaluators built from the same config but for sim.early_stop, interleaved
(gen 1 on, gen 1 off, gen 2 on, ...), for several rounds. Figure: median over rounds of the
ratio of evaluations per CPU-second (on / off); the wall-time ratio is in the JSON.

An episode ends at the first fall whether or not the stepping stops there, so early stop must
not change a single cost: the JSON says how many costs and CMA-ES rankings differ (expected:
none).

    python bench/early_stop.py [--generations 4] [--rounds 3]
"""

from __future__ import annotations

import benchlib  # first: one BLAS/OpenMP thread, set before numpy loads

# isort: split
import argparse
import sys

import numpy as np


def populations(ev, cfg, generations: int) -> list[np.ndarray]:
    """The first `generations` populations of the default CMA-ES, told ev's costs."""
    from evogen_dist.schedule import make_es

    es = make_es(cfg, ev.genome_map, 0)
    pops = []
    for _ in range(generations):
        asked = es.ask()
        x = np.array(asked)
        es.tell(asked, ev.evaluate(x).costs.tolist())
        pops.append(x)
    return pops


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--generations", type=int, default=4)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("overrides", nargs="*", help="config overrides for both arms")
    args = parser.parse_intermixed_args()
    machine = benchlib.machine_info()
    cfg = benchlib.compose_config(*args.overrides)
    on = benchlib.evaluator(*args.overrides, "sim.early_stop=true")
    off = benchlib.evaluator(*args.overrides, "sim.early_stop=false")
    pops = populations(on, cfg, args.generations)
    n_candidates = sum(len(p) for p in pops)

    results_on = [on.evaluate(p) for p in pops]
    results_off = [off.evaluate(p) for p in pops]
    fell = np.concatenate([r.fell for r in results_on])
    costs_on = np.concatenate([r.costs for r in results_on])
    costs_off = np.concatenate([r.costs for r in results_off])
    same_ranking = [bool(np.array_equal(np.argsort(a.costs, kind="stable"),
                                        np.argsort(b.costs, kind="stable")))
                    for a, b in zip(results_on, results_off, strict=True)]

    seconds: dict[str, dict[str, list[float]]] = {
        arm: {"cpu": [], "wall": []} for arm in ("on", "off")}
    for r in range(args.rounds):
        round_time = {arm: {"cpu": 0.0, "wall": 0.0} for arm in seconds}
        for pop in pops:
            times = benchlib.interleave({"on": lambda pop=pop: on.evaluate(pop),
                                         "off": lambda pop=pop: off.evaluate(pop)},
                                        reps=1, warmup=0)
            for arm in seconds:
                for clock in ("cpu", "wall"):
                    round_time[arm][clock] += times[arm][clock][0]
        for arm in seconds:
            for clock in ("cpu", "wall"):
                seconds[arm][clock].append(round_time[arm][clock])
        print(f"round {r + 1}: early stop on {n_candidates / round_time['on']['cpu']:.1f}, "
              f"off {n_candidates / round_time['off']['cpu']:.1f} evals/CPU-s", file=sys.stderr)

    # evals/s ratio on/off = time off / time on
    ratio = benchlib.paired_ratio(seconds["off"]["cpu"], seconds["on"]["cpu"])
    wall_ratio = benchlib.paired_ratio(seconds["off"]["wall"], seconds["on"]["wall"])
    figures = [benchlib.figure(
        "early stop speed-up, early generations", ratio["median"],
        unit="x evals/s (early_stop=true / false)",
        how=(f"first {args.generations} default CMA-ES populations ({n_candidates} candidates, "
             f"{fell.mean():.0%} fall), each evaluated by both evaluators in turn; median of "
             f"{args.rounds} rounds, CPU time (wall-time ratio {wall_ratio['median']:.2f})"))]
    differ = int(np.sum(costs_on != costs_off))
    note = (f"Early stop only saves time: an episode ends at the first fall either way, so "
            f"{differ} of the {n_candidates} costs differ (bitwise) and CMA-ES ranks "
            f"{sum(not s for s in same_ranking)} of {len(same_ranking)} populations "
            f"differently with it off ({fell.mean():.0%} of these candidates fall; "
            f"sim.check_interval {cfg.sim.check_interval} s).")
    details = {
        "readme_note": note,
        "config_overrides": args.overrides, "generations": args.generations,
        "rounds": args.rounds, "candidates": n_candidates, "popsize": cfg.optimizer.popsize,
        "episode_s": cfg.sim.duration, "check_interval_s": cfg.sim.check_interval,
        "fell_fraction": float(fell.mean()),
        "fell_fraction_per_generation": [float(r.fell.mean()) for r in results_on],
        "ratio_cpu": ratio, "ratio_wall": wall_ratio, "seconds_per_round": seconds,
        "evals_per_cpu_s": {arm: n_candidates / benchlib.median(seconds[arm]["cpu"])
                            for arm in seconds},
        "costs_differ": int(np.sum(costs_on != costs_off)),
        "same_cma_ranking_per_generation": same_ranking,
        "method": benchlib.method(__doc__),
    }
    on.close()
    off.close()
    benchlib.finish("early_stop", "Early stop", machine, figures, details)


if __name__ == "__main__":
    main()
