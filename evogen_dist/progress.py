"""What a run says while it runs: its first lines about the body, and a line per generation.

The per-generation line shows generation (0-based, as in the run file), evaluations, the best
so far and the generation's median cost, the forward distance in metres of the generation's
best, sigma, evaluations per second, elapsed time and the time left by the nearest budget.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from evogen_dist.config import Config
from evogen_dist.creatures import Creature
from evogen_dist.evaluate import Evaluation
from evogen_dist.sharing import GenomeMap, given_bounds


_SIDES = {1: "left", -1: "right", 0: "midline"}


def describe_legs(cfg: Config, creature: Creature, genome_map: GenomeMap,
                  switch: int) -> list[str]:
    """The run's first lines about the body: which legs, where from, and how they share
    (switch: the generation per_joint's mirrored prior frees the deviations)."""
    origin = ("built in" if cfg.creature.name != "mjcf" else
              "from creature.legs" if cfg.creature.legs else "found from the kinematic tree")
    names = creature.joint_names
    legs = "; ".join(f"{leg.name} ({_SIDES[leg.side]}: {', '.join(names[j] for j in leg.joints)})"
                     for leg in creature.legs) or "none"
    lines = [*creature.notes, f"legs, {origin}: {legs}"]
    overridden = {kind: b for kind, b in given_bounds(cfg.sharing).items()
                  if creature.search_bounds and kind in creature.search_bounds}
    if overridden:
        units = {"a": "rad", "omega": "rad/s"}
        lines.append("search intervals from sharing.bounds instead of the shape: " + ", ".join(
            f"{kind} {b[0]:.4g} to {b[1]:.4g} {units.get(kind, '')}".rstrip()
            for kind, b in overridden.items()))
    loose = [names[j] for j in np.flatnonzero(creature.leg_of_joint < 0)
             if j not in creature.held_joints]
    if loose:
        lines.append(f"joints in no leg, each with its own parameters: {', '.join(loose)}")
    if genome_map.reference_leg is not None:
        own = [leg.name for leg in creature.legs if leg.name != genome_map.reference_leg
               and leg.name not in genome_map.copied_legs]
        copied = (f"{genome_map.reference_leg} is learned and copied to "
                  f"{', '.join(genome_map.copied_legs)}")
        if cfg.sharing.mode == "per_joint":  # the mirrored prior
            copied = (f"the search starts mirrored ({copied}); from generation {switch} each "
                      "copied joint also searches its own deviation (sharing.prior=mirrored)")
        if own:
            copied += f"; with their own parameters (another number of joints): {', '.join(own)}"
        lines.append(copied)
    if genome_map.has_feedback:
        fb = cfg.feedback
        n_gains = len(np.unique(genome_map.gain_source[genome_map.gain_source >= 0]))
        turns = (f"; the perturbed episodes are commanded to turn +-{fb.train_turn_deg:g} deg"
                 if fb.train_turn_deg and cfg.sim.perturbations else "")
        lines.append(f"feedback: reflex law at {fb.rate:g} Hz, {n_gains} gains learned with "
                     f"the signals (docs/feedback.md){turns}")
    return lines


@dataclass
class Progress:
    """Budget bookkeeping and the per-generation line."""

    cfg: Config
    started: float = field(default_factory=time.perf_counter)
    elapsed_before: float = 0.0  # s spent in earlier sessions of a resumed run

    def elapsed(self) -> float:
        return self.elapsed_before + time.perf_counter() - self.started

    def eta(self, generations_done: int, evaluations: int) -> float:
        o = self.cfg.optimizer
        fractions = [generations_done / o.max_generations]
        if o.max_evaluations:
            fractions.append(evaluations / o.max_evaluations)
        if o.max_wall_time:
            fractions.append(self.elapsed() / o.max_wall_time)
        done = max(fractions)
        return self.elapsed() * (1 - done) / done if done > 0 else math.inf

    def line(self, generation: int, evaluations: int, ev: Evaluation, sigma: float,
             best_cost: float, wall: float) -> str:
        """Progress after generation `generation` (0-based, as in the run file)."""
        i_best = int(np.argmin(ev.costs))
        return (f"gen {generation:4d}  evals {evaluations:6d}  best {best_cost:9.4f}  "
                f"median {np.median(ev.costs):9.4f}  forward {ev.distance[i_best]:6.2f} m  "
                f"sigma {sigma:.3f}  evals/s {len(ev.costs) / wall:6.1f}  "
                f"elapsed {clock(self.elapsed())}  "
                f"eta {clock(self.eta(generation + 1, evaluations))}")


def clock(seconds: float) -> str:
    """A duration (s) as m:ss or h:mm:ss; --:-- when it is not finite."""
    if not math.isfinite(seconds):
        return "--:--"
    minutes, secs = divmod(int(round(seconds)), 60)
    if minutes >= 60:
        return f"{minutes // 60}:{minutes % 60:02d}:{secs:02d}"
    return f"{minutes}:{secs:02d}"
