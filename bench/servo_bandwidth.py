"""How fast each model's servos can follow its gaits: natural frequency over the top of the
frequency search interval, with the proportional kp alone and with the floor of
creature.servo_frequency_ratio.

A PD servo of stiffness kp on a joint of inertia I (the diagonal of the joint-space inertia
matrix at the standing pose, armature included) has the natural frequency
f_n = sqrt(kp / I) / 2 pi; critically damped, it follows a sinusoid at f with
1 / (1 + (f / f_n)^2) of its amplitude. Printed per model: f_n / f_top, median and least
over its joints, f_top the top of the frequency search interval (search.top_frequency; for a
built-in creature, sharing.bounds' omega).

    python bench/servo_bandwidth.py quadruped hexapod bench/models/ant/ant.xml tests/data/*.xml
"""

from __future__ import annotations

import argparse

import numpy as np

from evogen_dist.config import CreatureConfig, SharingConfig
from evogen_dist.creatures import build_creature
from evogen_dist.creatures.geometry import posed


def ratios(creature_arg: str, floor: float) -> np.ndarray:
    """(J,) f_n / f_top of each servo of a built-in (by name) or an MJCF file, built with
    creature.servo_frequency_ratio = floor."""
    if creature_arg.endswith(".xml"):
        cfg = CreatureConfig(name="mjcf", path=creature_arg, servo_frequency_ratio=floor)
    else:
        cfg = CreatureConfig(name=creature_arg)
    creature = build_creature(cfg, timestep=0.004)
    model = creature.model()
    _, inertia = posed(model, creature.init_qpos)
    natural = np.sqrt(model.actuator_gainprm[:, 0] / inertia[creature.joint_dofadr])
    top = (creature.search_bounds["omega"][:, 1].max() if creature.search_bounds
           else SharingConfig().bounds["omega"][1])
    return natural / top


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("creatures", nargs="+", help="built-in names or MJCF files")
    args = parser.parse_args()
    default = CreatureConfig().servo_frequency_ratio
    print(f"{'creature':28s} {'kp proportional':>22s} {f'with the floor {default:g}':>22s}")
    for name in args.creatures:
        plain, floored = ratios(name, 0.0), ratios(name, default)
        print(f"{name.split('/')[-1]:28s} {np.median(plain):9.2f} (least {plain.min():4.2f})"
              f" {np.median(floored):9.2f} (least {floored.min():4.2f})")


if __name__ == "__main__":
    main()
