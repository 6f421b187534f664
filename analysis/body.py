"""The creature as a run file describes it: compiled model, legs, root, size and mass.

A run may be analysed where its creature file does not exist, so nothing here builds the
creature from its config. Schema-2 files log the creature's description as the run built it
(RunHeader.body: legs, joint axes, root, standing height, body length, mass); only the model's
own tables (actuators' ctrlrange, geoms and their colours) are read from the logged model.
Schema-1 files, which logged no description, are described by analysis/legacy_body.py.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from evogen_dist.config import Config
from evogen_dist.creatures import Leg, creature_geoms, mujoco_message, search
from evogen_dist.creatures.geometry import foot_motion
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
    held_joints: tuple[int, ...] = ()  # indices into joint_names held at their pose
    # (J, 3) m/rad, foot velocity per joint rate at the start pose (geometry.foot_motion),
    # as the run derived it for sharing.flips=motion; None for schema-1 files
    foot_motion: NDArray[np.float64] | None = None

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
    """The Body of `run` (cfg: the run's logged config; schema-1 files re-derive from it)."""
    header = run.header
    model = compile_model(run)
    if header.body is None:
        from evogen_dist.analysis.legacy_body import derive_body

        return derive_body(run, cfg, model)
    described = header.body
    index = {name: j for j, name in enumerate(header.joint_names)}
    try:
        actuator_joint = np.array([index[name] for name in header.actuator_joints])
    except KeyError as exc:
        raise AnalysisError(f"{run.path}: actuator joint {exc} is not one of the header's "
                            "joints") from None
    if model.nu != len(actuator_joint):
        raise AnalysisError(f"{run.path}: expected {len(actuator_joint)} actuators in the "
                            f"logged model, found {model.nu}")
    free = np.flatnonzero((model.jnt_type == _FREE)
                          & (model.jnt_qposadr == described.root_qposadr))
    if free.size == 0:
        raise AnalysisError(f"{run.path}: the logged model has no free joint at qpos "
                            f"address {described.root_qposadr}")
    root = int(model.jnt_bodyid[free[0]])
    legs = tuple(Leg(leg.name, tuple(index[name] for name in leg.joints), leg.side)
                 for leg in described.legs)
    search_bounds = None
    joints = np.array([model.joint(name).id for name in header.joint_names])
    data = mujoco.MjData(model)
    data.qpos[:] = header.init_qpos
    mujoco.mj_forward(model, data)
    if cfg.creature.name == "mjcf":  # as creatures.assembly derived them, at the start pose
        hips = [int(joints[leg.joints[0]]) for leg in legs]
        search_bounds = search.from_model(model, data, joints, hips, int(free[0]))[0]
    return Body(
        model=model,
        joint_names=tuple(header.joint_names),
        legs=legs,
        joint_axes=np.asarray(described.joint_axes),
        actuator_joint=actuator_joint,
        ctrl_range=model.actuator_ctrlrange.copy(),
        root_body=root,
        root_qposadr=described.root_qposadr,
        standing_height=described.standing_height,
        body_length=described.body_length,
        mass=described.mass,
        geom_rgba=model.geom_rgba[creature_geoms(model, root)].copy(),
        search_bounds=search_bounds,
        held_joints=tuple(index[name] for name in described.held),
        foot_motion=foot_motion(model, data, joints, [leg.joints for leg in legs]),
    )


def genome_map(run: Run, cfg: Config, body: Body) -> GenomeMap:
    """The run's genome layout, rebuilt from the file, checked against the logged gait."""
    gmap = build_genome_map(body, cfg.sharing, cfg.feedback)
    if gmap.names != tuple(run.header.genome_names):
        raise AnalysisError(f"{run.path}: cannot rebuild the genome layout from the file "
                            f"({gmap.size} entries, the run logged "
                            f"{len(run.header.genome_names)}); only the best candidate can "
                            "be replayed")
    gait = run.gait
    if gait is not None and gait.joint_params is not None:
        rebuilt = gmap.to_params(gait.genome)
        if not np.allclose(rebuilt, gait.joint_params[:, :4], rtol=0, atol=1e-12):
            raise AnalysisError(f"{run.path}: the rebuilt genome layout does not reproduce "
                                "the logged gait's joint parameters; only the gait can be "
                                "replayed")
    return gmap


def joint_params(run: Run, cfg: Config, body: Body, genome: NDArray[np.float64]
                 ) -> NDArray[np.float64]:
    """(J, 5) a, omega, theta, lambda, center of a logged genome (D,)."""
    gmap = genome_map(run, cfg, body)
    center = run.header.init_qpos[body.model.jnt_qposadr[
        [body.model.joint(n).id for n in body.joint_names]]]
    return np.column_stack([gmap.to_params(genome), center])
