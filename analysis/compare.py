"""`compare`: runs side by side, grouped by the config values that differ, seeds pooled.

Per run: final cost (the best's), distance and speed of the best in its learning episode,
generations until 90 % of the final improvement (from the first generation's best to the
final best) was reached, wall time. Per group: mean and standard deviation over its runs
(seeds), as markdown and CSV (a group of one run: its value, no standard deviation), and
the best-so-far curves against evaluations (median with the range over seeds as a band, a
dashed line where sharing.prior=mirrored freed the deviations).
"""

from __future__ import annotations

import csv
import io
import math
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from evogen_dist.runlog import Run, RunLogError

from evogen_dist.analysis.errors import AnalysisError
from evogen_dist.analysis.runs import NOT_A_SETTING, find_run_files, flat_config, load, run_name

IMPROVEMENT_FRACTION = 0.9
UNSET = "<unset>"  # the value of a key a run's config does not have
# The config groups with several YAMLs in conf/ (creature=hexapod, sharing=mirrored) and the key
# that names the YAML chosen; the group's other keys differ between YAMLs by their defaults.
GROUP_CHOICES = {"creature": "creature.name", "sharing": "sharing.mode"}
# keys of other groups that a choice sets by default: feedback.law=by_creature
CHOSEN_BY = {"feedback.law": "creature.name"}
METRICS = (  # attribute, column title, format
    ("final_cost", "final cost", ".4g"),
    ("distance_m", "distance (m)", ".3f"),
    ("speed_m_s", "speed (m/s)", ".3f"),
    ("speed_bl_s", "speed (BL/s)", ".2f"),
    ("generations_to_90", "gens to 90 %", ".1f"),
    ("wall_time_s", "wall time (s)", ".1f"),
)


@dataclass(frozen=True)
class RunStats:
    """One run's numbers (NaN where a run has no best yet)."""

    path: str
    name: str
    seed: str
    state: str
    generations: int
    popsize: int
    evaluations: int
    final_cost: float
    distance_m: float
    speed_m_s: float
    speed_bl_s: float
    generations_to_90: float
    wall_time_s: float
    prior_switch: int  # generation (0-based) from which the deviations were searched; 0: none
    evaluations_axis: NDArray[np.float64]  # (G,) evaluations after each generation
    best_cost: NDArray[np.float64]  # (G,) best so far after each generation


def generations_to_fraction(best_cost: NDArray[np.float64],
                            fraction: float = IMPROVEMENT_FRACTION) -> float:
    """Generations (counted from 1) until the best so far had made `fraction` of its total
    improvement from the first generation's best to the last; 1 when nothing improved."""
    finite = np.flatnonzero(np.isfinite(best_cost))
    if finite.size == 0:
        return math.nan
    curve = best_cost[finite[0]:]
    gain = curve[0] - curve[-1]
    if gain <= 0:
        return float(finite[0] + 1)
    reached = np.flatnonzero(curve[0] - curve >= fraction * gain - 1e-12 * abs(gain))
    return float(finite[0] + reached[0] + 1)


def run_stats(run: Run) -> RunStats:
    from evogen_dist.analysis.body import body_of
    from evogen_dist.analysis.figures import prior_switch
    from evogen_dist.analysis.runs import config

    cfg = config(run)
    body = body_of(run, cfg)
    g = run.n_generations
    p = run.header.popsize
    best = run.best
    nan = math.nan
    distance = float(run.distance[best.generation, best.index]) if best is not None else nan
    speed = distance / run.header.duration
    return RunStats(
        path=str(run.path), name=run_name(run), seed=str(cfg.seed), state=run.state,
        generations=g, popsize=p, evaluations=g * p,
        final_cost=best.cost if best is not None else nan, distance_m=distance,
        speed_m_s=speed, speed_bl_s=speed / body.body_length,
        generations_to_90=generations_to_fraction(run.best_cost),
        wall_time_s=float(run.elapsed_s[-1]) if g else nan,
        prior_switch=prior_switch(run, cfg, body),
        evaluations_axis=np.arange(1, g + 1, dtype=np.float64) * p,
        best_cost=np.asarray(run.best_cost, dtype=np.float64))


@dataclass(frozen=True)
class Group:
    label: str  # "creature.name=hexapod, sharing.mode=mirrored" or "all runs"
    settings: dict[str, str]  # the grouping keys' values
    runs: list[RunStats]

    def mean_std(self, attribute: str) -> tuple[float, float, int]:
        """Mean and sample standard deviation of a metric over the runs where it is finite,
        and their number; the std is NaN for fewer than two (one run has no spread)."""
        values = np.array([getattr(r, attribute) for r in self.runs], dtype=np.float64)
        values = values[np.isfinite(values)]
        if values.size == 0:
            return math.nan, math.nan, 0
        std = float(values.std(ddof=1)) if values.size > 1 else math.nan
        return float(values.mean()), std, int(values.size)

    @property
    def legend_label(self) -> str:
        """The grouping values and the run count: "hexapod, mirrored (2 runs)"."""
        n = len(self.runs)
        return f"{', '.join(self.settings.values()) or self.label} ({n} run{'s' * (n > 1)})"


@dataclass(frozen=True)
class Comparison:
    keys: tuple[str, ...]  # the grouping keys
    groups: list[Group]
    skipped: list[str]  # "path: why" of run files that could not be used
    markdown: str


def grouping_keys(configs: list[dict[str, str]], by: tuple[str, ...] | None) -> tuple[str, ...]:
    """`by`, or the keys whose values differ across the runs, less two kinds that are no
    setting of their own:

    - NOT_A_SETTING (the seed, the file's path, threads);
    - a key of a config group in GROUP_CHOICES whose value follows from the group's choice
      when that choice differs too: creature.kp_scale comparing creature=hexapod (its YAML
      sets 8) with the quadruped (the schema's 4), or sharing.prior comparing sharing=per_joint
      with mirrored; also feedback.law, which the creature chooses by default (CHOSEN_BY).
      It stays when it varies within one choice (creature.kp_scale=2 on some
      quadruped runs); a key set differently for each choice looks like a default and is left
      out (name it in --by).
    """
    if by:
        known = set().union(*configs)
        unknown = [k for k in by if k not in known]
        if unknown:
            raise AnalysisError(f"--by: unknown config key {', '.join(unknown)}; keys look "
                                "like creature.name, sharing.mode, optimizer.popsize")
        return tuple(by)
    keys = sorted(set().union(*configs))
    differing = [k for k in keys if k not in NOT_A_SETTING
                 and len({c.get(k, UNSET) for c in configs}) > 1]
    return tuple(k for k in differing if not _follows_choice(k, differing, configs))


def _follows_choice(key: str, differing: list[str], configs: list[dict[str, str]]) -> bool:
    """Whether `key` is a function of its differing group choice over the runs' configs."""
    choice = CHOSEN_BY.get(key) or GROUP_CHOICES.get(key.split(".", 1)[0])
    if choice is None or choice == key or choice not in differing:
        return False
    value_of: dict[str, str] = {}
    return all(value_of.setdefault(c.get(choice, UNSET), c.get(key, UNSET)) == c.get(key, UNSET)
               for c in configs)


def _load_all(paths: list[str]) -> tuple[list[Run], list[str]]:
    from tqdm import tqdm

    explicit, found = find_run_files(paths)
    runs, skipped = [], []
    files = [(p, True) for p in explicit] + [(p, False) for p in found]
    for path, named in tqdm(files, desc="runs", unit="run", leave=False,
                            disable=len(files) < 4):
        try:
            run = load(path)
        except RunLogError as exc:
            if named:
                raise
            skipped.append(str(exc))
            continue
        if run.n_generations == 0 or run.best is None:
            message = f"{path}: no complete generation with a best candidate yet"
            if named and len(files) == 1:
                raise AnalysisError(message)
            skipped.append(message)
            continue
        runs.append(run)
    if not runs:
        raise AnalysisError("no usable runs: " + "; ".join(skipped or ["none given"]))
    return runs, skipped


def compare(paths: list[str], *, by: tuple[str, ...] | None = None) -> Comparison:
    """Compare the runs in `paths` (files, or folders searched recursively for *.h5)."""
    from tqdm import tqdm

    runs, skipped = _load_all(paths)
    for message in skipped:
        print(f"evogen-analyze: skipped {message}", file=sys.stderr)
    configs = [flat_config(run) for run in runs]
    keys = grouping_keys(configs, by)
    groups: dict[tuple[str, ...], list[RunStats]] = {}
    for run, cfg in zip(tqdm(runs, desc="stats", unit="run", leave=False,
                             disable=len(runs) < 4), configs, strict=True):
        groups.setdefault(tuple(cfg.get(k, UNSET) for k in keys), []).append(run_stats(run))
    result = []
    for values, members in sorted(groups.items()):
        settings = dict(zip(keys, values, strict=True))
        label = ", ".join(f"{k}={v}" for k, v in settings.items()) or "all runs"
        result.append(Group(label=label, settings=settings, runs=members))
    return Comparison(keys=keys, groups=result, skipped=skipped,
                      markdown=to_markdown(keys, result))


def _cell(mean: float, std: float, fmt: str) -> str:
    """"1.121 ± 0.047", or "1.121" without a std (one run), or "n/a" without a value."""
    if not math.isfinite(mean):
        return "n/a"
    if not math.isfinite(std):
        return f"{mean:{fmt}}"
    std_fmt = ".2g" if fmt.endswith("g") else fmt  # 1.121 ± 0.047, not 1.121 ± 0.04721
    return f"{mean:{fmt}} ± {std:{std_fmt}}"


def to_markdown(keys: tuple[str, ...], groups: list[Group]) -> str:
    """One row per group: the grouping values, the run count, mean ± std of each metric
    (the value alone for one run)."""
    head = [*(keys or ("runs",)), "n", "states", *(title for _, title, _ in METRICS)]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join(["---"] * len(head)) + "|"]
    for group in groups:
        states = _states(group)
        values = list(group.settings.values()) or [group.label]
        cells = [_cell(*group.mean_std(attr)[:2], fmt) for attr, _, fmt in METRICS]
        lines.append("| " + " | ".join([*values, str(len(group.runs)), states, *cells]) + " |")
    lines.append("")
    lines.append("mean ± standard deviation over the runs (seeds) of each group (one run: "
                 "its value); final cost and distance of each run's best; gens to 90 %: "
                 f"generations until {IMPROVEMENT_FRACTION:.0%} of the run's cost improvement "
                 "was reached; BL: body lengths.")
    return "\n".join(lines)


def _states(group: Group) -> str:
    counts: dict[str, int] = {}
    for r in group.runs:
        counts[r.state] = counts.get(r.state, 0) + 1
    return ", ".join(f"{n} {state}" for state, n in sorted(counts.items()))


def to_csv(comparison: Comparison) -> str:
    """One row per group: grouping values, n, and <metric>_mean, <metric>_std columns (the
    std empty for a group of one run)."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    keys = list(comparison.keys) or ["group"]
    writer.writerow([*keys, "n_runs", "states",
                     *(f"{attr}_{stat}" for attr, _, _ in METRICS for stat in ("mean", "std"))])
    for group in comparison.groups:
        values = list(group.settings.values()) or [group.label]
        stats = []
        for attr, _, _ in METRICS:
            mean, std, _ = group.mean_std(attr)
            stats += [_number(mean), _number(std)]
        writer.writerow([*values, len(group.runs), _states(group), *stats])
    return out.getvalue()


def runs_csv(comparison: Comparison) -> str:
    """One row per run, with its group."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["group", "path", "seed", "state", "generations", "evaluations",
                     *(attr for attr, _, _ in METRICS)])
    for group in comparison.groups:
        for r in group.runs:
            writer.writerow([group.label, r.path, r.seed, r.state, r.generations, r.evaluations,
                             *(_number(getattr(r, attr)) for attr, _, _ in METRICS)])
    return out.getvalue()


def _number(value: float) -> str:
    return "" if not math.isfinite(value) else repr(float(value))


def convergence_figure(comparison: Comparison):
    """Best-so-far cost against evaluations, one colour per group: the median over its runs
    and the range (min to max) over seeds as a band; log scale. A dashed line where a group's
    runs freed their deviations (grey where several groups share it), the legend under the
    axes."""
    from evogen_dist.analysis import plotting
    from evogen_dist.analysis.plotting import plt

    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    colours = plt.get_cmap("tab10")
    groups = comparison.groups
    for k, group in enumerate(groups):
        _plot_group(ax, group, colours(k % 10))
    for (switch, x), members in _switches(groups).items():
        shared = len(members) > 1 or len(groups) == 1
        plotting.mark_prior_switch(ax, x, switch, plotting.PRIOR_SWITCH if shared
                                   else colours(members[0] % 10))
    plotting.log_scale(ax)
    ax.set_xlabel("evaluations")
    ax.set_ylabel("best cost so far (log scale)")
    ax.set_title("Convergence by group: median over seeds, band = range over seeds")
    _legend_below(fig, ax, comparison.keys)
    return fig


def _plot_group(ax, group: Group, colour) -> None:
    """The group's median best-so-far curve against evaluations, and its range as a band."""
    length = max(len(r.best_cost) for r in group.runs)
    curves = np.full((len(group.runs), length), np.nan)
    for i, r in enumerate(group.runs):
        curves[i, :len(r.best_cost)] = r.best_cost
    x = max(group.runs, key=lambda r: len(r.best_cost)).evaluations_axis
    with warnings.catch_warnings():  # all-NaN columns: before a run's first best
        warnings.simplefilter("ignore", RuntimeWarning)
        median = np.nanmedian(curves, axis=0)
        low, high = np.nanmin(curves, axis=0), np.nanmax(curves, axis=0)
    ax.plot(x, median, color=colour, lw=2.0, drawstyle="steps-post", label=group.legend_label)
    if len(group.runs) > 1:
        ax.fill_between(x, low, high, color=colour, alpha=0.18, lw=0, step="post")


def _switches(groups: list[Group]) -> dict[tuple[int, float], list[int]]:
    """{(switch generation, evaluations between its held and free search): indices of the
    groups whose runs all switched there}, for switches within the groups' generations."""
    from evogen_dist.analysis.figures import switch_shown

    marks: dict[tuple[int, float], list[int]] = {}
    for k, group in enumerate(groups):
        at = {(r.prior_switch, r.popsize) for r in group.runs}
        if len(at) != 1:
            continue
        ((switch, popsize),) = at
        if switch_shown(switch, max(r.generations for r in group.runs)):
            marks.setdefault((switch, switch * popsize + 0.5), []).append(k)
    return marks


def _legend_below(fig, ax, keys: tuple[str, ...]) -> None:
    """The axes' legend under them, titled by the grouping keys, in as many columns (up to
    3) as its labels fit across the figure; the figure grows by its rows (about 0.17 in)."""
    from evogen_dist.analysis import plotting

    handles, labels = ax.get_legend_handles_labels()
    fits = plotting.line_chars(fig, 8, share=0.9) // (max(map(len, labels)) + 6)
    ncols = max(1, min(3, len(labels), fits))
    labels = [plotting.wrap(label, fig, 8, share=0.8 / ncols) for label in labels]
    rows = math.ceil(len(labels) / ncols) * max(label.count("\n") + 1 for label in labels)
    fig.set_figheight(fig.get_figheight() + 0.17 * rows)
    fig.legend(handles, labels, loc="outside lower center", ncols=ncols,
               title=plotting.wrap(", ".join(keys), fig, 8, share=0.9) if keys else None)


def write(comparison: Comparison, out_dir: Path) -> list[Path]:
    """compare.md, compare.csv, compare_runs.csv and convergence.png in out_dir."""
    from evogen_dist.analysis import plotting

    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in (("compare.md", comparison.markdown + "\n"),
                       ("compare.csv", to_csv(comparison)),
                       ("compare_runs.csv", runs_csv(comparison))):
        path = out_dir / name
        path.write_text(text)
        paths.append(path)
    paths += plotting.save(convergence_figure(comparison), out_dir, "convergence", ("png",))
    return paths
