"""`figures`: the figures of one run, as PNG and PDF, into one folder.

    convergence     every evaluation's cost and the best so far against evaluations, log
                    scale (paper Figure 5: convergence red, evaluations blue)
    terms_sigma     cost terms of each generation's best, CMA-ES sigma, share fallen/diverged
    trajectories    the gait's reference trajectories per joint over two periods (the best
                    candidate's in a run without a gait), one panel per leg (paper Figure 4)
    signal_family   f(t) for lambda from -1 to 1 (paper Figure 2)
    signal_map      f over lambda and t, red positive, blue negative (paper Figure 3)

convergence and terms_sigma mark with a dashed line where sharing.prior=mirrored freed the
joints' deviations from the mirrored gait (CMA-ES sigma drops there). Titles are wrapped to
the figure's width and legends sit where the constrained layout makes room for them, so
nothing is cut off at the edges of the saved image.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
from matplotlib.ticker import MaxNLocator
from numpy.typing import NDArray

from evogen_dist import signals
from evogen_dist.config import Config, SignalConfig
from evogen_dist.runlog import Run

from evogen_dist.analysis import plotting
from evogen_dist.analysis.plotting import plt
from evogen_dist.analysis.runs import (
    AnalysisError,
    candidate,
    config,
    require_generations,
    run_name,
)

FIGURES = ("convergence", "terms_sigma", "trajectories", "signal_family", "signal_map")
FAMILY_LAMBDAS = (-0.999, -0.9, -0.6, -0.3, 0.0, 0.3, 0.6, 0.9, 0.999)
_LAMBDA_EDGE = 0.999  # |lambda| = 1 is a perfect impulse (beta infinite): shown at 0.999


def title_of(run: Run, cfg: Config) -> str:
    return f"{run_name(run)}: {cfg.creature.name}, {cfg.sharing.mode} sharing, seed {cfg.seed}"


def prior_switch(run: Run, cfg: Config, body) -> int:
    """The generation (0-based) from which a run with sharing.prior=mirrored searched its
    joints' deviations from the mirrored gait, by the run's own schedule; 0 when it held none
    (no deviation entries in its genome) or its genome layout cannot be rebuilt from the file."""
    from evogen_dist import schedule
    from evogen_dist.analysis.body import genome_map

    try:
        return schedule.prior_switch(cfg, genome_map(run, cfg, body))
    except AnalysisError:
        return 0


def switch_shown(switch: int, n_generations: int) -> bool:
    """Whether a prior switch at generation `switch` happened within the logged generations."""
    return 0 < switch < n_generations


def best_so_far(costs: NDArray[np.float64], diverged: NDArray[np.bool_]) -> NDArray[np.float64]:
    """(N,) running minimum of costs over evaluations, diverged ones excluded (NaN before the
    first that did not diverge), as the driver keeps its best."""
    valid = np.where(diverged, np.inf, costs)
    running = np.minimum.accumulate(valid)
    return np.where(np.isfinite(running), running, np.nan)


def convergence(run: Run, cfg: Config, switch: int = 0) -> plt.Figure:
    """Paper Figure 5: cost of every evaluation (blue) and the best so far (red); a dashed
    line between the last held and the first free evaluation at the prior switch (generation
    `switch`, 0-based; 0: none)."""
    costs, diverged = run.costs.ravel(), run.diverged.ravel()
    evaluations = np.arange(1, costs.size + 1)
    fig, ax = plt.subplots(figsize=(7.0, 4.2))
    ok = ~diverged & (costs > 0)
    ax.scatter(evaluations[ok], costs[ok], s=7, color=plotting.EVALUATIONS, alpha=0.45,
               linewidths=0, label="cost of each evaluation")
    if diverged.any():
        ax.scatter(evaluations[diverged], costs[diverged], s=14, marker="x", color="0.45",
                   linewidths=0.8, label=f"diverged ({int(diverged.sum())})")
    best = best_so_far(costs, diverged)
    ax.step(evaluations, best, where="post", color=plotting.CONVERGENCE, lw=2.0,
            label=f"best so far (final {np.nanmin(best):.4g})")
    popsize = run.costs.shape[1]
    if switch_shown(switch, run.n_generations):
        plotting.mark_prior_switch(ax, switch * popsize + 0.5, switch)
    plotting.log_scale(ax)
    ax.set_xlabel("evaluations")
    ax.set_ylabel("cost (log scale)")
    ax.set_xlim(0, costs.size + 1)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    top = ax.secondary_xaxis("top", functions=(lambda e: e / popsize, lambda g: g * popsize))
    top.set_xlabel("generations", fontsize=8)
    top.tick_params(labelsize=7)
    ax.set_title(plotting.wrap(f"CMA-ES convergence\n{title_of(run, cfg)}", fig, 11,
                                share=0.85))
    ax.legend(loc="upper right", framealpha=0.95)
    return fig


def terms_sigma(run: Run, cfg: Config, switch: int = 0) -> plt.Figure:
    """Cost terms of each generation's best candidate, sigma, and the share that fell; a
    dashed line before generation `switch` (0-based; 0: none), where the prior switch freed
    the deviations and sigma drops."""
    g = np.arange(run.n_generations)
    costs = np.where(run.diverged, np.inf, run.costs)
    best = np.argmin(costs, axis=1)
    terms = run.terms[g, best]  # (G, K)
    names = run.header.term_names
    fig, axes = plt.subplots(3, 1, figsize=(7.0, 7.2), sharex=True,
                             gridspec_kw={"height_ratios": [2.2, 1.2, 1.0]})
    ax = axes[0]
    ax.plot(g, run.costs[g, best], color="black", lw=1.8, label="total (generation's best)")
    ax.plot(g, np.median(run.costs, axis=1), color="0.5", lw=1.0, ls="--",
            label="population median")
    colours = plt.get_cmap("tab10")
    for k, name in enumerate(names):
        values = terms[:, k]
        if not np.any(values > 0):
            continue
        ax.plot(g, np.where(values > 0, values, np.nan), lw=1.3, marker="o", ms=2.5,
                color=colours(k), label=name)
    plotting.log_scale(ax)
    ax.set_ylabel("cost term (log scale)")
    fig.suptitle(plotting.wrap(title_of(run, cfg), fig, 11), fontsize=11)
    ax.set_title("Cost terms of each generation's best candidate")

    ax = axes[1]
    ax.plot(g, run.sigma, color="#8c564b", lw=1.5, marker="o", ms=2.5, label="sigma")
    if run.sigma.min() > 0 and run.sigma.max() / run.sigma.min() > 10:
        plotting.log_scale(ax)
    ax.set_ylabel("sigma (genome units)")
    ax.set_title("CMA-ES step size after each generation")

    ax = axes[2]
    ax.plot(g, 100 * run.fell.mean(axis=1), color="#ff7f0e", lw=1.3, label="fell")
    ax.plot(g, 100 * run.diverged.mean(axis=1), color="0.4", lw=1.3, label="diverged")
    ax.set_ylim(-3, 103)
    ax.set_ylabel("population (%)")
    ax.set_xlabel("generation (0-based)")
    ax.set_title("Candidates that fell or diverged")
    for panel in axes:
        if switch_shown(switch, run.n_generations):
            plotting.mark_prior_switch(panel, switch - 0.5, switch)
        panel.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    if run.n_generations == 1:
        ax.set_xlim(-0.5, 0.5)
    fig.align_ylabels(axes)
    return fig


def trajectories(run: Run, cfg: Config, body) -> plt.Figure:
    """Paper Figure 4: the gait's servo targets center + f(t) (the best candidate's in a run
    without a gait), clipped to the joint range, over two periods of its slowest joint, one
    panel per leg."""
    from evogen_dist.analysis.body import joint_params

    cand = candidate(run)
    params = cand.joint_params
    if params is None:
        params = joint_params(run, cfg, body, cand.genome)
    period = float(signals.gait_period(params))
    t = np.linspace(0.0, 2 * period, 600)
    raw = params[:, 4] + signals.evaluate(params[:, :4], t, cfg.signal)  # (T, J)
    lo = np.full(len(body.joint_names), -np.inf)
    hi = np.full(len(body.joint_names), np.inf)
    lo[body.actuator_joint], hi[body.actuator_joint] = body.ctrl_range.T
    target = np.clip(raw, lo, hi)

    groups = [(leg.name, list(leg.joints)) for leg in body.legs]
    in_legs = {j for _, joints in groups for j in joints}
    others = [j for j in range(len(body.joint_names)) if j not in in_legs]
    if others:
        groups.append(("other joints", others))
    n = len(groups)
    cols = 1 if n <= 2 else 2
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(6.8 * cols, 2.4 * rows + 0.9), sharex=True,
                             sharey=True, squeeze=False, layout="constrained")
    for ax, (name, joints) in zip(axes.ravel(), groups, strict=False):  # spare panels
        for position, j in enumerate(joints):
            colour = plotting.JOINT_COLOURS[position % len(plotting.JOINT_COLOURS)]
            role = body.joint_names[j].removeprefix(f"{name}_")
            a, _, _, lam, center = params[j]
            ax.plot(t, target[:, j], color=colour, lw=1.8,
                    label=f"{role}  (a {a:.2f}, λ {lam:+.2f})")
            if np.any(target[:, j] != raw[:, j]):
                ax.plot(t, raw[:, j], color=colour, lw=0.8, ls=":")
            ax.axhline(center, color=colour, lw=0.7, ls="--", alpha=0.6)
        ax.set_title(name)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
        ax.axvline(period, color="0.6", lw=0.8)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    for ax in axes[:, 0]:
        ax.set_ylabel("target angle (rad)")
    fig.suptitle(plotting.wrap(
        f"Reference trajectories of the {cand.label}: two periods of {period:.3f} s (grey "
        f"line: one period)\n"
        f"{title_of(run, cfg)}; dashed: standing pose; dotted: before clipping to the joint "
        "range", fig, 10), fontsize=10)
    return fig


def signal_family(signal: SignalConfig, lambdas: tuple[float, ...] = FAMILY_LAMBDAS
                  ) -> plt.Figure:
    """Paper Figure 2: f(t) for lambda from -1 to 1, a = 1, omega = 2 pi rad/s, theta = 0."""
    t = np.linspace(0.0, 2.0, 800)
    lam = np.asarray(lambdas)
    f = signals.evaluate(np.column_stack([np.ones_like(lam), np.full_like(lam, 2 * math.pi),
                                          np.zeros_like(lam), lam]), t, signal)
    cmap = plt.get_cmap("coolwarm")
    fig, ax = plt.subplots(figsize=(7.0, 4.0))
    for k, value in enumerate(lam):
        shown = "0" if value == 0 else f"{value:+.3g}"
        colour = "black" if value == 0 else cmap((value + 1) / 2)
        ax.plot(t, f[:, k], color=colour, lw=2.0 if value == 0 else 1.4,
                label=f"λ = {shown}" + (" (cosine)" if value == 0 else ""))
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("f(t) (units of a)")
    ax.set_ylim(-1.1, 1.1)
    ax.set_xlim(t[0], t[-1])
    ax.set_title(f"EvoGen signal family, Eq. 1 (a = 1, ω = 2π rad/s, θ = 0, "
                 f"regulator {signal.regulator})")
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5))
    return fig


def signal_map(signal: SignalConfig) -> plt.Figure:
    """Paper Figure 3: f over lambda (vertical) and t, red positive, blue negative. The
    regulators are odd, so f(-lambda, t) = -f(lambda, t + T/2): mirrored about lambda = 0,
    the colours swap and shift by half the period T = 1 s."""
    t = np.linspace(0.0, 2.0, 800)
    lam = np.linspace(-_LAMBDA_EDGE, _LAMBDA_EDGE, 401)
    params = np.column_stack([np.ones_like(lam), np.full_like(lam, 2 * math.pi),
                              np.zeros_like(lam), lam])
    f = signals.evaluate(params, t, signal).T  # (lambda, t)
    fig, ax = plt.subplots(figsize=(7.0, 4.0))
    image = ax.imshow(f, origin="lower", aspect="auto", cmap="bwr", vmin=-1, vmax=1,
                      extent=(t[0], t[-1], lam[0], lam[-1]), interpolation="bilinear")
    ax.axhline(0.0, color="black", lw=0.6, ls="--")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("impulse shape λ")
    ax.grid(False)
    bar = fig.colorbar(image, ax=ax, pad=0.02)
    bar.set_label("f(t) (units of a)")
    ax.set_title(plotting.wrap(f"f(t) over λ and time (a = 1, ω = 2π rad/s, θ = 0, regulator "
                               f"{signal.regulator})\nred positive, blue negative; "
                               "f(−λ, t) = −f(λ, t + T/2), T = 1 s", fig, 11, share=0.9))
    return fig


def write_all(run: Run, out_dir: Path, *, formats: tuple[str, ...] = plotting.FORMATS,
              only: tuple[str, ...] = FIGURES) -> list[Path]:
    """Write the figures `only` of `run` into out_dir; returns the files written."""
    from tqdm import tqdm

    require_generations(run)
    cfg = config(run)
    body = functools.cache(lambda: _body(run, cfg))  # compiled once, and only when needed
    switch = functools.cache(lambda: prior_switch(run, cfg, body()))
    makers = {
        "convergence": lambda: convergence(run, cfg, switch()),
        "terms_sigma": lambda: terms_sigma(run, cfg, switch()),
        "trajectories": lambda: trajectories(run, cfg, body()),
        "signal_family": lambda: signal_family(cfg.signal),
        "signal_map": lambda: signal_map(cfg.signal),
    }
    paths: list[Path] = []
    for name in tqdm(only, desc="figures", unit="figure", leave=False):
        if name == "trajectories" and run.best is None:
            continue
        paths += plotting.save(makers[name](), out_dir, name, formats)
    return paths


def _body(run: Run, cfg: Config):
    from evogen_dist.analysis.body import body_of

    return body_of(run, cfg)
