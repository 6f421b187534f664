"""Bring-your-own creatures as a new user meets them: legs given on the command line or found
under a spine, a creature YAML of one's own, run files named after the model, MuJoCo's own
words (line numbers included) when a file does not parse."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from conftest import TINY, compose_config, run_cli
from evogen_dist.config import ConfigError, CreatureConfig, SharingConfig
from evogen_dist.creatures import build_creature
from evogen_dist.sharing import build_genome_map

DATA = Path(__file__).resolve().parent / "data"
CENTIPEDE = DATA / "centipede.xml"
QUICK = [*TINY, "optimizer.max_generations=1", "validation.candidates=0"]


def legs_of(path: Path) -> list:
    with h5py.File(path, "r") as file:
        return json.loads(file["creature"].attrs["legs"])


def test_legs_hanging_from_a_spine_are_found_and_mirrored():
    creature = build_creature(CreatureConfig(name="mjcf", path=str(CENTIPEDE)), timestep=0.004)
    names = creature.joint_names
    legs = [(leg.name, [names[j] for j in leg.joints], leg.side) for leg in creature.legs]
    assert [name for name, _, _ in legs] == ["l0", "r0", "l1", "r1", "l2", "r2", "l3", "r3"]
    assert all(joints == [f"{name}_swing", f"{name}_lift", f"{name}_bend"]
               for name, joints, _ in legs)
    assert [side for _, _, side in legs] == [1, -1] * 4
    in_legs = {j for leg in creature.legs for j in leg.joints}
    assert [names[j] for j in range(len(names)) if j not in in_legs] == \
        ["spine1", "spine2", "spine3"]
    gmap = build_genome_map(creature, SharingConfig(mode="mirrored"))
    assert gmap.reference_leg == "l0"
    assert gmap.copied_legs == ("r0", "l1", "r1", "l2", "r2", "l3", "r3")


@pytest.mark.integration
def test_legs_given_on_the_command_line_are_used_logged_and_said(workdir):
    legs = "{front:[l0_swing,l0_lift,l0_bend],back:[l3_swing,l3_lift,l3_bend]}"
    proc = run_cli([*QUICK, "creature=mjcf", f"creature.path={CENTIPEDE}", "sharing=mirrored",
                    f"creature.legs={legs}", "run.path=legs.h5"])
    assert proc.returncode == 0, proc.stderr
    said = proc.stdout + proc.stderr
    assert "legs, from creature.legs: front (left: l0_swing, l0_lift, l0_bend); back (left:" \
        in said
    assert "front is learned and copied to back" in said
    assert legs_of(workdir / "legs.h5") == [
        ["front", ["l0_swing", "l0_lift", "l0_bend"], 1],
        ["back", ["l3_swing", "l3_lift", "l3_bend"], 1]]


@pytest.mark.integration
def test_found_legs_are_said_in_the_first_lines(workdir):
    proc = run_cli([*QUICK, "creature=mjcf", f"creature.path={CENTIPEDE}", "sharing=mirrored"])
    assert proc.returncode == 0, proc.stderr
    said = proc.stdout + proc.stderr
    assert "legs, found from the kinematic tree: l0 (left: l0_swing, l0_lift, l0_bend); " \
        "r0 (right: r0_swing" in said
    assert "joints in no leg, each with its own parameters: spine1, spine2, spine3" in said
    assert "l0 is learned and copied to r0, l1, r1, l2, r2, l3, r3" in said
    # the default file is named after the model, so a second creature does not collide
    assert [leg[0] for leg in legs_of(workdir / "runs/centipede-mirrored-seed0.h5")] == \
        ["l0", "r0", "l1", "r1", "l2", "r2", "l3", "r3"]


@pytest.mark.integration
def test_a_creature_yaml_of_ones_own_in_config_dir(workdir):
    (workdir / "mine/creature").mkdir(parents=True)
    (workdir / "mine/creature/beast.yaml").write_text(
        f"defaults:\n  - mjcf\npath: {CENTIPEDE}\nlegs:\n  a: [l0_swing, l0_lift, l0_bend]\n"
        "  b: [r0_swing, r0_lift, r0_bend]\n")
    proc = run_cli(["--config-dir", str(workdir / "mine"), "creature=beast", *QUICK,
                    "sharing=mirrored", "run.path=beast.h5"])
    assert proc.returncode == 0, proc.stderr
    assert [leg[0] for leg in legs_of(workdir / "beast.h5")] == ["a", "b"]
    (workdir / "mine/creature/typo.yaml").write_text(
        f"defaults:\n  - mjcf\npath: {CENTIPEDE}\nkp_scal: 3\n")
    proc = run_cli(["--config-dir", str(workdir / "mine"), "creature=typo", *QUICK])
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "creature/typo" in lines[0] and "kp_scal" in lines[0], lines


@pytest.mark.parametrize("model, stem", [("ant_like.xml", "ant_like"),
                                         ("robot_dog.xml", "robot_dog")])
def test_default_run_file_carries_the_model_name(model, stem):
    cfg = compose_config("creature=mjcf", f"creature.path={DATA / model}", "seed=3",
                         "sharing=mirrored")
    assert cfg.run.path == f"runs/{stem}-mirrored-seed3.h5"
    assert compose_config("creature=hexapod").run.path == "runs/hexapod-per_joint-seed0.h5"


@pytest.mark.parametrize("text, where", [
    ("<mujoco>\n<worldbody>\n<body>\n<geom size='1'/>\n</bodz>\n</worldbody>\n</mujoco>\n",
     "Line number=3"),
    ("<mujoco>\n<worldbody>\n<body>\n<geom size='1' foo='2'/>\n</body>\n</worldbody>\n"
     "</mujoco>\n", "line 4"),
])
@pytest.mark.integration
def test_a_file_that_does_not_parse_keeps_mujocos_line_number(workdir, text, where):
    (workdir / "broken.xml").write_text(text)
    with pytest.raises(ConfigError, match=where):
        build_creature(CreatureConfig(name="mjcf", path=str(workdir / "broken.xml")),
                       timestep=0.004)
    proc = run_cli([*QUICK, "creature=mjcf", "creature.path=broken.xml"])
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and where in lines[0] and "broken.xml" in lines[0], proc.stderr


@pytest.mark.integration
def test_an_existing_file_names_the_override_that_replaces_it(workdir):
    (workdir / "taken.h5").write_bytes(b"precious")
    proc = run_cli([*QUICK, "run.path=taken.h5"])
    assert proc.returncode == 2
    assert "run.overwrite=true" in proc.stderr and "overwrite=True" not in proc.stderr
    assert (workdir / "taken.h5").read_bytes() == b"precious"


def kneeling_walker(folder: Path) -> Path:
    """tests/data/keyed_walker.xml with a keyframe home that kneels: thighs on the floor."""
    import mujoco

    spec = mujoco.MjSpec.from_file(str(DATA / "keyed_walker.xml"))
    home = next(key for key in spec.keys if key.name == "home")
    qpos = list(home.qpos)
    qpos[7:15] = [0.2, -2.6] * 4  # rad: hip, knee of each leg
    home.qpos = qpos
    path = folder / "kneeling_walker.xml"
    path.write_text(spec.to_xml())
    return path


def test_a_pose_that_does_not_stand_is_replaced_by_a_searched_one(tmp_path):
    import mujoco

    from evogen_dist.creatures import finish, geometry, standing
    from evogen_dist.creatures.mjcf import load_mjcf

    cfg = CreatureConfig(name="mjcf", path=str(kneeling_walker(tmp_path)))
    as_filed = finish(load_mjcf(cfg), cfg, 0.004)
    assert as_filed.off_feet == ("FL", "FR", "HL", "HR")  # the thighs
    creature = build_creature(cfg, timestep=0.004)
    assert creature.off_feet == ()
    assert creature.notes[0].startswith("standing pose: searched, since in the file's keyframe "
                                        "home FL, FR, HL, HR touch the floor besides the feet")
    assert "only the feet touch the floor" in creature.notes[-1]
    legs = creature.center[:8].reshape(4, 2)
    assert np.ptp(legs, axis=0).max() == 0.0  # every leg copies the first's angles
    # the hips at about HEIGHT_FRACTION of the legs' reach
    model = creature.model()
    data = mujoco.MjData(model)
    data.qpos[:] = creature.init_qpos
    mujoco.mj_kinematics(model, data)
    joints = [[model.joint(creature.joint_names[j]).id for j in leg.joints]
              for leg in creature.legs]
    feet = geometry.foot_geoms(model, [leg[-1] for leg in joints])
    reach = np.mean([standing.leg_reach(model, data, leg, f) for leg, f in zip(joints, feet)])
    hips = np.mean(data.xanchor[[leg[0] for leg in joints], 2])
    assert hips / reach == pytest.approx(standing.HEIGHT_FRACTION, abs=0.1)
    # the same pose every time (every rank builds the creature)
    assert np.array_equal(build_creature(cfg, timestep=0.004).init_qpos, creature.init_qpos)
    # a model that stands keeps its own pose
    walker = build_creature(CreatureConfig(name="mjcf", path=str(DATA / "keyed_walker.xml")),
                            timestep=0.004)
    assert walker.off_feet == () and walker.notes[0] == "standing pose: the file's keyframe home"


def test_scenery_that_is_not_a_floor_is_removed_and_said(tmp_path):
    """A ball dropped from above (declared before the creature, so that its qpos comes first in
    the keyframe), walls, an obstacle, and a weld, an exclude and a camera that name the ball
    go; a floor, a slightly tilted plane and a geom that collides with nothing stay. The
    creature is then the file's without them."""
    import mujoco

    text = (DATA / "keyed_walker.xml").read_text()
    scenery = """<body name="ball" pos="0 0 3"><freejoint name="ball_root"/>
      <geom name="ball" size="0.1"/><light name="ball_light" mode="trackcom"/></body>
    <body name="post"><geom name="post" type="cylinder" size="0.05 0.5" pos="2 0 0.5"/></body>
    <body name="sign"><geom name="sign" type="box" size="0.1 0.1 0.1" pos="0 3 1"
      contype="0" conaffinity="0"/></body>
    <geom name="wall" type="plane" size="5 5 0.1" pos="8 0 0.5" zaxis="-1 0 1"/>
    <geom name="tilted_ground" type="plane" size="5 5 0.1" pos="0 0 -0.5" zaxis="0.05 0 1"/>
    <geom name="rock" type="box" size="0.2 0.2 0.2" pos="3 1 0"/>
    """
    text = text.replace('<body name="chassis"', scenery + '<body name="chassis"')
    text = text.replace('<joint name="float" type="free"/>', '<joint name="float" type="free"/>'
                        '<camera name="watch" mode="targetbody" target="ball"/>')
    text = text.replace('qpos="0 0 1 1 0 0 0  0.4', 'qpos="0 0 3 1 0 0 0  0 0 1 1 0 0 0  0.4')
    text = text.replace('qpos="0 0 0.3 1 0 0 0', 'qpos="0 0 3 1 0 0 0  0 0 0.3 1 0 0 0')
    text = text.replace("</worldbody>", """</worldbody>
  <equality><weld body1="ball"/></equality>
  <contact><exclude body1="ball" body2="chassis"/></contact>""")
    path = tmp_path / "walker_in_a_room.xml"
    path.write_text(text)
    mujoco.MjModel.from_xml_path(str(path))  # the file itself is sound

    creature = build_creature(CreatureConfig(name="mjcf", path=str(path)), timestep=0.004)
    assert creature.notes[1] == (
        "removed what is neither the creature nor a floor (a gait is learned and tested on open "
        "flat ground): body ball, body post, geom wall, geom rock")
    model = creature.model()
    for gone in ["ball", "post", "wall", "rock"]:
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, gone) == -1
    assert model.neq == 0 and model.nexclude == 0
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "watch") == -1
    for kept in ["ground", "tilted_ground", "sign"]:
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, kept) >= 0
    walker = build_creature(CreatureConfig(name="mjcf", path=str(DATA / "keyed_walker.xml")),
                            timestep=0.004)
    assert np.array_equal(creature.init_qpos, walker.init_qpos)  # the keyframe's, ball left out
    assert np.array_equal(creature.center, walker.center)
    assert "removed" not in " ".join(walker.notes)


@pytest.mark.integration
def test_a_held_limb_is_logged_and_analysis_rebuilds_the_genome_with_it(workdir):
    """keyed_walker's tail is held: the run file names it, its servo target stays at the
    standing angle in the logged gait, and analysis rebuilds the genome layout from the file;
    creature.limbs=bad is refused in one line."""
    from evogen_dist.analysis import body, runs
    from evogen_dist.runlog import open_run

    proc = run_cli([*QUICK, "creature=mjcf", f"creature.path={DATA / 'keyed_walker.xml'}",
                    "sharing=mirrored", "run.path=tail.h5"])
    assert proc.returncode == 0, proc.stderr
    assert "held at their standing pose (creature.limbs=learn learns them): Tail (tail_wag)" \
        in proc.stdout + proc.stderr
    with open_run(workdir / "tail.h5") as run:
        cfg = runs.config(run)
        assert run.header.body.held == ("tail_wag",)
        rebuilt = body.genome_map(run, cfg, body.body_of(run, cfg))
        assert rebuilt.names == tuple(run.header.genome_names)
        tail = run.header.joint_names.index("tail_wag")
        center = run.header.body.center[tail]
        assert np.all(run.gait.targets[:, run.header.actuator_joints.index("tail_wag")]
                      == center)
    proc = run_cli([*QUICK, "creature=mjcf", f"creature.path={DATA / 'keyed_walker.xml'}",
                    "creature.limbs=wave"])
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "creature.limbs" in lines[0], proc.stderr


@pytest.mark.integration
def test_creature_pose_sets_the_standing_pose_and_bad_ones_are_refused(workdir):
    walker = kneeling_walker(workdir)
    pose = "{FL_hip:0.5,FR_hip:0.5,HL_hip:0.5,HR_hip:0.5}"
    proc = run_cli([*QUICK, "creature=mjcf", f"creature.path={walker}",
                    f"creature.pose={pose}", "run.path=posed.h5"])
    assert proc.returncode == 0, proc.stderr
    said = proc.stdout + proc.stderr
    assert ("standing pose: the file's keyframe home, with creature.pose for FL_hip, FR_hip, "
            "HL_hip, HR_hip") in said
    with h5py.File(workdir / "posed.h5", "r") as file:
        qpos = file["creature"]["init_qpos"][()]
    assert list(qpos[7:15]) == pytest.approx([0.5, -2.6] * 4)  # the given hips, the file's knees
    for override, words in [("creature.pose={paw:0.1}", ["creature.pose.paw", "FL_hip"]),
                            ("creature.pose={FL_knee:0.5}", ["creature.pose.FL_knee", "range"])]:
        proc = run_cli([*QUICK, "creature=mjcf", f"creature.path={walker}", override])
        assert proc.returncode == 2
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and all(w in lines[0] for w in words), proc.stderr
    proc = run_cli([*QUICK, "creature=quadruped", "creature.pose={leg_fl_hip:0.1}"])
    assert proc.returncode == 2 and "creature.pose: only for creature=mjcf" in proc.stderr


def test_sharing_bounds_given_replace_the_intervals_from_the_shape():
    from evogen_dist.progress import describe_legs

    path = f"creature.path={DATA / 'ant_like.xml'}"
    shaped = compose_config("creature=mjcf", path, "sharing=mirrored")
    creature = build_creature(shaped.creature, timestep=0.004)
    own = build_genome_map(creature, shaped.sharing)
    omega = own.names.index("omega")
    assert own.lower[omega] == pytest.approx(creature.search_bounds["omega"][0, 0])
    given = compose_config("creature=mjcf", path, "sharing=mirrored",
                           "sharing.bounds.omega=[6.0,30.0]")
    gmap = build_genome_map(creature, given.sharing)
    assert (gmap.lower[omega], gmap.upper[omega]) == (6.0, 30.0)
    amplitude = [i for i, n in enumerate(gmap.names) if n.endswith(".a")]
    assert np.array_equal(gmap.upper[amplitude], own.upper[amplitude])  # a: still the shape's
    said = describe_legs(given, creature, gmap, switch=0)
    assert "search intervals from sharing.bounds instead of the shape: omega 6 to 30 rad/s" \
        in said
    assert not any("sharing.bounds" in line for line in describe_legs(shaped, creature, own, 0))
