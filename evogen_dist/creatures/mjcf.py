"""User MJCF files (creature=mjcf): parse, gather assets, read the file's actuator strengths,
strip actuators, sensors, keyframes and the scenery that is not a floor, and find the legs."""

from __future__ import annotations

import math
import os

import mujoco
import numpy as np
from numpy.typing import NDArray

from evogen_dist.config import ConfigError, CreatureConfig, creature_label
from evogen_dist.creatures.records import (FREE, HINGE, PLANE, Draft, compile_spec,
                                           joint_range_of, mujoco_message)


def load_mjcf(cfg: CreatureConfig) -> Draft:
    """Parse creature.path, gather its files, and strip actuators, sensors, keyframes and
    scenery."""
    label = f"creature.path: {cfg.path}"
    path = os.path.abspath(cfg.path or "")
    if not os.path.isfile(path):
        raise ConfigError(f"creature.path: no such MJCF file {cfg.path!r}")
    try:
        spec = mujoco.MjSpec.from_file(path)
    except ValueError as err:
        raise ConfigError(f"{label} cannot be parsed as MJCF: {mujoco_message(err)}") from None
    assets = _gather_assets(spec, label)
    free = [b for b in spec.worldbody.bodies if any(j.type == FREE for j in b.joints)]
    if not free:
        raise ConfigError(f"{label} has no free-floating root (a body under <worldbody> with a "
                          "free joint), expected one")
    walkers = [b for b in free if any(j.type == HINGE for j in b.find_all("joint"))]
    if not walkers:
        raise ConfigError(f"{label} has no hinge joints under its free root body, expected "
                          "at least one")
    root = walkers[0]
    _name_anonymous(root)
    hinges = [j.name for j in root.find_all("joint") if j.type == HINGE]
    original = compile_spec(spec, label)  # for keyframe "home" and the model order of the joints
    hinges.sort(key=lambda name: original.joint(name).id)
    home = original.key("home").qpos.copy() if any(k.name == "home" for k in spec.keys) else None
    pose = _pose_from_config(cfg, original, hinges)
    notes = ["standing pose: " + ("the file's keyframe home" if home is not None else
                                  "the file's qpos0 (it has no keyframe home)")
             + (f", with creature.pose for {', '.join(pose)}" if pose else "")]
    torque_limits = file_torque_limits(original, hinges)
    stiffness = {joint: kp for joint, kp in file_stiffness(original, hinges).items()
                 if joint in torque_limits}  # the file's servo, strength and stiffness
    for element in [*spec.actuators, *spec.sensors, *spec.keys]:
        spec.delete(element)
    removed = _drop_scenery(spec, root, original)
    if removed:
        notes.append("removed what is neither the creature nor a floor (a gait is learned and "
                     f"tested on open flat ground): {', '.join(removed)}")
        if home is not None:
            home = _home_without_scenery(home, original, compile_spec(spec, label))
    legs = _legs_from_config(cfg, hinges) if cfg.legs else _legs_from_tree(root)
    return Draft(creature_label(cfg.name, path), spec, root, hinges, legs, pose, home, [], assets,
                 label, torque_limits=torque_limits, stiffness=stiffness, notes=notes,
                 imported=True)


def file_torque_limits(model: mujoco.MjModel, hinges: list[str]) -> dict[str, float]:
    """{hinge: the largest torque (N m) the file's own actuators and joint limits allow it}, for
    the hinges the file says it of: |gear| x an actuator's largest force, which its forcerange
    and, for a motor, |gain x ctrlrange| limit; a joint's actuatorfrcrange caps it. Position
    servos without a forcerange, tendon and other transmissions say nothing about one joint."""
    limits: dict[str, float] = {}
    for name in hinges:
        joint = model.joint(name).id
        strengths = []
        for a in _joint_actuators(model, joint):
            forces = []  # the actuator's largest force, by each limit that applies
            if model.actuator_forcelimited[a]:
                forces.append(float(np.abs(model.actuator_forcerange[a]).max()))
            if (model.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED
                    and model.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE
                    and model.actuator_ctrllimited[a]):  # a motor: force = gain ctrl
                forces.append(abs(float(model.actuator_gainprm[a, 0]))
                              * float(np.abs(model.actuator_ctrlrange[a]).max()))
            if forces:
                strengths.append(abs(float(model.actuator_gear[a, 0])) * min(forces))
        if model.jnt_actfrclimited[joint]:
            strengths = [min([*strengths, float(np.abs(model.jnt_actfrcrange[joint]).max())])]
        if strengths and max(strengths) > 0:
            limits[name] = max(strengths)
    return limits


def file_stiffness(model: mujoco.MjModel, hinges: list[str]) -> dict[str, float]:
    """{hinge: kp (N m/rad)} of the file's position servos on a joint (a fixed gain with the
    affine bias -gain x length: force = kp (ctrl - q)), gear^2 x gain; the stiffest where a
    joint has several."""
    stiffness: dict[str, float] = {}
    for name in hinges:
        kp = [float(model.actuator_gear[a, 0] ** 2 * model.actuator_gainprm[a, 0])
              for a in _joint_actuators(model, model.joint(name).id)
              if model.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED
              and model.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_AFFINE
              and model.actuator_gainprm[a, 0] > 0
              and model.actuator_biasprm[a, 1] == -model.actuator_gainprm[a, 0]]
        if kp:
            stiffness[name] = max(kp)
    return stiffness


def _joint_actuators(model: mujoco.MjModel, joint: int) -> NDArray[np.int_]:
    """Ids of the actuators that drive `joint` directly (joint transmission)."""
    return np.flatnonzero((model.actuator_trntype == mujoco.mjtTrn.mjTRN_JOINT)
                          & (model.actuator_trnid[:, 0] == joint))


def _drop_scenery(spec: mujoco.MjSpec, root: mujoco.MjsBody, model: mujoco.MjModel
                  ) -> list[str]:
    """Delete the world's other bodies that move or collide (a ball, a door, another robot)
    and its collidable geoms that are neither an upward plane nor a height field (walls,
    obstacles), with the equalities, contact pairs, excludes, cameras and lights that name
    them; their names.
    `model` is `spec` compiled, for the geoms' orientation."""
    bodies = [b for b in spec.worldbody.bodies if b is not root and (
        b.find_all("joint") or any(_collides(g) for g in b.find_all("geom")))]
    geoms = [g for g in spec.worldbody.geoms if _collides(g) and not (
        g.type == mujoco.mjtGeom.mjGEOM_HFIELD
        or (g.type == PLANE and _normal_z(model, g.id) >= FLOOR_NORMAL_Z))]
    gone = {g.name for g in geoms} | {b.name for b in bodies}
    for body in bodies:
        gone |= {e.name for kind in ("body", "joint", "geom", "site")
                 for e in body.find_all(kind)}
    gone.discard("")
    references = [e for e in spec.equalities if {e.name1, e.name2} & gone]
    references += [p for p in spec.pairs if {p.geomname1, p.geomname2} & gone]
    references += [x for x in spec.excludes if {x.bodyname1, x.bodyname2} & gone]
    references += [v for v in [*spec.cameras, *spec.lights] if v.targetbody in gone]
    names = [f"body {b.name or '(unnamed)'}" for b in bodies]
    names += [f"geom {g.name or '(unnamed)'}" for g in geoms]
    for element in [*references, *geoms, *bodies]:
        spec.delete(element)
    return names


FLOOR_NORMAL_Z = math.cos(math.radians(8.0))  # a world plane tilted less than this is a floor


def _collides(geom: mujoco.MjsGeom) -> bool:
    return bool(geom.contype or geom.conaffinity)


def _normal_z(model: mujoco.MjModel, geom: int) -> float:
    """z component of a world geom's normal (its frame's z axis)."""
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, model.geom_quat[geom])
    return float(rot[8])


def _home_without_scenery(home: NDArray[np.float64], original: mujoco.MjModel,
                          stripped: mujoco.MjModel) -> NDArray[np.float64]:
    """(nq of `stripped`,) keyframe `home` of `original` (its qpos) for the joints left."""
    qpos = stripped.qpos0.copy()
    for joint in range(stripped.njnt):
        source = original.joint(stripped.joint(joint).name)
        width = len(source.qpos0)
        start = int(stripped.jnt_qposadr[joint])
        qpos[start:start + width] = home[source.qposadr[0]:source.qposadr[0] + width]
    return qpos


def _gather_assets(spec: mujoco.MjSpec, label: str) -> dict[str, bytes]:
    """Read every file the spec refers to into {plain name: bytes} and point the spec at the
    plain names, so that the saved MJCF compiles anywhere with these assets."""
    assets: dict[str, bytes] = {}
    dirs = {"mesh": spec.meshdir, "texture": spec.texturedir}
    elements = [("mesh", e) for e in spec.meshes] + [("texture", e) for e in spec.textures]
    elements += [("mesh", e) for e in [*spec.hfields, *spec.skins]]
    for kind, element in elements:
        if not element.file:
            continue
        file = os.path.join(spec.modelfiledir, dirs[kind], element.file)
        try:
            with open(file, "rb") as handle:
                content = handle.read()
        except OSError:
            raise ConfigError(f"{label} refers to a missing file {file}") from None
        name = os.path.basename(element.file)
        stem, ext = os.path.splitext(name)
        serial = 1
        while name in assets and assets[name] != content:
            name, serial = f"{stem}_{serial}{ext}", serial + 1
        assets[name] = content
        element.file = name
    spec.meshdir = ""
    spec.texturedir = ""
    spec.assets = assets
    return assets


def _name_anonymous(root: mujoco.MjsBody) -> None:
    """Name the unnamed bodies and joints of the creature: actuators and excludes need names."""
    root.name = root.name or "root"
    for i, body in enumerate(root.find_all("body")):
        body.name = body.name or f"body{i}"
    for i, joint in enumerate(root.find_all("joint")):
        joint.name = joint.name or f"joint{i}"


def _hinges(body: mujoco.MjsBody) -> list[str]:
    """Names of the hinges of `body` and its whole subtree, in tree order."""
    return [j.name for j in body.find_all("joint") if j.type == HINGE]


def _legs_from_tree(root: mujoco.MjsBody) -> list[tuple[str, list[str]]]:
    """The legs: every unbranched chain of bodies that holds hinges and hangs from the root or
    from a branching body (one with two or more such subtrees), named after its first body.

    A branching body's own hinges (a spine segment carrying a pair of legs and the next
    segment, say) belong to no leg; a leg with two jointed toes would split the same way.
    """
    legs = []
    for child in root.bodies:
        if not _hinges(child):
            continue
        if _is_chain(child):
            legs.append((child.name, _hinges(child)))
        else:
            legs += _legs_from_tree(_first_branch(child))
    return legs


def _jointed_children(body: mujoco.MjsBody) -> list[mujoco.MjsBody]:
    return [child for child in body.bodies if _hinges(child)]


def _first_branch(body: mujoco.MjsBody) -> mujoco.MjsBody:
    """The first body at or below `body` with two or more jointed subtrees."""
    while len(children := _jointed_children(body)) == 1:
        body = children[0]
    return body


def _is_chain(body: mujoco.MjsBody) -> bool:
    return len(_jointed_children(_first_branch(body))) == 0


def _pose_from_config(cfg: CreatureConfig, model: mujoco.MjModel, hinges: list[str]
                      ) -> dict[str, float]:
    """creature.pose: hinge -> standing angle (rad), each within its joint's range."""
    pose = {}
    for joint, angle in (cfg.pose or {}).items():
        if joint not in hinges:
            raise ConfigError(f"creature.pose.{joint}: unknown hinge joint in {cfg.path}, "
                              f"expected one of {', '.join(hinges)}")
        low, high = joint_range_of(model, model.joint(joint).id)
        if not low <= angle <= high:
            raise ConfigError(f"creature.pose.{joint}: expected an angle within the joint's "
                              f"range [{low:.4g}, {high:.4g}] rad, got {angle}")
        pose[joint] = float(angle)
    return pose


def _legs_from_config(cfg: CreatureConfig, hinges: list[str]) -> list[tuple[str, list[str]]]:
    """creature.legs: leg name -> its hinge joints hip to foot."""
    legs, seen = [], set()
    for leg, joints in (cfg.legs or {}).items():
        if not joints:
            raise ConfigError(f"creature.legs.{leg}: expected a list of hinge joints, got none")
        for joint in joints:
            if joint not in hinges:
                raise ConfigError(f"creature.legs.{leg}: unknown hinge joint {joint!r} in "
                                  f"{cfg.path}, expected one of {', '.join(hinges)}")
            if joint in seen:
                raise ConfigError(f"creature.legs.{leg}: joint {joint!r} is already in "
                                  "another leg")
            seen.add(joint)
        legs.append((leg, list(joints)))
    return legs
