"""Assembly, common to every creature: floor, servos, standing pose, scenery; then the
description read back from the compiled model."""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

from evogen_dist.config import ConfigError, CreatureConfig, LimbMode
from evogen_dist.creatures import search, standing
from evogen_dist.creatures.geometry import (creature_geoms, floor_gaps, foot_geoms, foot_motion,
                                            posed, subtree_geoms)
from evogen_dist.creatures.records import (FLOOR, FREE, FRICTION, PLANE, TRACK_CAMERA, Creature,
                                           Draft, Leg, compile_spec, joint_range_of)


def finish(draft: Draft, cfg: CreatureConfig, timestep: float) -> Creature:
    """Floor, servos, standing keyframe, camera and lights; then describe the saved model."""
    spec = draft.spec
    if draft.imported and spec.option.timestep != timestep:
        draft.notes.append(f"timestep {timestep * 1e3:g} ms (sim.timestep), not the file's "
                           f"{spec.option.timestep * 1e3:g} ms")
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    if not any(g.type == PLANE for g in spec.worldbody.geoms):
        _add_floor(spec)
    if not cfg.self_collision:
        bodies = [draft.root, *draft.root.find_all("body")]
        for i, body in enumerate(bodies):
            for other in bodies[i + 1:]:
                spec.add_exclude(bodyname1=body.name, bodyname2=other.name)

    bare = compile_spec(spec, draft.label)
    qpos = _standing_qpos(bare, draft)
    root = bare.body(draft.root.name).id
    root_adr = int(bare.jnt_qposadr[free_joint(bare, root)])
    mass = float(bare.body_subtreemass[root])
    tau_ref = mass * float(np.linalg.norm(bare.opt.gravity)) * float(qpos[root_adr + 2])

    armature = cfg.armature_scale * mass * float(qpos[root_adr + 2]) ** 2
    derived_torque = cfg.torque_scale * tau_ref
    least_kp = (_least_stiffness(bare, qpos, draft, armature, cfg.servo_frequency_ratio)
                if draft.imported else {})
    stiffened = []
    for joint in draft.joints:
        torque = draft.torque_limits.get(joint, derived_torque)
        # A file's position servo keeps its stiffness; another torque limit from the file keeps
        # the servo's stiffness in the built-ins' proportion to it, at least least_kp (which
        # leaves the file's servos out).
        kp = draft.stiffness.get(joint, cfg.kp_scale * tau_ref * (
            torque / derived_torque if derived_torque > 0 else 1.0))
        if least_kp.get(joint, 0.0) > kp:
            kp = least_kp[joint]
            stiffened.append(joint)
        _add_servo(spec, joint, joint_range_of(bare, bare.joint(joint).id), kp=kp,
                   torque=torque, dampratio=cfg.dampratio)
        spec.joint(joint).armature = max(spec.joint(joint).armature, armature)
    if draft.imported:
        draft.notes += _servo_notes(draft, bare, derived_torque, armature)
        if stiffened:
            draft.notes.append(
                f"kp raised on {len(stiffened)} of {len(draft.joints)} joints to "
                f"{min(least_kp[j] for j in stiffened):.3g} to "
                f"{max(least_kp[j] for j in stiffened):.3g} N m/rad, so that each servo's "
                f"natural frequency sqrt(kp / I) is {cfg.servo_frequency_ratio:g} x the top "
                "of the frequency search interval (creature.servo_frequency_ratio)")
    center = [float(qpos[bare.joint(j).qposadr[0]]) for j in draft.joints]
    spec.add_key(name="home", qpos=qpos.tolist(), ctrl=center)
    # qpos0 puts the root where it stands, so the tracking camera's offset is the intended one.
    draft.root.pos = qpos[root_adr:root_adr + 3].tolist()
    draft.root.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
    draft.root.quat = qpos[root_adr + 3:root_adr + 7].tolist()
    _add_scenery(spec, draft.root, bare, qpos)
    compile_spec(spec, draft.label)
    return _describe(spec.to_xml(), draft, tau_ref,
                     cfg.limbs if draft.imported and not cfg.legs else None)


def _least_stiffness(model: mujoco.MjModel, qpos: NDArray[np.float64], draft: Draft,
                     armature: float, ratio: float) -> dict[str, float]:
    """{joint: kp (N m/rad)} at which the servo of each of the draft's joints without a
    stiffness from the file (Draft.stiffness) has the natural frequency sqrt(kp / I) = ratio x
    search.top_frequency, I (kg m^2) the joint's diagonal of the joint-space inertia at the
    standing pose qpos (nq,) with its armature raised to `armature`; the hip height is the
    mean of all the draft's legs'. {} for ratio 0."""
    if ratio <= 0:
        return {}
    data, inertia = posed(model, qpos)
    hips = [model.joint(names[0]).id for _, names in draft.legs]
    root_joint = free_joint(model, model.body(draft.root.name).id)
    top = search.top_frequency(search.hip_height_of(model, data, hips, root_joint),
                               float(np.linalg.norm(model.opt.gravity)))
    omega = 2.0 * np.pi * ratio * top  # rad/s
    least = {}
    for joint in [j for j in draft.joints if j not in draft.stiffness]:
        dof = int(model.jnt_dofadr[model.joint(joint).id])
        own = (inertia[dof] - model.dof_armature[dof]
               + max(model.dof_armature[dof], armature))
        least[joint] = float(own * omega ** 2)
    return least


def _servo_notes(draft: Draft, bare: mujoco.MjModel, derived_torque: float,
                 armature: float) -> list[str]:
    """Log lines: servo strengths, ranges and armature, from the file or derived."""
    ids = [bare.joint(j).id for j in draft.joints]
    from_file = [draft.torque_limits[j] for j in draft.joints if j in draft.torque_limits]
    lines = []
    if from_file:
        lines.append(f"servo torque limits from the file's actuators: {len(from_file)} of "
                     f"{len(ids)} joints, {min(from_file):.3g} to {max(from_file):.3g} N m; kp "
                     "in the built-ins' proportion to them (kp_scale / torque_scale)"
                     + (", but the file's own on its position servos" if draft.stiffness
                        else ""))
    if draft.stiffness:
        kp = list(draft.stiffness.values())
        lines.append(f"servo stiffness from the file's position servos: {len(kp)} of "
                     f"{len(ids)} joints, kp {min(kp):.3g} to {max(kp):.3g} N m/rad")
    if len(from_file) < len(ids):
        lines.append(f"servo torque limits derived for {len(ids) - len(from_file)} joints "
                     f"(the file's actuators give none): torque_scale x m g h = "
                     f"{derived_torque:.3g} N m")
    unlimited = [j for j, i in zip(draft.joints, ids) if not bare.jnt_limited[i]]
    lines.append(f"joint ranges from the file: {len(ids) - len(unlimited)} of {len(ids)}"
                 + (f"; unlimited (targets within [-pi, pi]): {', '.join(unlimited)}"
                    if unlimited else ""))
    dofs = bare.jnt_dofadr[ids]
    raised = int(np.sum(bare.dof_armature[dofs] < armature))
    lines.append(f"damping and armature from the file; armature raised to armature_scale x "
                 f"m h^2 = {armature:.3g} kg m^2 on {raised} of {len(ids)} joints")
    return lines


def free_joint(model: mujoco.MjModel, body: int) -> int:
    """Id of the free joint of `body`."""
    return int(np.flatnonzero((model.jnt_bodyid == body) & (model.jnt_type == FREE))[0])


def _standing_qpos(model: mujoco.MjModel, draft: Draft) -> NDArray[np.float64]:
    """(nq,) `home` (or qpos0) with the draft's standing angles, hinges clipped into their
    ranges, and the root shifted vertically so that the lowest geom touches the floor."""
    qpos = model.qpos0.copy() if draft.home is None else draft.home.copy()
    clipped = []
    for joint in draft.joints:
        jid = model.joint(joint).id
        adr = model.jnt_qposadr[jid]
        angle = draft.pose.get(joint, qpos[adr])
        qpos[adr] = np.clip(angle, *joint_range_of(model, jid))
        if qpos[adr] != angle:
            clipped.append(joint)
    if clipped and draft.imported:
        draft.notes.append(f"the standing pose puts {', '.join(clipped)} outside their "
                           "ranges; they stand at the nearest limit")
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_forward(model, data)
    root = model.body(draft.root.name).id
    gaps = floor_gaps(model, data, root)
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
    qpos[model.jnt_qposadr[free_joint(model, root)] + 2] -= lowest
    return qpos


def _add_servo(spec: mujoco.MjSpec, joint: str, joint_range: tuple[float, float], *,
               kp: float, torque: float, dampratio: float) -> None:
    """A PD position servo on `joint`, named after it: stiffness kp (N m/rad), torque limited
    to +-torque (N m), target limited to joint_range (rad)."""
    servo = spec.add_actuator(name=joint, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    servo.set_to_position(kp=kp, dampratio=dampratio)
    servo.gear = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    servo.ctrlrange = list(joint_range)
    servo.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    servo.forcerange = [-torque, torque]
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
    spec.worldbody.add_geom(name=FLOOR, type=PLANE, size=[0, 0, 0.05], material=FLOOR,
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


LIMB_CLEARANCE = 0.25  # x the root's standing height: a chain this far above the floor is a limb


def _clear_of_floor(model: mujoco.MjModel, data: mujoco.MjData,
                    legs: list[tuple[str, list[str]]], root: int) -> list[tuple[str, list[str]]]:
    """The legs whose geoms all stay more than LIMB_CLEARANCE x the root's height above the
    floor in data (after the rest): limbs such as a tail, a neck or an arm on the back."""
    gaps = floor_gaps(model, data, root)
    clearance = LIMB_CLEARANCE * float(data.xpos[root, 2])
    return [(leg, names) for leg, names in legs
            if min((gaps[g] for g in subtree_geoms(model, int(model.jnt_bodyid[
                model.joint(names[0]).id])) if g in gaps), default=np.inf) > clearance]


def world_aabb(model: mujoco.MjModel, data: mujoco.MjData,
                geoms: NDArray[np.int_]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(3,) lower and upper corners of the world box around `geoms`, m (after mj_forward)."""
    rot = data.geom_xmat[geoms].reshape(-1, 3, 3)
    center = data.geom_xpos[geoms] + np.einsum("gij,gj->gi", rot, model.geom_aabb[geoms, :3])
    half = np.einsum("gij,gj->gi", np.abs(rot), model.geom_aabb[geoms, 3:])
    return (center - half).min(axis=0), (center + half).max(axis=0)


def _describe(xml: str, draft: Draft, tau_ref: float, limbs: LimbMode | None) -> Creature:
    """Read the Creature's numbers from the model compiled from `xml`, at keyframe "home";
    limbs: what to do with the found legs that stay clear of the floor (None: keep them)."""
    model = mujoco.MjModel.from_xml_string(xml, draft.assets)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    root = model.body(draft.root.name).id
    root_joint = free_joint(model, root)
    joints = np.array([model.joint(j).id for j in draft.joints])
    low, high = world_aabb(model, data, creature_geoms(model, root))
    body_length = float(high[0] - low[0])

    notes, held, found = list(draft.notes), [], draft.legs
    rested = standing.rest(model, data.qpos, data.ctrl) if draft.imported else None
    if rested is not None and limbs is not None:
        clear = _clear_of_floor(model, rested, draft.legs, root)
        if clear:
            named = ", ".join(f"{leg} ({', '.join(names)})" for leg, names in clear)
            if limbs == LimbMode.hold:
                found = [leg for leg in draft.legs if leg not in clear]
                held = [name for _, names in clear for name in names]
                notes.append("limbs that stay clear of the floor, held at their standing pose "
                             f"(creature.limbs=learn learns them): {named}")
            else:
                notes.append(f"limbs that stay clear of the floor, learned like legs "
                             f"(creature.limbs=learn): {named}")
    index = {name: i for i, name in enumerate(draft.joints)}
    root_rot = data.xmat[root].reshape(3, 3)
    legs, leg_of_joint = [], np.full(len(joints), -1)
    for leg_id, (leg, names) in enumerate(found):
        hip = root_rot.T @ (data.xanchor[model.joint(names[0]).id] - data.xpos[root])
        side = 0 if abs(hip[1]) <= 1e-3 * body_length else int(np.sign(hip[1]))
        legs.append(Leg(leg, tuple(index[n] for n in names), side))
        leg_of_joint[[index[n] for n in names]] = leg_id

    def frozen(array: NDArray) -> NDArray:
        array = np.array(array)
        array.setflags(write=False)
        return array

    init_qpos = frozen(data.qpos)
    search_bounds, off_feet = None, ()
    if rested is not None:
        hips = [model.joint(names[0]).id for _, names in found]
        bounds, hip_height = search.from_model(model, data, joints, hips, root_joint)
        search_bounds = {kind: frozen(b) for kind, b in bounds.items()}
        feet = foot_geoms(model, [model.joint(names[-1]).id for _, names in found])
        off_feet = tuple(standing.off_feet(model, rested, feet, root))
        notes += [search.describe(search_bounds, hip_height), standing.rest_note(list(off_feet))]
    return Creature(
        name=draft.name,
        xml=xml,
        assets=dict(draft.assets),
        joint_names=tuple(draft.joints),
        legs=tuple(legs),
        joint_axes=frozen(data.xaxis[joints]),
        foot_motion=frozen(foot_motion(model, data, joints, [leg.joints for leg in legs])),
        center=frozen(init_qpos[model.jnt_qposadr[joints]]),
        joint_range=frozen([joint_range_of(model, j) for j in joints]),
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
        search_bounds=search_bounds,
        off_feet=off_feet,
        notes=tuple(notes),
        held_joints=tuple(index[name] for name in held),
    )
