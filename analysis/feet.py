"""The feet of a replayed creature: which leg's foot touches the floor after each step.

A leg's foot is every geom on the body of its last (most distal) joint and on that body's
descendants (the shin with its foot sphere, a foot body below an ankle, toes). The floor is
every geom of the world body (the plane, and any terrain a model brings). A foot touches
when MuJoCo's collision finds a contact between one of its geoms and the floor at a distance
of at most the pair's margin less its gap (mjContact.includemargin): a contact MuJoCo's
solver acts on. With zero margins that is a distance <= 0 (touching or penetrating); a model
with margins (gymnasium's ant: 0.01 m on every geom) stands on feet a little apart from the
floor. Each state is set with mj_setState, then mj_kinematics and mj_collision: positions
and collisions only, no dynamics.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

from evogen_dist.creatures import Leg, geometry
from evogen_dist.rollout import FULLPHYSICS


def foot_geoms(model: mujoco.MjModel, legs: tuple[Leg, ...], joint_names: tuple[str, ...]
               ) -> list[NDArray[np.int_]]:
    """(L,) the geom ids of each leg's foot: the geoms on its last joint's body subtree.
    joint_names: (J,) the names the legs' joint indices refer to."""
    return geometry.foot_geoms(model, [model.joint(joint_names[leg.joints[-1]]).id
                                       for leg in legs])


def floor_contacts(model: mujoco.MjModel, feet: list[NDArray[np.int_]],
                   states: NDArray[np.float64]) -> NDArray[np.bool_]:
    """(S, L) whether each foot (its geom ids, foot_geoms) touches the floor in each full
    physics state of states (S, nstate) (mjSTATE_FULLPHYSICS, as rollout.Simulator writes)."""
    data = mujoco.MjData(model)
    leg_of_geom = np.full(model.ngeom, -1)
    for leg, geoms in enumerate(feet):
        leg_of_geom[geoms] = leg
    touching = np.zeros((len(states), len(feet)), dtype=bool)
    for k, state in enumerate(states):
        mujoco.mj_setState(model, data, state, FULLPHYSICS)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_collision(model, data)
        legs = leg_of_geom[geometry.floor_touches(model, data)]
        touching[k, legs[legs >= 0]] = True
    return touching
