"""Simulation efficiency: physics steps/s of our episode evaluation vs raw MuJoCo stepping.

Per creature, on the one compiled model of an Evaluator (the model a rank uses), from the same
initial state (the episode's start state), for what a rank evaluates each generation, its
share of the population (P = popsize / 2 candidates, as under `mpirun -n 2`), two physics
cases:

- stand: our `Evaluator.evaluate` of P zero-magnitude genomes (every a = 0: the servos hold
  the standing pose) vs P times raw `mujoco.mj_step(m, d, nstep=T)` with ctrl = the standing
  targets held. The controls are constant, so both are exactly the same physics.
- walk: our `Evaluator.evaluate` of P moving genomes (those of the first CMA-ES population at
  the defaults that do not fall, repeated up to P) vs raw stepping of the same P (T, nu)
  control sequences, one `mujoco.rollout` call each (Rollout(nthread=0), preallocated
  outputs, skip_checks): the fastest open-loop stepping MuJoCo offers for per-step controls.

"Ours" is the whole evaluation: genomes -> signals -> targets, the chunked rollouts with fall
checks between chunks, the episode summaries and the costs. Both sides step the same number of
steps (the genomes do not fall, so early stop never cuts ours short; checked), and the final
states are compared bitwise. Figure: median over interleaved repetitions of t_raw / t_ours,
i.e. our steps/s as a fraction of raw steps/s, with t the CPU time of the benchmark thread
(the wall-time ratio, which on a shared machine also counts the time other tenants held the
core, is in the JSON beside it). Then, without the interleaving, our evaluation is timed once
more per section (targets, rollout calls, checks between chunks, episode summary, rest) with
the involuntary context switches per episode: where the overhead is.

    python bench/sim_efficiency.py [--steps 1000] [--reps 30]
"""

from __future__ import annotations

import benchlib  # first: one BLAS/OpenMP thread, set before numpy loads

# isort: split
import argparse
import sys
import time

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

CREATURES = ("quadruped", "hexapod", "biped_ball")
GOAL = 0.95
FULLPHYSICS = mujoco.mjtState.mjSTATE_FULLPHYSICS


def standing_genomes(ev, share: int) -> np.ndarray:
    """(P, D) every magnitude a at 0 (the lower end of its interval), the rest mid-interval."""
    names = ev.genome_map.names
    genome = np.array([0.0 if n.endswith(".a") else 0.5 for n in names])
    a = ev.signal_params(genome)[:, 0]
    if np.any(a != 0):
        raise RuntimeError(f"standing genome: expected a = 0 everywhere, got {a}")
    return np.tile(genome, (share, 1))


def walking_genomes(ev, overrides: list[str], share: int) -> tuple[np.ndarray, dict]:
    """(P, D) the first default CMA-ES population's candidates that do not fall, repeated
    up to P."""
    from evogen_dist.schedule import make_es

    cfg = benchlib.compose_config(*overrides)
    es = make_es(cfg, ev.genome_map, 0)
    population = np.array(es.ask())
    result = ev.evaluate(population)
    upright = np.flatnonzero(~result.fell & ~result.diverged)
    if upright.size == 0:
        raise RuntimeError("walking genomes: every candidate of the first population fell")
    chosen = np.resize(upright, share)
    return population[chosen], {
        "generation": 0, "indices": chosen.tolist(),
        "distance_m": result.distance[chosen].tolist(),
        "upright_in_population": int(upright.size), "population": len(population)}


class _Timed:
    """Wraps a callable and sums this thread's CPU time spent in it."""

    def __init__(self, fn) -> None:
        self.fn, self.seconds = fn, 0.0

    def __call__(self, *args, **kwargs):
        start = time.thread_time()
        try:
            return self.fn(*args, **kwargs)
        finally:
            self.seconds += time.thread_time() - start


class _TimedEngine:
    """Stands in for Simulator._engine; times its rollout calls."""

    def __init__(self, engine) -> None:
        self.engine = engine
        self.rollout = _Timed(engine.rollout)


def breakdown(ev, batch: np.ndarray, raw, *, reps: int) -> dict[str, float]:
    """Median CPU seconds per evaluation of `batch` in each section of our evaluation, measured
    by wrapping the Simulator's and Evaluator's own calls (instance attributes shadow the
    methods; nothing in evogen_dist is changed), interleaved with `raw()`, whose median is
    "raw". "rest" is the evaluation minus the sections: Python bookkeeping, run() set-up, cost
    terms, and the wrappers' own clock reads (about 2 us each)."""
    sim = ev.simulators[0]
    engine = sim._engine
    wanted = {"targets": (ev, "targets"), "divergence checks": (sim, "_diverged_at"),
              "fall checks": (sim, "_fallen_at"), "summary": (sim, "_summarise")}
    wrapped = {k: _Timed(getattr(obj, name)) for k, (obj, name) in wanted.items()
               if hasattr(obj, name)}  # a section the code no longer has is left out
    for k, w in wrapped.items():
        obj, name = wanted[k]
        setattr(obj, name, w)
    timed_engine = _TimedEngine(engine)
    sim._engine = timed_engine
    samples: dict[str, list[float]] = {k: [] for k in ("total", "rollout calls", *wrapped)}
    raw_cpu = []
    try:
        for i in range(reps + 1):
            start = time.thread_time()
            raw()
            raw_cpu.append(time.thread_time() - start)
            for w in (*wrapped.values(), timed_engine.rollout):
                w.seconds = 0.0
            start = time.thread_time()
            ev.evaluate(batch)
            total = time.thread_time() - start
            if i == 0:
                continue  # warm-up
            samples["total"].append(total)
            samples["rollout calls"].append(timed_engine.rollout.seconds)
            for k, w in wrapped.items():
                samples[k].append(w.seconds)
    finally:
        for k in wrapped:
            obj, name = wanted[k]
            delattr(obj, name)
        sim._engine = engine
    result = {"raw": benchlib.median(raw_cpu[1:])}
    result.update({k: benchlib.median(v) for k, v in samples.items()})
    result["rest"] = benchlib.median([
        samples["total"][i] - sum(samples[k][i] for k in samples if k != "total")
        for i in range(reps)])
    return result


def held_stepping(model, data, start: np.ndarray, held: np.ndarray, steps: int):
    """(raw, final): raw() steps `steps` from start (nstate,) with ctrl = held[p] (nu,) by one
    mj_step(m, d, nstep=steps) for each p of held (P, nu); final() is the state (P, nstate)
    after each."""
    finals = np.empty((len(held), mujoco.mj_stateSize(model, FULLPHYSICS)))

    def raw() -> None:
        for p, row in enumerate(held):
            mujoco.mj_resetData(model, data)
            mujoco.mj_setState(model, data, start, FULLPHYSICS)
            data.ctrl[:] = row
            mujoco.mj_step(model, data, nstep=steps)
            mujoco.mj_getState(model, data, finals[p], FULLPHYSICS)

    return raw, lambda: finals.copy()


def one_rollout(model, data, start: np.ndarray, ctrls: np.ndarray):
    """(raw, final): raw() steps each of ctrls (P, T, nu) from start (nstate,) with one
    mujoco.rollout call (preallocated outputs, skip_checks); final() is the state (P, nstate)
    after each."""
    share, steps = ctrls.shape[:2]
    engine = mj_rollout.Rollout(nthread=0)
    state_out = np.empty((share, 1, steps, len(start)))
    sensor_out = np.empty((1, steps, model.nsensordata))
    start_row = start.reshape(1, -1).copy()
    warm = np.zeros((1, model.nv))
    controls = [np.ascontiguousarray(c).reshape(1, steps, -1) for c in ctrls]

    def raw() -> None:
        for p, control in enumerate(controls):
            mujoco.mj_resetData(model, data)
            engine.rollout([model], [data], start_row, control, skip_checks=True, nstep=steps,
                           initial_warmstart=warm, state=state_out[p], sensordata=sensor_out)

    return raw, lambda: state_out[:, 0, -1].copy()


def bench_creature(creature: str, steps: int, reps: int) -> dict:
    # One episode per candidate: the robust objective's other episodes (sim.perturbations)
    # are the same kind of episode from other starts, so the ratio per step is the same.
    overrides = [f"creature={creature}", "sim.perturbations=0", "sim.extra_durations=[]"]
    probe = benchlib.compose_config(*overrides)
    duration = steps * probe.sim.timestep
    overrides.append(f"sim.duration={duration!r}")
    share = probe.optimizer.popsize // 2
    ev = benchlib.evaluator(*overrides)
    if ev.n_steps != steps or len(ev.episodes) != 1:
        raise RuntimeError(f"expected one {steps}-step episode, got {ev.n_steps} steps")
    model, sim = ev.model, ev.simulators[0]
    start = ev.episodes[0].initial_state
    raw_data = mujoco.MjData(model)
    nstate = sim.nstate

    walk, walk_info = walking_genomes(ev, overrides, share)
    out: dict = {"steps": steps, "timestep_s": model.opt.timestep, "nq": model.nq,
                 "nv": model.nv, "nu": model.nu, "genome_size": ev.genome_map.size,
                 "share": share, "walking_genomes": walk_info, "cases": {}}

    for case, genomes in (("stand", standing_genomes(ev, share)), ("walk", walk)):
        ctrls = ev.targets(genomes, steps)
        check = ev.evaluate(genomes)
        if check.fell.any() or check.diverged.any():
            raise RuntimeError(f"{creature} {case}: a genome falls; steps would differ")
        ours_finals = np.empty((share, nstate))
        states = np.empty((steps, nstate))
        for p, ctrl in enumerate(ctrls):
            episode = sim.run(start, ctrl, states=states)
            if round(episode.simulated / model.opt.timestep) != steps:
                raise RuntimeError(f"{creature} {case}: ours simulated {episode.simulated} s")
            ours_finals[p] = states[-1]

        if case == "stand":
            if not np.all(ctrls == ctrls[0, 0]):
                raise RuntimeError("stand: expected constant targets")
            raw, raw_final = held_stepping(model, raw_data, start, ctrls[:, 0].copy(), steps)
            raw_how = "mj_step(m, d, nstep=T) per candidate, ctrl = standing targets held"
        else:
            raw, raw_final = one_rollout(model, raw_data, start, ctrls)
            raw_how = ("one mujoco.rollout call per candidate over its whole (T, nu) control "
                       "sequence")
        raw()
        batch = genomes.copy()

        def ours(batch: np.ndarray = batch) -> None:
            ev.evaluate(batch)

        times = benchlib.interleave({"ours": ours, "raw": raw}, reps=reps, warmup=2)
        ratio = benchlib.paired_ratio(times["raw"]["cpu"], times["ours"]["cpu"])
        wall_ratio = benchlib.paired_ratio(times["raw"]["wall"], times["ours"]["wall"])
        switches = benchlib.involuntary_switches()
        section_reps = max(5, reps // 2)
        sections = breakdown(ev, batch, raw, reps=section_reps)
        switches = (benchlib.involuntary_switches() - switches) / (section_reps * share)
        cpu_raw = benchlib.median(times["raw"]["cpu"])
        raw_beside = sections["raw"]
        total_steps = steps * share
        out["cases"][case] = {
            "ratio_cpu": ratio,
            "ratio_wall": wall_ratio,
            "ours_steps_per_s_cpu": total_steps / benchlib.median(times["ours"]["cpu"]),
            "raw_steps_per_s_cpu": total_steps / cpu_raw,
            "ours_steps_per_s_wall": total_steps / benchlib.median(times["ours"]["wall"]),
            "raw_steps_per_s_wall": total_steps / benchlib.median(times["raw"]["wall"]),
            "times_s": times,
            "ours_sections_cpu_ms_per_episode": {k: v * 1e3 / share for k, v in sections.items()},
            "ours_sections_fraction_of_raw": {k: v / raw_beside for k, v in sections.items()},
            "involuntary_switches_per_episode": switches,
            "final_state_bitwise_equal": bool(np.array_equal(ours_finals, raw_final())),
            "raw": raw_how,
        }
        print(f"{creature:10s} {case:5s} ours/raw steps/s = {ratio['median']:.3f} CPU "
              f"(q25 {ratio['q25']:.3f}, q75 {ratio['q75']:.3f}), {wall_ratio['median']:.3f} "
              f"wall; raw {total_steps / cpu_raw:.0f} steps/CPU-s; bitwise equal "
              f"{out['cases'][case]['final_state_bitwise_equal']}; "
              f"{switches:.1f} involuntary switches/episode", file=sys.stderr)
        print("    ours per episode, CPU ms: " + ", ".join(
            f"{k} {v * 1e3 / share:.3f}" for k, v in sections.items()), file=sys.stderr)
    ev.close()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=1000, help="physics steps per episode")
    parser.add_argument("--reps", type=int, default=30, help="interleaved repetitions")
    parser.add_argument("--creatures", nargs="+", default=list(CREATURES), choices=CREATURES)
    args = parser.parse_args()
    machine = benchlib.machine_info()
    results = {c: bench_creature(c, args.steps, args.reps) for c in args.creatures}
    figures = []
    for creature, res in results.items():
        for case, r in res["cases"].items():
            goal = creature == "quadruped"
            value = r["ratio_cpu"]["median"]
            figures.append(benchlib.figure(
                f"sim efficiency, {creature}, {case}, {args.steps} steps", value,
                unit="x raw MuJoCo steps/s", at_least=GOAL if goal else None,
                how=(f"Evaluator.evaluate of a rank's share ({res['share']} genomes) vs "
                     f"{r['raw']}; same model and start "
                     f"state, final state bitwise equal: {r['final_state_bitwise_equal']}; "
                     f"median of {r['ratio_cpu']['n']} interleaved pairs, CPU time "
                     f"(wall-time ratio {r['ratio_wall']['median']:.3f}; "
                     f"{r['involuntary_switches_per_episode']:.1f} involuntary context "
                     "switches per episode)")))
    note = None
    if "quadruped" in results:
        parts = []
        for case, r in results["quadruped"]["cases"].items():
            f = r["ours_sections_fraction_of_raw"]
            extra = ", ".join(f"{k} {v:.1%}" for k, v in f.items()
                              if k not in ("raw", "total", "rollout calls"))
            parts.append(f"{case}: rollout calls {f['rollout calls'] - 1:+.1%}, {extra}")
        note = ("Simulation efficiency, where our time goes beyond raw stepping (quadruped, "
                f"per {args.steps}-step episode, as a fraction of the raw time): "
                + "; ".join(parts) + ".")
    details = {"steps": args.steps, "reps": args.reps, "creatures": results,
               "readme_note": note,
               "method": benchlib.method(__doc__)}
    benchlib.finish("sim_efficiency", "Simulation efficiency", machine, figures,
                                 details)


if __name__ == "__main__":
    main()
