"""What a creature is, once built: its records, shared names, and MuJoCo's errors in one line."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from evogen_dist.config import ConfigError

FRICTION = (1.0, 0.005, 0.0001)  # sliding, torsional, rolling
TRACK_CAMERA = "track"
FLOOR = "floor"

HINGE = mujoco.mjtJoint.mjJNT_HINGE
FREE = mujoco.mjtJoint.mjJNT_FREE
PLANE = mujoco.mjtGeom.mjGEOM_PLANE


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
    # (J, 3) m/rad, each joint's foot velocity per unit joint rate, standing pose (zero for a
    # joint in no leg): geometry.foot_motion, for sharing.mirror_flips
    foot_motion: NDArray[np.float64]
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
    # kind ("a", "omega") -> (J, 2) search interval of each joint, from the shape (imported
    # models; creatures.search); None: sharing.bounds (the built-ins).
    search_bounds: dict[str, NDArray[np.float64]] | None = None
    # imported models: bodies besides the feet on the floor after the servos held the pose
    # for a while (creatures.standing); () where only the feet touch
    off_feet: tuple[str, ...] = ()
    # imported models: the limbs (creature.limbs=hold) whose joints keep their standing angle,
    # with no signal and no feedback: indices into joint_names
    held_joints: tuple[int, ...] = ()
    notes: tuple[str, ...] = ()  # what was taken from the file and what was derived, for the log

    def model(self) -> mujoco.MjModel:
        """Compile `xml` with `assets`: a fresh model on every call (about 10 ms)."""
        return mujoco.MjModel.from_xml_string(self.xml, self.assets)


@dataclass
class Draft:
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
    # A user's file (creature=mjcf): joint -> its actuators' torque limit, N m (creatures.mjcf),
    # notes on what was taken from it; its search intervals come from its shape.
    torque_limits: dict[str, float] = field(default_factory=dict)
    # ... joint -> the stiffness of the file's position servo where its torque limit is the
    # file's too (N m/rad)
    stiffness: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    imported: bool = False


def mujoco_message(err: Exception) -> str:
    """MuJoCo's error text on one line, its line number included ("XML parse error 14:
    Error=... Line number=3: ...", "...: unrecognized attribute: 'foo'; Element 'geom', line 4")."""
    text = ""
    for line in (raw.strip() for raw in str(err).splitlines()):
        if line:
            text += ("" if not text else " " if text.endswith(":") else "; ") + line
    return text or type(err).__name__


def compile_spec(spec: mujoco.MjSpec, label: str) -> mujoco.MjModel:
    """Compile `spec`; ConfigError naming `label` and MuJoCo's message if it does not."""
    try:
        return spec.compile()
    except ValueError as err:
        raise ConfigError(f"{label} does not compile: {mujoco_message(err)}") from None


def joint_range_of(model: mujoco.MjModel, joint: int) -> tuple[float, float]:
    """A hinge's range in rad; [-pi, pi] when unlimited."""
    if model.jnt_limited[joint]:
        return float(model.jnt_range[joint, 0]), float(model.jnt_range[joint, 1])
    return -math.pi, math.pi
