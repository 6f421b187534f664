"""How fast a model's legs can walk it without flight: an upper bound in body lengths/s.

A joint that sweeps +-A (rad) as a sinusoid at angular frequency w needs a peak torque of
I A w^2, with I the joint's inertia at the standing pose (the diagonal of the joint-space
inertia matrix, armature included). The servo's torque limit tau so caps the frequency at
f = sqrt(tau / (I A)) / 2 pi (gravity and the ground's forces left out). In a gait without
flight or slip the body moves at most as far per stride as a stance foot sweeps in x, dx (m,
the foot's lowest point over the sweep): the speed is at most dx f. Smaller sweeps allow
higher frequencies, so every sweep within the range is tried (60 steps of it) and the best
kept. Each joint of the first leg gets its bound; their sum bounds the leg, since the foot's
sweep is at most the sum of the joints' sweeps. A gait with flight phases (bounding,
leaping) is not bound by it.

    python bench/stride_bound.py bench/models/ant/ant.xml tests/data/ant_like.xml
"""

from __future__ import annotations

import argparse
import math

import mujoco
import numpy as np

from evogen_dist.config import CreatureConfig
from evogen_dist.creatures import build_creature
from evogen_dist.creatures.geometry import posed, tip_geoms


SAMPLES = 60  # angles across a joint's range


def foot_point(model: mujoco.MjModel, data: mujoco.MjData, geoms: np.ndarray
               ) -> tuple[int, np.ndarray]:
    """The body of the lowest point of `geoms` at the pose in `data` (capsule and cylinder
    ends, other geoms' centers) and that point (3,) in the body's frame."""
    points = []
    for g in geoms:
        center, axis = data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3)[:, 2]
        if model.geom_type[g] in (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER):
            half = model.geom_size[g, 1]
            points += [(g, center + half * axis), (g, center - half * axis)]
        else:
            points.append((g, center))
    geom, lowest = min(points, key=lambda p: p[1][2])
    body = int(model.geom_bodyid[geom])
    return body, data.xmat[body].reshape(3, 3).T @ (lowest - data.xpos[body])


def bounds(path: str) -> list[dict]:
    """One row per joint of the first leg: its range, inertia, torque, and the sweep, its
    frequency cap and foot travel in x that give the highest speed bound."""
    creature = build_creature(CreatureConfig(name="mjcf", path=path), timestep=0.004)
    model = creature.model()
    data, inertia = posed(model, creature.init_qpos)
    leg = creature.legs[0]
    last = model.joint(creature.joint_names[leg.joints[-1]]).id
    tip, foot = foot_point(model, data, tip_geoms(model, [last])[0])
    rows = []
    for j in leg.joints:
        joint = model.joint(creature.joint_names[j]).id
        low, high = creature.joint_range[j]
        angles = np.linspace(low, high, SAMPLES + 1)
        x = np.empty(len(angles))
        for i, angle in enumerate(angles):
            data.qpos[:] = creature.init_qpos
            data.qpos[model.jnt_qposadr[joint]] = angle
            mujoco.mj_kinematics(model, data)
            x[i] = (data.xpos[tip] + data.xmat[tip].reshape(3, 3) @ foot)[0]
        dof = int(model.jnt_dofadr[joint])
        torque = float(model.actuator_forcerange[j, 1])
        best = {"bound_bl_s": 0.0}
        for width in range(1, SAMPLES + 1):  # a sweep over `width` samples of the range
            amplitude = (high - low) * width / SAMPLES / 2
            frequency = math.sqrt(torque / (inertia[dof] * amplitude)) / (2 * math.pi)
            sweep = max(np.ptp(x[i:i + width + 1]) for i in range(SAMPLES - width + 1))
            if sweep * frequency / creature.body_length > best["bound_bl_s"]:
                best = {"bound_bl_s": sweep * frequency / creature.body_length,
                        "amplitude_deg": math.degrees(amplitude), "f_max_hz": frequency,
                        "sweep_m": sweep}
        rows.append({"model": path, "joint": creature.joint_names[j],
                     "range_deg": np.degrees([low, high]).round(1).tolist(),
                     "inertia": inertia[dof], "armature": float(model.dof_armature[dof]),
                     "torque": torque, "body_length": creature.body_length,
                     "f_max_hz": 0.0, "sweep_m": 0.0, "amplitude_deg": 0.0, **best})
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", nargs="+", metavar="FILE.xml")
    args = parser.parse_args()
    for path in args.models:
        rows = bounds(path)
        for r in rows:
            print(f"{path}  {r['joint']:<18} range {r['range_deg']} deg  I {r['inertia']:.4g} "
                  f"kg m^2 (armature {r['armature']:.3g})  torque {r['torque']:.3g} N m  "
                  f"best: +-{r['amplitude_deg']:.0f} deg at f <= {r['f_max_hz']:.2f} Hz, foot "
                  f"sweep {r['sweep_m']:.3f} m  "
                  f"-> <= {r['bound_bl_s']:.2f} BL/s (body length {r['body_length']:.3f} m)")
        print(f"{path}: at most {sum(r['bound_bl_s'] for r in rows):.2f} body lengths/s "
              "(the joints' bounds added)")


if __name__ == "__main__":
    main()
