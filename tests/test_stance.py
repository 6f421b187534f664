"""The footfall term of a style: the feet's contact sensors see what the footfall analysis
sees, leave the physics alone, and the error tells one stance per stride at the style's lags
from double steps and wrong lags."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from mujoco import rollout

from evogen_dist.analysis.feet import floor_contacts, foot_geoms
from conftest import compose_config, with_margins
from evogen_dist import styles
from evogen_dist.creatures import build_creature
from evogen_dist.evaluate import Evaluator
from evogen_dist.rollout import FULLPHYSICS
from evogen_dist.stance import DUTY_MARGIN, FootfallTarget, footfall_target

DT = 0.004
PERIOD = 0.4  # s: 100 steps a stride
TROT = np.array([0.0, 0.5, 0.5, 0.0])  # LF RF LH RH


def pattern(lags, duty=0.4, strides=10, stances=1):
    """(S, F) contacts of feet that stand `duty` of each stride, touching down `stances`
    times a stride, the first at lag (a fraction of a stride) after t = 0."""
    per = round(PERIOD / DT)
    phase = (np.arange(strides * per)[:, None] / per - np.asarray(lags)[None]) % 1.0
    return (phase * stances) % 1.0 < duty


def target(lags, min_duty=None):
    return FootfallTarget(sensors=np.zeros(len(lags), dtype=int), reach=np.zeros(len(lags)),
                          lags=np.asarray(lags), min_duty=min_duty)


def test_the_style_itself_scores_near_zero_and_its_lags_shifted_score_more():
    exact = target(TROT).error(pattern(TROT), DT, PERIOD)
    assert exact < 1e-3
    # the same pattern, any start: only the lags between legs count
    assert target(TROT).error(pattern(TROT + 0.37), DT, PERIOD) < 1e-3
    pace = np.array([0.0, 0.5, 0.0, 0.5])
    shifted = [target(TROT).error(pattern(TROT + [0, 0, 0, d]), DT, PERIOD)
               for d in (0.05, 0.1, 0.2, 0.5)]
    assert np.all(np.diff(shifted) > 0) and shifted[0] > exact
    assert target(TROT).error(pattern(pace), DT, PERIOD) > 0.4


def test_a_double_step_scores_like_a_foot_that_never_steps():
    double = pattern(TROT, duty=0.2, stances=2)
    assert target(TROT).error(double, DT, PERIOD) > 0.95
    front_double = pattern(TROT)
    front_double[:, :2] = double[:, :2]
    assert target(TROT).error(front_double, DT, PERIOD) == pytest.approx(0.5, abs=0.03)
    standing = np.ones_like(double)
    assert target(TROT).error(standing, DT, PERIOD) == 1.0


def test_a_walk_is_asked_for_its_duty_factor():
    walk = np.array([0.0, 0.5, 0.75, 0.25])
    short = target(walk, min_duty=0.5).error(pattern(walk, duty=0.3), DT, PERIOD)
    long = target(walk, min_duty=0.5).error(pattern(walk, duty=0.6), DT, PERIOD)
    assert long < 1e-3
    duty = pattern(walk, duty=0.3).mean()
    assert short == pytest.approx(0.5 + DUTY_MARGIN - duty, abs=1e-3)


def test_only_whole_periods_of_the_second_half_count():
    contact = pattern(TROT)
    half = len(contact) // 2
    contact[:half] = True  # the start: standing
    assert target(TROT).error(contact, DT, PERIOD) < 1e-3
    assert target(TROT).error(contact[:150], DT, PERIOD) == 1.0  # 1.5 strides
    assert target(TROT).error(contact, DT, None) == 1.0


@pytest.mark.parametrize("creature", ["quadruped", "hexapod", "margins"])
def test_the_contact_sensors_see_what_the_analysis_sees_and_change_no_step(creature, tmp_path):
    # margins: an MJCF model whose geoms have contact margins of 0.01 m (gymnasium's ant's)
    cfg = (compose_config("creature=mjcf", f"creature.path={with_margins(tmp_path)}")
           if creature == "margins" else compose_config(f"creature={creature}"))
    body = build_creature(cfg.creature, timestep=cfg.sim.timestep)
    plain = body.model()
    sensed, feet = footfall_target(body, plain, "tripod" if creature == "hexapod" else "trot")
    assert len(feet.sensors) == len(body.legs)
    rng = np.random.default_rng(3)
    steps = 600
    t = np.arange(steps)[:, None] * plain.opt.timestep
    ctrl = body.center + 0.4 * np.sin(2 * np.pi * 1.7 * t + rng.uniform(0, 6, plain.nu))
    runs = []
    for model in (plain, sensed):
        data = mujoco.MjData(model)
        data.qpos[:] = body.init_qpos
        start = np.empty(mujoco.mj_stateSize(model, FULLPHYSICS))
        mujoco.mj_getState(model, data, start, FULLPHYSICS)
        states = np.empty((1, steps, start.size))
        sensors = np.empty((1, steps, model.nsensordata))
        rollout.rollout(model, data, start[None], ctrl[None], state=states, sensordata=sensors)
        runs.append((states[0], sensors[0]))
    (plain_states, _), (sensed_states, readings) = runs
    assert np.array_equal(plain_states, sensed_states)
    seen = floor_contacts(plain, foot_geoms(plain, body.legs, body.joint_names), plain_states)
    assert 0.05 < seen.mean() < 0.95  # the feet both stand and swing
    # a step's reading is of the state before it
    assert np.array_equal(feet.contacts(readings)[1:], seen[:-1])


def test_a_styled_run_scores_the_feet_as_its_last_term_and_an_unstyled_one_does_not():
    cfg = styles.resolve(compose_config("creature=quadruped", "sharing=mirrored", "style=trot",
                                        "style.mode=constraint", "sim.perturbations=0"))
    body = build_creature(cfg.creature, timestep=cfg.sim.timestep)
    styled = Evaluator(cfg, body)
    assert styled.term_names[-1] == "footfall"
    genomes = np.random.default_rng(5).uniform(0.2, 0.8, (3, styled.genome_map.size))
    result = styled.evaluate(genomes)
    assert result.terms.shape == (3, len(styled.term_names))
    footfall = result.terms[:, -1] / cfg.cost.w_footfall
    assert np.all((footfall >= 0) & (footfall <= 1))
    assert np.allclose(result.terms.sum(axis=1), result.costs)
    off = Evaluator(styles.resolve(compose_config(
        "creature=quadruped", "sharing=mirrored", "style=trot", "style.mode=constraint",
        "sim.perturbations=0", "cost.w_footfall=0")), body)
    assert "footfall" not in off.term_names
    unscored = off.evaluate(genomes)
    # the sensors change no step: every other term is the same
    assert np.array_equal(unscored.terms, result.terms[:, :-1])
