"""Steering in the gait choice: reflex runs' gaits chosen again with validation.steer_deg, their
learning untouched, and each choice put to the steering test both ways, the 60 s test and the
robustness test.

For each run file (feedback.law=reflex): the logged gait and the gait that `choose_gait` picks
from the same logged populations with `validation.steer_deg=DEG` (the run's other settings
kept); for both, `evogen-analyze test --heading +DEG@T` and `-DEG@T` (T a third of the
validation's seconds, as the choice asks), the 60 s test's speed and pass, and
`evogen-analyze robust --seed 101` (10 random starts and two pushes). Writes the rows to
bench/results/steering.json and README's "Steering in the gait choice" table.

    python bench/steering.py RUN.h5 [RUN.h5 ...] [--deg 90] [--no-readme]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

import readme
from evogen_dist.analysis.replay import run_test
from evogen_dist.analysis.robust import robustness
from evogen_dist.analysis.runs import candidate, config
from evogen_dist.creatures import build_creature
from evogen_dist.evaluate import Evaluator
from evogen_dist.gait_choice import choose_gait, steer_time
from evogen_dist.runlog import open_run

RESULTS = Path(__file__).resolve().parent / "results" / "steering.json"
ROBUST_SEED = 101


def measure(run, generation: int, index: int, deg: float, at: float) -> dict:
    """The candidate's 60 s test, steering tests both ways and robustness replays passing."""
    cand = candidate(run, generation, index)
    test = run_test(run, cand, progress=False)
    out = {"speed_bl_s": test.speed_bl_s, "test_passed": test.passed}
    for sign in (1, -1):
        (turn,) = run_test(run, cand, progress=False,
                           schedule=((at, math.radians(sign * deg)),)).steering
        out[f"steer_{'left' if sign > 0 else 'right'}"] = turn["passed"]
    out["robust_passed"] = sum(r.passed for r in robustness(run, cand, seed=ROBUST_SEED).replays)
    return out


def row(path: Path, deg: float) -> dict:
    with open_run(path) as run:
        cfg = config(run)
        if cfg.feedback.law != "reflex":
            raise SystemExit(f"{path}: feedback.law={cfg.feedback.law}; only reflex gaits steer")
        steered = replace(cfg, validation=replace(cfg.validation, steer_deg=deg))
        evaluator = Evaluator(steered, build_creature(cfg.creature,
                                                      timestep=cfg.sim.timestep))
        choice = choose_gait(evaluator, np.asarray(run.genomes), np.asarray(run.costs),
                             np.asarray(run.diverged))
        at = steer_time(steered.validation)
        logged = (int(run.gait.generation), int(run.gait.index))
        new = (choice.generation, choice.index)
        before = measure(run, *logged, deg, at)
        after = before if new == logged else measure(run, *new, deg, at)
        return {"file": path.name, "creature": cfg.creature.name, "sharing": cfg.sharing.mode,
                "seed": cfg.seed, "logged": logged, "chosen": new,
                "validated": choice.validated, "before": before, "after": after}


def table(rows: list[dict], deg: float) -> str:
    lines = ["| run | gait | 60 s test (BL/s) | turns +-%g° held | robustness replays |" % deg,
             "| --- | --- | --- | --- | --- |"]

    def cells(m: dict) -> str:
        turns = sum((m["steer_left"], m["steer_right"]))
        return (f"{'pass' if m['test_passed'] else 'fail'} {m['speed_bl_s']:.2f} | {turns}/2 | "
                f"{m['robust_passed']}/12")

    for r in rows:
        name = f"{r['creature']} {r['sharing']} seed {r['seed']}"
        lines.append(f"| {name} | as logged | {cells(r['before'])} |")
        moved = "the same" if r["chosen"] == r["logged"] else "re-chosen"
        lines.append(f"| | {moved} | {cells(r['after'])} |")
    total = {k: (sum(r["before"][k] for r in rows), sum(r["after"][k] for r in rows))
             for k in ("steer_left", "steer_right", "robust_passed", "test_passed")}
    lines.append(f"| all {len(rows)} | as logged → re-chosen | "
                 f"{total['test_passed'][0]} → {total['test_passed'][1]} pass | "
                 f"left {total['steer_left'][0]} → {total['steer_left'][1]}, right "
                 f"{total['steer_right'][0]} → {total['steer_right'][1]} | "
                 f"{total['robust_passed'][0]} → {total['robust_passed'][1]} of "
                 f"{12 * len(rows)} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="*", type=Path)
    parser.add_argument("--deg", type=float, default=90.0, help="validation.steer_deg")
    parser.add_argument("--no-readme", action="store_true")
    parser.add_argument("--table-only", action="store_true",
                        help="only rewrite README's table from bench/results/steering.json")
    args = parser.parse_args()
    if args.table_only:
        saved = json.loads(RESULTS.read_text())
    else:
        if not args.runs:
            parser.error("expected run files (or --table-only)")
        rows = []
        for path in args.runs:
            rows.append(row(path, args.deg))
            print(json.dumps(rows[-1]), flush=True)
        saved = {"made_by": " ".join(["python bench/steering.py", *sys.argv[1:]]),
                 "date": datetime.now(timezone.utc).strftime("%Y-%m-%d"), "deg": args.deg,
                 "rows": rows}
        RESULTS.write_text(json.dumps(saved, indent=1))
    text = table(saved["rows"], saved["deg"])
    print(text)
    if not args.no_readme:
        start, end = readme.markers("steering")
        readme.write_section("steering", f"{start}\n{text}\n\nMade by `{saved['made_by']}` on "
                                         f"{saved['date']}.\n{end}")


if __name__ == "__main__":
    main()
