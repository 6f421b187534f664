"""Time to gait: wall time of the quickstart until its best candidate passes the 60 s test.

Runs the quickstart, `mpirun -n 2 evogen-dist` at the defaults (100 generations), timed from
process start. Then, in order, every candidate that became the run's best so far (the lowest
cost of a non-diverged candidate up to that generation) is put through the paper's test,
`evogen-analyze test RUN.h5 --generation G --index I --seconds 60` (exit code 0 = pass: no
fall, >= 1 body length/s forward, sideways drift <= 0.25 of the forward distance, heading
kept within 45 degrees). The first one that passes dates the gait: time to gait = start-up
(process wall time minus the loop's elapsed_s) + elapsed_s at its generation. If the
`evogen-analyze test` command is missing, a replay with evogen_dist's Simulator (early stop
off; pass = no fall, speed >= 1 body length/s, |drift| <= 0.25 of the distance) stands in.

Beside it: the paper's ~7 wall-clock minutes on a 12-core 2.7 GHz CPU for its biped (Sec. 3,
Figure 5); as ratios, wall time / 7 min and core-minutes / (12 x 7). The two are not the same
creature and cost unless --biped (the paper's biped: biped_ball, one leg mirrored onto the
other with a fixed pi/2 phase shift) is given; then it is run too.

    python bench/time_to_gait.py [--biped] [OVERRIDES ...]
"""

from __future__ import annotations

import benchlib  # first: one BLAS/OpenMP thread, set before numpy loads

# isort: split
import argparse
import json
import math
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

PAPER_WALL_S = 7 * 60.0
PAPER_CORES = 12
RANKS = 2
TEST_S = 60.0
BIPED = ["creature=biped_ball", "sharing=mirrored", "sharing.phase=fixed",
         f"+sharing.phase_offsets.leg_r={math.pi / 2!r}"]


def best_so_far(run) -> list[tuple[int, int, float]]:
    """(generation, index, cost) of every candidate that became the best so far."""
    costs = np.where(np.asarray(run.diverged), np.inf, np.asarray(run.costs))
    best, out = math.inf, []
    for g in range(run.n_generations):
        i = int(np.argmin(costs[g]))
        if costs[g, i] < best:
            best = float(costs[g, i])
            out.append((g, i, best))
    return out


def analyze_test(path: Path, g: int, i: int) -> dict:
    """`evogen-analyze test` of candidate (g, i); its JSON report with "passed"."""
    exe = benchlib.BIN / "evogen-analyze"
    cmd = [str(exe), "test", str(path), "--generation", str(g), "--index", str(i),
           "--seconds", f"{TEST_S:g}", "--json", "--no-progress"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    if proc.returncode not in (0, 1):
        raise RuntimeError(f"{' '.join(cmd)}: exit code {proc.returncode}: {proc.stderr}")
    report = json.loads(proc.stdout)
    report["exit_code"] = proc.returncode
    report["passed"] = proc.returncode == 0
    return report


def fallback_test(path: Path, g: int, i: int) -> dict:
    """The 60 s test with evogen_dist's Simulator, for when evogen-analyze is missing."""
    from evogen_dist import signals
    from evogen_dist.config import from_yaml
    from evogen_dist.creatures import build_creature
    from evogen_dist.evaluate import Evaluator
    from evogen_dist.rollout import Simulator
    from evogen_dist.runlog import open_run

    with open_run(path) as run:
        cfg = from_yaml(run.config_yaml)
        genome = np.asarray(run.genomes[g, i])
    creature = build_creature(cfg.creature, timestep=cfg.sim.timestep)
    ev = Evaluator(cfg, creature)
    dt = ev.model.opt.timestep
    n = round(TEST_S / dt)
    f = signals.evaluate(ev.signal_params(genome), np.arange(n) * dt, cfg.signal)
    lo, hi = creature.joint_range.T
    ctrl = np.clip(creature.center + f, lo, hi)
    sim0 = ev.simulators[0]
    sim = Simulator(ev.model, root_qposadr=creature.root_qposadr, fall=sim0.fall,
                    check_steps=sim0.check_steps, early_stop=False)
    ep = sim.run(ev.episodes[0].initial_state, ctrl)
    speed_bl = ep.distance / ep.simulated / creature.body_length
    checks = {"no divergence": not ep.diverged, "no fall": not ep.fell,
              "speed": speed_bl >= 1.0,
              "drift": ep.distance > 0 and abs(ep.drift) <= 0.25 * ep.distance}
    ev.close()
    return {"distance_m": ep.distance, "drift_m": ep.drift, "speed_bl_s": speed_bl,
            "fell": ep.fell, "checks": checks, "passed": all(checks.values())}


def time_to_gait(label: str, overrides: list[str], scratch: Path) -> dict:
    from evogen_dist.runlog import open_run

    path = scratch / f"{label}.h5"
    cmd = benchlib.evogen_dist_command(RANKS, [*overrides, f"run.path={path}"])
    print(f"{label}: {' '.join(cmd)}", file=sys.stderr)
    wall, _ = benchlib.run_timed(cmd, cwd=scratch, timeout=3600)
    with open_run(path) as run:
        elapsed = np.asarray(run.elapsed_s)
        improvements = best_so_far(run)
        n_generations = run.n_generations
    startup = wall - float(elapsed[-1])
    use_cli = shutil.which("evogen-analyze", path=str(benchlib.BIN)) is not None
    tester = analyze_test if use_cli else fallback_test
    tested, first = [], None
    for g, i, cost in improvements:
        report = tester(path, g, i)
        tested.append({"generation": g, "index": i, "cost": cost,
                       "time_s": startup + float(elapsed[g]), "passed": report["passed"],
                       "report": report})
        print(f"  best at generation {g + 1} (cost {cost:.4f}): "
              f"{'PASS' if report['passed'] else 'fail'} "
              f"{', '.join(k for k, v in report.get('checks', {}).items() if not v)}",
              file=sys.stderr)
        if report["passed"]:
            first = tested[-1]
            break
    result = {"overrides": overrides, "ranks": RANKS, "generations": n_generations,
              "process_wall_s": wall, "startup_s": startup, "loop_s": float(elapsed[-1]),
              "tester": "evogen-analyze test" if use_cli else "bench fallback (Simulator)",
              "improvements": len(improvements), "tested": tested}
    if first is not None:
        t = first["time_s"]
        result.update(reached=True, time_to_gait_s=t, generation=first["generation"] + 1,
                      ratio_to_paper_wall=t / PAPER_WALL_S,
                      ratio_to_paper_core_minutes=(RANKS * t) / (PAPER_CORES * PAPER_WALL_S))
    else:
        result.update(reached=False, time_to_gait_s=None, generation=None,
                      ratio_to_paper_wall=None, ratio_to_paper_core_minutes=None)
    return result


def figure_of(label: str, r: dict) -> dict:
    if r["reached"]:
        value = r["time_to_gait_s"]
        how = (f"passed the 60 s test at generation {r['generation']} "
               f"({r['ratio_to_paper_wall']:.2f}x the paper's 7 min wall time, "
               f"{r['ratio_to_paper_core_minutes']:.2f}x its 84 core-minutes)")
    else:
        value = None
        last = r["tested"][-1] if r["tested"] else None
        failed = ", ".join(k for k, v in last["report"].get("checks", {}).items() if not v) \
            if last else "no candidate"
        how = (f"not reached in {r['generations']} generations "
               f"({(r['startup_s'] + r['loop_s']) / 60:.1f} min); {r['improvements']} "
               f"successive bests tested, the last fails: {failed}")
    return benchlib.figure(f"time to gait, {label} (mpirun -n {RANKS})", value,
                           unit="s wall", goal="paper: ~7 min on 12 cores (biped)",
                           how=how)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--biped", action="store_true", help="also the paper's biped")
    parser.add_argument("overrides", nargs="*", help="extra overrides for the quickstart")
    args = parser.parse_intermixed_args()
    machine = benchlib.machine_info()
    results = {}
    with tempfile.TemporaryDirectory(prefix="evogen-bench-") as tmp:
        scratch = Path(tmp)
        results["quickstart"] = time_to_gait("quickstart", list(args.overrides), scratch)
        if args.biped:
            results["paper_biped"] = time_to_gait("paper_biped", BIPED, scratch)
    figures = [figure_of(label, r) for label, r in results.items()]
    details = {"runs": results, "paper_wall_s": PAPER_WALL_S, "paper_cores": PAPER_CORES,
               "test_seconds": TEST_S,
               "method": benchlib.method(__doc__)}
    benchlib.finish("time_to_gait", "Time to gait", machine, figures, details)


if __name__ == "__main__":
    main()
