"""`summary`: one run in a screenful: the config essentials, progress, the best, time, ranks."""

from __future__ import annotations

from collections import Counter

import numpy as np

from evogen_dist.progress import clock
from evogen_dist.runlog import Run

from evogen_dist.analysis.runs import config


def summarize(run: Run, *, with_body: bool = True) -> dict:
    """The summary as plain data (JSON-ready). with_body compiles the logged model for the
    body length (speed in body lengths per second)."""
    cfg = config(run)
    h = run.header
    g, p = run.costs.shape if run.n_generations else (0, h.popsize)
    best = run.best
    out: dict = {
        "path": str(run.path),
        "state": run.state,  # live | finished | interrupted
        "status": run.status,
        "status_reason": run.status_reason,
        "start_time": h.start_time,
        "command": h.command,
        "creature": cfg.creature.name + (f" ({cfg.creature.path})" if cfg.creature.path else ""),
        "sharing": cfg.sharing.mode,
        "free_params": list(cfg.sharing.free),
        "shared_omega": cfg.sharing.shared_omega,
        "regulator": h.regulator,
        "seed": cfg.seed,
        "popsize": h.popsize,
        "genome_size": len(h.genome_names),
        "joints": len(h.joint_names),
        "episode_s": h.duration,
        "timestep_s": h.timestep,
        "max_generations": cfg.optimizer.max_generations,
        "max_evaluations": cfg.optimizer.max_evaluations,
        "max_wall_time_s": cfg.optimizer.max_wall_time,
        "generations": run.n_generations,
        "evaluations": g * p,
        "diverged": int(run.diverged.sum()) if g else 0,
        "fell": int(run.fell.sum()) if g else 0,
        "wall_time_s": float(run.elapsed_s[-1]) if g else 0.0,
        "mean_generation_s": float(run.wall_time_s.mean()) if g else None,
        "evaluations_per_s": (g * p / float(run.wall_time_s.sum())
                              if g and run.wall_time_s.sum() > 0 else None),
        "n_ranks": h.n_ranks,
        "hosts": dict(Counter(h.hosts)),
        "versions": {k: " ".join(str(h.versions[k]).split())
                     for k in ("evogen-dist", "mujoco", "cma", "mpi") if k in h.versions},
        "best": None,
        "gait": None if run.gait is None else {
            "generation": run.gait.generation, "index": run.gait.index,
            "cost": float(run.costs[run.gait.generation, run.gait.index]),
            "validated": run.gait.validated, "tried": run.gait.tried,
            "validation_s": cfg.validation.seconds},
    }
    if best is not None:
        distance = float(run.distance[best.generation, best.index])
        speed = distance / h.duration
        entry = {
            "cost": best.cost,
            "generation": best.generation,
            "index": best.index,
            "terms": {n: float(v) for n, v in zip(h.term_names, best.terms, strict=True)},
            "distance_m": distance,
            "speed_m_s": speed,
            "fell": bool(run.fell[best.generation, best.index]),
            "first_cost": float(run.best_cost[np.isfinite(run.best_cost)][0]),
        }
        if with_body:
            from evogen_dist.analysis.body import body_of

            body = body_of(run, cfg)
            entry["body_length_m"] = body.body_length
            entry["speed_bl_s"] = speed / body.body_length
        out["best"] = entry
    return out


def format_summary(s: dict) -> str:
    """The summary as text (what `evogen-analyze summary` prints)."""
    state = {"live": "LIVE (a writer is appending)", "finished": "finished",
             "interrupted": "interrupted"}.get(s["state"], s["state"])
    reason = f": {s['status_reason']}" if s["status_reason"] else ""
    budget = [f"{s['max_generations']} generations"]
    if s["max_evaluations"]:
        budget.append(f"{s['max_evaluations']} evaluations")
    if s["max_wall_time_s"]:
        budget.append(f"{clock(s['max_wall_time_s'])} wall time")
    omega = ", one omega for all joints" if s["shared_omega"] else ""
    lines = [
        f"run       {s['path']}",
        f"state     {state}{reason}",
        f"started   {s['start_time']}",
        f"problem   {s['creature']}, {s['sharing']} sharing (free: "
        f"{', '.join(s['free_params'])}{omega}), regulator {s['regulator']}, seed {s['seed']}",
        f"          {s['joints']} joints, genome of {s['genome_size']}, popsize "
        f"{s['popsize']}, learning episode {s['episode_s']:g} s at {s['timestep_s'] * 1e3:g} ms",
        f"progress  {s['generations']} of {s['max_generations']} generations, "
        f"{s['evaluations']} evaluations ({s['fell']} fell, {s['diverged']} diverged); "
        f"budget {', '.join(budget)}",
    ]
    best = s["best"]
    if best is None:
        lines.append("best      none yet")
    else:
        terms = ", ".join(f"{n} {v:.4g}" for n, v in best["terms"].items() if v) or "all zero"
        lines += [
            f"best      cost {best['cost']:.4f} ({terms}); first generation's best "
            f"{best['first_cost']:.4f}",
            f"          generation {best['generation']}, index {best['index']} (0-based)"
            f"{', fell' if best['fell'] else ''}",
            f"          distance {best['distance_m']:.3f} m in {s['episode_s']:g} s = "
            f"{best['speed_m_s']:.3f} m/s"
            + (f" = {best['speed_bl_s']:.2f} body lengths/s (body {best['body_length_m']:.3f} m)"
               if "speed_bl_s" in best else ""),
        ]
    gait = s["gait"]
    if gait is not None:
        how = (f"the cheapest that passed the test for {gait['validation_s']:g} s "
               f"({gait['tried']} tried in order of cost)" if gait["validated"] else
               f"not validated: none of {gait['tried']} tried passed the test for "
               f"{gait['validation_s']:g} s from every start" if gait["tried"] else
               "the best (not validated)")
        lines.append(f"gait      generation {gait['generation']}, index {gait['index']}, cost "
                     f"{gait['cost']:.4f}: {how}")
    time_line = f"time      {clock(s['wall_time_s'])} wall time"
    if s["mean_generation_s"] is not None:
        time_line += f", {s['mean_generation_s']:.2f} s per generation"
    if s["evaluations_per_s"]:
        time_line += f", {s['evaluations_per_s']:.1f} evaluations/s"
    hosts = ", ".join(f"{h} x{n}" if n > 1 else h for h, n in s["hosts"].items())
    lines += [
        time_line,
        f"ranks     {s['n_ranks']} on {hosts}",
        f"versions  {', '.join(f'{k} {v}' for k, v in s['versions'].items())}",
    ]
    return "\n".join(lines)
