"""Footfall analysis: duty factors, strides and lags from contacts; the gait classifier on
synthetic footfalls of every named pattern and on near-misses; feet's contacts in real MuJoCo;
and `evogen-analyze test --footfall` end to end on a real run."""

from __future__ import annotations

import json
import subprocess

import mujoco
import numpy as np
import pytest

from conftest import BIN, compose_config, run_cli, with_margins
from evogen_dist import gait_patterns
from evogen_dist.analysis import feet, footfall, gait_pattern
from evogen_dist.analysis.gait_pattern import classify
from evogen_dist.gait_patterns import LegPlace
from evogen_dist.creatures import build_creature

DT = 0.004  # s
PERIOD = 0.6  # s

# Legs as an imported model might list them: names that say nothing, in no useful order; the
# roles come from the sides and the hips' x.
QUADRUPED = {"RH": LegPlace("b", -1, -0.3), "LF": LegPlace("c", 1, 0.3),
             "LH": LegPlace("a", 1, -0.3), "RF": LegPlace("d", -1, 0.28)}
HEXAPOD = {"LM": LegPlace("l2", 1, 0.0), "RF": LegPlace("r1", -1, 0.25),
           "LF": LegPlace("l1", 1, 0.25), "RH": LegPlace("r3", -1, -0.25),
           "LH": LegPlace("l3", 1, -0.25), "RM": LegPlace("r2", -1, 0.01)}
BIPED = {"R": LegPlace("right", -1, 0.0), "L": LegPlace("left", 1, 0.0)}
BODIES = {4: QUADRUPED, 6: HEXAPOD, 2: BIPED}


def square_waves(touchdown: dict[str, float], duty: float, body: dict[str, LegPlace],
                 seconds: float = 20.0, period: float = PERIOD) -> np.ndarray:
    """(S + 1, L) contacts in the order of body's legs: each leg in stance from its touchdown
    phase (fraction of a period) for duty of the period."""
    t = np.arange(round(seconds / DT) + 1) * DT
    return np.stack([((t / period - touchdown[role]) % 1.0) < duty for role in body], axis=1)


def pattern_of(contact: np.ndarray, body: dict[str, LegPlace]) -> gait_pattern.Pattern:
    places = list(body.values())
    numbers = footfall.analyse(contact, DT, tuple(p.name for p in places),
                               gait_pattern.reference_leg(places))
    return classify(places, numbers.lags, numbers.duties, [leg.note for leg in numbers.legs])


# (pattern, variant, touchdown phases by role, duty factor): the textbook footfalls.
NAMED = [
    ("pronk", "", {"LF": 0, "RF": 0, "LH": 0, "RH": 0}, 0.3),
    ("bound", "", {"LF": 0, "RF": 0, "LH": 0.5, "RH": 0.5}, 0.35),
    ("trot", "", {"LF": 0.2, "RF": 0.7, "LH": 0.7, "RH": 0.2}, 0.45),
    ("pace", "", {"LF": 0, "RF": 0.5, "LH": 0, "RH": 0.5}, 0.55),
    ("walk", "lateral sequence", {"LH": 0, "LF": 0.25, "RH": 0.5, "RF": 0.75}, 0.75),
    ("walk", "diagonal sequence", {"LH": 0, "RF": 0.25, "RH": 0.5, "LF": 0.75}, 0.7),
    ("gallop", "transverse", {"LH": 0, "RH": 0.12, "LF": 0.5, "RF": 0.62}, 0.3),
    ("gallop", "rotary", {"LH": 0, "RH": 0.15, "RF": 0.5, "LF": 0.65}, 0.3),
    ("tripod", "", {"LF": 0, "RM": 0, "LH": 0, "RF": 0.5, "LM": 0.5, "RH": 0.5}, 0.5),
    ("ripple", "", {"LH": 0, "LM": 1 / 3, "LF": 2 / 3, "RH": 0.5, "RM": 5 / 6, "RF": 1 / 6},
     0.65),
    ("wave", "", {"LH": 0, "LM": 1 / 6, "LF": 2 / 6, "RH": 0.5, "RM": 4 / 6, "RF": 5 / 6},
     0.8),
    ("walk", "", {"L": 0, "R": 0.5}, 0.6),
    ("run", "", {"L": 0.1, "R": 0.6}, 0.35),
    ("hop", "", {"L": 0, "R": 0}, 0.4),
]


@pytest.mark.parametrize("name, variant, touchdown, duty", NAMED,
                         ids=[f"{n}-{v or len(t)}" for n, v, t, _ in NAMED])
def test_each_named_pattern_is_recognised(name, variant, touchdown, duty):
    body = BODIES[len(touchdown)]
    pattern = pattern_of(square_waves(touchdown, duty, body), body)
    assert (pattern.name, pattern.variant) == (name, variant), pattern.reason


def test_no_gait_is_within_the_tolerance_of_two_templates():
    for templates in gait_patterns.TEMPLATES.values():
        for a in templates:
            for b in templates:
                if a.lags != b.lags:  # (a biped's walk and run differ by duty only)
                    far = max(gait_patterns.circular_distance(a.lags[r], b.lags[r])
                              for r in a.lags)
                    assert far > a.tolerance + b.tolerance, (a.name, b.name)


# Near-misses: one leg moved past the tolerance, or a duty factor on the wrong side.
NEAR_MISSES = [
    ("trot, hind-right 0.15 early", {"LF": 0, "RF": 0.5, "LH": 0.5, "RH": 0.85}, 0.5, "trot"),
    ("pace, left-hind 0.13 late", {"LF": 0, "RF": 0.5, "LH": 0.13, "RH": 0.5}, 0.5, "pace"),
    ("bound, fore pair 0.15 apart", {"LF": 0, "RF": 0.15, "LH": 0.5, "RH": 0.5}, 0.4,
     "bound"),
    ("pronk, a hind pair 0.2 late", {"LF": 0, "RF": 0, "LH": 0.2, "RH": 0.2}, 0.3, "pronk"),
    ("walk lags with duty 0.4 (a running walk)",
     {"LH": 0, "LF": 0.25, "RH": 0.5, "RF": 0.75}, 0.4, "walk"),
    ("gallop, fore pair 0.03 apart", {"LH": 0, "RH": 0.15, "LF": 0.5, "RF": 0.53}, 0.3,
     "gallop"),
    ("tripod, one leg 0.12 off", {"LF": 0, "RM": 0.12, "LH": 0, "RF": 0.5, "LM": 0.5,
                                  "RH": 0.5}, 0.5, "tripod"),
    ("ripple, one leg 0.12 off", {"LH": 0, "LM": 1 / 3, "LF": 2 / 3, "RH": 0.5, "RM": 5 / 6,
                                  "RF": 1 / 6 + 0.12}, 0.65, "ripple"),
    ("ripple, sides 0.38 apart", {"LH": 0, "LM": 1 / 3, "LF": 2 / 3, "RH": 0.38,
                                  "RM": 0.38 + 1 / 3, "RF": 0.38 + 2 / 3}, 0.65, "ripple"),
    ("wave running front to back", {"LF": 0, "LM": 1 / 6, "LH": 2 / 6, "RF": 0.5, "RM": 4 / 6,
                                    "RH": 5 / 6}, 0.8, "wave"),
    ("biped 0.3 apart", {"L": 0, "R": 0.3}, 0.6, "walk"),
]


@pytest.mark.parametrize("what, touchdown, duty, not_this", NEAR_MISSES,
                         ids=[m[0] for m in NEAR_MISSES])
def test_near_misses_are_not_recognised(what, touchdown, duty, not_this):
    body = BODIES[len(touchdown)]
    pattern = pattern_of(square_waves(touchdown, duty, body), body)
    assert pattern.name != not_this
    assert pattern.name == "unclassified" or pattern.name == "gallop", pattern
    if pattern.name == "unclassified":
        assert pattern.reason.startswith("nearest: "), pattern.reason


def test_duty_stride_and_lags_are_measured():
    touchdown = {"RH": 0.1, "LF": 0.35, "LH": 0.6, "RF": 0.85}
    contact = square_waves(touchdown, 0.625, QUADRUPED, seconds=30.0, period=0.64)
    numbers = footfall.analyse(contact, DT, tuple(p.name for p in QUADRUPED.values()),
                               reference=1)
    assert numbers.start_s == pytest.approx(footfall.SETTLE_S)
    for leg, role in zip(numbers.legs, QUADRUPED):
        assert leg.stride_s == pytest.approx(0.64, abs=DT / 10)
        assert leg.duty == pytest.approx(0.625, abs=DT / 0.64)
        expected = (touchdown[role] - touchdown["LF"]) % 1.0
        assert leg.lag == pytest.approx(expected, abs=DT / 0.64), role
        assert leg.per_stride == pytest.approx(1.0, abs=0.05)
    assert numbers.legs[1].lag == 0.0 and numbers.reference == 1
    # Whole strides after the settling time: (30 s - 2 s) / 0.64 s = 43.75, so 42 or 43.
    assert all(42 <= leg.strides <= 43 for leg in numbers.legs)


def test_a_short_replay_settles_for_half_its_length():
    contact = square_waves({"L": 0, "R": 0.5}, 0.6, BIPED, seconds=3.0)
    numbers = footfall.analyse(contact, DT, ("right", "left"), reference=1)
    assert numbers.start_s == pytest.approx(1.5)


def test_bounces_and_jitter_do_not_change_the_steps():
    rng = np.random.default_rng(0)
    touchdown = {"LF": 0, "RF": 0, "LH": 0, "RH": 0}
    contact = square_waves(touchdown, 0.4, QUADRUPED)
    # Jitter the in-phase feet by a step or two either way, and in every stride add a bounce
    # (a 2-step lift-off mid-stance) and a scuff (a 2-step touch mid-swing).
    shaken = np.stack([np.roll(contact[:, leg], rng.integers(-2, 3)) for leg in range(4)], 1)
    stride = round(PERIOD / DT)
    for start in range(0, len(shaken) - stride, stride):
        mid_stance, mid_swing = start + round(0.2 * stride), start + round(0.7 * stride)
        shaken[mid_stance:mid_stance + 2] = False
        shaken[mid_swing:mid_swing + 2] = True
    assert (shaken != contact).sum() > 500
    pattern = pattern_of(shaken, QUADRUPED)
    assert pattern.name == "pronk", pattern.reason
    # Without the debouncing each mid-stance lift-off would split a stance into two steps.
    names = tuple(p.name for p in QUADRUPED.values())
    raw = footfall.analyse(shaken, DT, names, 1, period_s=PERIOD, min_phase_s=DT)
    assert all(leg.lag is None and leg.per_stride == pytest.approx(2.0, abs=0.1)
               and "times per stride" in leg.note for leg in raw.legs)


def test_a_scuff_on_the_reference_leg_leaves_the_lags():
    """A real hexapod's front-left foot touched down a second time, briefly but longer than a
    bounce, in some strides: a scuff, not a step, and the lags still come from the stances."""
    touchdown = {"LF": 0, "RM": 0, "LH": 0, "RF": 0.5, "LM": 0.5, "RH": 0.5}
    contact = square_waves(touchdown, 0.5, HEXAPOD)
    stride = round(PERIOD / DT)
    lf = list(HEXAPOD).index("LF")
    for start in range(0, len(contact) - stride, 2 * stride):
        scuff = start + round(0.75 * stride)
        contact[scuff:scuff + round(0.04 / DT), lf] = True  # 40 ms, more than a bounce
    places = list(HEXAPOD.values())
    numbers = footfall.analyse(contact, DT, tuple(p.name for p in places),
                               gait_pattern.reference_leg(places), period_s=PERIOD)
    assert numbers.legs[lf].per_stride == pytest.approx(1.0, abs=0.05)
    assert numbers.legs[lf].duty == pytest.approx(0.5 + 0.04 / PERIOD / 2, abs=0.01)
    assert classify(places, numbers.lags, numbers.duties).name == "tripod"


def test_a_leg_out_of_step_is_unclassified_with_the_reason():
    trot = square_waves({"LF": 0, "RF": 0.5, "LH": 0.5, "RH": 0}, 0.5, QUADRUPED)
    double = square_waves({"LF": 0, "RF": 0.5, "LH": 0.5, "RH": 0}, 0.5, QUADRUPED,
                          period=PERIOD / 2)
    trot[:, 0] = double[:, 0]  # RH ("b") steps twice per stride
    pattern = pattern_of(trot, QUADRUPED)
    assert pattern.name == "unclassified"
    assert pattern.reason.startswith("leg b: touches down 2.0") and "per stride" in pattern.reason
    dragged = trot.copy()
    dragged[:, 0] = True
    assert pattern_of(dragged, QUADRUPED).reason == "leg b: never lifts off"


def test_roles_come_from_geometry_and_odd_bodies_have_none():
    roles, _ = gait_patterns.leg_roles(list(QUADRUPED.values()))
    assert roles == {"LF": 1, "LH": 2, "RF": 3, "RH": 0}
    roles, _ = gait_patterns.leg_roles(list(HEXAPOD.values()))
    assert {r: list(HEXAPOD.values())[i].name for r, i in roles.items()} == {
        "LF": "l1", "LM": "l2", "LH": "l3", "RF": "r1", "RM": "r2", "RH": "r3"}
    tail = [*QUADRUPED.values(), LegPlace("tail", 0, -0.5)]  # takes no part, lag or none
    assert classify(tail, [0.0] * 4 + [None], [0.5] * 4 + [None]).name == "pronk"
    assert classify(tail, [0.0, 0.0, 0.5, 0.5, 0.3], [0.5] * 5).name == "trot"  # RH LF LH RF
    three_one = [LegPlace("a", 1, 0.2), LegPlace("b", 1, 0.0), LegPlace("c", 1, -0.2),
                 LegPlace("d", -1, 0.0)]
    pattern = classify(three_one, [0.0] * 4, [0.5] * 4)
    assert pattern.reason.startswith("3 legs on the left and 1 on the right: patterns")
    level = [LegPlace("a", 1, 0.0), LegPlace("b", 1, 0.0), LegPlace("c", -1, 0.2),
             LegPlace("d", -1, -0.2)]
    assert "same x" in classify(level, [0.0] * 4, [0.5] * 4).reason


# -- feet in real MuJoCo ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def quadruped():
    cfg = compose_config("creature=quadruped")
    creature = build_creature(cfg.creature, timestep=cfg.sim.timestep)
    return creature, creature.model()


def test_feet_touch_standing_and_not_lifted(quadruped):
    creature, model = quadruped
    data = mujoco.MjData(model)
    feet_geoms = feet.foot_geoms(model, creature.legs, creature.joint_names)
    for leg, geoms in zip(creature.legs, feet_geoms):
        assert f"{leg.name}_foot" in {model.geom(g).name for g in geoms}
    states = []
    for lift in (0.0, 0.05):
        data.qpos[:] = creature.init_qpos
        data.qpos[creature.root_qposadr + 2] += lift
        state = np.empty(mujoco.mj_stateSize(model, feet.FULLPHYSICS))
        mujoco.mj_getState(model, data, state, feet.FULLPHYSICS)
        states.append(state)
    touching = feet.floor_contacts(model, feet_geoms, np.array(states))
    assert touching.tolist() == [[True] * 4, [False] * 4]
    places = gait_patterns.leg_places(model, creature.legs, creature.joint_names,
                                      creature.init_qpos)
    roles, _ = gait_patterns.leg_roles(places)
    assert {r: creature.legs[i].name for r, i in roles.items()} == {
        "LF": "leg_fl", "RF": "leg_fr", "LH": "leg_hl", "RH": "leg_hr"}


@pytest.fixture(scope="module", params=["quadruped", "margins"])
def tumbling(request, tmp_path_factory):
    """States of a creature kicking at random (feet on and off the floor) and its model: the
    built-in quadruped, and an MJCF model whose geoms have contact margins of 0.01 m."""
    if request.param == "quadruped":
        cfg = compose_config("creature=quadruped")
    else:
        path = with_margins(tmp_path_factory.mktemp("margins"))
        cfg = compose_config("creature=mjcf", f"creature.path={path}")
    creature = build_creature(cfg.creature, timestep=cfg.sim.timestep)
    model = creature.model()
    data = mujoco.MjData(model)
    data.qpos[:] = creature.init_qpos
    rng = np.random.default_rng(1)
    states = []
    for _ in range(400):
        data.ctrl[:] = creature.center + rng.uniform(-0.8, 0.8, model.nu)
        mujoco.mj_step(model, data, nstep=3)
        state = np.empty(mujoco.mj_stateSize(model, feet.FULLPHYSICS))
        mujoco.mj_getState(model, data, state, feet.FULLPHYSICS)
        states.append(state)
    return creature, model, np.array(states)


def test_contacts_from_kinematics_are_those_the_solver_acts_on(tumbling):
    creature, model, states = tumbling
    feet_geoms = feet.foot_geoms(model, creature.legs, creature.joint_names)
    touching = feet.floor_contacts(model, feet_geoms, states)
    active = np.zeros_like(touching)  # contacts in the constraint (exclude 0), after mj_forward
    apart = np.zeros_like(touching)  # ... and those of them at a distance > 0
    check = mujoco.MjData(model)
    for k, state in enumerate(states):
        mujoco.mj_setState(model, check, state, feet.FULLPHYSICS)
        mujoco.mj_forward(model, check)
        for c in check.contact:
            for leg, geoms in enumerate(feet_geoms):
                pair = {int(c.geom1), int(c.geom2)}
                if c.exclude == 0 and pair & set(geoms.tolist()) and pair & {0}:
                    active[k, leg] = True
                    apart[k, leg] |= c.dist > 0
    assert np.array_equal(touching, active)
    assert np.abs(np.diff(touching.astype(int), axis=0)).sum() > 20  # feet on and off
    if model.geom_margin.max() > 0:  # the margins matter: feet bear on the floor from apart
        assert apart.mean() > 0.2


# -- end to end ------------------------------------------------------------------------------


@pytest.mark.integration
def test_analyze_test_prints_stores_and_draws_the_footfall(tmp_path):
    run = tmp_path / "run.h5"
    proc = run_cli(["optimizer.popsize=6", "optimizer.max_generations=3", "sim.duration=0.5",
                    "sharing=mirrored", f"run.path={run}"], ranks=2, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    figure = tmp_path / "footfall.png"
    analyze = [str(BIN / "evogen-analyze"), "test", str(run), "--seconds", "6",
               "--no-progress"]
    proc = subprocess.run([*analyze, "--json", "--footfall", str(figure)], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode in (0, 1), proc.stderr
    result = json.loads(proc.stdout)
    ff = result["footfall"]
    assert ff["pattern"] in {"pronk", "bound", "trot", "pace", "walk", "gallop",
                             "unclassified"}
    assert ff["reason"] and ff["reference_leg"] == "leg_fl"
    assert ff["start_s"] == pytest.approx(min(2.0, result["simulated_s"] / 2), abs=0.01)
    assert [leg["role"] for leg in ff["legs"]] == ["LF", "RF", "LH", "RH"]
    for leg in ff["legs"]:
        assert set(leg) >= {"duty", "stride_s", "lag", "note", "hip_x_m", "side"}
        assert leg["duty"] is None or 0.0 <= leg["duty"] <= 1.0
    import matplotlib.image

    image = matplotlib.image.imread(figure)
    assert image.shape[0] > 200 and image.shape[1] > 600
    assert (image[..., :3] < 0.3).all(axis=-1).mean() > 0.01  # stance bars were drawn

    text = subprocess.run(analyze, capture_output=True, text=True, timeout=300)
    assert "footfall" in text.stdout and "leg_fl" in text.stdout
    bad = subprocess.run([*analyze, "--footfall", str(tmp_path / "f.jpg")],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2
    assert bad.stderr.strip() == ("evogen-analyze: error: --footfall: expected a .png, .pdf "
                                  f"or .svg file, got '{tmp_path / 'f.jpg'}'")
