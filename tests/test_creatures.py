"""Creatures: built-in bodies and foreign MJCF files compile, stand, round-trip and are described
correctly; bad input gives one-line ConfigErrors."""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
import os
from pathlib import Path

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import compose_config
from evogen_dist.config import ConfigError, CreatureConfig, FeedbackConfig, SharingConfig
from evogen_dist.creatures import Creature, build_creature
from evogen_dist.creatures.geometry import posed
from evogen_dist.sharing import build_genome_map

DATA = Path(__file__).parent / "data"
TIMESTEP = 0.002
BUILT_IN = {
    "quadruped": CreatureConfig(name="quadruped"),
    "hexapod": CreatureConfig(name="hexapod"),
    "biped_ball": CreatureConfig(name="biped_ball", foot_length=0.1),
}
FOREIGN = ("ant_like", "mesh_crawler", "keyed_walker", "robot_dog")


def _mjcf(file: str | Path, **kwargs) -> CreatureConfig:
    return CreatureConfig(name="mjcf", path=str(file), **kwargs)


@functools.cache
def _build(name: str) -> Creature:
    """A built-in creature or a foreign file of tests/data, built once per test session."""
    cfg = BUILT_IN[name] if name in BUILT_IN else _mjcf(DATA / f"{name}.xml")
    return build_creature(cfg, timestep=TIMESTEP)


@pytest.fixture(params=list(BUILT_IN))
def built_in(request: pytest.FixtureRequest) -> Creature:
    return _build(request.param)


@pytest.fixture(params=[*BUILT_IN, *FOREIGN])
def creature(request: pytest.FixtureRequest) -> Creature:
    return _build(request.param)


def _hold_still(creature: Creature, seconds: float, timestep: float = TIMESTEP
                ) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """Simulate `seconds` from the standing pose under a zero signal (targets = center)."""
    model = creature.model()
    model.opt.timestep = timestep
    data = mujoco.MjData(model)
    data.qpos[:] = creature.init_qpos
    data.qvel[:] = creature.init_qvel
    data.ctrl[:] = creature.center
    mujoco.mj_step(model, data, nstep=round(seconds / timestep))
    return model, data


def _tilt_deg(quat: np.ndarray) -> float:
    """Angle between the body's up axis and world up, degrees."""
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, quat)
    return math.degrees(math.acos(min(1.0, mat[8])))


def _contacts(model: mujoco.MjModel, data: mujoco.MjData) -> set[tuple[str, str]]:
    names = {(model.geom(c.geom1).name, model.geom(c.geom2).name) for c in data.contact}
    return {tuple(sorted(pair)) for pair in names}


# --- structure -------------------------------------------------------------------------------


@pytest.mark.parametrize(("name", "dof", "legs"), [
    ("quadruped", 12, ["leg_fl", "leg_fr", "leg_hl", "leg_hr"]),
    ("hexapod", 18, ["leg_fl", "leg_fr", "leg_ml", "leg_mr", "leg_hl", "leg_hr"]),
    ("biped_ball", 6, ["leg_l", "leg_r"]),
])
def test_built_in_joints_and_legs(name: str, dof: int, legs: list[str]) -> None:
    creature = build_creature(BUILT_IN[name], timestep=TIMESTEP)
    model = creature.model()
    assert len(creature.joint_names) == dof == model.nu
    assert [leg.name for leg in creature.legs] == legs
    assert sorted(j for leg in creature.legs for j in leg.joints) == list(range(dof))
    assert all(len(leg.joints) == 3 for leg in creature.legs)
    assert [leg.side for leg in creature.legs] == [+1, -1] * (len(legs) // 2)
    assert "ball_roll" not in creature.joint_names
    assert creature.name == name


def test_actuator_i_drives_hinge_i(creature: Creature) -> None:
    model = creature.model()
    for i, joint in enumerate(creature.joint_names):
        jid = model.joint(joint).id
        assert model.jnt_type[jid] == mujoco.mjtJoint.mjJNT_HINGE
        assert model.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_JOINT
        assert model.actuator_trnid[i, 0] == jid
        assert model.jnt_qposadr[jid] == creature.joint_qposadr[i]
        assert model.jnt_dofadr[jid] == creature.joint_dofadr[i]
    root = list(model.jnt_qposadr).index(creature.root_qposadr)
    assert model.jnt_type[root] == mujoco.mjtJoint.mjJNT_FREE
    assert model.jnt_dofadr[root] == creature.root_qveladr


def test_servos_share_the_gains(built_in: Creature) -> None:
    creature, cfg = built_in, CreatureConfig()
    model = creature.model()
    gravity = float(np.linalg.norm(model.opt.gravity))
    assert creature.tau_ref == pytest.approx(creature.mass * gravity * creature.standing_height,
                                             rel=1e-4)
    kp = cfg.kp_scale * creature.tau_ref
    np.testing.assert_allclose(model.actuator_gainprm[:, 0], kp, rtol=1e-5)
    np.testing.assert_allclose(model.actuator_biasprm[:, 1], -kp, rtol=1e-5)
    assert np.all(model.actuator_biasprm[:, 2] < 0)  # damping from dampratio
    assert np.all(model.actuator_biastype == mujoco.mjtBias.mjBIAS_AFFINE)
    assert np.all(model.actuator_dyntype == mujoco.mjtDyn.mjDYN_NONE)
    np.testing.assert_array_equal(model.actuator_gear[:, 0], 1.0)
    assert np.all(model.actuator_ctrllimited) and np.all(model.actuator_forcelimited)
    np.testing.assert_allclose(model.actuator_ctrlrange, creature.joint_range, atol=1e-6)
    limit = cfg.torque_scale * creature.tau_ref
    np.testing.assert_allclose(model.actuator_forcerange, [[-limit, limit]] * model.nu, rtol=1e-5)
    armature = cfg.armature_scale * creature.mass * creature.standing_height**2
    assert np.all(model.dof_armature[creature.joint_dofadr] >= armature * (1 - 1e-5))
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.opt.timestep == TIMESTEP
    assert model.nsensor == 0


def test_gains_follow_the_config() -> None:
    cfg = dataclasses.replace(BUILT_IN["quadruped"], kp_scale=2.0, torque_scale=0.3,
                              dampratio=0.0)
    creature = build_creature(cfg, timestep=0.005)
    model = creature.model()
    np.testing.assert_allclose(model.actuator_gainprm[:, 0], 2.0 * creature.tau_ref, rtol=1e-5)
    np.testing.assert_allclose(model.actuator_forcerange[:, 1], 0.3 * creature.tau_ref,
                               rtol=1e-5)
    np.testing.assert_array_equal(model.actuator_biasprm[:, 2], 0.0)
    assert model.opt.timestep == 0.005


def test_description_is_consistent(creature: Creature) -> None:
    model = creature.model()
    j = len(creature.joint_names)
    assert creature.joint_axes.shape == (j, 3)
    np.testing.assert_allclose(np.linalg.norm(creature.joint_axes, axis=1), 1.0, atol=1e-6)
    assert creature.center.shape == (j,) and creature.joint_range.shape == (j, 2)
    assert np.all(creature.joint_range[:, 0] <= creature.center)
    assert np.all(creature.center <= creature.joint_range[:, 1])
    assert creature.init_qpos.shape == (model.nq,)
    np.testing.assert_array_equal(creature.init_qvel, np.zeros(model.nv))
    np.testing.assert_array_equal(creature.init_qpos[creature.joint_qposadr], creature.center)
    root = creature.root_qposadr
    assert creature.standing_height == creature.init_qpos[root + 2] > 0
    assert np.linalg.norm(creature.init_qpos[root + 3:root + 7]) == pytest.approx(1.0, abs=1e-5)
    assert creature.body_length > 0 and creature.mass > 0
    for i, leg in enumerate(creature.legs):
        assert np.all(creature.leg_of_joint[list(leg.joints)] == i)
    with pytest.raises(ValueError):
        creature.init_qpos[0] = 1.0  # read-only
    # The model's keyframe "home" is the standing pose.
    np.testing.assert_array_equal(model.key("home").qpos, creature.init_qpos)
    np.testing.assert_array_equal(model.key("home").ctrl, creature.center)


def test_leg_joints_run_hip_to_foot(creature: Creature) -> None:
    model = creature.model()
    for leg in creature.legs:
        bodies = [model.jnt_bodyid[model.joint(creature.joint_names[j]).id] for j in leg.joints]
        for proximal, distal in itertools.pairwise(bodies):
            ancestors = {distal}
            while distal != 0:
                distal = model.body_parentid[distal]
                ancestors.add(distal)
            assert proximal in ancestors


def test_built_in_legs_are_mirror_images(built_in: Creature) -> None:
    model = built_in.model()
    data = mujoco.MjData(model)
    data.qpos[:] = built_in.init_qpos
    mujoco.mj_forward(model, data)
    legs = {leg.name: leg for leg in built_in.legs}
    pairs = [(name, name[:-1] + "r") for name in legs if name.endswith("l")]
    assert len(pairs) == len(legs) // 2
    flip = np.array([1.0, -1.0, 1.0])
    for left, right in pairs:
        assert legs[left].side == +1 and legs[right].side == -1
        for jl, jr in zip(legs[left].joints, legs[right].joints, strict=True):
            anchor_l = data.xanchor[model.joint(built_in.joint_names[jl]).id]
            anchor_r = data.xanchor[model.joint(built_in.joint_names[jr]).id]
            np.testing.assert_allclose(anchor_r, anchor_l * flip, atol=1e-6)
            # Rotation axes mirror as pseudovectors: one signal gives mirror-image motion.
            np.testing.assert_allclose(built_in.joint_axes[jr], -built_in.joint_axes[jl] * flip,
                                       atol=1e-6)
            assert built_in.center[jr] == built_in.center[jl]
            np.testing.assert_array_equal(built_in.joint_range[jr], built_in.joint_range[jl])
        hip_l = data.xanchor[model.joint(built_in.joint_names[legs[left].joints[0]]).id]
        assert hip_l[1] > 0


# --- standing --------------------------------------------------------------------------------


def test_feet_touch_the_floor_and_nothing_overlaps(creature: Creature) -> None:
    model = creature.model()
    data = mujoco.MjData(model)
    data.qpos[:] = creature.init_qpos
    mujoco.mj_forward(model, data)
    floor = next(g for g in range(model.ngeom) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE)
    body_geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] != 0]
    gaps = [mujoco.mj_geomDistance(model, data, g, floor, 1.0, None) for g in body_geoms]
    assert min(gaps) == pytest.approx(0.0, abs=1e-5)
    floor_name = model.geom(floor).name
    assert all(floor_name in pair for pair in _contacts(model, data))


@pytest.mark.parametrize("timestep", [0.002, 0.005, 0.01])
def test_stands_still_for_5_s(creature: Creature, timestep: float) -> None:
    _, data = _hold_still(creature, 5.0, timestep)
    root = creature.root_qposadr
    start, end = creature.init_qpos[root:root + 7], data.qpos[root:root + 7]
    assert abs(end[2] - start[2]) < 0.08 * creature.standing_height
    assert np.linalg.norm(end[:2] - start[:2]) < 0.02 * creature.body_length
    assert _tilt_deg(end[3:]) < 2.0
    assert np.linalg.norm(data.qvel[creature.root_qveladr:creature.root_qveladr + 3]) < 0.01
    assert np.abs(data.qpos[creature.joint_qposadr] - creature.center).max() < 0.06


def test_quadruped_trots_forward_under_a_simple_gait() -> None:
    """A hand-made trot (diagonal legs in phase, knees bent in the swing) moves the quadruped
    forward within the default torque limits."""
    creature = build_creature(BUILT_IN["quadruped"], timestep=TIMESTEP)
    model = creature.model()
    data = mujoco.MjData(model)
    data.qpos[:] = creature.init_qpos
    omega = 2 * math.pi * 2.0
    phases = {"leg_fl": 0.0, "leg_hr": 0.0, "leg_fr": math.pi, "leg_hl": math.pi}
    for _ in range(round(3.0 / TIMESTEP)):
        ctrl = creature.center.copy()
        for leg in creature.legs:
            _, pitch, knee = leg.joints
            phase = omega * data.time + phases[leg.name]
            ctrl[pitch] += 0.25 * math.sin(phase)  # + swings the foot backward
            ctrl[knee] += 0.2 * math.cos(phase)  # extended while the foot moves back
        data.ctrl[:] = ctrl
        mujoco.mj_step(model, data)
    assert data.qpos[creature.root_qposadr] > 0.5
    assert _tilt_deg(data.qpos[creature.root_qposadr + 3:creature.root_qposadr + 7]) < 30


# --- MJCF text -------------------------------------------------------------------------------


def test_xml_round_trip_elsewhere(creature: Creature, tmp_path: Path,
                                  monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # relative paths of the source files must not matter
    again = mujoco.MjModel.from_xml_string(creature.xml, creature.assets)
    model = creature.model()
    for size in ("nq", "nv", "nu", "nbody", "ngeom", "njnt", "nmesh"):
        assert getattr(again, size) == getattr(model, size)
    np.testing.assert_allclose(again.body_mass, model.body_mass)
    root = again.jnt_bodyid[list(again.jnt_qposadr).index(creature.root_qposadr)]
    assert again.body_subtreemass[root] == pytest.approx(creature.mass)
    np.testing.assert_allclose(again.actuator_gainprm, model.actuator_gainprm)
    assert 'angle="radian"' in creature.xml
    assert model.camera("track").mode == mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM


def test_building_is_deterministic() -> None:
    for cfg in [*BUILT_IN.values(), _mjcf(DATA / "keyed_walker.xml")]:
        a, b = (build_creature(cfg, timestep=TIMESTEP) for _ in range(2))
        assert a.xml == b.xml
        np.testing.assert_array_equal(a.init_qpos, b.init_qpos)


def test_the_creature_is_in_view_of_the_tracking_camera(built_in: Creature) -> None:
    model = built_in.model()
    data = mujoco.MjData(model)
    data.qpos[:] = built_in.init_qpos
    mujoco.mj_forward(model, data)
    cam = model.camera("track").id
    to_torso = data.xpos[model.body("torso").id] - data.cam_xpos[cam]
    looking = -data.cam_xmat[cam].reshape(3, 3)[:, 2]
    assert np.dot(looking, to_torso) / np.linalg.norm(to_torso) > math.cos(math.radians(10))
    assert to_torso[0] < 0 < to_torso[1]  # the camera is in front, on the right side
    colours = {tuple(np.round(rgba, 3)) for rgba in model.geom_rgba[model.geom_bodyid != 0]}
    assert len(colours) >= 4


# --- built-in options ------------------------------------------------------------------------


def test_self_collision_can_be_switched_off() -> None:
    """Rolling both front legs inward makes the front feet meet under the torso."""
    for self_collision in (True, False):
        cfg = dataclasses.replace(BUILT_IN["quadruped"], self_collision=self_collision)
        creature = build_creature(cfg, timestep=TIMESTEP)
        model = creature.model()
        data = mujoco.MjData(model)
        data.qpos[:] = creature.init_qpos
        for leg in ("leg_fl", "leg_fr"):
            data.qpos[model.joint(f"{leg}_hip_roll").qposadr] = -0.6  # inward on both sides
        mujoco.mj_forward(model, data)
        feet_meet = ("leg_fl_foot", "leg_fr_foot") in _contacts(model, data)
        assert feet_meet == self_collision


@settings(max_examples=12, deadline=None)
@given(name=st.sampled_from(list(BUILT_IN)), torso_length=st.floats(0.25, 1.0),
       torso_width=st.floats(0.12, 0.5), thigh_length=st.floats(0.08, 0.3),
       shin_length=st.floats(0.08, 0.3), limb_radius=st.floats(0.01, 0.04),
       stance_width=st.floats(0.0, 0.1))
def test_any_size_stands_on_its_feet_or_says_why_not(name: str, **sizes: float) -> None:
    cfg = dataclasses.replace(BUILT_IN[name], **sizes)
    try:
        creature = build_creature(cfg, timestep=TIMESTEP)
    except ConfigError as error:  # e.g. short shins under a sprawled hexapod
        assert str(error).startswith("creature.shin_length: ") and "touches the" in str(error)
        return
    model = creature.model()
    data = mujoco.MjData(model)
    data.qpos[:] = creature.init_qpos
    mujoco.mj_forward(model, data)
    feet = {model.geom(g).name for g in range(model.ngeom)
            if model.geom_bodyid[g] != 0
            and mujoco.mj_geomDistance(model, data, g, model.geom("floor").id, 1.0, None) < 1e-5}
    expected = {f"{leg.name}_foot" for leg in creature.legs} | ({"ball"} if name == "biped_ball"
                                                                 else set())
    assert feet == expected
    assert np.all(creature.joint_range[:, 0] <= creature.center)
    assert np.all(creature.center <= creature.joint_range[:, 1])


def test_biped_needs_a_foot() -> None:
    with pytest.raises(ConfigError, match=r"^creature\.foot_length: "):
        build_creature(CreatureConfig(name="biped_ball", foot_length=0.0), timestep=TIMESTEP)


# --- foreign MJCF ----------------------------------------------------------------------------


def test_ant_like_with_include_motors_and_degrees() -> None:
    creature = build_creature(_mjcf(DATA / "ant_like.xml"), timestep=TIMESTEP)
    model = creature.model()
    assert creature.name == "ant_like"
    assert len(creature.joint_names) == model.nu == 8  # the eight motors became servos
    assert [(leg.name, leg.side) for leg in creature.legs] == [
        ("FrontLeftLeg", 1), ("FrontRightLeg", -1), ("BackLeftLeg", 1), ("BackRightLeg", -1)]
    assert [creature.joint_names[j] for j in creature.legs[0].joints] == [
        "FrontLeftHip", "FrontLeftKnee"]
    hip = creature.joint_names.index("FrontLeftHip")
    np.testing.assert_allclose(creature.joint_range[hip], np.radians([-30, 30]), atol=1e-6)
    # qpos0 puts the knees outside their ranges (30..70 deg): the pose is clipped into them.
    knee = creature.joint_names.index("FrontLeftKnee")
    assert creature.center[knee] == pytest.approx(math.radians(30), abs=1e-6)
    right_knee = creature.joint_names.index("FrontRightKnee")
    assert creature.center[right_knee] == pytest.approx(math.radians(-30), abs=1e-6)
    assert ("the standing pose puts FrontLeftKnee, FrontRightKnee, BackLeftKnee, BackRightKnee "
            "outside their ranges; they stand at the nearest limit") in creature.notes
    assert model.ngeom == 14  # the creature's 13 and our floor
    assert model.opt.timestep == TIMESTEP  # not the file's 0.01


def test_a_files_actuator_strengths_become_the_servos_torque_limits(tmp_path: Path) -> None:
    """ant_like's motors: gear 30 x ctrl 1, or a forcerange below that; a joint's
    actuatorfrcrange caps both, and a joint without an actuator of its own gets m g h's."""
    text = (DATA / "ant_like.xml").read_text()
    text = text.replace('<motor joint="FrontLeftHip"',
                        '<motor forcelimited="true" forcerange="-0.4 0.4" joint="FrontLeftHip"')
    text = text.replace('<motor joint="BackRightKnee"/>', '')
    assert text.count("joint=\"") == 7 + 1  # seven motors and a sensor
    (tmp_path / "ant_like.xml").write_text(text)
    legs = (DATA / "ant_like_legs.xml").read_text()
    (tmp_path / "ant_like_legs.xml").write_text(
        legs.replace('name="FrontLeftKnee"', 'name="FrontLeftKnee" actuatorfrcrange="-7 7"'))
    creature = build_creature(_mjcf(tmp_path / "ant_like.xml", servo_frequency_ratio=0.0),
                              timestep=TIMESTEP)
    model = creature.model()
    limit = dict(zip(creature.joint_names, model.actuator_forcerange[:, 1]))
    derived = CreatureConfig().torque_scale * creature.tau_ref
    assert limit["FrontLeftHip"] == pytest.approx(12.0)
    assert limit["FrontLeftKnee"] == pytest.approx(7.0)
    assert limit["BackLeftHip"] == pytest.approx(30.0)
    assert limit["BackRightKnee"] == pytest.approx(derived, rel=1e-5)
    # the stiffness keeps the built-ins' proportion to the torque limit
    kp = model.actuator_gainprm[:, 0]
    np.testing.assert_allclose(kp / model.actuator_forcerange[:, 1],
                               CreatureConfig().kp_scale / CreatureConfig().torque_scale,
                               rtol=1e-5)
    said = "\n".join(creature.notes)
    assert "servo torque limits from the file's actuators: 7 of 8 joints, 7 to 30 N m" in said
    assert "servo torque limits derived for 1 joints" in said


def test_a_position_servo_of_the_file_keeps_its_stiffness(tmp_path) -> None:
    """A joint whose file actuator is a position servo with a force range keeps that servo's
    kp (gear^2 x gain, as Spot-with-arm's kp 500 against our 6667 from its 1000 N m); one
    without a force range gets ours, as do motors."""
    text = (DATA / "ant_like.xml").read_text()
    text = text.replace('<motor joint="FrontLeftHip"/>', '<position joint="FrontLeftHip" '
                        'kp="10" gear="2" forcelimited="true" forcerange="-12 12"/>')
    text = text.replace('<motor joint="FrontLeftKnee"/>',
                        '<position joint="FrontLeftKnee" kp="40"/>')
    (tmp_path / "ant_like.xml").write_text(text)
    (tmp_path / "ant_like_legs.xml").write_text((DATA / "ant_like_legs.xml").read_text())
    creature = build_creature(_mjcf(tmp_path / "ant_like.xml", servo_frequency_ratio=0.0),
                              timestep=TIMESTEP)
    model = creature.model()
    kp = dict(zip(creature.joint_names, model.actuator_gainprm[:, 0]))
    limit = dict(zip(creature.joint_names, model.actuator_forcerange[:, 1]))
    assert kp["FrontLeftHip"] == pytest.approx(40.0) and limit["FrontLeftHip"] == \
        pytest.approx(24.0)
    ratio = CreatureConfig().kp_scale / CreatureConfig().torque_scale
    for joint in ("FrontLeftKnee", "BackLeftHip"):  # no force range; a motor
        assert kp[joint] == pytest.approx(ratio * limit[joint], rel=1e-5)
    assert ("servo stiffness from the file's position servos: 1 of 8 joints, kp 40 to 40 "
            "N m/rad") in creature.notes


def test_derived_servos_are_stiff_enough_to_follow_the_fastest_gait(tmp_path: Path) -> None:
    """ant_like's motors (30 N m on joints of armature 0.01 and heavy legs) with the
    proportional kp track at 1 to 1.3 x the top searched frequency: its kp is raised to
    servo_frequency_ratio x that frequency, never lowered, and a file's position servo keeps
    its own (FrontLeftHip here)."""
    text = (DATA / "ant_like.xml").read_text().replace(
        '<motor joint="FrontLeftHip"/>',
        '<position joint="FrontLeftHip" kp="10" forcelimited="true" forcerange="-12 12"/>')
    (tmp_path / "ant_like.xml").write_text(text)
    (tmp_path / "ant_like_legs.xml").write_text((DATA / "ant_like_legs.xml").read_text())

    def servos(ratio: float) -> tuple[Creature, dict[str, float], dict[str, float]]:
        creature = build_creature(_mjcf(tmp_path / "ant_like.xml",
                                        servo_frequency_ratio=ratio), timestep=TIMESTEP)
        model = creature.model()
        _, inertia = posed(model, creature.init_qpos)
        kp = model.actuator_gainprm[:, 0]
        natural = np.sqrt(kp / inertia[creature.joint_dofadr]) / (2 * math.pi)
        top = creature.search_bounds["omega"][:, 1].max() / (2 * math.pi)
        return (creature, dict(zip(creature.joint_names, kp)),
                dict(zip(creature.joint_names, natural / top)))

    plain, plain_kp, plain_ratio = servos(0.0)
    stiff, stiff_kp, stiff_ratio = servos(2.5)
    motors = [j for j in plain.joint_names if j != "FrontLeftHip"]
    assert max(plain_ratio[j] for j in motors) < 2.0  # the proportional kp is soft here
    for joint in motors:
        assert stiff_ratio[joint] == pytest.approx(2.5, rel=1e-4)
        assert stiff_kp[joint] > plain_kp[joint]
    # the file's servo: gear^2 x kp, with ant_like's default gear 30
    assert stiff_kp["FrontLeftHip"] == plain_kp["FrontLeftHip"] == pytest.approx(30 ** 2 * 10)
    assert any(note.startswith("kp raised on 7 of 8 joints") for note in stiff.notes)
    assert not any(note.startswith("kp raised") for note in plain.notes)
    lenient, lenient_kp, _ = servos(0.5)  # a floor below the proportional kp changes nothing
    assert lenient_kp == plain_kp


def test_a_run_logged_before_the_servo_floor_is_rebuilt_without_it() -> None:
    """A logged config without creature.servo_frequency_ratio (an earlier version's) ran
    with the proportional kp alone: resume and analysis read it as 0."""
    from omegaconf import OmegaConf

    from evogen_dist.config import from_yaml, to_yaml

    cfg = compose_config("creature=mjcf", f"creature.path={DATA / 'ant_like.xml'}")
    assert cfg.creature.servo_frequency_ratio == 2.0
    assert from_yaml(to_yaml(cfg)).creature.servo_frequency_ratio == 2.0
    logged = OmegaConf.to_container(OmegaConf.create(to_yaml(cfg)))
    del logged["creature"]["servo_frequency_ratio"]
    assert from_yaml(OmegaConf.to_yaml(logged)).creature.servo_frequency_ratio == 0.0


def test_mesh_crawler_assets_travel_with_the_xml() -> None:
    creature = build_creature(_mjcf(DATA / "mesh_crawler.xml"), timestep=TIMESTEP)
    assert creature.assets == {"hull.obj": (DATA / "meshes" / "hull.obj").read_bytes()}
    assert 'file="hull.obj"' in creature.xml and "meshdir" not in creature.xml
    model = creature.model()
    assert model.nmesh == 1 and model.nsensor == 0 and model.ntendon == 1
    assert len(creature.joint_names) == model.nu == 8  # two servos and a tendon motor replaced
    assert [leg.name for leg in creature.legs] == ["arm_l1", "arm_r1", "arm_l2", "arm_r2"]
    assert [leg.side for leg in creature.legs] == [1, -1, 1, -1]
    assert all(name for name in creature.joint_names)  # the unnamed knees got names


def test_keyed_walker_stands_in_its_home_pose() -> None:
    creature = build_creature(_mjcf(DATA / "keyed_walker.xml"), timestep=TIMESTEP)
    model = creature.model()
    names = creature.joint_names
    assert creature.center[names.index("FL_hip")] == pytest.approx(0.4)
    assert creature.center[names.index("FL_knee")] == pytest.approx(-0.8)
    assert creature.standing_height < 1.0  # lowered from the keyframe's 1 m onto the ground
    planes = [g for g in range(model.ngeom) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE]
    assert [model.geom(g).name for g in planes] == ["ground"]  # no second floor
    assert model.nkey == 1  # "crouch" is gone, "home" is ours
    assert {leg.name: leg.side for leg in creature.legs} == {"FL": 1, "FR": -1, "HL": 1, "HR": -1}


def test_a_limb_clear_of_the_floor_is_held_or_learned() -> None:
    """keyed_walker's tail is a chain of the tree that never comes near the floor: held at its
    pose by default (no genome entries, zero signal, no gains), a leg with creature.limbs=learn."""
    held = build_creature(_mjcf(DATA / "keyed_walker.xml"), timestep=TIMESTEP)
    tail = held.joint_names.index("tail_wag")
    assert held.held_joints == (tail,) and held.leg_of_joint[tail] == -1
    assert ("limbs that stay clear of the floor, held at their standing pose "
            "(creature.limbs=learn learns them): Tail (tail_wag)") in held.notes
    for sharing in (SharingConfig(mode="mirrored"), SharingConfig(mode="per_joint")):
        gmap = build_genome_map(held, sharing, FeedbackConfig(law="reflex"))
        assert not any(name.startswith("tail_wag") for name in gmap.names)
        params = gmap.to_params(np.random.default_rng(0).random((5, gmap.size)))
        assert np.all(params[:, tail, 0] == 0.0)  # a = 0: the target is the standing angle
        assert np.all(params[:, tail, 1] == params[:, 0, 1])  # the gait's frequency
        assert np.all(gmap.gain_source[tail] == -1)
    learned = build_creature(_mjcf(DATA / "keyed_walker.xml", limbs="learn"), timestep=TIMESTEP)
    assert learned.held_joints == () and learned.legs[-1].name == "Tail"
    assert any(n.startswith("limbs that stay clear of the floor, learned like legs")
               for n in learned.notes)
    gmap = build_genome_map(learned, SharingConfig(mode="mirrored"))
    assert "tail_wag.a" in gmap.names


def test_robot_dog_legs_from_its_naming_and_mirrored_abduction() -> None:
    """Robot-description style: `<leg>_hip_joint` abduction about x, then thigh and calf
    pitch; legs listed right first; motors with ctrlrange become servos; RK4 becomes
    implicitfast."""
    creature = build_creature(_mjcf(DATA / "robot_dog.xml"), timestep=TIMESTEP)
    model = creature.model()
    assert [(leg.name, leg.side) for leg in creature.legs] == [
        ("FR_hip", -1), ("FL_hip", 1), ("RR_hip", -1), ("RL_hip", 1)]
    assert len(creature.joint_names) == model.nu == 12
    assert creature.center[creature.joint_names.index("FL_calf_joint")] == pytest.approx(-1.6)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert creature.mass == pytest.approx(13.2)  # the file's inertial masses


def test_legs_from_the_config() -> None:
    legs = {"left_fore": ["FL_hip", "FL_knee"], "right_fore": ["FR_hip", "FR_knee"]}
    creature = build_creature(_mjcf(DATA / "keyed_walker.xml", legs=legs), timestep=TIMESTEP)
    assert [(leg.name, leg.side) for leg in creature.legs] == [("left_fore", 1),
                                                               ("right_fore", -1)]
    assert [creature.joint_names[j] for j in creature.legs[1].joints] == ["FR_hip", "FR_knee"]
    assert np.sum(creature.leg_of_joint == -1) == len(creature.joint_names) - 4


def test_our_own_xml_loads_back_as_mjcf(built_in: Creature, tmp_path: Path) -> None:
    file = tmp_path / f"{built_in.name}.xml"
    file.write_text(built_in.xml)
    again = build_creature(_mjcf(file), timestep=TIMESTEP)
    extra = ["ball_roll"] if built_in.name == "biped_ball" else []
    assert list(again.joint_names) == [*built_in.joint_names, *extra]
    assert [(leg.name, leg.side, leg.joints) for leg in again.legs][:len(built_in.legs)] == [
        (leg.name, leg.side, leg.joints) for leg in built_in.legs]
    np.testing.assert_allclose(again.center[:len(built_in.center)], built_in.center, atol=1e-6)
    np.testing.assert_allclose(again.init_qpos, built_in.init_qpos, atol=1e-6)


_LEG = """<body name="{n}" pos="{x} {y} 0"><joint name="{n}_hip" axis="0 1 0" range="-1 1"/>
  <geom type="capsule" fromto="0 0 0 0 0 -0.15" size="0.02"/>
  <body pos="0 0 -0.15"><joint name="{n}_knee" axis="0 1 0" range="-1.5 0"/>
  <geom type="capsule" fromto="0 0 0 0 0 -0.15" size="0.02"/></body></body>"""
_BARE = """<mujoco><compiler angle="radian"/><option cone="elliptic"/><worldbody>
  <body name="torso" pos="0 0 1"><freejoint/>
  <geom type="box" size="0.2 0.1 0.03"/>{legs}</body></worldbody>{rest}</mujoco>"""


@pytest.mark.parametrize("rest", [
    "",  # no actuators, no keyframe, no floor
    "<actuator>" + "".join(f'<motor joint="{n}_{j}" gear="5" ctrlrange="-1 1"/>'
                           for n in ("fl", "fr", "hl", "hr") for j in ("hip", "knee"))
    + '</actuator><keyframe><key name="home" qpos="0 0 0.5 1 0 0 0' + " 0.3 -0.6" * 4
    + '" ctrl="' + " 0.1" * 8 + '"/></keyframe>',  # motors and a keyframe with ctrl
])
def test_bare_models_stand_on_the_floor_we_add(tmp_path: Path, rest: str) -> None:
    legs = "".join(_LEG.format(n=n, x=x, y=y) for n, x, y in
                   [("fl", 0.15, 0.1), ("fr", 0.15, -0.1), ("hl", -0.15, 0.1),
                    ("hr", -0.15, -0.1)])
    creature = build_creature(_mjcf(_write(tmp_path, _BARE.format(legs=legs, rest=rest))),
                              timestep=0.004)
    model = creature.model()
    assert model.nu == 8 and model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert [leg.name for leg in creature.legs] == ["fl", "fr", "hl", "hr"]
    keyed = bool(rest)
    np.testing.assert_allclose(creature.center, [0.3, -0.6] * 4 if keyed else 0.0)
    np.testing.assert_allclose(model.key("home").ctrl, creature.center, atol=1e-6)
    _, data = _hold_still(creature, 2.0, 0.004)
    root = creature.root_qposadr
    assert _tilt_deg(data.qpos[root + 3:root + 7]) < 10.0
    assert data.qpos[root + 2] > 0.8 * creature.standing_height


# --- errors ----------------------------------------------------------------------------------


def _write(tmp_path: Path, text: str) -> Path:
    file = tmp_path / "creature.xml"
    file.write_text(text)
    return file


_NO_FREE_JOINT = """<mujoco><worldbody><body name="b" pos="0 0 1">
  <joint name="slide" type="slide"/><geom size="0.1"/>
  <body><joint name="h" type="hinge"/><geom size="0.1"/></body></body></worldbody></mujoco>"""
_NO_HINGE = """<mujoco><worldbody><body name="b" pos="0 0 1"><freejoint/><geom size="0.1"/>
  <body><joint name="ball" type="ball"/><geom size="0.1" pos="0.2 0 0"/></body></body>
  </worldbody></mujoco>"""
_MISSING_MESH = """<mujoco><asset><mesh name="m" file="nowhere.stl"/></asset><worldbody>
  <body><freejoint/><geom type="mesh" mesh="m"/></body></worldbody></mujoco>"""


@pytest.mark.parametrize(("text", "message"), [
    (None, "no such MJCF file"),
    ("this is < not xml", "cannot be parsed as MJCF"),
    ("<mujoco><worldbody><bogus/></worldbody></mujoco>", "cannot be parsed as MJCF"),
    (_NO_FREE_JOINT, "has no free-floating root"),
    (_NO_HINGE, "has no hinge joints"),
    (_MISSING_MESH, "missing file"),
])
def test_bad_files_give_one_line_errors(tmp_path: Path, text: str | None, message: str) -> None:
    file = tmp_path / "absent.xml" if text is None else _write(tmp_path, text)
    with pytest.raises(ConfigError, match=r"^creature\.path: ") as error:
        build_creature(_mjcf(file), timestep=TIMESTEP)
    assert message in str(error.value) and "\n" not in str(error.value)


@pytest.mark.parametrize(("legs", "message"), [
    ({"front": ["FL_hip", "FL_ankle"]}, "unknown hinge joint 'FL_ankle'"),
    ({"front": ["FL_hip"], "also": ["FL_hip"]}, "already in another leg"),
    ({"front": []}, "expected a list of hinge joints"),
])
def test_bad_legs_give_one_line_errors(legs: dict[str, list[str]], message: str) -> None:
    with pytest.raises(ConfigError, match=r"^creature\.legs\.\w+: ") as error:
        build_creature(_mjcf(DATA / "keyed_walker.xml", legs=legs), timestep=TIMESTEP)
    assert message in str(error.value) and "\n" not in str(error.value)


def test_relative_paths_resolve_from_the_working_directory(monkeypatch: pytest.MonkeyPatch
                                                           ) -> None:
    monkeypatch.chdir(DATA)
    creature = build_creature(_mjcf("mesh_crawler.xml"), timestep=TIMESTEP)
    assert creature.assets and os.getcwd() == str(DATA)
