"""The paper's test, judged once: whether a long replay of a gait holds (Sec. 3, "test for
about a minute"), for the run's gait choice (gait_choice.py) and `evogen-analyze test` alike.

A replay passes when it stays finite, never falls (unless allowed), moves forward at least
`min_speed_bl` body lengths per second, drifts sideways at most `max_drift_ratio` of its
forward distance and turns at most `max_yaw_deg` from its start heading. The limits' defaults
live in config.ValidationConfig; a run asked for a speed is held to its own (speed_floor_bl).

A steering replay (feedback.law=reflex, a commanded heading over time) is judged by `steering`
instead: each command reached within STEER_WITHIN_S and held within STEER_TOLERANCE_DEG.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from evogen_dist.config import Config
from evogen_dist.cost import GRAVITY, target_speed
from evogen_dist.rollout import Episode, yaw

ON_TARGET = 0.1  # a gait asked for a speed goes at least (1 - ON_TARGET) of it


@dataclass(frozen=True)
class Limits:
    """What passes; speeds in body lengths per second, angles in degrees."""

    min_speed_bl: float
    max_drift_ratio: float  # |sideways drift| / forward distance
    max_yaw_deg: float  # largest |heading change| during the replay
    allow_fall: bool = False
    max_cot: float | None = None  # cost of transport W / (m g d), -

    @staticmethod
    def of(cfg: Config, body_length: float, **changes: float | bool | None) -> "Limits":
        """The limits of a run of `cfg` (its validation config, and its speed floor for a
        creature of body_length m), with `changes` applied."""
        v = cfg.validation
        limits = {"min_speed_bl": speed_floor_bl(cfg, body_length),
                  "max_drift_ratio": v.max_drift_ratio, "max_yaw_deg": v.max_yaw_deg}
        return Limits(**{**limits, **{k: v for k, v in changes.items() if v is not None}})


def speed_floor_bl(cfg: Config, body_length: float) -> float:
    """Body lengths/s the test asks of a run's gait: validation.min_speed_bl or, for a run
    asked for a speed (cost.target_speed, cost.target_speed_bl), 1 - ON_TARGET of that speed,
    slow or fast."""
    target = target_speed(cfg.cost, body_length)
    if target is None:
        return cfg.validation.min_speed_bl
    return (1.0 - ON_TARGET) * target / body_length


@dataclass(frozen=True)
class Judgement:
    """A replay's numbers as the test reads them, and its verdicts."""

    speed_m_s: float  # forward distance / time until the end (the fall, if it fell)
    speed_bl_s: float  # the same in body lengths per second
    drift_ratio: float | None  # |drift| / distance; None when distance <= 0
    max_abs_yaw_deg: float | None  # largest |heading change|; None if it diverged
    cost_of_transport: float | None  # W / (m g d); None when distance <= 0
    checks: dict[str, bool]  # check name -> passed, in the order they are reported

    @property
    def passed(self) -> bool:
        return all(self.checks.values())

    @property
    def held(self) -> bool:
        """Passed every check but the speed floor."""
        return all(ok for name, ok in self.checks.items() if name != "speed")


def judge(episode: Episode, *, body_length: float, mass: float, limits: Limits) -> Judgement:
    """Judge a replay: `episode` summarises it, body_length (m) and mass (kg) of the creature."""
    ended = episode.fall_time  # the end: the fall, the divergence, or the planned length
    speed = episode.distance / ended if ended > 0 else 0.0
    forward = episode.distance > 0
    drift_ratio = abs(episode.drift) / episode.distance if forward else None
    max_yaw = None if episode.diverged else math.degrees(episode.max_yaw)
    cot = episode.work / (mass * GRAVITY * episode.distance) if forward else None
    checks = {
        "no divergence": not episode.diverged,
        "no fall": limits.allow_fall or not episode.fell,
        "speed": speed / body_length >= limits.min_speed_bl,
        "drift": drift_ratio is not None and drift_ratio <= limits.max_drift_ratio,
        "heading": max_yaw is not None and max_yaw <= limits.max_yaw_deg,
    }
    if limits.max_cot is not None:
        checks["cost of transport"] = cot is not None and cot <= limits.max_cot
    return Judgement(speed, speed / body_length, drift_ratio, max_yaw, cot, checks)


STEER_TOLERANCE_DEG = 10.0  # a commanded heading is reached within this ...
STEER_WITHIN_S = 10.0  # ... this long after the command, and held to within it after


def steering(states: NDArray, root_qposadr: int, timestep: float, period_s: float,
             schedule: tuple[tuple[float, float], ...]) -> list[dict]:
    """Per command (t s, psi rad) of a replay under that schedule: when the gait's heading
    came within STEER_TOLERANCE_DEG of psi, and the largest error after that until the next
    command or the end (degrees). states: (S + 1, nstate) the start state, then after each
    step of timestep s (column 0 time, then qpos: the free root's at root_qposadr). The
    gait's heading is the root's yaw change from the start averaged over the last gait
    period of period_s (a trailing mean): the twist within a stride is not a change of
    course."""
    root = 1 + root_qposadr
    turned = np.unwrap(yaw(states[:, root + 3:root + 7]))
    turned -= turned[0]
    window = max(1, round(period_s / timestep))
    sums = np.concatenate([[0.0], np.cumsum(turned)])
    count = np.minimum(np.arange(1, len(turned) + 1), window)
    turned = (sums[1:] - sums[np.arange(1, len(turned) + 1) - count]) / count
    t = np.arange(len(turned)) * timestep
    out = []
    for k, (at, psi) in enumerate(schedule):
        until = schedule[k + 1][0] if k + 1 < len(schedule) else math.inf
        window = (t >= at) & (t < until)
        error = np.degrees(np.abs(turned - psi))
        inside = np.flatnonzero(window & (error <= STEER_TOLERANCE_DEG))
        reached = float(t[inside[0]]) if inside.size else None
        held = (float(error[(t >= reached) & window].max()) if reached is not None else None)
        ok = (reached is not None and reached - at <= STEER_WITHIN_S
              and held <= STEER_TOLERANCE_DEG)
        out.append({"command_deg": math.degrees(psi), "at_s": at, "reached_at_s": reached,
                    "largest_error_after_deg": held, "passed": bool(ok)})
    return out
