"""Opening runs, choosing a candidate, finding a sweep's runs, and flattening configs.

Everything here goes through `evogen_dist.runlog.open_run`; nothing opens the HDF5 file.
Generations and indices are 0-based, as stored in the file (`run.distance[g, i]`); the
driver's log lines count generations from 1.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from evogen_dist.config import Config, from_yaml
from evogen_dist.runlog import Run, RunLogError, open_run

from evogen_dist.analysis.errors import AnalysisError

RUN_SUFFIX = ".h5"
# Config keys that never make two runs different problems: where the file went, how many
# threads computed it, and the seed (seeds are pooled).
NOT_A_SETTING = ("seed", "resume", "run.path", "run.overwrite", "run.allow_other_versions",
                 "sim.threads")


def load(path: str | os.PathLike[str]) -> Run:
    """The run at `path`; RunLogError (a ValueError) names the file and what is wrong."""
    path = Path(path)
    if path.is_dir():
        raise AnalysisError(f"{path}: is a directory, expected a run file ({RUN_SUFFIX})")
    return open_run(path)


def config(run: Run) -> Config:
    """The run's resolved, typed config, as logged."""
    return from_yaml(run.header.config_yaml)


def require_generations(run: Run) -> None:
    if run.n_generations == 0:
        raise AnalysisError(f"{run.path}: no complete generation yet ({run.state})")


@dataclass(frozen=True)
class Candidate:
    """One logged candidate. joint_params is None when only its genome is in the file."""

    generation: int  # 0-based
    index: int  # 0-based, in that generation's population
    genome: NDArray[np.float64]  # (D,)
    cost: float
    terms: NDArray[np.float64]  # (K,)
    distance: float  # m, logged forward displacement of its learning episode
    fell: bool
    diverged: bool
    is_best: bool
    joint_params: NDArray[np.float64] | None  # (J, 5) a, omega, theta, lambda, center
    is_gait: bool = False  # the run's chosen gait (validated or not)

    @property
    def label(self) -> str:
        roles = [role for role, on in (("gait", self.is_gait), ("best", self.is_best)) if on]
        return ", ".join([*roles, f"generation {self.generation}, index {self.index}"])


def candidate(run: Run, generation: int | None = None, index: int | None = None) -> Candidate:
    """The run's gait (both None; the best candidate if the run chose none) or candidate
    (generation, index) of `run`."""
    require_generations(run)
    best, gait = run.best, run.gait
    if generation is None and index is None:
        if gait is not None:
            generation, index = gait.generation, gait.index
        elif best is None:
            raise AnalysisError(f"{run.path}: no best candidate (every candidate diverged)")
        else:
            generation, index = best.generation, best.index
    elif generation is None or index is None:
        raise AnalysisError("--generation and --index: expected both or neither, got one")
    g_count, p_count = run.costs.shape
    if not 0 <= generation < g_count:
        raise AnalysisError(f"--generation: expected 0 to {g_count - 1} ({g_count} complete "
                            f"generations in {run.path}), got {generation}")
    if not 0 <= index < p_count:
        raise AnalysisError(f"--index: expected 0 to {p_count - 1} (population of "
                            f"{p_count}), got {index}")
    is_best = best is not None and (best.generation, best.index) == (generation, index)
    is_gait = gait is not None and (gait.generation, gait.index) == (generation, index)
    return Candidate(
        generation=generation, index=index, genome=run.genomes[generation, index].copy(),
        cost=float(run.costs[generation, index]), terms=run.terms[generation, index].copy(),
        distance=float(run.distance[generation, index]),
        fell=bool(run.fell[generation, index]), diverged=bool(run.diverged[generation, index]),
        is_best=is_best, is_gait=is_gait,
        joint_params=gait.joint_params.copy() if is_gait and gait.joint_params is not None
        else None)


def find_run_files(paths: list[str]) -> tuple[list[Path], list[Path]]:
    """Run files named on the command line (explicit) and found under folders (searched
    recursively for *.h5, hidden files skipped). Raises AnalysisError for a missing path
    or a folder without runs."""
    explicit: list[Path] = []
    found: list[Path] = []
    for text in paths:
        path = Path(text)
        if path.is_dir():
            files = sorted(p for p in path.rglob(f"*{RUN_SUFFIX}")
                           if p.is_file() and not any(part.startswith(".")
                                                      for part in p.relative_to(path).parts))
            if not files:
                raise AnalysisError(f"{path}: no run files (*{RUN_SUFFIX}) in this folder")
            found.extend(files)
        elif path.exists():
            explicit.append(path)
        else:
            raise AnalysisError(f"{path}: no such file or folder")
    return explicit, found


def flat_config(run: Run) -> dict[str, str]:
    """The logged config as {"dotted.key": value as text}, lists and maps as their YAML."""
    from omegaconf import OmegaConf

    tree = OmegaConf.to_container(OmegaConf.create(run.header.config_yaml), resolve=True)
    flat: dict[str, str] = {}

    def walk(prefix: str, node: Any) -> None:
        if isinstance(node, dict) and node:
            for key, value in node.items():
                walk(f"{prefix}{key}.", value)
        else:
            flat[prefix[:-1]] = _text(node)

    walk("", tree)
    return flat


def _text(value: Any) -> str:
    if isinstance(value, float) and value.is_integer() and math.isfinite(value):
        return str(value)
    if isinstance(value, (list, dict)):
        return repr(value)
    return str(value)


def run_name(run: Run) -> str:
    """A short name for a run: its file name without the suffix."""
    return Path(run.path).name.removesuffix(RUN_SUFFIX)


__all__ = ["AnalysisError", "Candidate", "RunLogError", "candidate", "config", "find_run_files",
           "flat_config", "load", "require_generations", "run_name", "NOT_A_SETTING"]
