"""Whether an imported model's pose stands, and a pose that does where the file's does not.

A pose stands when, after REST_SECONDS of the servos holding it (from the pose placed on the
floor), only the feet touch the floor: the geoms of each leg's last joint's body and below,
touching as analysis/feet.py counts it (a contact at a distance of at most its margin less
its gap). A file's keyframe can hold another pose (mini_cheetah's home folds the front legs
onto their thighs), and a gait learned from it crawls.

Where the file's pose does not stand, `search_pose` finds one: CMA-ES (pycma, seeded, so
every rank finds the same), from the middle of each range, over the angles of the first
leg's joints within their ranges, copied to every leg of as many joints as mirrored sharing
copies signals (sharing.mirror_flips: a joint that turns the opposite way gets the negated
angle), minimising after the rest

    10 n + 5 (1 - u) + ((h - HEIGHT_FRACTION L) / L)^2 + (s / L)^2

with n the bodies besides the legs' tips on the floor (a tip: the childless bodies of a foot,
so that a leg folded onto its knee does not stand), u the z component of the root's up axis,
h the hips' mean height above the floor, L the legs' mean reach (joint anchor to joint
anchor, then to the farthest point of the foot's geoms: the same in every pose) and s the
legs' mean horizontal distance from hip to tip (feet under the hips, not splayed). Legs of
another length, and joints in no leg, keep the file's angles.
"""

from __future__ import annotations

import cma
import mujoco
import numpy as np
from numpy.typing import NDArray

from evogen_dist.creatures.geometry import (creature_geoms, floor_gaps, floor_touches,
                                            foot_geoms, tip_geoms)
from evogen_dist.creatures.records import Creature
from evogen_dist.sharing import mirror_flips

REST_SECONDS = 1.0  # s the servos hold a pose before its floor contacts are read
# Hips at this fraction of the legs' reach (leg_reach): where the public quadrupeds' own
# standing poses put them by that measure (go1, go2, aliengo, spot, hyqreal2, dm_control's
# quadruped: 0.48 to 0.52), knees well bent.
HEIGHT_FRACTION = 0.5
_SEARCH = {"popsize": 8, "maxiter": 15, "seed": 1, "verbose": -9}


def rest(model: mujoco.MjModel, qpos: NDArray, ctrl: NDArray) -> mujoco.MjData:
    """The state after REST_SECONDS from qpos (nq,) at rest, the servos' targets ctrl (nu,)."""
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    data.ctrl[:] = ctrl
    mujoco.mj_step(model, data, nstep=max(1, round(REST_SECONDS / model.opt.timestep)))
    mujoco.mj_forward(model, data)
    return data


def off_feet(model: mujoco.MjModel, data: mujoco.MjData, feet: list[NDArray[np.int_]],
             root: int) -> list[str]:
    """Names of root's bodies besides the feet (geom ids) that touch the floor in data."""
    foot = set(np.concatenate(feet).tolist()) if feet else set()
    ours = set(creature_geoms(model, root).tolist())
    return sorted({model.body(model.geom_bodyid[g]).name for g in floor_touches(model, data)
                   if g in ours and g not in foot})


def rest_note(touching: list[str]) -> str:
    """Log line: what touched the floor besides the feet after the rest."""
    held = f"after {REST_SECONDS:g} s of the servos holding the standing pose"
    if not touching:
        return f"{held}, only the feet touch the floor"
    return f"{held}, {', '.join(touching)} touch the floor besides the feet"


def leg_reach(model: mujoco.MjModel, data: mujoco.MjData, joints: list[int],
              foot: NDArray[np.int_]) -> float:
    """m, the largest hip-to-foot distance of a leg (its joint ids hip to foot, its foot's
    geom ids) in any pose: anchor to anchor, then to the foot's farthest geom point."""
    anchors = data.xanchor[joints]
    links = float(np.sum(np.linalg.norm(np.diff(anchors, axis=0), axis=1)))
    tip = np.linalg.norm(data.geom_xpos[foot] - anchors[-1], axis=1) + model.geom_rbound[foot]
    return links + float(tip.max())


def search_pose(creature: Creature) -> dict[str, float]:
    """{joint name: rad} a standing pose for the legs' joints (module docstring)."""
    model = creature.model()
    legs = creature.legs
    jid = np.array([model.joint(n).id for n in creature.joint_names])
    reference = legs[0]
    copies = [leg for leg in legs if len(leg.joints) == len(reference.joints)]
    flips = mirror_flips(creature.joint_axes, copies, reference, creature.foot_motion)
    last = [int(jid[leg.joints[-1]]) for leg in legs]
    feet, tips = foot_geoms(model, last), tip_geoms(model, last)
    root = int(model.jnt_bodyid[np.flatnonzero(model.jnt_qposadr == creature.root_qposadr)[0]])
    standing = mujoco.MjData(model)
    standing.qpos[:] = creature.init_qpos
    mujoco.mj_kinematics(model, standing)
    reach = float(np.mean([leg_reach(model, standing, list(jid[list(leg.joints)]), f)
                           for leg, f in zip(legs, feet)]))
    hips = jid[[leg.joints[0] for leg in legs]]
    ref = list(reference.joints)
    low, high = creature.joint_range[ref, 0], creature.joint_range[ref, 1]

    def pose_of(x: NDArray) -> NDArray:
        """(J,) the joints' angles with the reference leg's at low + x (high - low)."""
        angles = np.array(creature.center)
        values = low + x * (high - low)
        for leg in copies:
            for value, j in zip(values, leg.joints):
                angles[j] = np.clip(-value if flips[j] else value, *creature.joint_range[j])
        return angles

    def cost(x: NDArray) -> float:
        angles = pose_of(np.clip(x, 0.0, 1.0))
        qpos = np.array(creature.init_qpos)
        qpos[creature.joint_qposadr] = angles
        placed = mujoco.MjData(model)
        placed.qpos[:] = qpos
        mujoco.mj_kinematics(model, placed)
        qpos[creature.root_qposadr + 2] -= min(floor_gaps(model, placed, root).values())
        after = rest(model, qpos, angles)
        up = after.xmat[root].reshape(3, 3)[2, 2]
        height = float(np.mean(after.xanchor[hips, 2]))
        under = np.array([after.geom_xpos[tip, :2].mean(axis=0) for tip in tips])
        splay = float(np.mean(np.linalg.norm(under - after.xanchor[hips, :2], axis=1)))
        return (10.0 * len(off_feet(model, after, tips, root)) + 5.0 * (1.0 - up)
                + ((height - HEIGHT_FRACTION * reach) / reach) ** 2 + (splay / reach) ** 2)

    # From the middle of each range: the file's pose is the one that does not stand.
    best = cma.fmin(cost, np.full(len(ref), 0.5), 0.3, {**_SEARCH, "bounds": [0.0, 1.0]})[0]
    angles = pose_of(best)
    return {creature.joint_names[j]: float(angles[j]) for leg in copies for j in leg.joints}
