"""Episode summaries -> cost terms: Eq. 5 of the paper plus energy, speed, drift, turning. Pure.

    C = w_d / max(d, d_min) + w_j j + w_b b + w_e CoT + w_v |v - v*| + w_y |y| + w_psi psi
        + w_r |r|  [+ w_f e]

d: forward displacement of the root along +x (m) during the episode, floored at d_min so that
   standing still or walking backwards costs w_d / d_min, large but finite. With
   cost.distance=steady, d = v_s t_up instead: v_s the steady speed (m/s, the forward
   displacement's trend over whole gait periods of the episode's second half,
   rollout.period_trend), t_up the time until the fall or the end; a start-up lunge earns
   nothing, as over the 60 s test.
j: rise of the root above the standing height beyond `jump_margin` (m), the jump penalty.
b: fall indicator, graded by time: 1 - t_fall / (2 T) if the creature fell at t_fall (so an
   early fall costs up to twice a late one), 0 if it never fell.
CoT: cost of transport W / (m g max(d, d_min)), W the actuators' absolute mechanical work (J).
v: mean forward speed d / T (m/s), or v_s with cost.distance=steady; v* the target speed,
   cost.target_speed (m/s) or cost.target_speed_bl (body lengths/s); no term without one.
y: sideways drift of the root (m).
psi: the largest change of heading, max over t of |yaw(t) - yaw(0)| of the root (rad,
   unwrapped: a full circle costs 2 pi), what the 60 s test's heading check measures.
r: the turn rate (rad/s), the yaw's trend over whole gait periods (rollout.period_trend). A
   turn too slow to show in psi within the episode adds up over the 60 s test: w_r is the
   horizon (s) over which it is weighed like psi.
e: with a style (style=NAME) and w_f = cost.w_footfall != 0 only, the footfall error of the
   episode (stance.py): 0 when every foot steps once per stride at the style's lag, up to 1;
   its term "footfall" follows the others (`term_names`).
A diverged simulation gets only the `failure` term, `cost.failure_cost`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from evogen_dist.config import CostConfig
from evogen_dist.rollout import Episode

TERM_NAMES = ("distance", "jump", "fall", "energy", "speed", "drift", "heading", "turn",
              "failure")
FOOTFALL = "footfall"  # the style's term, after TERM_NAMES when the run has one
GRAVITY = 9.81  # m/s^2


def target_speed(cost: CostConfig, body_length: float) -> float | None:
    """m/s, the speed asked for: cost.target_speed, or cost.target_speed_bl body lengths
    (of body_length m) per second; None if neither is set."""
    if cost.target_speed is not None:
        return cost.target_speed
    return None if cost.target_speed_bl is None else cost.target_speed_bl * body_length


def term_names(footfall: bool) -> tuple[str, ...]:
    """The cost terms of a run, in order: TERM_NAMES, then the footfall term if it has one."""
    return (*TERM_NAMES, FOOTFALL) if footfall else TERM_NAMES


def episode_terms(episode: Episode, *, duration: float, standing_height: float, mass: float,
                  body_length: float, cost: CostConfig, footfall: bool = False) -> NDArray:
    """(K,) cost terms, in term_names(footfall) order, of one episode planned to last
    `duration` s, of a creature of standing_height (m), mass (kg) and body_length (m);
    footfall: whether the run scores the feet (Episode.footfall)."""
    terms = np.zeros(len(term_names(footfall)))
    if episode.diverged:
        terms[TERM_NAMES.index("failure")] = cost.failure_cost
        return terms
    steady = cost.distance == "steady"
    d = max(episode.steady_speed * episode.fall_time if steady else episode.distance,
            cost.d_min)
    rise = max(0.0, episode.max_height - standing_height - cost.jump_margin)
    fall = 1.0 - episode.fall_time / (2.0 * duration) if episode.fell else 0.0
    speed = episode.steady_speed if steady else episode.distance / duration
    target = target_speed(cost, body_length)
    speed_error = abs(speed - target) if target is not None else 0.0
    terms[:len(TERM_NAMES)] = (
        cost.w_distance / d,
        cost.w_jump * rise,
        cost.w_fall * fall,
        cost.w_energy * episode.work / (mass * GRAVITY * d) if cost.w_energy else 0.0,
        cost.w_speed * speed_error,
        cost.w_drift * abs(episode.drift),
        cost.w_heading * episode.max_yaw,
        cost.w_turn * abs(episode.turn_rate),
        0.0,
    )
    if footfall:
        terms[-1] = cost.w_footfall * episode.footfall
    return terms


def aggregate(terms: NDArray, how: str) -> NDArray:
    """Episode terms (E, K) -> candidate terms (K,): the worst episode's, or the mean."""
    if len(terms) == 1:
        return terms[0]
    if how == "worst":
        return terms[int(np.argmax(terms.sum(axis=1)))]
    return terms.mean(axis=0)
