"""`watch`: follow a live run in the terminal, its summary and a text convergence chart.

Refreshes every `interval_s` until the run is no longer live (finished, interrupted, or its
writer gone), then prints the final state once more and exits 0; Ctrl-C exits 130.
"""

from __future__ import annotations

import math
import sys
import time
from typing import TextIO

import numpy as np
from numpy.typing import NDArray

from evogen_dist.runlog import Run, RunLogError

from evogen_dist.analysis.runs import load
from evogen_dist.analysis.summary import format_summary, summarize

_CLEAR = "\x1b[H\x1b[2J"
_MAX_FAILED_REFRESHES = 5  # consecutive unreadable snapshots before giving up


def text_chart(best: NDArray[np.float64], median: NDArray[np.float64], *, width: int = 60,
               height: int = 10) -> str:
    """Best so far ('*') and each generation's median ('.') per generation, log scale."""
    finite = np.concatenate([best[np.isfinite(best) & (best > 0)],
                             median[np.isfinite(median) & (median > 0)]])
    if finite.size == 0:
        return "(no costs yet)"
    lo, hi = math.log10(finite.min()), math.log10(finite.max())
    if hi - lo < 1e-9:
        lo, hi = lo - 0.5, hi + 0.5
    g = len(best)
    columns = min(width, g)
    grid = [[" "] * columns for _ in range(height)]

    def row(value: float) -> int | None:
        if not (math.isfinite(value) and value > 0):
            return None
        return int(round((math.log10(value) - lo) / (hi - lo) * (height - 1)))

    for c in range(columns):
        gen = min(g - 1, int((c + 1) * g / columns) - 1)
        for series, mark in ((median, "."), (best, "*")):
            r = row(float(series[gen]))
            if r is not None:
                grid[height - 1 - r][c] = mark
    labels = {0: 10 ** hi, height // 2: 10 ** (lo + (hi - lo) * (height - 1 - height // 2)
                                                 / (height - 1)), height - 1: 10 ** lo}
    lines = [f"{labels[i]:>9.3g} |" + "".join(cells) if i in labels else
             f"{'':>9} |" + "".join(cells) for i, cells in enumerate(grid)]
    lines.append(f"{'':>9} +" + "-" * columns)
    lines.append(f"{'':>9}  generation 0{'':>{max(0, columns - 14 - len(str(g - 1)))}}"
                 f"{g - 1}   (* best so far, . generation median; log scale)")
    return "\n".join(lines)


def screen(run: Run) -> str:
    """What one refresh shows."""
    text = format_summary(summarize(run))
    if run.n_generations == 0:
        return text + "\n\nwaiting for the first generation..."
    g = run.n_generations - 1
    age = max(0.0, time.time() - run.heartbeat)
    last = (f"last generation {g}: best {np.min(run.costs[g]):.4g}, median "
            f"{np.median(run.costs[g]):.4g}, sigma {run.sigma[g]:.3g}, "
            f"{run.wall_time_s[g]:.2f} s; file updated {age:.0f} s ago")
    chart = text_chart(run.best_cost, np.median(run.costs, axis=1))
    return f"{text}\n\n{last}\n\n{chart}"


def watch(path: str, *, interval_s: float, once: bool, out: TextIO = sys.stdout) -> int:
    """Show `path` and refresh every interval_s while it is live. Returns the exit code."""
    run = load(path)
    clear = out.isatty() and not once
    failures = 0
    while True:
        out.write((_CLEAR if clear else "") + screen(run) + "\n")
        if once or not run.is_live:
            if not once:
                out.write(f"\nthe run is {run.state}; stopped watching\n")
            out.flush()
            return 0
        if not clear:
            out.write("\n")
        out.flush()
        while True:
            time.sleep(interval_s)
            try:
                run.refresh()
                failures = 0
                break
            except RunLogError:  # e.g. being rewritten by a resume: try again
                failures += 1
                if failures >= _MAX_FAILED_REFRESHES:
                    raise
