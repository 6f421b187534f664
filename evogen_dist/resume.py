"""Resume: continue a run from its file, bitwise as if it had never stopped.

Four checks guard it, all before the file is touched: the overrides may change only the
budget and the like (RESUMABLE_CHANGES), the run's genome entries and cost terms must be this
version's, the packages that make its numbers (PHYSICS_PACKAGES) must be the versions that
started it, and the creature model built from its config must be the one it logged. The
driver then replays the logged generations through a fresh CMA-ES, checking each asked
population against the logged one (`check_replayed`).
"""

from __future__ import annotations

import logging
import os
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from evogen_dist.config import Config, ConfigError, OptimizerConfig, from_yaml
from evogen_dist.runlog import Run, RunHeader, check_resumable_schema, open_run

log = logging.getLogger("evogen_dist")

# Overrides a resumed run may change; anything else must equal the logged run's value.
RESUMABLE_CHANGES = ("resume", "optimizer.max_generations", "optimizer.max_evaluations",
                     "optimizer.max_wall_time", "sim.threads", "run.overwrite",
                     "run.allow_other_versions", "validation.candidates", "validation.seconds",
                     "validation.max_drift_ratio", "validation.max_yaw_deg",
                     "validation.min_speed_bl", "cluster.watchdog_floor",
                     "cluster.watchdog_factor")


class ResumeMismatch(ValueError):
    """The run in the file cannot be continued as itself: other versions, another genome or
    cost layout, or populations that this machine's CMA-ES does not ask for on replay."""


PHYSICS_PACKAGES = ("mujoco", "numpy", "cma")
"""Packages whose version can change a run's numbers: the physics, the arrays, the search."""


def check_resumable(path: str, header: RunHeader, allow_other_versions: bool = False,
                    budget: OptimizerConfig | None = None) -> str | None:
    """Raise ResumeMismatch, before the file is touched, if the run at `path` logged other
    genome entries or cost terms than this version of evogen-dist makes, or was started with
    other versions of PHYSICS_PACKAGES or logged another creature model than the one built
    now (unless allow_other_versions: then those two only warn).
    Returns why there is nothing to do when the run is finished and `budget` (the resumed
    config's) would not take it further, else None."""
    with open_run(path) as logged:
        old = logged.header
        finished = None if budget is None else _finished(logged, budget)
    changed = [f"{name} {old.versions.get(name, 'unknown')} -> {header.versions[name]}"
               for name in PHYSICS_PACKAGES
               if old.versions.get(name) != header.versions[name]]
    if changed and allow_other_versions:
        log.warning("resume: %s was started with other versions (%s): the continuation may "
                    "simulate other physics than the run so far (run.allow_other_versions)",
                    path, ", ".join(changed))
    elif changed:
        raise ResumeMismatch(
            f"resume: {path} was started with other versions ({', '.join(changed)}), whose "
            "physics or search may differ, so the continuation would not be the run it "
            "claims to be; install the logged versions, or pass run.allow_other_versions=true "
            "to continue anyway")
    if old.model_xml != header.model_xml:
        built = (f"resume: {path} logs another creature model than this evogen-dist builds from "
                 "its config (servos, pose or scenery built otherwise since the version that "
                 f"started it, {old.versions.get('evogen-dist', 'unknown')})")
        if not allow_other_versions:
            raise ResumeMismatch(f"{built}, so the continuation would not be the run it claims "
                                 "to be; continue it with that version, or pass "
                                 "run.allow_other_versions=true to continue anyway")
        log.warning("%s: the continuation simulates this version's model "
                    "(run.allow_other_versions)", built)
    for name, what in (("genome_names", "genome entries"), ("term_names", "cost terms")):
        before, now = tuple(getattr(old, name)), tuple(getattr(header, name))
        if before != now:
            shown = (f"({', '.join(before)}) where this one makes ({', '.join(now)})"
                     if name == "term_names" else f"{len(before)}, this one makes {len(now)}")
            raise ResumeMismatch(
                f"resume: {path} logs {what} {shown}; continue it with the evogen-dist that "
                f"started it (logged version: {old.versions.get('evogen-dist', 'unknown')})")
    return finished


def _finished(logged: Run, budget: OptimizerConfig) -> str | None:
    """Why a finished run would stop again at once under `budget`, or None if it goes on (a
    raised max_generations, max_evaluations or max_wall_time continues it)."""
    if logged.status != "finished":
        return None
    n = logged.n_generations
    reason = f"the run is finished ({logged.status_reason}, {n} generations)"
    if logged.status_reason.startswith("cma"):
        return reason  # CMA-ES stopped itself: replayed, it stops at the same generation
    elapsed = float(logged.elapsed_s[-1]) if n else 0.0
    goes_on = (n < budget.max_generations
               and (budget.max_evaluations is None
                    or n * logged.header.popsize < budget.max_evaluations)
               and (budget.max_wall_time is None or elapsed < budget.max_wall_time))
    return None if goes_on else reason


def check_replayed(asked: NDArray, logged: NDArray, generation: int, path: str) -> None:
    """Raise ResumeMismatch unless CMA-ES asked, on replay, for the logged population."""
    if not np.array_equal(asked, logged):
        raise ResumeMismatch(
            f"resume: generation {generation} of {path} differs from what CMA-ES asks for on "
            "replay (another numpy, BLAS or package version?); the run cannot be continued "
            "bitwise")


def _get(obj: Any, dotted: str) -> Any:
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


def resumed_config(cfg: Config, overrides: list[str]) -> Config:
    """The logged run's config, with the overrides a resume may change applied.

    Raises ConfigError when an override would change the problem being solved."""
    with open_run(cfg.resume) as logged:
        check_resumable_schema(logged)
        stored = from_yaml(logged.config_yaml)
    stored = replace(stored, resume=cfg.resume)
    for override in overrides:
        key = override.split("=", 1)[0].lstrip("+~")
        if key in RESUMABLE_CHANGES or key.startswith("hydra"):
            continue
        if key == "run.path" and os.path.abspath(cfg.run.path) == os.path.abspath(cfg.resume):
            continue
        try:
            new, old = _get(cfg, key), _get(stored, key)
        except AttributeError:
            continue
        if new != old:
            shown_new = getattr(new, "name", getattr(new, "mode", new))
            shown_old = getattr(old, "name", getattr(old, "mode", old))
            raise ConfigError(f"resume: {key}={shown_new} differs from the logged run's "
                              f"{shown_old!s}; a resumed run keeps its problem (start a new "
                              "run with another run.path instead)")
    for key in RESUMABLE_CHANGES[1:]:
        section, name = key.split(".")
        if any(o.split("=", 1)[0] == key for o in overrides):
            setattr(getattr(stored, section), name, _get(cfg, key))
    return stored
