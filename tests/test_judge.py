"""The 60 s test's judgement (judge.py), shared by the gait choice and `evogen-analyze test`."""

import math

import numpy as np
import pytest

from conftest import compose_config
from evogen_dist.judge import Limits, judge
from evogen_dist.rollout import Episode

BODY_LENGTH, MASS = 0.5, 2.0  # m, kg


def episode(**changes):
    """60 s, 40 m forward (1.33 body lengths/s), 8 m sideways (ratio 0.2), 30 deg yaw."""
    base = dict(distance=40.0, drift=8.0, heading=0.0, max_yaw=math.radians(30.0),
                turn_rate=0.0, steady_speed=0.67, max_height=0.3, fell=False, fall_time=60.0,
                diverged=False, work=392.0, simulated=60.0)
    return Episode(**{**base, **changes})


def verdict(limits=None, **changes):
    limits = limits or Limits.of(compose_config(), BODY_LENGTH)
    return judge(episode(**changes), body_length=BODY_LENGTH, mass=MASS, limits=limits)


def test_the_limits_come_from_the_validation_config():
    assert Limits.of(compose_config(), BODY_LENGTH) == Limits(
        min_speed_bl=1.0, max_drift_ratio=0.25, max_yaw_deg=45.0)
    lax = Limits.of(compose_config("validation.max_yaw_deg=90"), BODY_LENGTH,
                    min_speed_bl=0.5, max_drift_ratio=None)
    assert (lax.min_speed_bl, lax.max_drift_ratio, lax.max_yaw_deg) == (0.5, 0.25, 90.0)


@pytest.mark.parametrize("target, floor_bl", [
    ("cost.target_speed_bl=0.5", 0.45),  # slow: below the 1 BL/s floor, judged by itself
    ("cost.target_speed_bl=2", 1.8),  # fast: above it
    ("cost.target_speed=0.25", 0.45),  # m/s, of a 0.5 m body: 0.5 BL/s
])
def test_a_run_asked_for_a_speed_is_held_to_it(target, floor_bl):
    limits = Limits.of(compose_config(target), BODY_LENGTH)
    assert limits.min_speed_bl == pytest.approx(floor_bl)
    slow = 0.95 * floor_bl * BODY_LENGTH * 60.0  # m in 60 s, 5 % under the floor
    assert not verdict(limits, distance=slow, drift=0.0).checks["speed"]
    assert verdict(limits, distance=slow / 0.9, drift=0.0).checks["speed"]


def test_the_numbers_it_reads():
    j = verdict()
    assert j.passed and list(j.checks) == ["no divergence", "no fall", "speed", "drift",
                                           "heading"]
    assert j.speed_m_s == pytest.approx(40 / 60) and j.speed_bl_s == pytest.approx(80 / 60)
    assert j.drift_ratio == pytest.approx(0.2) and j.max_abs_yaw_deg == pytest.approx(30.0)
    assert j.cost_of_transport == pytest.approx(392.0 / (MASS * 9.81 * 40.0), rel=1e-3)
    fell = verdict(fell=True, fall_time=20.0)  # speed until the fall
    assert fell.speed_m_s == pytest.approx(2.0) and fell.checks["no fall"] is False


@pytest.mark.parametrize("changes, failing", [
    (dict(diverged=True), {"no divergence", "heading"}),
    (dict(fell=True), {"no fall"}),
    (dict(distance=29.0, drift=1.0), {"speed"}),  # 0.97 body lengths/s
    (dict(drift=-10.5), {"drift"}),  # either side
    (dict(distance=-1.0), {"speed", "drift"}),
    (dict(distance=0.0), {"speed", "drift"}),
    (dict(max_yaw=math.radians(46.0)), {"heading"}),
])
def test_each_check_fails_alone(changes, failing):
    j = verdict(**changes)
    assert {name for name, ok in j.checks.items() if not ok} == failing


def test_at_the_limits_it_passes():
    assert verdict(drift=-10.0, distance=40.0).checks["drift"]  # 0.25 exactly
    assert verdict(max_yaw=math.radians(45.0)).checks["heading"]
    assert verdict(distance=30.0).checks["speed"]  # 1 body length/s exactly


def test_without_a_floor_any_speed_but_not_going_backwards():
    any_speed = Limits.of(compose_config(), BODY_LENGTH, min_speed_bl=0.0)
    assert verdict(any_speed, distance=0.5, drift=0.1).passed
    assert not verdict(any_speed, distance=-0.5, drift=0.0).passed


def test_falls_allowed_and_cost_of_transport():
    base = Limits.of(compose_config(), BODY_LENGTH)
    assert verdict(Limits(**{**vars(base), "allow_fall": True}), fell=True).passed
    strict = Limits(**{**vars(base), "max_cot": 0.1})
    assert verdict(strict).checks["cost of transport"] is False
    assert verdict(Limits(**{**vars(base), "max_cot": 1.0})).passed


# -- steering ---------------------------------------------------------------------------------

DT, PERIOD = 0.01, 0.5  # s


def states_of(yaw_deg):
    """(S + 1, nstate) states of a free root at qpos 0..6 whose yaw follows yaw_deg (S + 1,)."""
    half = np.radians(np.asarray(yaw_deg, dtype=float)) / 2
    states = np.zeros((len(half), 1 + 7))
    states[:, 0] = np.arange(len(half)) * DT
    states[:, 4], states[:, 7] = np.cos(half), np.sin(half)  # w, z of the root's quaternion
    return states


def turn(t, *, at=2.0, to=90.0, rate=20.0, swing=0.0, wobble=0.0, wobble_period=4.0):
    """Degrees: a turn towards `to` at `rate` deg/s from `at` s, a stride's swing of amplitude
    `swing` (period PERIOD) and a slow wobble about the course of amplitude `wobble`."""
    course = np.clip((t - at) * rate, 0.0, to) + wobble * np.sin(2 * np.pi * t / wobble_period) \
        * (t > at + to / rate)
    return course + swing * np.sin(2 * np.pi * t / PERIOD)


@pytest.mark.parametrize("changes, reached, passed", [
    ({}, 2.0 + 80 / 20, True),  # reached 10 deg short of 90, after 4 s; then settles
    ({"swing": 25.0}, None, True),  # the twist within a stride is not a change of course
    ({"wobble": 15.0}, 2.0 + 80 / 20, False),  # swings 15 deg about the course
    ({"to": 70.0}, None, False),  # never within 10 deg
    ({"rate": 7.0}, 2.0 + 80 / 7, False),  # reached after 11.4 s: too late
])
def test_a_turn_is_reached_within_10_s_and_held_within_10_deg(changes, reached, passed):
    from evogen_dist.judge import steering

    t = np.arange(0.0, 30.0 + DT / 2, DT)
    (verdict_,) = steering(states_of(turn(t, **changes)), 0, DT, PERIOD,
                           ((2.0, math.radians(90.0)),))
    assert verdict_["passed"] == passed
    if reached is not None:
        assert verdict_["reached_at_s"] == pytest.approx(reached, abs=PERIOD)
    if passed:
        assert verdict_["largest_error_after_deg"] <= 10.0
