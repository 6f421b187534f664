"""Typed configuration: dataclass schemas for Hydra, and the one DictConfig -> typed boundary.

Every section is a dataclass registered in Hydra's ConfigStore, so a wrong type or an unknown
key in a YAML file or an override is refused by OmegaConf. `to_typed` turns the composed
DictConfig into these dataclasses once, at the entry point, and runs the cross-field checks
that a schema cannot express. Units are in the field comments (SI, angles in radians).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
import typing
from dataclasses import dataclass, field
from enum import StrEnum, auto
from typing import Any, Dict, List, Optional

PARAM_KINDS = ("a", "omega", "theta", "lambda")
"""The four signal parameters of Eq. 1: magnitude (rad), angular frequency (rad/s), phase (rad),
impulse shape (-)."""


# The choices of the string-valued settings: OmegaConf refuses any other value, naming the key.
# StrEnum members are their names as strings (cfg.sharing.mode == "mirrored").
class CreatureName(StrEnum):
    quadruped, hexapod, biped_ball, mjcf = auto(), auto(), auto(), auto()


class SharingMode(StrEnum):
    per_joint, mirrored = auto(), auto()


class Prior(StrEnum):
    none, mirrored = auto(), auto()


class PhaseMode(StrEnum):
    learned, fixed = auto(), auto()


class StyleMode(StrEnum):
    prior, constraint = auto(), auto()


class Regulator(StrEnum):
    atanh, asinh, power = auto(), auto(), auto()


class Aggregate(StrEnum):
    worst, mean = auto(), auto()


class DistanceMeasure(StrEnum):
    end, steady = auto(), auto()


class FeedbackLaw(StrEnum):
    open_loop, reflex, by_creature = auto(), auto(), auto()


class LimbMode(StrEnum):
    hold, learn = auto(), auto()


class FlipRule(StrEnum):
    axes, motion = auto(), auto()


class ConfigError(ValueError):
    """A configuration value is not allowed; the message names the key and what is allowed."""


@dataclass
class CreatureConfig:
    """Which body to simulate, and the size parameters of the built-in bodies (metres, kg/m^3)."""

    name: CreatureName = CreatureName.quadruped
    path: Optional[str] = None  # mjcf: the MJCF file
    # mjcf: {leg: [its hinge joints hip to foot]}; null: found from the kinematic tree. Typed
    # Any, so that a mapping given on the command line replaces null (check() checks it).
    legs: Any = None
    # mjcf: {hinge joint: rad}, standing angles over the file's keyframe home (or qpos0), for
    # a file whose pose does not stand (the run's first lines say what else touches the floor);
    # null: the file's, or a searched one where it does not stand. Typed Any, as legs.
    pose: Any = None
    # mjcf: the chains found from the kinematic tree whose tips stay clear of the floor at the
    # standing pose (a tail, a neck, an arm on the back): held at their pose (no signal, no
    # feedback), or learned like a leg, each with its own parameters.
    limbs: LimbMode = LimbMode.hold
    # Size parameters of the built-in creatures (ignored for mjcf), metres.
    torso_length: float = 0.5
    torso_width: float = 0.25
    torso_height: float = 0.08
    thigh_length: float = 0.16
    shin_length: float = 0.18
    foot_length: float = 0.0  # biped_ball: length of the flat foot
    limb_radius: float = 0.025
    stance_width: float = 0.05  # extra sideways hip offset (sprawl)
    ball_radius: float = 0.08  # biped_ball: the rolling ball at the rear
    density: float = 500.0  # kg/m^3
    # PD tracking, one set of gains for every joint (paper Sec. 2.2). With the reference
    # torque tau_ref = m g h (total mass, gravity, standing root height), in N m:
    kp_scale: float = 4.0  # kp = kp_scale * tau_ref, N m/rad
    dampratio: float = 1.0  # MuJoCo position-actuator damping ratio (kv from kp and inertia)
    torque_scale: float = 0.6  # actuator forcerange = +-torque_scale * tau_ref, N m
    # Rotor inertia of every servo: joint armature >= armature_scale * m h^2, kg m^2. Steadies
    # the light shins and feet, so that sim.timestep can go up to 10 ms.
    armature_scale: float = 0.005
    # creature=mjcf: a servo whose kp is derived (not a file's position servo's) is at least
    # as stiff as gives it a natural frequency sqrt(kp / I) of this multiple of the top of the
    # frequency search interval, I the joint's inertia at the standing pose (armature
    # included); 0: no floor. 2: a critically damped servo follows a sinusoid at that top
    # frequency with 1 / (1 + 1/2^2) = 80 % of its amplitude. The built-ins have 2.4 to 3.4.
    servo_frequency_ratio: float = 2.0
    self_collision: bool = True  # legs collide with each other and with the body


@dataclass
class SharingConfig:
    """Genome <-> per-joint signal parameters (the paper's Sec. 2.3 sharing choices)."""

    mode: SharingMode = SharingMode.per_joint
    free: List[str] = field(default_factory=lambda: list(PARAM_KINDS))  # learned kinds
    fixed: Dict[str, float] = field(default_factory=dict)  # value of every kind not free
    shared_omega: bool = True  # one frequency for all joints: the gait has one period
    reference_leg: Optional[str] = None  # mirrored: the leg that is learned; None: the first
    # A copied joint takes the negated signal where it turns the opposite way to its
    # reference-leg joint (sharing.mirror_flips): by its axis against the reference's
    # (mirrored for a leg on the other side), or, with motion, where those two axes are
    # nearly perpendicular (legs splayed diagonally, an ant's), by its foot's motion.
    flips: FlipRule = FlipRule.motion
    phase: PhaseMode = PhaseMode.learned  # mirrored: learned or fixed per-leg phase offsets
    phase_offsets: Dict[str, float] = field(default_factory=dict)  # mirrored+fixed: leg -> rad
    # learned phases: leg -> rad, the initial CMA-ES mean of phase.<leg> (set by style=NAME)
    phase_prior: Dict[str, float] = field(default_factory=dict)
    # per_joint: none | mirrored. With mirrored, every joint of a copied leg has its own
    # deviation from the mirrored gait: held at zero for the first prior_fraction of
    # optimizer.max_generations, then searched with prior_scale times the step at that point.
    prior: Prior = Prior.none
    prior_fraction: float = 0.6
    prior_scale: float = 0.2
    # Search interval of each kind; the genome lives in [0, 1] and maps linearly onto these,
    # so one sigma0 means the same fraction of the range for every entry. Imported models
    # search a and omega in intervals from their shape, unless they are given here.
    bounds: Dict[str, List[float]] = field(
        default_factory=lambda: {
            "a": [0.0, 0.6],  # rad
            "omega": [2.0 * math.pi * 0.5, 2.0 * math.pi * 3.0],  # rad/s (0.5 to 3 Hz)
            "theta": [-math.pi, math.pi],  # rad
            "lambda": [-0.95, 0.95],  # -
            "phase": [-math.pi, math.pi],  # rad, mirrored per-leg offsets
        }
    )


GAIN_KINDS = ("tilt", "tilt_rate", "heading", "stride")
"""The reflex law's gains per joint (evogen_dist/feedback.py): on the tilt of the joint's
attachment point (rad per unit of height error / standing height), its rate (rad s), the
heading error (rad/rad) and the stride's scaling by the heading error (1/rad)."""


@dataclass
class FeedbackConfig:
    """Closed-loop control beyond the paper (evogen_dist/feedback.py): reflex adds learned
    balance and heading feedback to the servo targets; open_loop is the paper's. The default,
    by_creature, is whichever passed more of the robustness test for that creature (README
    "Open and closed loop"; open_loop on a tie): reflex for REFLEX_CREATURES, open_loop for
    the hexapod and creature=mjcf; a typed Config (and so every run file) holds the law it
    resolved to."""

    law: FeedbackLaw = FeedbackLaw.by_creature
    gains: List[str] = field(default_factory=lambda: list(GAIN_KINDS))  # learned; others 0
    rate: float = 50.0  # Hz, control ticks (the targets' feedback part is held over a tick)
    # reflex: the perturbed learning episodes are commanded to turn by +-train_turn_deg
    # (alternately), so that the heading gains learn to steer; 0: every episode goes straight.
    train_turn_deg: float = 45.0
    # reflex: ... and pushed sideways (alternately left and right, over 0.1 s) at
    # train_push_at s, so that the balance gains learn to recover; 0: no push.
    train_push_speed: float = 0.5  # m/s of root velocity
    train_push_at: float = 2.0  # s
    # The commanded heading the law tracks moves towards each command at most this fast
    # (a steering wheel, not a step), in training and in replays alike.
    turn_rate_deg: float = 20.0  # deg/s
    heading_clip_deg: float = 30.0  # the heading error the law sees is clipped to +-this
    # Each gain's initial CMA-ES step as a multiple of optimizer.sigma0: the search starts
    # near the open-loop gait (the gains at zero) and adds feedback as it pays.
    gain_step: float = 0.3
    # Search interval of each gain; the genome's midpoint is a zero gain (the open-loop gait).
    bounds: Dict[str, List[float]] = field(
        default_factory=lambda: {
            "tilt": [-3.0, 3.0],  # rad per unit of (height error / standing height)
            "tilt_rate": [-0.3, 0.3],  # rad s
            "heading": [-0.6, 0.6],  # rad per rad of heading error
            "stride": [-1.0, 1.0],  # per rad of heading error: amplitude x (1 + k e)
        }
    )


@dataclass
class StyleConfig:
    """A named footfall pattern for the legs' phase offsets (evogen_dist/styles.py): none, or
    one of conf/style/ (trot, pace, bound, pronk, walk, gallop_transverse, gallop_rotary;
    tripod, ripple, wave; walk, run, hop for bipeds)."""

    name: str = "none"
    mode: StyleMode = StyleMode.prior  # prior: the search starts there; constraint: fixed


@dataclass
class SignalConfig:
    """The impulse-shape regulator beta(lambda) of Eq. 2 and its alternatives."""

    regulator: Regulator = Regulator.atanh  # atanh is Eq. 2
    beta_max: float = 8.0  # asinh/power: beta at |lambda| = 1
    power: float = 3.0  # power: beta = beta_max * sign(l) |l|^power


@dataclass
class CostConfig:
    """Weights and thresholds of the cost, Eq. 5 plus energy, speed and drift terms."""

    w_distance: float = 1.0  # w_d, m: cost w_d / max(d, d_min)
    # d: `end`, the displacement at the episode's end (the paper's); `steady`, the speed kept
    # over whole gait periods of the episode's second half times the time upright, so that a
    # start-up lunge earns nothing (what the 60 s test measures). Also the speed term's v.
    distance: DistanceMeasure = DistanceMeasure.end
    d_min: float = 0.02  # m, floor of the forward displacement
    w_jump: float = 1.0  # w_j, 1/m: per metre of root rise above the standing height
    jump_margin: float = 0.05  # m of rise that is free
    w_fall: float = 10.0  # w_b: cost of a fall at t = 0, falling to 0 at the episode's end
    fall_height: float = 0.5  # fell when the root is below this fraction of standing height
    fall_tilt_deg: float = 60.0  # ... or the body's up axis tilts more than this
    w_energy: float = 0.0  # weight of the cost of transport W / (m g d), -
    # The speed asked for: cost w_speed |v - v*| (see cost.py); m/s, or body lengths/s.
    target_speed: Optional[float] = None  # m/s
    target_speed_bl: Optional[float] = None  # body lengths/s
    w_speed: float = 10.0  # s/m; acts only with a target speed
    # Drift and heading keep gaits straight over the 60 s test, not only the learning episode.
    w_drift: float = 0.5  # 1/m: per metre of sideways drift
    w_heading: float = 1.0  # 1/rad: per radian of heading change (turning)
    w_turn: float = 0.0  # s/rad: per rad/s of steady turning; 5 to 20 made gaits straighter
    # but slower
    # With a style (style=NAME) only: per unit of the footfall error, how far the feet's
    # stance pattern in the learning episodes is from the style's (stance.py); 0: none.
    w_footfall: float = 2.0
    failure_cost: float = 1000.0  # a diverged simulation's cost (finite, never NaN)


@dataclass
class SimConfig:
    """Physics and episodes."""

    timestep: float = 0.004  # s, implicitfast integrator (the servos stand still up to 10 ms)
    duration: float = 4.0  # s, the learning episode
    early_stop: bool = True  # stop an episode once the creature has fallen
    check_interval: float = 0.5  # s per rollout chunk: fall checks between (speed only)
    threads: int = 1  # threads per rank: a rank takes this many candidates at a time
    # Robustness (beyond the paper): also score on shorter episodes and on perturbed starts
    # and take the worst (or mean) cost. The perturbations are fixed by perturbation_seed,
    # so evaluation stays a pure function of the genome.
    extra_durations: List[float] = field(default_factory=list)  # s
    perturbations: int = 2  # number of perturbed starts beside the nominal one
    perturbation_scale: float = 0.3  # std of the start joint velocities, rad/s
    perturbation_seed: int = 1
    aggregate: Aggregate = Aggregate.worst


@dataclass
class OptimizerConfig:
    """CMA-ES (pycma) settings and stopping rules."""

    popsize: int = 24
    sigma0: float = 0.25  # in genome units: a fraction of each parameter's search interval
    x0: float = 0.5  # start mean, every genome entry, in [0, 1]
    max_generations: int = 100
    max_evaluations: Optional[int] = None
    tolfun: float = 1e-11
    tolx: float = 1e-11
    max_wall_time: Optional[float] = None  # s, whole run including earlier runs of a resume
    restarts: int = 0  # pycma-style restarts with the same popsize after a stop criterion


@dataclass
class ValidationConfig:
    """The paper's 60 s test and the run's gait (evogen_dist/judge.py, gait_choice.py): the gait
    is the lowest-cost of the `candidates` best that, over `seconds` from every perturbed
    start of the learning episodes and from `starts` new pushed ones, passes the test: never
    falls, keeps its speed floor and its heading; `evogen-analyze test` judges a replay by
    the same limits."""

    candidates: int = 16  # how many of the lowest-cost candidates are tried; 0: the best is it
    seconds: float = 60.0  # s per validation episode and, by default, per test
    # Beside the learning episodes' perturbed starts, `starts` new ones (hinge velocities
    # N(0, sim.perturbation_scale) rad/s, drawn from `seed`), pushed alternately left and
    # right by `push_speed` m/s sideways at `push_at` s: a gait chosen to hold from starts
    # and pushes it never learned on. If no candidate holds from all, the gait is the one
    # that held from the most (ties: the lower cost).
    starts: int = 4
    seed: int = 2  # must differ from sim.perturbation_seed
    push_speed: float = 0.5  # m/s; 0: no pushes
    push_at: float = 10.0  # s; a push at or after `seconds` is not given
    max_drift_ratio: float = 0.25  # |sideways drift| / forward distance
    max_yaw_deg: float = 45.0  # largest |heading change|, degrees
    # body lengths/s the test and the gait choice ask for (a run asked for a speed: 90 % of it)
    min_speed_bl: float = 1.0
    # feedback.law=reflex: the gait must also steer. Two more replays from the nominal start,
    # commanded to turn by +steer_deg (left) and -steer_deg at steer_at s, each reached and
    # held as `evogen-analyze test --heading` judges it (judge.steering). 0: not asked (as
    # before 2026-12-18). 90: re-choosing seeds 7-9's reflex runs with it, their gaits held a
    # 90-degree turn left in 12 of 14 and right in 13 (6 and 5 before), README "Steering in
    # the gait choice".
    steer_deg: float = 90.0
    steer_at: Optional[float] = None  # s; None: a third of `seconds` (20 s of 60)


@dataclass
class RunConfig:
    """Where the run is logged."""

    # The HDF5 file; creature_label is the creature's name, or the MJCF file's stem.
    path: str = "runs/${creature_label:}-${sharing.mode}-seed${seed}.h5"
    overwrite: bool = False  # allow replacing an existing file
    # resume: continue although this machine's mujoco, numpy or cma differ from the run's
    allow_other_versions: bool = False


@dataclass
class ClusterConfig:
    """The ranks. A rank that has not answered for the candidates it holds within
    max(watchdog_floor, watchdog_factor x the slowest generation so far) s, from the moment
    the population went out, ends the job (the run file resumable, exit code 75)."""

    watchdog_floor: float = 60.0  # s: start-up, the first generation, a slow shared node
    watchdog_factor: float = 10.0  # a generation may take this many times the slowest yet


@dataclass
class Config:
    seed: int = 0
    resume: Optional[str] = None  # path of a run file to continue
    creature: CreatureConfig = field(default_factory=CreatureConfig)
    sharing: SharingConfig = field(default_factory=SharingConfig)
    style: StyleConfig = field(default_factory=StyleConfig)
    signal: SignalConfig = field(default_factory=SignalConfig)
    feedback: FeedbackConfig = field(default_factory=FeedbackConfig)
    cost: CostConfig = field(default_factory=CostConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    optimizer: OptimizerConfig = field(default_factory=OptimizerConfig)
    validation: ValidationConfig = field(default_factory=ValidationConfig)
    run: RunConfig = field(default_factory=RunConfig)
    cluster: ClusterConfig = field(default_factory=ClusterConfig)


def creature_label(name: str, path: Optional[str]) -> str:
    """The creature's name in file names: the built-in's name, or the MJCF file's stem."""
    if name == "mjcf" and path:
        return os.path.splitext(os.path.basename(path))[0]
    return name


def register_configs() -> None:
    """Register the schema so that conf/config.yaml can extend it (defaults: - schema), and
    the `creature_label` resolver of run.path's default."""
    from hydra.core.config_store import ConfigStore
    from omegaconf import OmegaConf

    ConfigStore.instance().store(name="schema", node=Config)
    if not OmegaConf.has_resolver("creature_label"):
        OmegaConf.register_new_resolver(
            "creature_label",
            lambda *, _root_: creature_label(_root_.creature.name, _root_.creature.get("path")))


def check_key(dotted: str) -> bool:
    """Raise ConfigError unless `dotted` (such as optimizer.popsize) names a config field, or
    an entry of a mapping field (creature.legs.front_left); suggests the nearest field.
    Returns whether it names a section (a dataclass such as `optimizer`)."""
    schema: Any = Config
    parts = dotted.split(".")
    for depth, part in enumerate(parts):
        fields = [f.name for f in dataclasses.fields(schema)]
        if part not in fields:
            where = "".join(f"{p}." for p in parts[:depth])
            near = difflib.get_close_matches(part, fields, n=1)
            hint = f"did you mean {where}{near[0]}?" if near else \
                f"expected one of {', '.join(fields)}"
            raise ConfigError(f"{dotted}: unknown key; {hint}")
        schema = typing.get_type_hints(schema)[part]
        if not dataclasses.is_dataclass(schema):
            return False  # a value, or a free mapping whose entries check() checks
    return True


def _check_keys(given: dict[str, Any], prefix: str = "") -> None:
    """Every key of a composed config (nested mappings) is a known field: OmegaConf's merge
    into the schema lets a key added with `+key=...` through silently."""
    for key, value in given.items():
        if check_key(prefix + key) and isinstance(value, dict):
            _check_keys(value, f"{prefix}{key}.")


def to_typed(dict_cfg: Any) -> Config:
    """Composed Hydra DictConfig (or plain mapping) -> checked, typed Config."""
    from omegaconf import OmegaConf

    given = OmegaConf.to_container(dict_cfg) if OmegaConf.is_config(dict_cfg) else dict_cfg
    _check_keys({k: v for k, v in given.items() if k != "hydra"})
    schema = OmegaConf.structured(Config)
    merged = OmegaConf.merge(schema, dict_cfg)
    typed = OmegaConf.to_object(merged)
    from evogen_dist.config_check import check

    return check(_resolved(typed))  # type: ignore[arg-type]


# feedback.law=by_creature resolves to reflex for these. Robustness replays passing (README
# "Open and closed loop"): quadruped 69/72 reflex against 49/72 open loop (seeds 7 to 9),
# biped_ball 45/48 against 38/48 (seeds 7 and 9). The hexapod ties at 48/48 (seeds 7 and 9),
# where the reflex law costs 2-5x the energy, is slower when mirrored (and at seed 0 keeps
# 1 body length/s in neither sharing mode), so it stays open loop; so do MJCF files (tests/data:
# 27/36 against 35/36).
REFLEX_CREATURES = ("quadruped", "biped_ball")


def _resolved(cfg: Config) -> Config:
    """cfg with feedback.law=by_creature resolved: reflex for REFLEX_CREATURES, else
    open_loop."""
    if cfg.feedback.law == FeedbackLaw.by_creature:
        cfg.feedback.law = (FeedbackLaw.reflex if cfg.creature.name in REFLEX_CREATURES
                            else FeedbackLaw.open_loop)
    return cfg


def to_yaml(cfg: Config) -> str:
    """The resolved config as YAML text (what the run log stores and other ranks receive)."""
    from omegaconf import OmegaConf

    return OmegaConf.to_yaml(OmegaConf.structured(cfg))


# Defaults that changed: a logged config without the key (from a version before it existed)
# ran with this value, not today's default.
FORMER_DEFAULTS = {"feedback.law": FeedbackLaw.open_loop.name, "validation.steer_deg": 0.0,
                   "creature.limbs": LimbMode.learn.name, "sharing.flips": FlipRule.axes.name,
                   "creature.servo_frequency_ratio": 0.0}


def from_yaml(text: str) -> Config:
    """Inverse of to_yaml, also for the configs that earlier versions logged."""
    from omegaconf import OmegaConf

    logged = OmegaConf.create(text)
    for key, value in FORMER_DEFAULTS.items():
        if OmegaConf.select(logged, key) is None:
            OmegaConf.update(logged, key, value, force_add=True)
    return to_typed(logged)
