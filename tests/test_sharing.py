"""Genome <-> joint parameters: names, bounds, round trips, mirrored legs."""

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from evogen_dist import signals
from evogen_dist.config import Config, ConfigError, SharingConfig, SignalConfig
from evogen_dist.config_check import check
from evogen_dist.sharing import KIND_INDEX, build_genome_map


@dataclass(frozen=True)
class Leg:
    name: str
    joints: tuple[int, ...]
    side: int


@dataclass(frozen=True)
class Body:
    """A quadruped's joint layout: abduction (x axis), hip pitch and knee (y axes)."""

    joint_names: tuple[str, ...]
    legs: tuple[Leg, ...]
    joint_axes: np.ndarray


def quadruped_layout() -> Body:
    names, legs, axes = [], [], []
    for i, (leg, side) in enumerate([("leg_fl", 1), ("leg_fr", -1), ("leg_hl", 1), ("leg_hr", -1)]):
        names += [f"{leg}_abduct", f"{leg}_hip", f"{leg}_knee"]
        axes += [[1.0, 0, 0], [0, 1.0, 0], [0, 1.0, 0]]
        legs.append(Leg(leg, (3 * i, 3 * i + 1, 3 * i + 2), side))
    return Body(tuple(names), tuple(legs), np.array(axes))


BODY = quadruped_layout()


def genomes_for(size):
    return arrays(np.float64, size, elements=st.floats(0.0, 1.0))


def test_per_joint_layout_and_names():
    gm = build_genome_map(BODY, SharingConfig(mode="per_joint"))
    assert gm.size == 1 + 12 * 3  # one shared omega, then a, theta, lambda per joint
    assert gm.names[0] == "omega"
    assert "leg_fl_knee.lambda" in gm.names and "leg_hr_abduct.a" in gm.names
    assert len(set(gm.names)) == gm.size
    lo, hi = gm.to_params(np.zeros(gm.size)), gm.to_params(np.ones(gm.size))
    assert np.all(lo[:, KIND_INDEX["a"]] == 0.0) and np.all(hi[:, KIND_INDEX["a"]] == 0.6)
    assert np.all(lo[:, KIND_INDEX["omega"]] == pytest.approx(math.pi))


@settings(max_examples=50, deadline=None)
@given(st.data())
def test_per_joint_round_trip(data):
    gm = build_genome_map(BODY, SharingConfig(mode="per_joint", shared_omega=False))
    genome = data.draw(genomes_for(gm.size))
    params = gm.to_params(genome)
    assert params.shape == (12, 4)
    recovered = np.empty(gm.size)
    for j in range(12):
        for kind, k in KIND_INDEX.items():
            d = gm.source[j, k]
            recovered[d] = params[j, k]
    np.testing.assert_allclose(gm.lower + genome * (gm.upper - gm.lower), recovered)


def test_fixed_parameters_come_from_config():
    sharing = SharingConfig(free=["a", "lambda"], fixed={"omega": 6.0, "theta": 0.25})
    gm = build_genome_map(BODY, sharing)
    assert gm.size == 12 * 2
    params = gm.to_params(np.full(gm.size, 0.3))
    assert np.all(params[:, KIND_INDEX["omega"]] == 6.0)
    assert np.all(params[:, KIND_INDEX["theta"]] == 0.25)


@settings(max_examples=50, deadline=None)
@given(st.data())
def test_mirrored_legs_equal_up_to_their_offsets(data):
    gm = build_genome_map(BODY, SharingConfig(mode="mirrored"))
    assert gm.size == 1 + 3 * 3 + 3  # omega, fl's 3 joints x (a, theta, lambda), 3 phases
    assert [n for n in gm.names if n.startswith("phase.")] == ["phase.leg_fr", "phase.leg_hl",
                                                               "phase.leg_hr"]
    genome = data.draw(genomes_for(gm.size))
    params = gm.to_params(genome)
    t = np.linspace(0, 2, 200)
    f = signals.evaluate(params, t, SignalConfig())
    omega = params[0, KIND_INDEX["omega"]]
    for leg in BODY.legs[1:]:
        offset = gm.to_physical(genome)[gm.names.index(f"phase.{leg.name}")]
        shifted = signals.evaluate(params[:3], t + offset / omega, SignalConfig())
        for i, (j_ref, j) in enumerate(zip(BODY.legs[0].joints, leg.joints)):
            flip = -1.0 if (i == 0 and leg.side < 0) else 1.0  # only the abduction mirrors
            np.testing.assert_allclose(f[:, j], flip * shifted[:, i], atol=1e-9)


def test_fixed_phase_offsets():
    sharing = SharingConfig(mode="mirrored", phase="fixed",
                            phase_offsets={"leg_fr": math.pi, "leg_hl": math.pi, "leg_hr": 0.0})
    gm = build_genome_map(BODY, sharing)
    assert not any(n.startswith("phase.") for n in gm.names)
    params = gm.to_params(np.full(gm.size, 0.5))
    theta = params[:, KIND_INDEX["theta"]]
    assert theta[4] - theta[1] == pytest.approx(math.pi)  # fr hip vs fl hip
    assert theta[10] == pytest.approx(theta[1])  # hr hip in phase with fl hip


def test_batches_equal_single_genomes():
    gm = build_genome_map(BODY, SharingConfig(mode="mirrored"))
    batch = np.random.default_rng(0).random((5, gm.size))
    np.testing.assert_array_equal(gm.to_params(batch)[3], gm.to_params(batch[3]))


def test_bad_sharing_is_refused():
    with pytest.raises(ConfigError, match="sharing.fixed.omega: omega is also in sharing.free"):
        check(Config(sharing=SharingConfig(fixed={"omega": 3.0})))
    with pytest.raises(ConfigError, match="sharing.fixed.theta: required"):
        check(Config(sharing=SharingConfig(free=["a", "omega", "lambda"])))
    with pytest.raises(ConfigError, match="sharing.reference_leg: expected one of"):
        build_genome_map(BODY, SharingConfig(mode="mirrored", reference_leg="leg_x"))
    with pytest.raises(ConfigError, match="sharing.phase_offsets.leg_hr: required"):
        build_genome_map(BODY, SharingConfig(mode="mirrored", phase="fixed",
                                             phase_offsets={"leg_fr": 1.0, "leg_hl": 1.0}))
    with pytest.raises(ConfigError, match="sharing.bounds.lambda: expected inside"):
        check(Config(sharing=SharingConfig(bounds={**SharingConfig().bounds,
                                                   "lambda": [-1.0, 0.5]})))


def test_mirrored_keeps_a_limb_of_another_length_on_its_own_parameters():
    """keyed_walker's tail (learned, creature.limbs=learn) is a one-joint limb beside four
    two-joint legs: the legs copy the reference leg, the tail learns its own a, theta, lambda."""
    from evogen_dist.config import CreatureConfig
    from evogen_dist.creatures import build_creature

    data = Path(__file__).parent / "data" / "keyed_walker.xml"
    body = build_creature(CreatureConfig(name="mjcf", path=str(data), limbs="learn"),
                          timestep=0.004)
    genome_map = build_genome_map(body, SharingConfig(mode="mirrored"))
    names = set(genome_map.names)
    assert {"FL_hip.a", "FL_knee.lambda", "tail_wag.a", "tail_wag.theta", "phase.HR"} <= names
    assert not any(n.startswith(("FR_", "HL_", "HR_")) for n in names)


@pytest.mark.parametrize("model", ["ant_like.xml", "robot_dog.xml", "mesh_crawler.xml"])
def test_a_copied_joint_moves_its_foot_as_the_reference_joint_does(model):
    """Copied with the flips, each joint moves its foot as its reference-leg joint moves the
    reference foot, up or down, or forward or back, whichever is the larger (a hind knee of
    legs splayed diagonally cannot match both). ant_like's front and hind knees' axes are
    perpendicular and say nothing; sharing.flips=axes decides those by rounding, and gets
    one of the two wrong."""
    from evogen_dist.config import CreatureConfig
    from evogen_dist.creatures import build_creature

    body = build_creature(CreatureConfig(name="mjcf", path=str(Path(__file__).parent / "data"
                                                               / model)), timestep=0.004)
    gm = build_genome_map(body, SharingConfig(mode="mirrored"))
    legs = {leg.name: leg.joints for leg in body.legs}
    motion, checked = body.foot_motion, 0
    for leg in gm.copied_legs:
        for j_ref, j in zip(legs[gm.reference_leg], legs[leg]):
            sign = -1.0 if gm.flip[j] else 1.0
            axis = 0 if abs(motion[j_ref, 0]) > abs(motion[j_ref, 2]) else 2  # forward, up
            if abs(motion[j, axis]) > 0.2 * abs(motion[j_ref, axis]) > 0:
                assert np.sign(sign * motion[j, axis]) == np.sign(motion[j_ref, axis]), \
                    body.joint_names[j]
                checked += 1
    assert checked >= 2 * len(gm.copied_legs)
    if model == "ant_like.xml":
        axes = build_genome_map(body, SharingConfig(mode="mirrored", flips="axes"))
        knees = [body.joint_names.index(n) for n in ("BackLeftKnee", "BackRightKnee")]
        assert list(gm.flip[knees]) == [True, False] and not axes.flip[knees].any()


PRIOR = SharingConfig(mode="per_joint", prior="mirrored")


def test_prior_starts_at_the_mirrored_gait():
    """At zero deviation the per_joint genome with the mirrored prior gives the mirrored
    genome's joint parameters: same reference-leg entries, same phases."""
    gm, mirrored = build_genome_map(BODY, PRIOR), build_genome_map(BODY, SharingConfig(
        mode="mirrored"))
    deviations = [n for n in gm.names if n.endswith(".deviation")]
    assert gm.size == mirrored.size + len(deviations) == 13 + 9 * 3
    assert gm.names[:mirrored.size] == mirrored.names
    genome = np.random.default_rng(1).random(mirrored.size)
    with_zero_deviation = np.concatenate([genome, np.full(len(deviations), 0.5)])
    np.testing.assert_array_equal(gm.to_params(with_zero_deviation), mirrored.to_params(genome))
    assert np.all(gm.start_mean(0.3)[mirrored.size:] == 0.5)
    assert np.all(gm.start_mean(0.3)[:mirrored.size] == 0.3)
    assert np.all(gm.sigma_scale[mirrored.size:] == PRIOR.prior_scale)
    assert np.all(gm.sigma_scale[:mirrored.size] == 1.0)


@settings(max_examples=30, deadline=None)
@given(st.data())
def test_prior_leaves_every_joint_its_own_parameters(data):
    """A deviation entry moves its own joint's parameter only, and spans that kind's bounds
    from any mirrored base: per_joint with the prior searches the full per-joint space."""
    gm = build_genome_map(BODY, PRIOR)
    genome = data.draw(genomes_for(gm.size))
    base = gm.to_params(genome)
    for name in ("leg_hr_abduct.a.deviation", "leg_fr_knee.lambda.deviation",
                 "leg_hl_hip.theta.deviation"):
        d = gm.names.index(name)
        joint, kind = BODY.joint_names.index(name.split(".")[0]), KIND_INDEX[name.split(".")[1]]
        for end in (0.0, 1.0):
            moved = gm.to_params(np.where(np.arange(gm.size) == d, end, genome))
            changed = np.argwhere(moved != base)
            assert set(map(tuple, changed)) <= {(joint, kind)}
            if kind != KIND_INDEX["theta"]:  # a and lambda reach their bounds
                bounds = PRIOR.bounds[name.split(".")[1]]
                assert moved[joint, kind] == bounds[int(end)]


def test_prior_without_legs_is_the_plain_genome():
    legless = Body(BODY.joint_names, (), BODY.joint_axes)
    assert build_genome_map(legless, PRIOR).names == build_genome_map(
        legless, SharingConfig(mode="per_joint")).names


def test_prior_is_for_per_joint_only():
    with pytest.raises(ConfigError, match="sharing.prior: expected none with sharing.mode="):
        check(Config(sharing=SharingConfig(mode="mirrored", prior="mirrored")))
    from omegaconf.errors import ValidationError

    from evogen_dist.config import to_typed

    with pytest.raises(ValidationError, match=r"'symmetric', expected one of \[none, mirrored\]"):
        to_typed({"sharing": {"prior": "symmetric"}})  # the schema's Enum refuses it


def test_deviations_start_with_the_smaller_step():
    """make_es samples the deviation entries with sigma0 * prior_scale (pycma's CMA_stds)."""
    from evogen_dist.schedule import make_es

    cfg = Config(sharing=PRIOR)
    cfg.optimizer.popsize = 400
    gm = build_genome_map(BODY, PRIOR)
    population = np.array(make_es(cfg, gm, 0).ask())
    spread = population.std(axis=0)
    ratio = spread[gm.sigma_scale != 1.0].mean() / spread[gm.sigma_scale == 1.0].mean()
    assert ratio == pytest.approx(PRIOR.prior_scale, rel=0.15)


@pytest.mark.parametrize("held", [False, True])
def test_feedback_gains_start_with_the_smaller_step(held):
    """Under feedback.law=reflex make_es samples the gains with sigma0 * feedback.gain_step,
    in the held (mirrored prior) search as well; the deviations stay held at zero there."""
    from evogen_dist.config import FeedbackConfig
    from evogen_dist.schedule import make_es

    feedback = FeedbackConfig(law="reflex", gain_step=0.3)
    cfg = Config(sharing=PRIOR, feedback=feedback)
    cfg.optimizer.popsize = 400
    gm = build_genome_map(BODY, PRIOR, feedback)
    gains = gm.gain_entries
    assert len(gains) == 4 * 3  # 4 gain kinds x the reference leg's 3 joints, which the
    # copied legs share
    signal = np.setdiff1d(np.arange(gm.size), np.concatenate([gains, gm.deviation_entries]))
    spread = np.array(make_es(cfg, gm, 0, held=held).ask()).std(axis=0)
    assert spread[gains].mean() / spread[signal].mean() == pytest.approx(0.3, rel=0.15)
    if held:
        assert np.all(spread[gm.deviation_entries] == 0.0)


def test_held_search_then_continued_with_the_deviations_free():
    """make_es(held=True) keeps every deviation at zero; make_es(after=held) starts from the
    held search's mean and steps, the deviations at prior_scale times the mean step."""
    from evogen_dist.schedule import make_es

    cfg = Config(sharing=PRIOR)
    gm = build_genome_map(BODY, PRIOR)
    deviations = gm.deviation_entries
    held = make_es(cfg, gm, 0, held=True)
    rng = np.random.default_rng(0)
    target = rng.uniform(0.3, 0.7, gm.size)  # inside, where no bound biases the samples
    for _ in range(15):
        asked = held.ask()
        assert np.all(np.array(asked)[:, deviations] == 0.5)
        held.tell(asked, [float(np.sum((np.array(x) - target) ** 2)) for x in asked])
    cfg.optimizer.popsize = 2000
    continued = make_es(cfg, gm, 0, after=held)
    population = np.array(continued.ask())
    others = np.setdiff1d(np.arange(gm.size), deviations)
    np.testing.assert_allclose(population.mean(axis=0)[others], held.result.xfavorite[others],
                               atol=0.02)
    np.testing.assert_allclose(population.std(axis=0)[others], held.stds, rtol=0.15)
    np.testing.assert_allclose(population.std(axis=0)[deviations],
                               PRIOR.prior_scale * np.mean(held.stds), rtol=0.15)
