"""The paper's creatures, built with MjSpec: the quadruped, the hexapod and the biped with a
rolling ball (conventions in the package docstring)."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from evogen_dist.config import ConfigError, CreatureConfig
from evogen_dist.creatures.records import FRICTION, HINGE, Draft

FOOT_RADIUS_SCALE = 1.25  # foot radius / limb radius: feet are what touches the floor
CAPSULE = mujoco.mjtGeom.mjGEOM_CAPSULE
SPHERE = mujoco.mjtGeom.mjGEOM_SPHERE
BOX = mujoco.mjtGeom.mjGEOM_BOX

RGBA = {
    "torso": (0.93, 0.55, 0.18, 1.0),  # orange
    "hip": (0.55, 0.27, 0.60, 1.0),  # plum
    "thigh": (0.16, 0.66, 0.64, 1.0),  # teal
    "shin": (0.22, 0.42, 0.83, 1.0),  # blue
    "foot": (0.16, 0.16, 0.22, 1.0),  # charcoal
    "ball": (0.86, 0.22, 0.30, 1.0),  # red
}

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
        body.add_geom(name=name, rgba=RGBA[part], density=self.cfg.density, friction=FRICTION,
                      **kwargs)

    def limb(self, body: mujoco.MjsBody, name: str, part: str, start: list[float],
             end: list[float], radius: float | None = None) -> None:
        """A capsule from `start` to `end` (body frame, m), of the limb radius by default."""
        self.geom(body, name, part, type=CAPSULE, fromto=start + end,
                  size=[radius or self.cfg.limb_radius, 0, 0])

    def foot(self, body: mujoco.MjsBody, name: str, pos: list[float]) -> None:
        self.geom(body, name, "foot", type=SPHERE, pos=pos,
                  size=[FOOT_RADIUS_SCALE * self.cfg.limb_radius, 0, 0])

    @staticmethod
    def hinge(body: mujoco.MjsBody, name: str, axis: tuple[float, float, float], side: int,
              joint_range: tuple[float, float]) -> None:
        """A limited hinge at the body origin; `axis` is the left leg's."""
        body.add_joint(name=name, type=HINGE, axis=_mirror_axis(axis, side),
                       range=list(joint_range), limited=mujoco.mjtLimited.mjLIMITED_TRUE)

    def torso_spec(self, name: str) -> tuple[mujoco.MjSpec, mujoco.MjsBody]:
        """A radian spec holding the torso box, which carries the free root joint."""
        spec = mujoco.MjSpec()
        spec.modelname = name
        spec.compiler.degree = False
        torso = spec.worldbody.add_body(name="torso")
        torso.add_freejoint(name="root")
        c = self.cfg
        self.geom(torso, "torso", "torso", type=BOX,
                  size=[c.torso_length / 2, c.torso_width / 2, c.torso_height / 2])
        return spec, torso


def _built(spec: mujoco.MjSpec, torso: mujoco.MjsBody, legs: list[tuple[str, list[str]]],
           pose: dict[str, float], feet: list[str]) -> Draft:
    joints = [joint for _, leg_joints in legs for joint in leg_joints]
    return Draft(spec.modelname, spec, torso, joints, legs, pose, None, feet, {},
                  f"creature.name: {spec.modelname}")


def quadruped(cfg: CreatureConfig) -> Draft:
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


def hexapod(cfg: CreatureConfig) -> Draft:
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


def biped_ball(cfg: CreatureConfig) -> Draft:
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
    ball.add_joint(name="ball_roll", type=HINGE, axis=[0, 1, 0],
                   limited=mujoco.mjtLimited.mjLIMITED_FALSE)
    parts.geom(ball, "ball", "ball", type=SPHERE, size=[cfg.ball_radius, 0, 0])
    return _built(spec, torso, legs, pose, [*(f"{leg}_foot" for leg, _ in legs), "ball"])
