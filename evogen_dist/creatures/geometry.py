"""Where a creature's geoms are: subtrees, and their distances to the floor."""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np
from numpy.typing import NDArray

from evogen_dist.creatures.records import PLANE


def posed(model: mujoco.MjModel, qpos: NDArray) -> tuple[mujoco.MjData, NDArray]:
    """MjData at pose qpos (nq,) after mj_forward, and the diagonal (nv,) of the joint-space
    inertia matrix there (kg m^2 for hinges, armature included)."""
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_forward(model, data)
    inertia = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, inertia)
    return data, np.diag(inertia).copy()


def creature_geoms(model: mujoco.MjModel, root: int) -> NDArray[np.int_]:
    """Ids of the geoms on the bodies of root's subtree (root: a child of the world)."""
    return np.flatnonzero(model.body_rootid[model.geom_bodyid] == root)


def subtree_geoms(model: mujoco.MjModel, body: int) -> NDArray[np.int_]:
    """Ids of the geoms on `body` and its descendants (any body)."""
    in_subtree = np.zeros(model.nbody, dtype=bool)
    for b in range(model.nbody):  # parents come before children in a compiled model
        in_subtree[b] = b == body or (b > 0 and in_subtree[model.body_parentid[b]])
    return np.flatnonzero(in_subtree[model.geom_bodyid])


def floor_gaps(model: mujoco.MjModel, data: mujoco.MjData, root: int) -> dict[int, float]:
    """{geom id: m} the distance to the floor planes (world-body planes) of each of root's
    geoms that can collide with one, at data's positions (after mj_kinematics)."""
    floors = [g for g in range(model.ngeom)
              if model.geom_bodyid[g] == 0 and model.geom_type[g] == PLANE]
    return {int(g): min(mujoco.mj_geomDistance(model, data, int(g), f, 1e3, None)
                        for f in floors)
            for g in creature_geoms(model, root) if any(can_collide(model, g, f) for f in floors)}


def can_collide(model: mujoco.MjModel, g1: int, g2: int) -> bool:
    """Whether MuJoCo's contype/conaffinity filter lets geoms g1 and g2 collide."""
    return bool(model.geom_contype[g1] & model.geom_conaffinity[g2]
                or model.geom_contype[g2] & model.geom_conaffinity[g1])


def floor_touches(model: mujoco.MjModel, data: mujoco.MjData) -> NDArray[np.int_]:
    """Ids of the geoms (not the world body's) in a contact with a world-body geom that the
    solver acts on, in data's contacts (after mj_collision): at a distance of at most the
    pair's margin less its gap (mjContact.includemargin); with zero margins, <= 0."""
    contact = data.contact
    real = contact.dist <= contact.includemargin
    ends = np.concatenate([contact.geom1[real], contact.geom2[real]])
    others = np.concatenate([contact.geom2[real], contact.geom1[real]])
    on_floor = (model.geom_bodyid[others] == 0) & (model.geom_bodyid[ends] != 0)
    return ends[on_floor]


def foot_geoms(model: mujoco.MjModel, last_joints: list[int]) -> list[NDArray[np.int_]]:
    """(L,) geom ids of each leg's foot, the geoms on its last joint's body subtree, from the
    ids of the legs' last joints."""
    return [subtree_geoms(model, int(model.jnt_bodyid[j])) for j in last_joints]


def tip_geoms(model: mujoco.MjModel, last_joints: list[int]) -> list[NDArray[np.int_]]:
    """(L,) geom ids of each leg's tip: the geoms of the bodies without children below its
    last joint (a foot body under a shin, else the shin), where a standing leg touches down."""
    parents = set(model.body_parentid[1:].tolist())
    tips = []
    for foot in foot_geoms(model, last_joints):
        leaf = [g for g in foot if int(model.geom_bodyid[g]) not in parents]
        tips.append(np.array(leaf or foot, dtype=np.int_))
    return tips


def foot_motion(model: mujoco.MjModel, data: mujoco.MjData, joints: NDArray[np.int_],
                legs: Sequence[Sequence[int]]) -> NDArray[np.float64]:
    """(J, 3) m per rad: the velocity of each leg's foot (the mean position of its tip geoms)
    per unit rate of each of its joints, axis x (foot - anchor), at data's pose (after
    mj_kinematics); joints (J,) ids, legs: each leg's indices into joints, hip to foot. Zero
    for a joint in no leg."""
    motion = np.zeros((len(joints), 3))
    tips = tip_geoms(model, [int(joints[leg[-1]]) for leg in legs])
    for leg, tip in zip(legs, tips):
        foot = (data.geom_xpos[tip].mean(axis=0) if len(tip) else
                data.xpos[model.jnt_bodyid[joints[leg[-1]]]])  # a leg without geoms
        for j in leg:
            joint = int(joints[j])
            motion[j] = np.cross(data.xaxis[joint], foot - data.xanchor[joint])
    return motion
