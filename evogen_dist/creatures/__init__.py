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
their actuators, sensors and keyframes are replaced by servos as strong as the file's
actuators (assembly.py), whose kp, where the file gives none, lets each follow the fastest
gait searched (creature.servo_frequency_ratio). The standing pose is keyframe "home" or
qpos0 (with creature.pose's angles over it), hinges clipped into their ranges, lowered or
raised until the lowest geom touches the floor. Where it does not stand (more than the feet
on the floor after the servos held it for a second) and creature.pose is not given, a pose
that does is searched (creatures.standing). Both are pure functions of the file and config.

The numbers in a `Creature` are read from the model compiled from `Creature.xml` itself (MJCF
text keeps 6 digits), so `Creature.model()` is exactly the model they describe; its keyframe
"home" holds init_qpos and the center targets.
"""

from __future__ import annotations

from collections.abc import Callable

from evogen_dist.config import ConfigError, CreatureConfig
from evogen_dist.creatures.assembly import finish, free_joint, world_aabb
from evogen_dist.creatures.geometry import creature_geoms, subtree_geoms
from evogen_dist.creatures.builtin import biped_ball, hexapod, quadruped
from evogen_dist.creatures.mjcf import load_mjcf
from evogen_dist.creatures.standing import search_pose
from evogen_dist.creatures.records import TRACK_CAMERA, Creature, Draft, Leg, mujoco_message

__all__ = ["TRACK_CAMERA", "Creature", "Leg", "build_creature", "creature_geoms",
           "free_joint", "mujoco_message", "subtree_geoms", "world_aabb"]


def build_creature(cfg: CreatureConfig, *, timestep: float) -> Creature:
    """The creature `cfg.name` with the servo gains of `cfg`, simulated with `timestep` (s)."""
    builders: dict[str, Callable[[CreatureConfig], Draft]] = {
        "quadruped": quadruped,
        "hexapod": hexapod,
        "biped_ball": biped_ball,
        "mjcf": load_mjcf,
    }
    if cfg.name not in builders:
        raise ConfigError(f"creature.name: expected one of {', '.join(builders)}, "
                          f"got {cfg.name!r}")
    draft = builders[cfg.name](cfg)
    creature = finish(draft, cfg, timestep)
    if not (draft.imported and creature.legs and creature.off_feet and not cfg.pose):
        return creature
    # The file's pose does not stand and the user gave none: search one (creatures.standing).
    redraft = load_mjcf(cfg)
    redraft.pose.update(search_pose(creature))
    filed = redraft.notes[0].removeprefix("standing pose: ")
    redraft.notes[0] = (f"standing pose: searched, since in {filed} "
                        f"{', '.join(creature.off_feet)} touch the floor besides the feet")
    searched = finish(redraft, cfg, timestep)
    return searched if len(searched.off_feet) < len(creature.off_feet) else creature
