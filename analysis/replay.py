"""The paper's test: learn over a few seconds, test for about a minute (Sec. 3).

A logged candidate's periodic signals are continued past the learning episode and tracked in
the package's own `Simulator`, with the learning episode's model, start state, fall rule and
check interval, so that the numbers are the same physics:

    target_k = clip(center + f(k dt), ctrlrange),  k = 0 .. T-1      (Eq. 1, as evaluate.py)

For T = the learning episode's steps the targets equal the logged `gait.targets` bitwise, and
the distance equals the logged `distance[g, i]`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from types import SimpleNamespace

import numpy as np
from numpy.typing import NDArray

from evogen_dist import signals
from evogen_dist.config import Config, SignalConfig
from evogen_dist.evaluate import build_simulator
from evogen_dist.feedback import Reflex, padded_steps, run_closed_loop
from evogen_dist.judge import STEER_TOLERANCE_DEG, STEER_WITHIN_S, Limits, judge, steering
from evogen_dist.rollout import Episode
from evogen_dist.runlog import Run

from evogen_dist.analysis.body import Body, body_of, genome_map
from evogen_dist.analysis.body import joint_params as genome_joint_params
from evogen_dist.analysis.footfall_report import FootfallReport, footfall_report, format_footfall
from evogen_dist.analysis.runs import AnalysisError, Candidate, config


def reference_ctrl(params: NDArray[np.float64], *, n_steps: int, timestep: float,
                   signal: SignalConfig, actuator_joint: NDArray[np.int_],
                   ctrl_range: NDArray[np.float64]) -> NDArray[np.float64]:
    """(T, nu) servo targets of joint params (J, 5) (a, omega, theta, lambda, center) at
    t = k timestep, k < n_steps: center + f(t), clipped to each actuator's ctrlrange (rad)."""
    per_actuator = params[actuator_joint]
    return signals.servo_targets(per_actuator[:, :4], n_steps, timestep, signal,
                                 center=per_actuator[:, 4], joint_range=ctrl_range)


@dataclass(frozen=True)
class Replay:
    """A simulated replay: the Episode summary and every state."""

    episode: Episode
    states: NDArray[np.float64]  # (S + 1, nstate) the start state, then after each step
    ctrl: NDArray[np.float64]  # (T, nu) the planned targets
    body: Body
    timestep: float
    period_s: float  # the gait's period, signals.gait_period of the replayed parameters


def replay(run: Run, cand: Candidate, *, seconds: float, early_stop: bool | None = None,
           progress: bool = True, cfg: Config | None = None, body: Body | None = None,
           start: NDArray[np.float64] | None = None, kicks: dict[int, NDArray] | None = None,
           schedule: tuple[tuple[float, float], ...] = ()) -> Replay:
    """Replay `cand` for `seconds` (s) from the logged start state (or `start`, a state);
    early_stop defaults to the run's sim.early_stop (stop once fallen, at the end of that
    check interval). kicks: {step: (nv,) qvel change}, pushes (feedback.push_kicks); schedule:
    the commanded heading over time ((t s, psi rad), ...), under feedback.law=reflex."""
    from tqdm import tqdm

    if not (math.isfinite(seconds) and seconds > 0):
        raise AnalysisError(f"--seconds: expected a duration > 0 s, got {seconds}")
    cfg = cfg or config(run)
    if schedule and cfg.feedback.law != "reflex":
        raise AnalysisError(f"--heading: {run.path} has an open-loop gait "
                            f"(feedback.law={cfg.feedback.law}); only feedback.law=reflex "
                            "gaits can be steered")
    body = body or body_of(run, cfg)
    params = cand.joint_params
    if params is None:
        params = genome_joint_params(run, cfg, body, cand.genome)
    dt = body.timestep
    n_steps = max(1, round(seconds / dt))
    ctrl = reference_ctrl(params, n_steps=n_steps, timestep=dt, signal=cfg.signal,
                          actuator_joint=body.actuator_joint, ctrl_range=body.ctrl_range)
    sim = _simulator(cfg, body, early_stop)
    if start is None:
        start = sim.initial_state(run.header.init_qpos, run.header.init_qvel)
    states = np.empty((n_steps + 1, sim.nstate))
    states[0] = start
    period = float(signals.gait_period(params))
    with tqdm(total=n_steps, unit="step", unit_scale=True, desc="replay", leave=False,
              disable=not progress) as bar:
        if cfg.feedback.law == "reflex":
            reflex = reflex_of(run, cfg, body)
            t = np.arange(padded_steps(n_steps, reflex.tick)) * dt
            signal = signals.evaluate(params[:, :4], t, cfg.signal)[None]
            gains = genome_map(run, cfg, body).to_gains(cand.genome)[None]
            episode = run_closed_loop(
                sim, reflex, signal, gains, start[None], np.array([n_steps]), np.zeros(1),
                schedules=[schedule] if schedule else None, kicks=kicks,
                periods=np.array([period]), states=states[None, 1:],
                progress=bar.update)[0][0]
        else:
            episode = sim.run(start, ctrl, states=states[1:], period=period,
                              kicks=kicks, progress=bar.update)
    done = round(episode.simulated / dt)
    return Replay(episode, states[:done + 1], ctrl, body, dt, period)


def _simulator(cfg: Config, body: Body, early_stop: bool | None = None):
    """The learning episode's Simulator on the logged model, summing the work."""
    return build_simulator(cfg, body.model, root_qposadr=body.root_qposadr,
                           standing_height=body.standing_height, early_stop=early_stop,
                           work=True)


def nominal_start(run: Run, cfg: Config, body: Body) -> NDArray[np.float64]:
    """(nstate,) the logged start state, the one a replay starts from by default."""
    return _simulator(cfg, body).initial_state(run.header.init_qpos, run.header.init_qvel)


def reflex_of(run: Run, cfg: Config, body: Body) -> Reflex:
    """The run's reflex law (feedback.py) from the file: its legs, start pose and ranges."""
    if not np.array_equal(body.actuator_joint, np.arange(len(body.joint_names))):
        raise AnalysisError(f"{run.path}: feedback.law=reflex expects actuator i to drive "
                            "joint i")
    described = run.header.body
    if described is None:  # schema 1: reflex runs of an early version, without /creature
        raise AnalysisError(f"{run.path}: a {run.schema} file logs no creature record, which "
                            "the reflex law's replay needs (its center and ranges); learn it "
                            "again with this version")
    creature = SimpleNamespace(
        joint_names=body.joint_names, legs=body.legs, center=described.center,
        joint_range=described.joint_range, init_qpos=run.header.init_qpos,
        root_qposadr=body.root_qposadr, standing_height=body.standing_height)
    return Reflex.of(creature, body.model, cfg.feedback)


# -- the test ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class GaitReport:
    """The test's numbers (SI, angles in degrees) and verdicts."""

    run: str
    candidate: str
    generation: int
    index: int
    planned_s: float  # s asked for
    simulated_s: float  # s simulated (shorter if stopped at a fall)
    early_stop: bool
    distance_m: float  # forward (+x) root displacement
    drift_m: float  # sideways (+y) root displacement
    speed_m_s: float  # distance / time until the end (the fall, if it fell)
    body_length_m: float
    speed_bl_s: float  # body lengths per second
    drift_ratio: float | None  # |drift| / distance; None when distance <= 0
    heading_deg: float  # direction of travel, atan2(drift, distance)
    yaw_change_deg: float | None  # the root's heading at the end (or fall) minus at the start
    max_abs_yaw_deg: float | None  # largest |heading change| until the end (or fall)
    turn_rate_deg_min: float | None  # the yaw's trend over the second half (rollout.turn_rate)
    fell: bool
    fall_time_s: float | None
    diverged: bool
    max_height_m: float
    work_j: float  # actuators' absolute mechanical work
    mass_kg: float
    cost_of_transport: float | None  # W / (m g d); None when distance <= 0
    logged_distance_m: float  # the candidate's distance in its learning episode
    learning_s: float  # the learning episode's duration
    checks: dict[str, bool] = field(default_factory=dict)
    limits: dict[str, float | bool | None] = field(default_factory=dict)
    steering: list[dict] = field(default_factory=list)  # one per commanded heading
    footfall: FootfallReport | None = None  # None if the replay diverged

    @property
    def passed(self) -> bool:
        return all(self.checks.values())

    def as_dict(self) -> dict:
        footfall = self.footfall.as_dict() if self.footfall else None
        return {**asdict(replace(self, footfall=None)), "footfall": footfall,
                "passed": self.passed}


def run_test(run: Run, cand: Candidate, *, seconds: float | None = None,
             limits: dict | None = None, early_stop: bool | None = None,
             progress: bool = True, schedule: tuple[tuple[float, float], ...] = ()
             ) -> GaitReport:
    """Replay `cand` for `seconds` (default: the run's validation.seconds) and judge it
    (judge.py) by the run's limits with the changes `limits` (Limits fields; None:
    unchanged). With a heading schedule ((t s, psi rad), ...; feedback.law=reflex) it is a
    steering test instead: no fall, and each heading reached and held (`steering`); drift,
    heading and speed are reported only."""
    cfg = config(run)
    rep = replay(run, cand, seconds=seconds or cfg.validation.seconds, early_stop=early_stop,
                 progress=progress, cfg=cfg, schedule=schedule)
    ep, body = rep.episode, rep.body
    limits = Limits.of(cfg, body.body_length, **(limits or {}))
    verdict = judge(ep, body_length=body.body_length, mass=body.mass, limits=limits)
    checks, steer = verdict.checks, []
    if schedule:
        steer = steering(rep.states, body.root_qposadr, rep.timestep, rep.period_s,
                         schedule)
        checks = {"no divergence": checks["no divergence"], "no fall": checks["no fall"],
                  **{f"steer to {c['command_deg']:+.0f} deg at {c['at_s']:g} s": c["passed"]
                     for c in steer}}
    if ep.diverged:
        yaw_change = turn_rate = footfall = None
    else:  # until the end: the heading of a fallen body is meaningless
        yaw_change, turn_rate = math.degrees(ep.heading), math.degrees(ep.turn_rate) * 60.0
        footfall = footfall_report(body, rep.states, run.header.init_qpos, rep.period_s)
    return GaitReport(
        run=str(run.path), candidate=cand.label, generation=cand.generation, index=cand.index,
        planned_s=rep.ctrl.shape[0] * rep.timestep, simulated_s=ep.simulated,
        early_stop=cfg.sim.early_stop if early_stop is None else early_stop,
        distance_m=ep.distance, drift_m=ep.drift, speed_m_s=verdict.speed_m_s,
        body_length_m=body.body_length, speed_bl_s=verdict.speed_bl_s,
        drift_ratio=verdict.drift_ratio,
        heading_deg=math.degrees(math.atan2(ep.drift, ep.distance)),
        yaw_change_deg=yaw_change, max_abs_yaw_deg=verdict.max_abs_yaw_deg,
        turn_rate_deg_min=turn_rate, fell=ep.fell,
        fall_time_s=ep.fall_time if ep.fell else None, diverged=ep.diverged,
        max_height_m=ep.max_height, work_j=ep.work, mass_kg=body.mass,
        cost_of_transport=verdict.cost_of_transport, logged_distance_m=cand.distance,
        learning_s=run.header.duration, checks=checks, limits=asdict(limits),
        steering=steer, footfall=footfall)


def format_test(result: GaitReport) -> str:
    """The test as a short report, one quantity a line, the verdicts last."""
    r = result
    lim = r.limits

    def opt(value: float | None, fmt: str, unit: str = "") -> str:
        return "n/a" if value is None else f"{value:{fmt}}{unit}"

    fell = (f"yes, at {r.fall_time_s:.2f} s" if r.fell else "no")
    stop = ", stopped at the fall" if r.fell and r.early_stop and r.simulated_s < r.planned_s \
        else ""
    until = " until the fall" if r.fell else ""
    lines = [
        f"test of {r.run}: {r.candidate}",
        f"  simulated        {r.simulated_s:.2f} s of {r.planned_s:.2f} s{stop} "
        f"(its learning episode: {r.logged_distance_m:.3f} m in {r.learning_s:.2f} s)",
        f"  distance         {r.distance_m:.3f} m forward, {r.drift_m:+.3f} m sideways",
        f"  mean speed       {r.speed_m_s:.3f} m/s = {r.speed_bl_s:.2f} body lengths/s "
        f"(body length {r.body_length_m:.3f} m)",
        f"  heading          travel {r.heading_deg:+.1f} deg, yaw change{until} "
        f"{opt(r.yaw_change_deg, '+.1f', ' deg')} (largest "
        f"{opt(r.max_abs_yaw_deg, '.1f', ' deg')}), drift ratio {opt(r.drift_ratio, '.3f')}",
        f"  turning          {opt(r.turn_rate_deg_min, '+.1f', ' deg/min')} over the second "
        f"half",
        f"  fell             {fell}",
        f"  diverged         {'yes' if r.diverged else 'no'}",
        f"  energy           work {r.work_j:.1f} J, cost of transport "
        f"{opt(r.cost_of_transport, '.3f')} (mass {r.mass_kg:.2f} kg)",
    ]
    if r.footfall is not None:
        lines += format_footfall(r.footfall.as_dict())
    limits = {
        "no divergence": "the simulation stays finite",
        "no fall": "fall allowed" if lim["allow_fall"] else "never falls",
        "speed": f">= {lim['min_speed_bl']:g} body lengths/s",
        "drift": f"|drift| / distance <= {lim['max_drift_ratio']:g}",
        "heading": f"largest |yaw change| <= {lim['max_yaw_deg']:g} deg",
        "cost of transport": f"<= {lim['max_cot']}",
    }
    for c in r.steering:
        name = f"steer to {c['command_deg']:+.0f} deg at {c['at_s']:g} s"
        limits[name] = (f"within {STEER_TOLERANCE_DEG:g} deg in {STEER_WITHIN_S:g} s: "
                        + ("never reached" if c["reached_at_s"] is None else
                           f"at {c['reached_at_s']:.1f} s, then within "
                           f"{c['largest_error_after_deg']:.1f} deg"))
    for name, ok in r.checks.items():
        lines.append(f"  {'pass' if ok else 'FAIL'}  {name:18s} {limits[name]}")
    lines.append("PASS" if r.passed else "FAIL")
    return "\n".join(lines)
