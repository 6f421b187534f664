"""The simulated bodies: the paper's quadruped, hexapod and biped with a ball, and user MJCF files.

`build_creature` turns a CreatureConfig into a `Creature`: the MJCF text of the complete model
(floor, lights, camera "track", one PD position servo per actuated hinge) plus what the
controller and the cost need to know about it (joints, legs, standing pose, size, mass).

Conventions of the built-in creatures (metres, radians, +x forward, +z up, +y left):
- A joint's zero is the straight leg: pointing down (quadruped, biped) or sideways (hexapod).
  The standing pose `center` bends the legs away from zero.
- A right leg's hinge axes are the mirror images of the left leg's, as rotation axes
  ((x, y, z) -> (-x, y, -z)), so one signal applied to both moves them as mirror images.
  A positive hip pitch (quadruped, biped) or hip yaw (hexapod) swings the foot backward.

Every actuated hinge gets the same servo (paper Sec. 2.2): with tau_ref = m g h (total mass,
|gravity|, standing root height), kp = kp_scale tau_ref, damping from `dampratio`, torque
limited to +-torque_scale tau_ref, target limited to the joint range, and a rotor inertia
(joint armature) of at least armature_scale m h^2.

User MJCF files (creature=mjcf) keep their bodies, geoms, options and collision filtering;
their actuators, sensors and keyframes are replaced. The standing pose is keyframe "home" or
qpos0, hinges clipped into their ranges, lowered or raised until the lowest geom touches the
floor (a pure function of the file: nothing is simulated).

The numbers in a `Creature` are read from the model compiled from `Creature.xml` itself (MJCF
text keeps 6 digits), so `Creature.model()` is exactly the model they describe; its keyframe
"home" holds init_qpos and the center targets.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from evogen_dist.config import ConfigError, CreatureConfig

FRICTION = (1.0, 0.005, 0.0001)  # sliding, torsional, rolling
FOOT_RADIUS_SCALE = 1.25  # foot radius / limb radius: feet are what touches the floor
TRACK_CAMERA = "track"
FLOOR = "floor"

_HINGE = mujoco.mjtJoint.mjJNT_HINGE
_FREE = mujoco.mjtJoint.mjJNT_FREE
_PLANE = mujoco.mjtGeom.mjGEOM_PLANE
_CAPSULE = mujoco.mjtGeom.mjGEOM_CAPSULE
_SPHERE = mujoco.mjtGeom.mjGEOM_SPHERE
_BOX = mujoco.mjtGeom.mjGEOM_BOX

_RGBA = {
    "torso": (0.93, 0.55, 0.18, 1.0),  # orange
    "hip": (0.55, 0.27, 0.60, 1.0),  # plum
    "thigh": (0.16, 0.66, 0.64, 1.0),  # teal
    "shin": (0.22, 0.42, 0.83, 1.0),  # blue
    "foot": (0.16, 0.16, 0.22, 1.0),  # charcoal
    "ball": (0.86, 0.22, 0.30, 1.0),  # red
}


@dataclass(frozen=True)
class Leg:
    """One leg: its actuated joints from hip (proximal) to foot (distal)."""

    name: str  # e.g. "leg_fl", "leg_hr", "leg_ml"
    joints: tuple[int, ...]  # indices into Creature.joint_names, hip to foot
    side: int  # +1 left (hip at y > 0), -1 right (y < 0), 0 on the midline


@dataclass(frozen=True, eq=False)
class Creature:
    """A compiled-and-described body. Arrays are read-only; J actuated hinges, actuator i drives
    joint i."""

    name: str
    xml: str  # MJCF of the complete model we simulate (floor, actuators included), radians
    assets: dict[str, bytes]  # files the xml refers to by plain name (meshes, textures)
    joint_names: tuple[str, ...]  # the J actuated hinge joints
    legs: tuple[Leg, ...]
    joint_axes: NDArray[np.float64]  # (J, 3) world-frame unit axis of each joint, standing pose
    center: NDArray[np.float64]  # (J,) standing-pose angle of each joint, rad
    joint_range: NDArray[np.float64]  # (J, 2) rad; [-pi, pi] for unlimited joints
    init_qpos: NDArray[np.float64]  # (nq,) start of every episode: standing, feet on the floor
    init_qvel: NDArray[np.float64]  # (nv,) zeros
    root_qposadr: int  # qpos address of the free root joint: x y z qw qx qy qz
    root_qveladr: int  # qvel address of the free root joint: v (world frame), omega (body frame)
    standing_height: float  # root z at init_qpos, m
    body_length: float  # x-extent of the whole creature at the standing pose, m
    mass: float  # total mass, kg
    tau_ref: float  # m g h, N m: the unit of the servo gains and torque limits
    joint_qposadr: NDArray[np.int_]  # (J,) qpos address of each actuated joint
    joint_dofadr: NDArray[np.int_]  # (J,) qvel address of each actuated joint
    leg_of_joint: NDArray[np.int_]  # (J,) index into legs, -1 for a joint in no leg

    def model(self) -> mujoco.MjModel:
        """Compile `xml` with `assets`: a fresh model on every call (about 10 ms)."""
        return mujoco.MjModel.from_xml_string(self.xml, self.assets)


@dataclass
class _Draft:
    """A creature's spec before servos, placement and scenery."""

    name: str
    spec: mujoco.MjSpec
    root: mujoco.MjsBody  # the body with the free joint, a child of the world
    joints: list[str]  # actuated hinges, in model order
    legs: list[tuple[str, list[str]]]  # leg name, joint names hip to foot
    pose: dict[str, float]  # standing angles of hinges, on top of `home`
    home: NDArray[np.float64] | None  # (nq,) standing qpos before placement; None: qpos0
    feet: list[str]  # geoms that must all touch the floor when standing (built-ins)
    assets: dict[str, bytes]
    label: str  # what error messages name: "creature.path: FILE" or "creature.name: NAME"


def build_creature(cfg: CreatureConfig, *, timestep: float) -> Creature:
    """The creature `cfg.name` with the servo gains of `cfg`, simulated with `timestep` (s)."""
    builders: dict[str, Callable[[CreatureConfig], _Draft]] = {
        "quadruped": _quadruped,
        "hexapod": _hexapod,
        "biped_ball": _biped_ball,
        "mjcf": _load_mjcf,
    }
    if cfg.name not in builders:
        raise ConfigError(f"creature.name: expected one of {', '.join(builders)}, "
                          f"got {cfg.name!r}")
    draft = builders[cfg.name](cfg)
    return _finish(draft, cfg, timestep)


# ---------------------------------------------------------------------------------------------
# Built-in creatures

# Standing pose of the built-ins, rad.
_STAND_HIP_PITCH = 0.5  # quadruped, biped: thigh swung back; the knee puts the foot under the hip
_STAND_LIFT = 0.35  # hexapod: femur raised above horizontal
_STAND_SPLAY = 0.25  # hexapod: tibia tilted outward from vertical
_STAND_YAW = 0.4  # hexapod: front feet swung forward, hind feet backward

# Leg tables: name, hip x as a fraction of the torso half-length (+ front), side (+1 left).
_QUADRUPED_LEGS = (
    ("leg_fl", 0.8, +1),
    ("leg_fr", 0.8, -1),
    ("leg_hl", -0.8, +1),
    ("leg_hr", -0.8, -1),
)
_HEXAPOD_LEGS = (
    ("leg_fl", 0.8, +1),
    ("leg_fr", 0.8, -1),
    ("leg_ml", 0.0, +1),
    ("leg_mr", 0.0, -1),
    ("leg_hl", -0.8, +1),
    ("leg_hr", -0.8, -1),
)
_BIPED_LEGS = (
    ("leg_l", 0.5, +1),
    ("leg_r", 0.5, -1),
)
_BALL_BEHIND = 0.5  # biped: ball centre behind the torso's rear face, in ball radii


def _mirror_axis(axis: tuple[float, float, float], side: int) -> list[float]:
    """A left leg's rotation axis, mirrored (y -> -y) for a right leg (side -1)."""
    x, y, z = axis
    return [x, y, z] if side >= 0 else [-x, y, -z]


def _shin_tilt(cfg: CreatureConfig) -> float:
    """Forward tilt of the shin from vertical (rad) that puts the foot under the hip when the
    thigh is swung back by _STAND_HIP_PITCH."""
    return math.asin(min(1.0, cfg.thigh_length * math.sin(_STAND_HIP_PITCH) / cfg.shin_length))


def _hip_y(cfg: CreatureConfig) -> float:
    """|y| of the joint at the outer end of the hip stub: a limb radius plus the sprawl outside
    the torso side, so that a limb hanging from it clears the torso by stance_width."""
    return cfg.torso_width / 2 + cfg.limb_radius + cfg.stance_width


class _Parts:
    """Adds the geoms and joints of a built-in creature: the creature's density, friction,
    limb radius and colours."""

    def __init__(self, cfg: CreatureConfig) -> None:
        self.cfg = cfg

    def geom(self, body: mujoco.MjsBody, name: str, part: str, **kwargs) -> None:
        body.add_geom(name=name, rgba=_RGBA[part], density=self.cfg.density, friction=FRICTION,
                      **kwargs)

    def limb(self, body: mujoco.MjsBody, name: str, part: str, start: list[float],
             end: list[float], radius: float | None = None) -> None:
        """A capsule from `start` to `end` (body frame, m), of the limb radius by default."""
        self.geom(body, name, part, type=_CAPSULE, fromto=start + end,
                  size=[radius or self.cfg.limb_radius, 0, 0])

    def foot(self, body: mujoco.MjsBody, name: str, pos: list[float]) -> None:
        self.geom(body, name, "foot", type=_SPHERE, pos=pos,
                  size=[FOOT_RADIUS_SCALE * self.cfg.limb_radius, 0, 0])

    @staticmethod
    def hinge(body: mujoco.MjsBody, name: str, axis: tuple[float, float, float], side: int,
              joint_range: tuple[float, float]) -> None:
        """A limited hinge at the body origin; `axis` is the left leg's."""
        body.add_joint(name=name, type=_HINGE, axis=_mirror_axis(axis, side),
                       range=list(joint_range), limited=mujoco.mjtLimited.mjLIMITED_TRUE)

    def torso_spec(self, name: str) -> tuple[mujoco.MjSpec, mujoco.MjsBody]:
        """A radian spec holding the torso box, which carries the free root joint."""
        spec = mujoco.MjSpec()
        spec.modelname = name
        spec.compiler.degree = False
        torso = spec.worldbody.add_body(name="torso")
        torso.add_freejoint(name="root")
        c = self.cfg
        self.geom(torso, "torso", "torso", type=_BOX,
                  size=[c.torso_length / 2, c.torso_width / 2, c.torso_height / 2])
        return spec, torso


def _built(spec: mujoco.MjSpec, torso: mujoco.MjsBody, legs: list[tuple[str, list[str]]],
           pose: dict[str, float], feet: list[str]) -> _Draft:
    joints = [joint for _, leg_joints in legs for joint in leg_joints]
    return _Draft(spec.modelname, spec, torso, joints, legs, pose, None, feet, {},
                  f"creature.name: {spec.modelname}")


def _quadruped(cfg: CreatureConfig) -> _Draft:
    """12 DoF: hip roll (abduction), hip pitch and knee per leg; the knees point backward."""
    parts = _Parts(cfg)
    spec, torso = parts.torso_spec("quadruped")
    stub = _hip_y(cfg) - cfg.torso_width / 2
    foot = [0.0, 0.0, -cfg.shin_length]
    tilt = _shin_tilt(cfg)
    legs, pose = [], {}
    for leg, hip_x, side in _QUADRUPED_LEGS:
        hip = torso.add_body(name=leg, pos=[hip_x * cfg.torso_length / 2,
                                            side * cfg.torso_width / 2, 0.0])
        parts.hinge(hip, f"{leg}_hip_roll", (1, 0, 0), side, (-0.6, 0.6))
        stub_end = [0.0, side * stub, 0.0]
        parts.limb(hip, f"{leg}_hip", "hip", [0.0, 0.0, 0.0], stub_end)
        thigh = hip.add_body(name=f"{leg}_thigh", pos=stub_end)
        parts.hinge(thigh, f"{leg}_hip_pitch", (0, 1, 0), side, (-1.5, 1.5))
        parts.limb(thigh, f"{leg}_thigh", "thigh", [0.0, 0.0, 0.0], [0.0, 0.0, -cfg.thigh_length])
        shin = thigh.add_body(name=f"{leg}_shin", pos=[0.0, 0.0, -cfg.thigh_length])
        parts.hinge(shin, f"{leg}_knee", (0, 1, 0), side, (-2.6, 0.0))
        parts.limb(shin, f"{leg}_shin", "shin", [0.0, 0.0, 0.0], foot)
        parts.foot(shin, f"{leg}_foot", foot)
        joints = [f"{leg}_hip_roll", f"{leg}_hip_pitch", f"{leg}_knee"]
        legs.append((leg, joints))
        pose |= dict(zip(joints, [0.0, _STAND_HIP_PITCH, -(_STAND_HIP_PITCH + tilt)], strict=True))
    return _built(spec, torso, legs, pose, [f"{leg}_foot" for leg, _ in legs])


def _hexapod(cfg: CreatureConfig) -> _Draft:
    """18 DoF, insect-like: hip yaw, hip lift and knee per leg, the legs sprawled sideways."""
    parts = _Parts(cfg)
    spec, torso = parts.torso_spec("hexapod")
    stub = _hip_y(cfg) - cfg.torso_width / 2
    legs, pose = [], {}
    for leg, hip_x, side in _HEXAPOD_LEGS:
        coxa = torso.add_body(name=leg, pos=[hip_x * cfg.torso_length / 2,
                                             side * cfg.torso_width / 2, 0.0])
        parts.hinge(coxa, f"{leg}_hip_yaw", (0, 0, 1), side, (-0.9, 0.9))
        stub_end = [0.0, side * stub, 0.0]
        parts.limb(coxa, f"{leg}_hip", "hip", [0.0, 0.0, 0.0], stub_end)
        femur = coxa.add_body(name=f"{leg}_thigh", pos=stub_end)
        parts.hinge(femur, f"{leg}_hip_lift", (1, 0, 0), side, (-1.0, 1.2))
        knee = [0.0, side * cfg.thigh_length, 0.0]
        parts.limb(femur, f"{leg}_thigh", "thigh", [0.0, 0.0, 0.0], knee)
        tibia = femur.add_body(name=f"{leg}_shin", pos=knee)
        parts.hinge(tibia, f"{leg}_knee", (1, 0, 0), side, (-2.6, 0.0))
        foot = [0.0, side * cfg.shin_length, 0.0]
        parts.limb(tibia, f"{leg}_shin", "shin", [0.0, 0.0, 0.0], foot)
        parts.foot(tibia, f"{leg}_foot", foot)
        joints = [f"{leg}_hip_yaw", f"{leg}_hip_lift", f"{leg}_knee"]
        legs.append((leg, joints))
        yaw = -_STAND_YAW * float(np.sign(hip_x))
        knee = -(_STAND_LIFT + math.pi / 2 - _STAND_SPLAY)
        pose |= dict(zip(joints, [yaw, _STAND_LIFT, knee], strict=True))
    return _built(spec, torso, legs, pose, [f"{leg}_foot" for leg, _ in legs])


def _biped_ball(cfg: CreatureConfig) -> _Draft:
    """6 DoF: hip, knee and ankle pitch per leg with flat capsule feet, and a ball behind the
    torso on an unactuated hinge (a wheel): the creature stands on two feet and the ball."""
    if cfg.foot_length <= 0:
        raise ConfigError(f"creature.foot_length: biped_ball needs a flat foot, expected > 0, "
                          f"got {cfg.foot_length}")
    parts = _Parts(cfg)
    spec, torso = parts.torso_spec("biped_ball")
    tilt = _shin_tilt(cfg)
    foot_radius = FOOT_RADIUS_SCALE * cfg.limb_radius
    heel = 0.25 * cfg.foot_length  # the ankle sits above the rear quarter of the foot
    legs, pose = [], {}
    for leg, hip_x, side in _BIPED_LEGS:
        hip = [hip_x * cfg.torso_length / 2, side * _hip_y(cfg), 0.0]
        parts.limb(torso, f"{leg}_hip", "hip", [hip[0], side * cfg.torso_width / 2, 0.0], hip)
        thigh = torso.add_body(name=leg, pos=hip)
        parts.hinge(thigh, f"{leg}_hip", (0, 1, 0), side, (-1.5, 1.5))
        knee = [0.0, 0.0, -cfg.thigh_length]
        parts.limb(thigh, f"{leg}_thigh", "thigh", [0.0, 0.0, 0.0], knee)
        shin = thigh.add_body(name=f"{leg}_shin", pos=knee)
        parts.hinge(shin, f"{leg}_knee", (0, 1, 0), side, (-2.6, 0.0))
        ankle = [0.0, 0.0, -cfg.shin_length]
        parts.limb(shin, f"{leg}_shin", "shin", [0.0, 0.0, 0.0], ankle)
        foot = shin.add_body(name=f"{leg}_foot", pos=ankle)
        parts.hinge(foot, f"{leg}_ankle", (0, 1, 0), side, (-1.6, 1.6))
        parts.limb(foot, f"{leg}_foot", "foot", [-heel, 0.0, 0.0],
                   [cfg.foot_length - heel, 0.0, 0.0], radius=foot_radius)
        joints = [f"{leg}_hip", f"{leg}_knee", f"{leg}_ankle"]
        legs.append((leg, joints))
        pose |= dict(zip(joints, [_STAND_HIP_PITCH, -(_STAND_HIP_PITCH + tilt), tilt], strict=True))
    # The ball touches the floor when the soles do.
    hip_height = (cfg.thigh_length * math.cos(_STAND_HIP_PITCH)
                  + cfg.shin_length * math.cos(tilt) + foot_radius)
    rear = [-cfg.torso_length / 2, 0.0, 0.0]
    center = [rear[0] - _BALL_BEHIND * cfg.ball_radius, 0.0, cfg.ball_radius - hip_height]
    parts.limb(torso, "tail", "torso", rear, center)
    ball = torso.add_body(name="ball", pos=center)
    ball.add_joint(name="ball_roll", type=_HINGE, axis=[0, 1, 0],
                   limited=mujoco.mjtLimited.mjLIMITED_FALSE)
    parts.geom(ball, "ball", "ball", type=_SPHERE, size=[cfg.ball_radius, 0, 0])
    return _built(spec, torso, legs, pose, [*(f"{leg}_foot" for leg, _ in legs), "ball"])


# ---------------------------------------------------------------------------------------------
# User MJCF files


def _load_mjcf(cfg: CreatureConfig) -> _Draft:
    """Parse creature.path, gather its files, and strip actuators, sensors and keyframes."""
    label = f"creature.path: {cfg.path}"
    path = os.path.abspath(cfg.path or "")
    if not os.path.isfile(path):
        raise ConfigError(f"creature.path: no such MJCF file {cfg.path!r}")
    try:
        spec = mujoco.MjSpec.from_file(path)
    except ValueError as err:
        raise ConfigError(f"{label} cannot be parsed as MJCF: {mujoco_message(err)}") from None
    assets = _gather_assets(spec, label)
    free = [b for b in spec.worldbody.bodies if any(j.type == _FREE for j in b.joints)]
    if not free:
        raise ConfigError(f"{label} has no free-floating root (a body under <worldbody> with a "
                          "free joint), expected one")
    walkers = [b for b in free if any(j.type == _HINGE for j in b.find_all("joint"))]
    if not walkers:
        raise ConfigError(f"{label} has no hinge joints under its free root body, expected "
                          "at least one")
    root = walkers[0]
    _name_anonymous(root)
    hinges = [j.name for j in root.find_all("joint") if j.type == _HINGE]
    original = _compile(spec, label)  # for keyframe "home" and the model order of the joints
    hinges.sort(key=lambda name: original.joint(name).id)
    home = original.key("home").qpos.copy() if any(k.name == "home" for k in spec.keys) else None
    for element in [*spec.actuators, *spec.sensors, *spec.keys]:
        spec.delete(element)
    legs = _legs_from_config(cfg, hinges) if cfg.legs else _legs_from_tree(root)
    name = os.path.splitext(os.path.basename(path))[0]
    return _Draft(name, spec, root, hinges, legs, {}, home, [], assets, label)


def mujoco_message(err: Exception) -> str:
    """MuJoCo's error text on one line, its line number included ("XML parse error 14:
    Error=... Line number=3: ...", "...: unrecognized attribute: 'foo'; Element 'geom', line 4")."""
    text = ""
    for line in (raw.strip() for raw in str(err).splitlines()):
        if line:
            text += ("" if not text else " " if text.endswith(":") else "; ") + line
    return text or type(err).__name__


def _compile(spec: mujoco.MjSpec, label: str) -> mujoco.MjModel:
    try:
        return spec.compile()
    except ValueError as err:
        raise ConfigError(f"{label} does not compile: {mujoco_message(err)}") from None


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
    return [j.name for j in body.find_all("joint") if j.type == _HINGE]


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


# ---------------------------------------------------------------------------------------------
# Servos, placement, scenery: common to all creatures


def _finish(draft: _Draft, cfg: CreatureConfig, timestep: float) -> Creature:
    """Floor, servos, standing keyframe, camera and lights; then describe the saved model."""
    spec = draft.spec
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    if not any(g.type == _PLANE for g in spec.worldbody.geoms):
        _add_floor(spec)
    if not cfg.self_collision:
        bodies = [draft.root, *draft.root.find_all("body")]
        for i, body in enumerate(bodies):
            for other in bodies[i + 1:]:
                spec.add_exclude(bodyname1=body.name, bodyname2=other.name)

    bare = _compile(spec, draft.label)
    qpos = _standing_qpos(bare, draft)
    root = bare.body(draft.root.name).id
    root_adr = int(bare.jnt_qposadr[_free_joint(bare, root)])
    mass = float(bare.body_subtreemass[root])
    tau_ref = mass * float(np.linalg.norm(bare.opt.gravity)) * float(qpos[root_adr + 2])

    armature = cfg.armature_scale * mass * float(qpos[root_adr + 2]) ** 2
    for joint in draft.joints:
        _add_servo(spec, joint, _joint_range(bare, bare.joint(joint).id), cfg, tau_ref)
        spec.joint(joint).armature = max(spec.joint(joint).armature, armature)
    center = [float(qpos[bare.joint(j).qposadr[0]]) for j in draft.joints]
    spec.add_key(name="home", qpos=qpos.tolist(), ctrl=center)
    # qpos0 puts the root where it stands, so the tracking camera's offset is the intended one.
    draft.root.pos = qpos[root_adr:root_adr + 3].tolist()
    draft.root.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
    draft.root.quat = qpos[root_adr + 3:root_adr + 7].tolist()
    _add_scenery(spec, draft.root, bare, qpos)
    _compile(spec, draft.label)
    return _describe(spec.to_xml(), draft, tau_ref)


def _free_joint(model: mujoco.MjModel, body: int) -> int:
    """Id of the free joint of `body`."""
    return int(np.flatnonzero((model.jnt_bodyid == body) & (model.jnt_type == _FREE))[0])


def _joint_range(model: mujoco.MjModel, joint: int) -> tuple[float, float]:
    """A hinge's range in rad; [-pi, pi] when unlimited."""
    if model.jnt_limited[joint]:
        return float(model.jnt_range[joint, 0]), float(model.jnt_range[joint, 1])
    return -math.pi, math.pi


def creature_geoms(model: mujoco.MjModel, root: int) -> NDArray[np.int_]:
    """Ids of the geoms on the bodies of root's subtree."""
    return np.flatnonzero(model.body_rootid[model.geom_bodyid] == root)


def _standing_qpos(model: mujoco.MjModel, draft: _Draft) -> NDArray[np.float64]:
    """(nq,) `home` (or qpos0) with the draft's standing angles, hinges clipped into their
    ranges, and the root shifted vertically so that the lowest geom touches the floor."""
    qpos = model.qpos0.copy() if draft.home is None else draft.home.copy()
    for joint in draft.joints:
        jid = model.joint(joint).id
        adr = model.jnt_qposadr[jid]
        qpos[adr] = np.clip(draft.pose.get(joint, qpos[adr]), *_joint_range(model, jid))
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_forward(model, data)
    root = model.body(draft.root.name).id
    floors = [g for g in range(model.ngeom)
              if model.geom_bodyid[g] == 0 and model.geom_type[g] == _PLANE]
    gaps = {int(g): min(mujoco.mj_geomDistance(model, data, int(g), f, 1e3, None)
                        for f in floors)
            for g in creature_geoms(model, root)
            if any(model.geom_contype[g] & model.geom_conaffinity[f]
                   or model.geom_contype[f] & model.geom_conaffinity[g] for f in floors)}
    if not gaps:
        raise ConfigError(f"{draft.label}: no geom collides with the floor, expected feet "
                          "that can stand on it")
    lowest = min(gaps.values())
    for foot in draft.feet:
        if gaps[model.geom(foot).id] > lowest + 1e-6:
            body = model.geom(min(gaps, key=gaps.__getitem__)).name
            raise ConfigError(f"creature.shin_length: the {draft.name}'s {body} touches the "
                              f"floor before its {foot}, expected longer legs (shin_length, "
                              "thigh_length) or a lower torso_height")
    qpos[model.jnt_qposadr[_free_joint(model, root)] + 2] -= lowest
    return qpos


def _add_servo(spec: mujoco.MjSpec, joint: str, joint_range: tuple[float, float],
               cfg: CreatureConfig, tau_ref: float) -> None:
    """The shared PD position servo on `joint`, named after it."""
    servo = spec.add_actuator(name=joint, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    servo.set_to_position(kp=cfg.kp_scale * tau_ref, dampratio=cfg.dampratio)
    servo.gear = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    servo.ctrlrange = list(joint_range)
    servo.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    servo.forcerange = [-cfg.torque_scale * tau_ref, cfg.torque_scale * tau_ref]
    servo.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE


def _add_floor(spec: mujoco.MjSpec) -> None:
    """An infinite checkered plane at z = 0 that collides with every geom that collides with
    anything. Its fields are set in full: a loaded file's default class must not leak in."""
    spec.add_texture(name=FLOOR, type=mujoco.mjtTexture.mjTEXTURE_2D,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, rgb1=[0.32, 0.36, 0.40],
                     rgb2=[0.24, 0.27, 0.30], mark=mujoco.mjtMark.mjMARK_EDGE,
                     markrgb=[0.45, 0.50, 0.55], width=512, height=512)
    material = spec.add_material(name=FLOOR, texrepeat=[2, 2], texuniform=True,
                                 reflectance=0.08)
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = FLOOR
    every_bit = 2**31 - 1
    spec.worldbody.add_geom(name=FLOOR, type=_PLANE, size=[0, 0, 0.05], material=FLOOR,
                            rgba=[0.5, 0.5, 0.5, 1.0],  # MuJoCo's "take the material's"
                            contype=every_bit, conaffinity=every_bit, condim=3,
                            friction=FRICTION, margin=0.0, gap=0.0, priority=0, group=0,
                            solref=[0.02, 1.0], solimp=[0.9, 0.95, 0.001, 0.5, 2.0])


def _add_scenery(spec: mujoco.MjSpec, root: mujoco.MjsBody, model: mujoco.MjModel,
                 qpos: NDArray[np.float64]) -> None:
    """A sky, a light and the side-front camera "track" following the creature, unless the
    model has its own."""
    if not any(t.type == mujoco.mjtTexture.mjTEXTURE_SKYBOX for t in spec.textures):
        spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                         builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, rgb1=[0.55, 0.70, 0.88],
                         rgb2=[0.10, 0.14, 0.22], width=128, height=768)
    spec.visual.global_.offwidth = max(spec.visual.global_.offwidth, 1280)
    spec.visual.global_.offheight = max(spec.visual.global_.offheight, 720)
    if not spec.lights:
        spec.worldbody.add_light(name="sun", type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
                                 pos=[0.0, 0.0, 5.0], dir=[0.2, 0.3, -1.0],
                                 diffuse=[0.45, 0.45, 0.45], castshadow=False)
        root.add_light(name="spot", mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM,
                       type=mujoco.mjtLightType.mjLIGHT_SPOT, pos=[0.6, 0.8, 4.0],
                       dir=[-0.15, -0.2, -1.0], cutoff=35.0, exponent=2.0,
                       diffuse=[0.9, 0.9, 0.9], castshadow=True)
    if any(c.name == TRACK_CAMERA for c in spec.cameras):
        return
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_forward(model, data)
    rid = model.body(root.name).id
    low, high = world_aabb(model, data, creature_geoms(model, rid))
    target = (low + high) / 2
    view = np.array([-0.55, 1.0, -0.38])  # from the front right, slightly above
    view /= np.linalg.norm(view)
    eye = target - (0.8 + 1.5 * float(np.max(high - low))) * view
    right = np.cross(view, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    world_from_camera = np.column_stack([right, np.cross(right, view), -view])
    body_rot = data.xmat[rid].reshape(3, 3)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, (body_rot.T @ world_from_camera).ravel())
    root.add_camera(name=TRACK_CAMERA, mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM,
                    pos=(body_rot.T @ (eye - data.xpos[rid])).tolist(), quat=quat.tolist(),
                    fovy=45.0)


def world_aabb(model: mujoco.MjModel, data: mujoco.MjData,
                geoms: NDArray[np.int_]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(3,) lower and upper corners of the world box around `geoms`, m (after mj_forward)."""
    rot = data.geom_xmat[geoms].reshape(-1, 3, 3)
    center = data.geom_xpos[geoms] + np.einsum("gij,gj->gi", rot, model.geom_aabb[geoms, :3])
    half = np.einsum("gij,gj->gi", np.abs(rot), model.geom_aabb[geoms, 3:])
    return (center - half).min(axis=0), (center + half).max(axis=0)


def _describe(xml: str, draft: _Draft, tau_ref: float) -> Creature:
    """Read the Creature's numbers from the model compiled from `xml`, at keyframe "home"."""
    model = mujoco.MjModel.from_xml_string(xml, draft.assets)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    root = model.body(draft.root.name).id
    root_joint = _free_joint(model, root)
    joints = np.array([model.joint(j).id for j in draft.joints])
    low, high = world_aabb(model, data, creature_geoms(model, root))
    body_length = float(high[0] - low[0])

    index = {name: i for i, name in enumerate(draft.joints)}
    root_rot = data.xmat[root].reshape(3, 3)
    legs, leg_of_joint = [], np.full(len(joints), -1)
    for leg_id, (leg, names) in enumerate(draft.legs):
        hip = root_rot.T @ (data.xanchor[model.joint(names[0]).id] - data.xpos[root])
        side = 0 if abs(hip[1]) <= 1e-3 * body_length else int(np.sign(hip[1]))
        legs.append(Leg(leg, tuple(index[n] for n in names), side))
        leg_of_joint[[index[n] for n in names]] = leg_id

    def frozen(array: NDArray) -> NDArray:
        array = np.array(array)
        array.setflags(write=False)
        return array

    init_qpos = frozen(data.qpos)
    return Creature(
        name=draft.name,
        xml=xml,
        assets=dict(draft.assets),
        joint_names=tuple(draft.joints),
        legs=tuple(legs),
        joint_axes=frozen(data.xaxis[joints]),
        center=frozen(init_qpos[model.jnt_qposadr[joints]]),
        joint_range=frozen([_joint_range(model, j) for j in joints]),
        init_qpos=init_qpos,
        init_qvel=frozen(np.zeros(model.nv)),
        root_qposadr=int(model.jnt_qposadr[root_joint]),
        root_qveladr=int(model.jnt_dofadr[root_joint]),
        standing_height=float(init_qpos[model.jnt_qposadr[root_joint] + 2]),
        body_length=body_length,
        mass=float(model.body_subtreemass[root]),
        tau_ref=tau_ref,
        joint_qposadr=frozen(model.jnt_qposadr[joints]),
        joint_dofadr=frozen(model.jnt_dofadr[joints]),
        leg_of_joint=frozen(leg_of_joint),
    )
