"""Matplotlib on the headless Agg backend, one look for every figure, and saving."""

from __future__ import annotations

import math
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
