"""What closed-loop control costs: the reflex law at feedback.rate vs raw MuJoCo stepping.

Per creature, for what a rank evaluates each generation under the default objective (its
share P = popsize / 2 of the candidates, each scored on the nominal and the perturbed
episodes), five timings of the same genomes, interleaved:

- reflex: feedback.law=reflex as a rank evaluates it in a run: the share's candidates, one
  at a time (the work queue's unit, `Evaluator.chunk`), added to the rank's CandidateStream
  whenever it has a free slot, as the cluster's workers do (cluster.py). Every control tick
  (50 Hz, 5 steps at 4 ms) the law reads each episode's state and sets the tick's targets,
  and one `mujoco.rollout` call steps the episodes in the stream's slots together
  (STREAM_EPISODES), new episodes starting as others end;
- reflex, one call: `Evaluator.evaluate` on the whole share at once (every episode of the
  share in one batch), what the batching gives with no limit on its size;
- open loop: `Evaluator.evaluate` with feedback.law=open_loop (targets computed up front,
  one rollout call per episode chunk);
- raw: one `mujoco.rollout` call per episode over its whole precomputed (T, nu) open-loop
  control sequence, from the same start states: the fastest stepping MuJoCo offers;
- ticked: raw's control sequences stepped as the closed loop steps, one rollout call per
  tick for all episodes, each tick from the last one's states with the solver started cold:
  what the closed loop costs in MuJoCo alone. "reflex, one call" beside it is the law's and
  the loop's numpy work, the summaries and the costs; "reflex" beside that, what the smaller
  batches of the chunks cost.

The genomes are the first default CMA-ES population's candidates that do not fall, with every
feedback gain zero (the genome's midpoint) and the learning episodes' turn commands and pushes
off, so that all of them step every episode to its end (checked: the same number of steps).
Figure: median over interleaved repetitions of t_raw / t_ours, CPU time of this thread.

    python bench/feedback_cost.py [--reps 20] [--creatures quadruped hexapod biped_ball]
"""

from __future__ import annotations

import benchlib  # first: one BLAS/OpenMP thread, set before numpy loads

# isort: split
import argparse
import sys

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from evogen_dist.workqueue import chunks

CREATURES = ("quadruped", "hexapod", "biped_ball")
GOAL = 0.9


def upright_share(ev, overrides: list[str], share: int) -> np.ndarray:
    """(P, D) open-loop genomes: the first population's candidates that stay up, repeated."""
    from evogen_dist.schedule import make_es

    population = np.array(make_es(benchlib.compose_config(*overrides), ev.genome_map, 0).ask())
    result = ev.evaluate(population)
    upright = np.flatnonzero(~result.fell & ~result.diverged)
    if upright.size == 0:
        raise RuntimeError("every candidate of the first population fell")
    return population[np.resize(upright, share)]


def bench_creature(creature: str, reps: int) -> dict:
    base = [f"creature={creature}", "sharing=mirrored"]
    open_ev = benchlib.evaluator(*base, "feedback.law=open_loop")
    reflex_ev = benchlib.evaluator(*base, "feedback.law=reflex", "feedback.train_turn_deg=0",
                                   "feedback.train_push_speed=0")
    share = benchlib.compose_config(*base).optimizer.popsize // 2
    genomes = upright_share(open_ev, base, share)
    extra = reflex_ev.genome_map.size - open_ev.genome_map.size
    reflex_genomes = np.hstack([genomes, np.full((share, extra), 0.5)])  # zero gains
    check = reflex_ev.evaluate(reflex_genomes)
    if check.fell.any() or check.diverged.any():
        raise RuntimeError(f"{creature}: a genome falls under the law; steps would differ")

    model, data = open_ev.model, mujoco.MjData(open_ev.model)
    plans = open_ev.episodes
    steps = sum(p.n_steps for p in plans) * share
    engine = mj_rollout.Rollout(nthread=0)
    ctrls = [np.ascontiguousarray(c)[None] for c in open_ev.targets(genomes)]
    longest = max(p.n_steps for p in plans)
    state_out = np.empty((1, longest, open_ev.simulators[0].nstate))
    sensor_out = np.empty((1, longest, model.nsensordata))
    warm = np.zeros((1, model.nv))
    tick = reflex_ev.reflex.tick
    batch = np.concatenate(ctrls)[np.repeat(np.arange(share), len(plans))]  # (B, T, nu)
    batch_starts = np.stack([p.initial_state for p in plans] * share)
    ticks = [np.ascontiguousarray(batch[:, k:k + tick]) for k in range(0, longest, tick)]
    tick_out = np.empty((len(batch), tick, state_out.shape[-1]))
    tick_sensors = np.empty((len(batch), tick, model.nsensordata))
    cold = np.zeros((len(batch), model.nv))

    def ticked() -> None:
        now = batch_starts.copy()
        for ctrl in ticks:
            engine.rollout([model] * len(batch), [data], now, ctrl, skip_checks=True,
                           nstep=tick, initial_warmstart=cold, state=tick_out,
                           sensordata=tick_sensors)
            now = tick_out[:, -1].copy()

    def raw() -> None:
        for ctrl in ctrls:
            for plan in plans:
                n = plan.n_steps
                engine.rollout([model], [data], plan.initial_state[None], ctrl[:, :n],
                               skip_checks=True, nstep=n, initial_warmstart=warm,
                               state=state_out[:, :n], sensordata=sensor_out[:, :n])

    pieces = chunks(share, reflex_ev.chunk)  # as the work queue cuts a share
    stream = reflex_ev.population_work(ranks=2)

    def streamed() -> None:  # as cluster.py's workers feed their stream
        todo = list(pieces)
        while todo or stream.busy:
            while todo and (stream.hungry or not stream.busy):
                lo, hi = todo.pop(0)
                stream.add(lo, reflex_genomes[lo:hi])
            stream.step()

    times = benchlib.interleave({
        "reflex": streamed,
        "reflex, one call": lambda: reflex_ev.evaluate(reflex_genomes),
        "open loop": lambda: open_ev.evaluate(genomes),
        "raw": raw,
        "ticked": ticked}, reps=reps, warmup=2)
    out = {"share": share, "chunks": [hi - lo for lo, hi in pieces],
           "stream_episodes": stream.capacity,
           "episodes_per_candidate": len(plans), "steps": steps,
           "control_tick_steps": reflex_ev.reflex.tick,
           "control_rate_hz": 1.0 / (reflex_ev.reflex.tick * model.opt.timestep),
           "gain_entries": extra, "times_s": times}
    for case in ("reflex", "reflex, one call", "open loop", "ticked"):
        ratio = benchlib.paired_ratio(times["raw"]["cpu"], times[case]["cpu"])
        out[case] = {"ratio_cpu": ratio,
                     "over_raw_cpu": benchlib.paired_ratio(times[case]["cpu"],
                                                           times["raw"]["cpu"])["median"],
                     "steps_per_s_cpu": steps / benchlib.median(times[case]["cpu"])}
        print(f"{creature:10s} {case:9s} ours/raw steps/s = {ratio['median']:.3f} CPU "
              f"(q25 {ratio['q25']:.3f}, q75 {ratio['q75']:.3f})", file=sys.stderr)
    open_ev.close()
    reflex_ev.close()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--reps", type=int, default=20, help="interleaved repetitions")
    parser.add_argument("--creatures", nargs="+", default=list(CREATURES), choices=CREATURES)
    args = parser.parse_args()
    machine = benchlib.machine_info()
    results = {c: bench_creature(c, args.reps) for c in args.creatures}
    load = f"1-minute load average {machine['load_average_at_start'][0]:.1f} at the start, " \
        f"{benchlib.load_average()[0]:.1f} at the end"
    figures, where = [], []
    for creature, r in results.items():
        value = r["reflex"]["ratio_cpu"]["median"]
        figures.append(benchlib.figure(
            f"closed-loop sim efficiency, {creature}", value, unit="x raw MuJoCo steps/s",
            at_least=GOAL,
            how=(f"Evaluator.evaluate, feedback.law=reflex at {r['control_rate_hz']:g} Hz, of a "
                 f"rank's share ({r['share']} genomes x {r['episodes_per_candidate']} "
                 f"episodes) through the rank's stream of {r['stream_episodes']} episodes "
                 f"in chunks of {r['chunks'][0]}, as a run evaluates it, vs one "
                 f"mujoco.rollout call per episode over its open-loop targets; the whole "
                 f"share in one call {r['reflex, one call']['ratio_cpu']['median']:.3f}, "
                 f"open loop beside it "
                 f"{r['open loop']['ratio_cpu']['median']:.3f}, the same steps in one rollout "
                 f"call per tick {r['ticked']['ratio_cpu']['median']:.3f}; median of "
                 f"{r['reflex']['ratio_cpu']['n']} interleaved repetitions, CPU time; {load}")))
        ticked, whole = r["ticked"]["over_raw_cpu"], r["reflex, one call"]["over_raw_cpu"]
        reflex = r["reflex"]["over_raw_cpu"]
        where.append(f"{creature}: MuJoCo stepped per tick {ticked - 1:+.1%}, the law, the "
                     f"loop, the summaries and the costs {whole - ticked:+.1%}, the stream "
                     f"instead of one call {reflex - whole:+.1%}")
    note = ("Closed-loop cost, where the time goes beyond raw stepping (medians of the paired "
            "ratios to raw; the episodes of a share stepped together, one rollout call per "
            "50 Hz tick, the whole share at once or through the rank's stream, whose slots "
            "take a new episode as one ends, the solver started cold at "
            "every tick so that an episode does not depend on the batch): "
            f"{'; '.join(where)}; {load}.")
    benchlib.finish("feedback_cost", "Closed-loop cost", machine, figures,
                    {"reps": args.reps, "creatures": results, "readme_note": note,
                     "method": benchlib.method(__doc__)})


if __name__ == "__main__":
    main()
