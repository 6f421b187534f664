"""The creature as a run file describes it: compiled model, legs, root, size and mass.

A run may be analysed where its creature file does not exist, so nothing here builds the
creature from its config: the numbers are read from the logged model (model_xml + assets) at
the logged start pose (init_qpos), with the same definitions as evogen_dist.creatures:

- root: the body with the free joint whose subtree holds the actuated joints;
- legs: as the run logged them (RunHeader.legs); in files from before that, creature.legs of
  the config if given, else each child subtree of the root holding actuated joints, joints in
  model order (hip to foot), side from the hip's y in the root frame;
- body length: x-extent of the world box around the creature's geoms at the start pose;
- joint range of actuator k: its ctrlrange (what the servo clips its target to).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from evogen_dist.config import Config
from evogen_dist.creatures import Leg, creature_geoms, mujoco_message, search, world_aabb
from evogen_dist.runlog import Run
from evogen_dist.sharing import GenomeMap, build_genome_map

from evogen_dist.analysis.runs import AnalysisError

_FREE = mujoco.mjtJoint.mjJNT_FREE


@dataclass(frozen=True, eq=False)
class Body:
    """What analysis needs of the creature; J actuated joints (header.joint_names order)."""

    model: mujoco.MjModel
    joint_names: tuple[str, ...]  # (J,)
    legs: tuple[Leg, ...]
    joint_axes: NDArray[np.float64]  # (J, 3) world-frame axes at the start pose
    actuator_joint: NDArray[np.int_]  # (nu,) index into joint_names of each actuator's joint
    ctrl_range: NDArray[np.float64]  # (nu, 2) rad, each actuator's target range
    root_body: int  # body id of the free-floating root
    root_qposadr: int  # qpos address of the root's free joint: x y z qw qx qy qz
    standing_height: float  # m, root z at the start pose
    body_length: float  # m, x-extent of the creature at the start pose
    mass: float  # kg, the creature's total mass
    geom_rgba: NDArray[np.float32]  # (G, 4) colours of the creature's geoms
    # kind -> (J, 2) search intervals from the shape (imported models), as the run used them
    search_bounds: dict[str, NDArray[np.float64]] | None = None

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)


def compile_model(run: Run) -> mujoco.MjModel:
    """The logged model, compiled with its logged assets."""
    try:
        return mujoco.MjModel.from_xml_string(run.header.model_xml, dict(run.header.assets))
    except ValueError as exc:
        raise AnalysisError(f"{run.path}: the logged model does not compile: "
                            f"{mujoco_message(exc)}") from None


def body_of(run: Run, cfg: Config) -> Body:
    """The Body of `run` (cfg: the run's logged config, for creature.legs)."""
    header = run.header
    model = compile_model(run)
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
    if header.legs is not None:  # as the run used them
        legs = [Leg(name, tuple(index[m] for m in members), side)
                for name, members, side in header.legs]
    else:  # a file from before the legs were logged: the rules of that version
        root_rot = data.xmat[root].reshape(3, 3)
        legs = []
        for name, members in _leg_table(model, cfg, root, joints, header.joint_names):
            hip = root_rot.T @ (data.xanchor[model.joint(members[0]).id] - data.xpos[root])
            side = 0 if abs(hip[1]) <= 1e-3 * body_length else int(np.sign(hip[1]))
            legs.append(Leg(name, tuple(index[m] for m in members), side))

    actuator_joint = np.array([index[name] for name in header.actuator_joints])
    search_bounds = None
    if cfg.creature.name == "mjcf":  # as creatures.assembly derives them
        hips = [int(joints[leg.joints[0]]) for leg in legs]
        search_bounds = search.from_model(model, data, joints, hips, int(free[0]))[0]
    return Body(
        model=model,
        joint_names=tuple(header.joint_names),
        legs=tuple(legs),
        joint_axes=data.xaxis[joints].copy(),
        actuator_joint=actuator_joint,
        ctrl_range=model.actuator_ctrlrange.copy(),
        root_body=root,
        root_qposadr=root_qposadr,
        standing_height=float(header.init_qpos[root_qposadr + 2]),
        body_length=body_length,
        mass=float(model.body_subtreemass[root]),
        geom_rgba=model.geom_rgba[geoms].copy(),
        search_bounds=search_bounds,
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


def genome_map(run: Run, cfg: Config, body: Body) -> GenomeMap:
    """The run's genome layout, rebuilt from the file, checked against the logged best."""
    gmap = build_genome_map(body, cfg.sharing)
    if gmap.names != tuple(run.header.genome_names):
        raise AnalysisError(f"{run.path}: cannot rebuild the genome layout from the file "
                            f"({gmap.size} entries, the run logged "
                            f"{len(run.header.genome_names)}); only the best candidate can "
                            "be replayed")
    best = run.best
    if best is not None:
        rebuilt = gmap.to_params(best.genome)
        if not np.allclose(rebuilt, best.joint_params[:, :4], rtol=0, atol=1e-12):
            raise AnalysisError(f"{run.path}: the rebuilt genome layout does not reproduce "
                                "the logged best's joint parameters; only the best candidate "
                                "can be replayed")
    return gmap


def joint_params(run: Run, cfg: Config, body: Body, genome: NDArray[np.float64]
                 ) -> NDArray[np.float64]:
    """(J, 5) a, omega, theta, lambda, center of a logged genome (D,)."""
    gmap = genome_map(run, cfg, body)
    center = run.header.init_qpos[body.model.jnt_qposadr[
        [body.model.joint(n).id for n in body.joint_names]]]
    return np.column_stack([gmap.to_params(genome), center])
