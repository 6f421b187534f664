"""A Hildebrand footfall diagram: one row per leg, a bar while its foot is on the floor.

Rows front to hind, left above right within a pair (LF RF / LM RM / LH RH), over
`STRIDES_SHOWN` strides (the gait's period) from the start of the analysis window; each
row's label gives the leg's role, duty factor and lag (fraction of a stride after the
reference leg's touchdown).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from evogen_dist.analysis import plotting
from evogen_dist.analysis.footfall_report import FootfallReport
from evogen_dist.analysis.plotting import plt

STRIDES_SHOWN = 4
STANCE = "0.15"
_ROLE_ORDER = ("LF", "RF", "LM", "RM", "LH", "RH", "L", "R")


def _runs(column: np.ndarray) -> list[tuple[int, int]]:
    """[(start, length)] of the True runs of a bool column (S,)."""
    padded = np.concatenate([[False], column, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return [(int(a), int(b - a)) for a, b in zip(edges[::2], edges[1::2])]


def draw(ax, report: FootfallReport, title: str, fontsize: float = 10) -> None:
    """The footfall diagram of `report` on the axes `ax`, `title` above it."""
    f = report.footfall
    order = sorted(range(len(f.legs)), key=lambda i: (
        _ROLE_ORDER.index(report.role_of(i)) if report.role_of(i) else len(_ROLE_ORDER), i))
    stride = f.period_s
    first = round(f.start_s / f.dt)
    last = len(f.stance) if stride is None else min(
        len(f.stance), first + round(STRIDES_SHOWN * stride / f.dt))
    labels = []
    for row, leg in enumerate(order):
        runs = _runs(f.stance[first:last, leg])
        ax.broken_barh([((first + a) * f.dt, n * f.dt) for a, n in runs], (row - 0.35, 0.7),
                       facecolors=STANCE)
        numbers = f.legs[leg]
        duty = "-" if numbers.duty is None else f"{numbers.duty:.2f}"
        lag = "-" if numbers.lag is None else f"{numbers.lag:.2f}"
        role = report.role_of(leg)
        labels.append(f"{numbers.name}{f' ({role})' if role else ''}\nduty {duty}, lag {lag}")
    ax.set_yticks(range(len(order)), labels, fontsize=7)
    ax.set_ylim(len(order) - 0.5, -0.5)  # the first row on top
    ax.set_xlim(first * f.dt, last * f.dt)
    ax.set_xlabel("time (s)")
    ax.grid(axis="y", visible=False)
    shown = "" if stride is None else f", {STRIDES_SHOWN} strides of {stride:.3f} s"
    ax.set_title(plotting.wrap(f"{title}\nfootfall: {report.pattern.label}{shown}; bars: "
                               "foot on the floor", ax.figure, fontsize), fontsize=fontsize)


def diagram(report: FootfallReport, title: str) -> plt.Figure:
    """The footfall diagram of `report` with `title` above it."""
    fig, ax = plt.subplots(figsize=(7.5, 0.55 * len(report.footfall.legs) + 1.6))
    draw(ax, report, title)
    return fig


def write(report: FootfallReport, path: Path, title: str) -> Path:
    """The diagram as `path` (its suffix: png, pdf or svg)."""
    fmt = path.suffix.lower().lstrip(".")
    return plotting.save(diagram(report, title), path.parent, path.stem, (fmt,))[0]
