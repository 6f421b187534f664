"""The robustness test: the gait's 60 s test from new starts and with pushes.

Replays, each judged by the 60 s test (judge.py, the run's validation limits):
- K random starts: the start state with every actuated hinge's velocity changed by a normal
  draw of std `scale` rad/s, from a seed the user gives; the seed may not be the run's
  sim.perturbation_seed (those starts are the learning episodes') nor its validation.seed
  (those chose its gait);
- pushes from the nominal start: `push_speed` m/s of sideways root velocity, given in equal
  parts at the control ticks within 0.1 s (feedback.PUSH_SECONDS) from `push_at` s, to the
  left and to the right.
The pass rate is the passing share of the K + 2 replays.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

from numpy.typing import NDArray

from evogen_dist.creatures import free_joint
from evogen_dist.evaluate import random_starts
from evogen_dist.feedback import control_tick, push_kicks
from evogen_dist.judge import Limits, judge

from evogen_dist.analysis.body import body_of
from evogen_dist.analysis.errors import AnalysisError
from evogen_dist.analysis.replay import Replay, nominal_start, replay
from evogen_dist.analysis.runs import Candidate, config


@dataclass(frozen=True)
class RobustReplay:
    label: str  # "start 3", "push left"
    passed: bool
    speed_bl_s: float
    drift_ratio: float | None
    max_abs_yaw_deg: float | None
    fell: bool
    checks: dict[str, bool]


@dataclass(frozen=True)
class RobustReport:
    run: str
    candidate: str
    seed: int
    starts: int
    scale_rad_s: float
    push_speed_m_s: float
    push_at_s: float
    seconds: float
    replays: list[RobustReplay]

    @property
    def pass_rate(self) -> float:
        return sum(r.passed for r in self.replays) / len(self.replays)

    def as_dict(self) -> dict:
        return {**asdict(self), "pass_rate": self.pass_rate,
                "passed": sum(r.passed for r in self.replays), "replays_total": len(self.replays)}


def robustness(run, cand: Candidate, *, seed: int, starts: int = 10, scale: float = 0.3,
               push_speed: float = 0.5, push_at: float = 10.0,
               seconds: float | None = None, limits: dict | None = None,
               keep: list[Replay] | None = None) -> RobustReport:
    """The robustness test of `cand` (see the module docstring), judged by the run's limits
    with the changes `limits` (Limits fields; None: unchanged); `keep` collects the replays
    (for the figure)."""
    cfg = config(run)
    if cfg.validation.candidates and cfg.validation.starts and seed == cfg.validation.seed:
        raise AnalysisError(f"--seed: {seed} is the run's validation.seed, whose starts chose "
                            "its gait; give another")
    if seed == cfg.sim.perturbation_seed:
        raise AnalysisError(f"--seed: {seed} is the run's sim.perturbation_seed, whose starts "
                            "it learned on; give another")
    seconds = seconds or cfg.validation.seconds
    if push_at >= seconds:
        raise AnalysisError(f"--push-at: expected a time before the end ({seconds:g} s), "
                            f"got {push_at:g}")
    body = body_of(run, cfg)
    limits = Limits.of(cfg, body.body_length, **(limits or {}))
    nominal = nominal_start(run, cfg, body)
    tick = control_tick(cfg.feedback.rate, body.timestep)
    root_dof = int(body.model.jnt_dofadr[free_joint(body.model, body.root_body)])
    cases: list[tuple[str, NDArray, dict | None]] = [
        (f"start {k}", state, None) for k, state in enumerate(random_starts(
            body.model, nominal, count=starts, scale=scale, seed=seed))]
    for name, direction in (("push left", 1), ("push right", -1)):
        cases.append((name, nominal, push_kicks(
            body.model, at=push_at, speed=push_speed, tick=tick,
            root_qveladr=root_dof, direction=direction)))
    replays = []
    for label, start, kicks in cases:
        rep = replay(run, cand, seconds=seconds, cfg=cfg, body=body, start=start, kicks=kicks,
                     progress=False)
        if keep is not None:
            keep.append(rep)
        v = judge(rep.episode, body_length=body.body_length, mass=body.mass, limits=limits)
        replays.append(RobustReplay(label, v.passed, v.speed_bl_s, v.drift_ratio,
                                    v.max_abs_yaw_deg, rep.episode.fell, v.checks))
    return RobustReport(str(run.path), cand.label, seed, starts, scale, push_speed, push_at,
                        seconds, replays)


def format_robustness(report: RobustReport) -> str:
    """One line per replay, the pass rate last."""
    r = report
    lines = [f"robustness of {r.run}: {r.candidate}",
             f"  {r.starts} random starts (hinge velocities, std {r.scale_rad_s:g} rad/s, "
             f"seed {r.seed}) and pushes of {r.push_speed_m_s:g} m/s sideways at "
             f"{r.push_at_s:g} s; {r.seconds:g} s each"]
    for x in r.replays:
        failed = [name for name, ok in x.checks.items() if not ok]
        drift = "n/a" if x.drift_ratio is None else f"{x.drift_ratio:.3f}"
        yaw = "n/a" if x.max_abs_yaw_deg is None else f"{x.max_abs_yaw_deg:.1f}"
        lines.append(f"  {'pass' if x.passed else 'FAIL'}  {x.label:11s} "
                     f"{x.speed_bl_s:5.2f} BL/s, drift ratio {drift}, largest yaw {yaw} deg"
                     + (f"  (failed: {', '.join(failed)})" if failed else ""))
    n_pass = sum(x.passed for x in r.replays)
    lines.append(f"pass rate {n_pass}/{len(r.replays)} = {r.pass_rate:.2f}")
    return "\n".join(lines)


def robustness_figure(report: RobustReport, replays: list[Replay], path: Path) -> list[Path]:
    """The replays' root paths (x, y), passing ones solid, failing ones dashed, saved as
    `path` (its suffix the format)."""
    import matplotlib.pyplot as plt

    from evogen_dist.analysis.plotting import save

    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for x, rep in zip(report.replays, replays):
        root = 1 + rep.body.root_qposadr
        xy = rep.states[:, root:root + 2]
        ax.plot(xy[:, 0], xy[:, 1], "-" if x.passed else "--", lw=1.2,
                label=f"{x.label} ({'pass' if x.passed else 'FAIL'})")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"robustness: {sum(x.passed for x in report.replays)}/{len(report.replays)} "
                 f"pass (seed {report.seed})")
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.02, 0.5))
    return save(fig, path.parent, path.stem, (path.suffix.lstrip(".") or "png",))

