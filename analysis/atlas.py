"""The gait atlas of one creature: cost of transport against speed, one curve per style.

Hoyt and Taylor (1981, "Gait and the energetics of locomotion in horses") plotted the energy
a horse spends per metre against its speed, one curve per gait: each gait has a speed at
which it is cheapest. Here every run (a style x target speed sweep, `style=NAME
cost.target_speed_bl=V`) is put through the paper's test exactly as `evogen-analyze test`
does it (replay.run_test with the run's own limits, judge.speed_floor_bl), and gives a point:

    x = mean speed over the test (m/s; body lengths/s on the top axis)
    y = cost of transport W / (m g d) over the test (dimensionless)

grouped by the run's `style.name` ("none" too), sorted by speed. A point is filled when the
footfall classifier (gait_pattern.py) found the style the run asked for (walk in either
sequence; a gallop with its variant), a circle when the test passed and a cross when it
failed. Beside it, one footfall diagram per style: the run nearest the middle of that style's
speeds (the median).
"""

from __future__ import annotations

import math
import statistics
from dataclasses import asdict, dataclass
from pathlib import Path

from evogen_dist.cost import target_speed

from evogen_dist.analysis import footfall_diagram, plotting, replay, runs
from evogen_dist.analysis.body import body_of
from evogen_dist.analysis.errors import AnalysisError
from evogen_dist.analysis.gait_pattern import Pattern
from evogen_dist.analysis.plotting import plt
from evogen_dist.analysis.replay import GaitReport

FORMATS = (".png", ".pdf", ".svg")


@dataclass(frozen=True)
class AtlasPoint:
    """One run's place in the atlas (SI units)."""

    file: str
    style: str  # the run's style.name, "none" when it asked for none
    target_speed_m_s: float | None  # cost.target_speed(_bl) in m/s; None: no target
    target_speed_bl_s: float | None  # the same in body lengths/s
    speed_m_s: float  # mean forward speed over the test
    speed_bl_s: float
    cost_of_transport: float | None  # W / (m g d); None when it made no forward progress
    pattern: str | None  # the classified footfall ("walk (lateral sequence)"); None: diverged
    pattern_reason: str | None  # why: the classifier's reason ("nearest: bound, off by ...")
    agreed: bool | None  # classified as the style asked for; None for style none
    passed: bool  # the test (evogen-analyze test's checks, the run's limits)

    def as_dict(self) -> dict:
        return asdict(self)


def agrees(style: str, pattern: Pattern | None) -> bool | None:
    """Whether the classified pattern is the style asked for: its name (walk in either
    sequence), or name_variant for a gallop (gallop_rotary); None for style none."""
    if style == "none":
        return None
    return pattern is not None and style in (pattern.name, f"{pattern.name}_{pattern.variant}")


def creature_of(run) -> tuple[str, float]:
    """The run's creature: the built-in's name or the MJCF file's name, and its body length
    (m)."""
    cfg = runs.config(run)
    name = str(getattr(cfg.creature.name, "value", cfg.creature.name))
    label = Path(cfg.creature.path).name if name == "mjcf" and cfg.creature.path else name
    return label, body_of(run, cfg).body_length


def check_one_creature(loaded: list) -> tuple[str, float]:
    """The creature of every run (creature_of); AnalysisError naming the files if they
    differ: one figure has one body-lengths axis."""
    kinds = [creature_of(run) for run in loaded]
    if len({(name, round(length, 6)) for name, length in kinds}) > 1:
        listed = ", ".join(f"{run.path} ({name}, body {length:.3f} m)"
                           for run, (name, length) in zip(loaded, kinds))
        raise AnalysisError(f"expected runs of one creature in an atlas, got {listed}")
    return kinds[0]


def point(run, report: GaitReport) -> AtlasPoint:
    """The atlas point of `run`'s test report."""
    cfg = runs.config(run)
    target = target_speed(cfg.cost, report.body_length_m)
    pattern = report.footfall.pattern if report.footfall is not None else None
    return AtlasPoint(
        file=str(run.path), style=cfg.style.name,
        target_speed_m_s=target,
        target_speed_bl_s=None if target is None else target / report.body_length_m,
        speed_m_s=report.speed_m_s, speed_bl_s=report.speed_bl_s,
        cost_of_transport=report.cost_of_transport,
        pattern=None if pattern is None else pattern.label,
        pattern_reason=None if pattern is None else pattern.reason,
        agreed=agrees(cfg.style.name, pattern), passed=report.passed)


@dataclass(frozen=True)
class Atlas:
    """The runs of one creature, tested: a point and a test report per run (same order)."""

    creature: str
    body_length_m: float
    points: list[AtlasPoint]
    reports: list[GaitReport]


def measure(paths: list[Path], *, seconds: float | None, progress: bool = True) -> Atlas:
    """The test of each run's gait (seconds: default each run's validation.seconds) and its
    atlas point, in the order of `paths`; AnalysisError for runs of several creatures."""
    from tqdm import tqdm

    loaded = [runs.load(path) for path in paths]
    creature, body_length = check_one_creature(loaded)
    points, reports = [], []
    for run in tqdm(loaded, unit="run", desc="atlas", leave=False, disable=not progress):
        report = replay.run_test(run, runs.candidate(run), seconds=seconds, progress=False)
        points.append(point(run, report))
        reports.append(report)
    return Atlas(creature, body_length, points, reports)


def by_style(points: list[AtlasPoint]) -> dict[str, list[int]]:
    """style -> indices of its points sorted by speed, styles in the order first seen."""
    groups: dict[str, list[int]] = {}
    for i, p in enumerate(points):
        groups.setdefault(p.style, []).append(i)
    return {s: sorted(idx, key=lambda i: points[i].speed_m_s) for s, idx in groups.items()}


def middle(points: list[AtlasPoint], indices: list[int]) -> int | None:
    """Of `indices`, the point with a footfall whose speed is nearest the median of their
    speeds; None if every replay diverged."""
    drawn = [i for i in indices if points[i].pattern is not None]
    if not drawn:
        return None
    median = statistics.median(points[i].speed_m_s for i in drawn)
    return min(drawn, key=lambda i: abs(points[i].speed_m_s - median))


def cost_figure(points: list[AtlasPoint], creature: str, body_length_m: float) -> plt.Figure:
    """Cost of transport against speed, one line per style; thin grey ticks from each run's
    target speed to the speed it reached."""
    from matplotlib.lines import Line2D

    fig, ax = plt.subplots(figsize=(8.0, 5.2))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (style, indices) in enumerate(by_style(points).items()):
        colour = colours[k % len(colours)]
        shown = [points[i] for i in indices if points[i].cost_of_transport is not None]
        ax.plot([p.speed_m_s for p in shown], [p.cost_of_transport for p in shown],
                color=colour, lw=1.6, label=style)
        for p in shown:
            face = colour if p.agreed in (True, None) else "white"
            ax.plot(p.speed_m_s, p.cost_of_transport, marker="o" if p.passed else "X",
                    ms=8, mfc=face, mec=colour, mew=1.6, ls="none", zorder=3)
            if p.target_speed_m_s is not None:
                ax.plot([p.target_speed_m_s, p.speed_m_s], [p.cost_of_transport] * 2,
                        color="0.55", lw=0.9, zorder=2)
                ax.plot(p.target_speed_m_s, p.cost_of_transport, marker="|", ms=9,
                        color="0.55", ls="none", zorder=2)
    ax.set_xlabel("mean speed over the test (m/s)")
    ax.set_ylabel("cost of transport, work / (m g d)")
    top = ax.secondary_xaxis("top", functions=(lambda v: v / body_length_m,
                                               lambda b: b * body_length_m))
    top.set_xlabel(f"body lengths/s (body {body_length_m:.3f} m)")
    ax.set_ylim(bottom=0)
    first = ax.legend(title="style", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.add_artist(first)
    keys = [Line2D([], [], marker=marker, ms=8, ls="none", mfc=face, mec="0.3", mew=1.6,
                   label=f"{test}, footfall {footfall}")
            for marker, test in (("o", "test passed"), ("X", "test failed"))
            for face, footfall in (("0.3", "as asked"), ("white", "otherwise"))]
    keys.append(Line2D([], [], marker="|", ms=9, color="0.55", label="target speed"))
    ax.legend(handles=keys, loc="lower left", bbox_to_anchor=(1.01, 0.0), title="each run")
    ax.set_title(plotting.wrap(f"Gait atlas of the {creature}: {len(points)} runs, the test of "
                               "each run's gait", fig, 11), fontsize=11)
    return fig


def footfall_figure(points: list[AtlasPoint], reports: list[GaitReport]) -> plt.Figure | None:
    """One footfall diagram per style (its middle run), two columns; None if no replay has
    a footfall."""
    chosen = [(style, i) for style, idx in by_style(points).items()
              if (i := middle(points, idx)) is not None]
    if not chosen:
        return None
    n_legs = max(len(reports[i].footfall.footfall.legs) for _, i in chosen)
    cols = 1 if len(chosen) == 1 else 2
    rows = math.ceil(len(chosen) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(7.0 * cols, (0.55 * n_legs + 1.8) * rows),
                             squeeze=False)
    for ax, (style, i) in zip(axes.flat, chosen):
        p = points[i]
        footfall_diagram.draw(ax, reports[i].footfall,
                              f"style {style}: {Path(p.file).name}, {p.speed_m_s:.2f} m/s "
                              f"({p.speed_bl_s:.2f} BL/s)", fontsize=9)
    for ax in axes.flat[len(chosen):]:
        ax.set_visible(False)
    return fig


def footfall_path(out: Path) -> Path:
    """Where the footfall diagrams of the atlas `out` go: OUT_footfall with its suffix."""
    return out.with_name(f"{out.stem}_footfall{out.suffix}")


def check_out(out: Path) -> None:
    """AnalysisError unless `out` is a figure file name (FORMATS)."""
    if out.suffix.lower() not in FORMATS:
        raise AnalysisError(f"-o: expected a .png, .pdf or .svg file, got {str(out)!r}")


def write(atlas: Atlas, out: Path) -> list[Path]:
    """The atlas as `out` and the footfall diagrams beside it (footfall_path)."""
    check_out(out)
    written = plotting.save(cost_figure(atlas.points, atlas.creature, atlas.body_length_m),
                            out.parent, out.stem, (out.suffix.lower()[1:],))
    feet = footfall_figure(atlas.points, atlas.reports)
    if feet is not None:
        diagrams = footfall_path(out)
        written += plotting.save(feet, diagrams.parent, diagrams.stem,
                                 (diagrams.suffix.lower()[1:],))
    return written


def format_atlas(points: list[AtlasPoint]) -> str:
    """One line per run, grouped by style and sorted by speed."""
    def num(value: float | None, width: int, digits: int) -> str:
        return f"{'-':>{width}}" if value is None else f"{value:{width}.{digits}f}"

    lines = [f"{'style':18s} {'target BL/s':>11s} {'speed BL/s':>10s} {'m/s':>6s} "
             f"{'CoT':>6s}  {'test':4s}  footfall (as asked?)  file"]
    for style, indices in by_style(points).items():
        for i in indices:
            p = points[i]
            asked = {True: "yes", False: "no", None: "-"}[p.agreed]
            lines.append(f"{style:18s} {num(p.target_speed_bl_s, 11, 2)} "
                         f"{p.speed_bl_s:10.2f} {p.speed_m_s:6.3f} "
                         f"{num(p.cost_of_transport, 6, 3)}  "
                         f"{'pass' if p.passed else 'FAIL'}  {p.pattern or 'diverged'} "
                         f"({asked})  {p.file}")
    return "\n".join(lines)
