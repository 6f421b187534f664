"""Matplotlib on the headless Agg backend, one look for every figure, and saving."""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # before pyplot: no display is needed or used

import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import FuncFormatter  # noqa: E402

FORMATS = ("png", "pdf")
STYLE = {
    "figure.dpi": 100,
    "savefig.dpi": 150,
    "figure.constrained_layout.use": True,  # one layout pass; no second draw for "tight"
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.titlesize": 11,
    "axes.labelsize": 10,
    "legend.fontsize": 8,
    "legend.framealpha": 0.85,
    "font.size": 9,
}
plt.rcParams.update(STYLE)

# The paper's Figure 5: convergence red, evaluations blue. Figure 4: hip green, knee cyan,
# ankle orange; joints past the third of a leg get the next colours.
CONVERGENCE = "#d62728"
EVALUATIONS = "#1f77b4"
JOINT_COLOURS = ("#2ca02c", "#17becf", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2")
PRIOR_SWITCH = "0.3"  # the vertical line where sharing.prior=mirrored frees the deviations
# A generous average character width of DejaVu Sans, in em: wrapped lines stay within width.
_CHAR_EM = 0.62


def line_chars(fig: plt.Figure, fontsize: float, share: float = 1.0) -> int:
    """How many characters of `fontsize` points fit in `share` of the figure's width."""
    return int(share * fig.get_figwidth() * 72 / (_CHAR_EM * fontsize))


def wrap(text: str, fig: plt.Figure, fontsize: float, share: float = 1.0) -> str:
    """`text` with each of its lines broken at spaces to fit `share` of the figure's width at
    `fontsize` points: titles the layout cannot shrink stay inside the saved image. Names
    such as quadruped-per_joint-seed0 are broken only when longer than a line."""
    chars = max(20, line_chars(fig, fontsize, share))
    return "\n".join(textwrap.fill(line, chars, break_on_hyphens=False)
                     for line in text.splitlines())


def mark_prior_switch(ax, x: float, generation: int, colour=PRIOR_SWITCH) -> None:
    """A dashed vertical line at x (data units) for the legend: sharing.prior=mirrored freed
    the joints' deviations from the mirrored gait from generation `generation` (0-based) on.
    colour: any matplotlib colour."""
    ax.axvline(x, color=colour, lw=1.1, ls="--", label=f"deviations freed (gen {generation})")


def log_scale(ax, axis: str = "y") -> None:
    """A log axis labelled in plain numbers (0.5, 10, 200) rather than 10^x (which also costs
    a second of mathtext per figure); on spans of up to two decades 2 and 5 are labelled too."""
    getattr(ax, f"set_{axis}scale")("log")
    target = ax.yaxis if axis == "y" else ax.xaxis
    limits = ax.get_ylim if axis == "y" else ax.get_xlim

    def major(value: float, _pos: int) -> str:
        return f"{value:.3g}"

    def minor(value: float, _pos: int) -> str:
        low, high = sorted(limits())
        if low <= 0 or math.log10(high / low) > 2.0:
            return ""
        mantissa = value / 10 ** math.floor(math.log10(value) + 1e-9)
        return f"{value:.3g}" if round(mantissa) in (2, 5) and abs(mantissa - round(
            mantissa)) < 1e-6 else ""

    target.set_major_formatter(FuncFormatter(major))
    target.set_minor_formatter(FuncFormatter(minor))


def save(fig: plt.Figure, out_dir: Path, name: str, formats: tuple[str, ...] = FORMATS
         ) -> list[Path]:
    """Write `fig` as out_dir/name.<format> for each format and close it."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for fmt in formats:
        path = out_dir / f"{name}.{fmt}"
        fig.savefig(path, format=fmt, metadata=_metadata(fmt))
        paths.append(path)
    plt.close(fig)
    return paths


def _metadata(fmt: str) -> dict[str, str]:
    """Reproducible files: no creation date in PDFs."""
    return {"CreationDate": None} if fmt == "pdf" else {}  # type: ignore[dict-item]
