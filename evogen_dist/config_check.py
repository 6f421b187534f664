"""The cross-field checks of a typed Config that a schema cannot express (config.py holds
the schema; `config.to_typed` runs these once at the entry point). Each raises ConfigError
naming the key and what is allowed."""

from __future__ import annotations

import math
from typing import Any

from evogen_dist.config import GAIN_KINDS, PARAM_KINDS, Config, ConfigError


def _one_of(key: str, value: Any, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ConfigError(f"{key}: expected one of {', '.join(allowed)}, got {value!r}")


def _positive(key: str, value: float | int | None, *, allow_zero: bool = False) -> None:
    if value is None:
        return
    if not math.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ConfigError(f"{key}: expected a number {bound}, got {value!r}")


def check(cfg: Config) -> Config:
    """Cross-field checks a schema cannot express; raises ConfigError naming the key."""
    if cfg.creature.name == "mjcf" and not cfg.creature.path:
        raise ConfigError("creature.path: expected an MJCF file for creature=mjcf, got none")
    legs = cfg.creature.legs
    if legs is not None and not (
            isinstance(legs, dict) and all(
                isinstance(joints, list) and all(isinstance(j, str) for j in joints)
                for joints in legs.values())):
        raise ConfigError(f"creature.legs: expected a mapping {{leg: [joint, ...]}} or null, "
                          f"got {legs!r}")
    pose = cfg.creature.pose
    if pose is not None and not (isinstance(pose, dict) and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in pose.values())):
        raise ConfigError(f"creature.pose: expected a mapping {{joint: rad}} or null, "
                          f"got {pose!r}")
    if pose and cfg.creature.name != "mjcf":
        raise ConfigError(f"creature.pose: only for creature=mjcf (the {cfg.creature.name}'s "
                          f"pose follows from its sizes), got {dict(cfg.creature.pose)}")
    for key in ("torso_length", "torso_width", "torso_height", "thigh_length", "shin_length",
                "limb_radius", "ball_radius", "density", "kp_scale", "torque_scale"):
        _positive(f"creature.{key}", getattr(cfg.creature, key))
    for key in ("foot_length", "stance_width", "dampratio", "armature_scale",
                "servo_frequency_ratio"):
        _positive(f"creature.{key}", getattr(cfg.creature, key), allow_zero=True)

    sh = cfg.sharing
    if sh.mode == "mirrored" and sh.prior != "none":
        raise ConfigError(f"sharing.prior: expected none with sharing.mode=mirrored (a prior "
                          f"shapes per_joint's search), got {sh.prior}")
    _positive("sharing.prior_scale", sh.prior_scale)
    if not 0.0 <= sh.prior_fraction < 1.0:
        raise ConfigError(f"sharing.prior_fraction: expected in [0, 1), got {sh.prior_fraction}")
    for kind in sh.free:
        _one_of("sharing.free", kind, PARAM_KINDS)
    if len(set(sh.free)) != len(sh.free):
        raise ConfigError(f"sharing.free: expected each kind once, got {sh.free}")
    for kind in sh.fixed:
        _one_of("sharing.fixed", kind, PARAM_KINDS)
        if kind in sh.free:
            raise ConfigError(f"sharing.fixed.{kind}: {kind} is also in sharing.free; "
                              "a parameter is either free or fixed")
    for kind in PARAM_KINDS:
        if kind not in sh.free and kind not in sh.fixed:
            raise ConfigError(f"sharing.fixed.{kind}: required, since {kind} is not in "
                              "sharing.free")
    for kind, bounds in sh.bounds.items():
        _one_of("sharing.bounds", kind, PARAM_KINDS + ("phase",))
        if len(bounds) != 2 or not bounds[0] < bounds[1]:
            raise ConfigError(f"sharing.bounds.{kind}: expected [low, high] with low < high, "
                              f"got {list(bounds)}")
    for kind in PARAM_KINDS + ("phase",):
        if kind not in sh.bounds:
            raise ConfigError(f"sharing.bounds.{kind}: required")
    lam_lo, lam_hi = sh.bounds["lambda"]
    if lam_lo <= -1.0 or lam_hi >= 1.0:
        raise ConfigError(f"sharing.bounds.lambda: expected inside (-1, 1), got "
                          f"{[lam_lo, lam_hi]}")
    if sh.bounds["a"][0] < 0:
        raise ConfigError(f"sharing.bounds.a: expected magnitudes >= 0, got {sh.bounds['a']}")
    if sh.bounds["omega"][0] <= 0:
        raise ConfigError(f"sharing.bounds.omega: expected > 0 rad/s, got {sh.bounds['omega']}")
    if "lambda" in sh.fixed and not -1.0 < sh.fixed["lambda"] < 1.0:
        raise ConfigError(f"sharing.fixed.lambda: expected inside (-1, 1), got "
                          f"{sh.fixed['lambda']}")
    if "a" in sh.fixed and sh.fixed["a"] < 0:
        raise ConfigError(f"sharing.fixed.a: expected >= 0, got {sh.fixed['a']}")
    if "omega" in sh.fixed and sh.fixed["omega"] <= 0:
        raise ConfigError(f"sharing.fixed.omega: expected > 0 rad/s, got {sh.fixed['omega']}")
    if sh.mode == "mirrored" and sh.phase == "fixed" and not sh.phase_offsets:
        raise ConfigError("sharing.phase_offsets: required (leg -> rad) with sharing.phase=fixed")

    fb = cfg.feedback
    _positive("feedback.rate", fb.rate)
    _positive("feedback.train_turn_deg", fb.train_turn_deg, allow_zero=True)
    _positive("feedback.heading_clip_deg", fb.heading_clip_deg)
    _positive("feedback.turn_rate_deg", fb.turn_rate_deg)
    _positive("feedback.train_push_speed", fb.train_push_speed, allow_zero=True)
    _positive("feedback.train_push_at", fb.train_push_at, allow_zero=True)
    for kind in GAIN_KINDS:
        bounds = fb.bounds.get(kind)
        if bounds is None or len(bounds) != 2 or not bounds[0] < bounds[1]:
            raise ConfigError(f"feedback.bounds.{kind}: expected [low, high] with low < high, "
                              f"got {bounds}")
    for kind in fb.bounds:
        _one_of("feedback.bounds", kind, GAIN_KINDS)
    for kind in fb.gains:
        _one_of("feedback.gains", kind, GAIN_KINDS)
    _positive("feedback.gain_step", fb.gain_step)
    if fb.law == "reflex" and not fb.gains:
        raise ConfigError("feedback.gains: expected at least one of "
                          f"{', '.join(GAIN_KINDS)} with feedback.law=reflex, got none")

    _positive("signal.beta_max", cfg.signal.beta_max)
    _positive("signal.power", cfg.signal.power)

    c = cfg.cost
    for key in ("w_distance", "d_min"):
        _positive(f"cost.{key}", getattr(c, key))
    for key in ("w_jump", "jump_margin", "w_fall", "w_energy", "w_speed", "w_drift",
                "w_heading", "w_turn", "w_footfall", "failure_cost"):
        _positive(f"cost.{key}", getattr(c, key), allow_zero=True)
    _positive("cost.target_speed", c.target_speed, allow_zero=True)
    if not 0.0 < c.fall_height < 1.0:
        raise ConfigError(f"cost.fall_height: expected a fraction in (0, 1), got {c.fall_height}")
    if not 0.0 < c.fall_tilt_deg <= 180.0:
        raise ConfigError(f"cost.fall_tilt_deg: expected in (0, 180], got {c.fall_tilt_deg}")
    _positive("cost.target_speed_bl", c.target_speed_bl, allow_zero=True)
    if c.target_speed is not None and c.target_speed_bl is not None:
        raise ConfigError("cost.target_speed_bl: expected null when cost.target_speed is set "
                          f"(one target speed), got {c.target_speed_bl}")

    s = cfg.sim
    for key in ("timestep", "duration", "check_interval", "perturbation_scale"):
        _positive(f"sim.{key}", getattr(s, key))
    for d in s.extra_durations:
        _positive("sim.extra_durations", d)
    if s.threads < 1:
        raise ConfigError(f"sim.threads: expected an integer >= 1, got {s.threads}")
    if s.perturbations < 0:
        raise ConfigError(f"sim.perturbations: expected an integer >= 0, got {s.perturbations}")

    o = cfg.optimizer
    if o.popsize < 2:
        raise ConfigError(f"optimizer.popsize: expected an integer >= 2, got {o.popsize}")
    _positive("optimizer.sigma0", o.sigma0)
    if not 0.0 <= o.x0 <= 1.0:
        raise ConfigError(f"optimizer.x0: expected in [0, 1], got {o.x0}")
    if o.max_generations < 1:
        raise ConfigError(f"optimizer.max_generations: expected >= 1, got {o.max_generations}")
    if o.max_evaluations is not None and o.max_evaluations < 1:
        raise ConfigError(f"optimizer.max_evaluations: expected >= 1, got {o.max_evaluations}")
    _positive("optimizer.max_wall_time", o.max_wall_time)
    _positive("optimizer.tolfun", o.tolfun, allow_zero=True)
    _positive("optimizer.tolx", o.tolx, allow_zero=True)
    if o.restarts < 0:
        raise ConfigError(f"optimizer.restarts: expected an integer >= 0, got {o.restarts}")
    v = cfg.validation
    if v.candidates < 0:
        raise ConfigError(f"validation.candidates: expected an integer >= 0, got {v.candidates}")
    for key in ("seconds", "max_drift_ratio", "max_yaw_deg"):
        _positive(f"validation.{key}", getattr(v, key))
    _positive("validation.min_speed_bl", v.min_speed_bl, allow_zero=True)
    if v.starts < 0:
        raise ConfigError(f"validation.starts: expected an integer >= 0, got {v.starts}")
    if v.starts and v.seed == cfg.sim.perturbation_seed:
        raise ConfigError(f"validation.seed: expected another seed than "
                          f"sim.perturbation_seed ({v.seed}), whose starts the run learns on")
    _positive("validation.push_speed", v.push_speed, allow_zero=True)
    _positive("validation.push_at", v.push_at)
    if not (math.isfinite(v.steer_deg) and 0 <= v.steer_deg <= 180):
        raise ConfigError(f"validation.steer_deg: expected degrees in [0, 180] (0: no steering "
                          f"replays), got {v.steer_deg!r}")
    if v.steer_at is not None and not 0 <= v.steer_at < v.seconds:
        raise ConfigError(f"validation.steer_at: expected a time in [0, validation.seconds = "
                          f"{v.seconds:g}) s, or null (a third of it), got {v.steer_at!r}")
    _positive("cluster.watchdog_floor", cfg.cluster.watchdog_floor)
    _positive("cluster.watchdog_factor", cfg.cluster.watchdog_factor)
    if not cfg.run.path:
        raise ConfigError("run.path: expected a file path, got an empty string")
    return cfg
