"""Where a creature's geoms are: subtrees, and their distances to the floor."""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

from evogen_dist.creatures.records import PLANE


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
            for g in creature_geoms(model, root)
            if any(model.geom_contype[g] & model.geom_conaffinity[f]
                   or model.geom_contype[f] & model.geom_conaffinity[g] for f in floors)}


def foot_geoms(model: mujoco.MjModel, last_joints: list[int]) -> list[NDArray[np.int_]]:
    """(L,) geom ids of each leg's foot, the geoms on its last joint's body subtree, from the
    ids of the legs' last joints."""
    return [subtree_geoms(model, int(model.jnt_bodyid[j])) for j in last_joints]
