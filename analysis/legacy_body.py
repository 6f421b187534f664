"""The Body of a schema-1 run file, which logged no description of its creature: re-derived
from the logged model (model_xml + assets) at the logged start pose (init_qpos), with the
definitions evogen_dist.creatures used when such files were written:

- root: the body with the free joint whose subtree holds the actuated joints;
- legs: as the run logged them (a root attribute `legs`); in files from before that,
  creature.legs of the config if given, else each child subtree of the root holding actuated
  joints, joints in model order (hip to foot), side from the hip's y in the root frame;
- body length: x-extent of the world box around the creature's geoms at the start pose.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

from evogen_dist.config import Config
from evogen_dist.creatures import Leg, creature_geoms, world_aabb
from evogen_dist.runlog import Run

from evogen_dist.analysis.body import Body
from evogen_dist.analysis.runs import AnalysisError

_FREE = mujoco.mjtJoint.mjJNT_FREE


def derive_body(run: Run, cfg: Config, model: mujoco.MjModel) -> Body:
    """The Body of schema-1 `run` from its compiled `model` (cfg: for creature.legs)."""
    header = run.header
    try:
        joints = np.array([model.joint(name).id for name in header.joint_names])
        actuated = [model.joint(name).id for name in header.actuator_joints]
    except KeyError as exc:
        raise AnalysisError(f"{run.path}: joint {exc} of the header is not in the logged "
                            "model") from None
    if model.nu != len(actuated) or len(actuated) == 0:
        raise AnalysisError(f"{run.path}: expected {len(actuated)} actuators in the logged "
                            f"model, found {model.nu}")
    data = mujoco.MjData(model)
    if header.init_qpos.shape != (model.nq,):
        raise AnalysisError(f"{run.path}: init_qpos has shape {header.init_qpos.shape}, the "
                            f"model has nq = {model.nq}")
    data.qpos[:] = header.init_qpos
    mujoco.mj_forward(model, data)

    root = int(model.body_rootid[model.jnt_bodyid[joints[0]]])
    free = np.flatnonzero((model.jnt_bodyid == root) & (model.jnt_type == _FREE))
    if free.size == 0:
        raise AnalysisError(f"{run.path}: the logged model has no free-floating root")
    root_qposadr = int(model.jnt_qposadr[free[0]])
    geoms = creature_geoms(model, root)
    low, high = world_aabb(model, data, geoms)
    body_length = float(high[0] - low[0])

    index = {name: j for j, name in enumerate(header.joint_names)}
    logged = run.legacy_body.legs if run.legacy_body is not None else None
    if logged is not None:  # as the run used them
        legs = [Leg(name, tuple(index[m] for m in members), side)
                for name, members, side in logged]
    else:  # a file from before the legs were logged: the rules of that version
        root_rot = data.xmat[root].reshape(3, 3)
        legs = []
        for name, members in _leg_table(model, cfg, root, joints, header.joint_names):
            hip = root_rot.T @ (data.xanchor[model.joint(members[0]).id] - data.xpos[root])
            side = 0 if abs(hip[1]) <= 1e-3 * body_length else int(np.sign(hip[1]))
            legs.append(Leg(name, tuple(index[m] for m in members), side))

    return Body(
        model=model,
        joint_names=tuple(header.joint_names),
        legs=tuple(legs),
        joint_axes=data.xaxis[joints].copy(),
        actuator_joint=np.array([index[name] for name in header.actuator_joints]),
        ctrl_range=model.actuator_ctrlrange.copy(),
        root_body=root,
        root_qposadr=root_qposadr,
        standing_height=float(header.init_qpos[root_qposadr + 2]),
        body_length=body_length,
        mass=float(model.body_subtreemass[root]),
        geom_rgba=model.geom_rgba[geoms].copy(),
    )


def _leg_table(model: mujoco.MjModel, cfg: Config, root: int, joints: NDArray[np.int_],
               names: tuple[str, ...]) -> list[tuple[str, list[str]]]:
    """[(leg name, its joint names hip to foot)]: creature.legs, or the root's child subtrees."""
    if cfg.creature.legs:
        known = set(names)
        return [(leg, [j for j in members if j in known])
                for leg, members in cfg.creature.legs.items()
                if any(j in known for j in members)]
    legs: dict[int, list[str]] = {}
    for jid in sorted(int(j) for j in joints):
        body = int(model.jnt_bodyid[jid])
        while body != root and int(model.body_parentid[body]) != root:
            body = int(model.body_parentid[body])
        if body != root:
            legs.setdefault(body, []).append(model.joint(jid).name)
    return [(model.body(b).name, members) for b, members in sorted(legs.items())]
