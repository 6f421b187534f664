"""Shared helpers of the benchmark scripts: configs, interleaved timing, machine info, results.

Every figure a benchmark reports is a ratio of two things measured side by side in the same
process run (repetitions interleaved A B A B ..., medians taken), never an absolute time
compared across runs: the machine is shared, and only a ratio survives its load.

A result file is bench/results/<name>.json:

    {"benchmark": name, "title": ..., "machine": {...}, "figures": [row, ...], "details": {...}}

with one row per reported figure: {"figure", "value", "unit", "goal", "met", "how"}; report.py
turns the rows of every file into the README table.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "bench" / "results"
BIN = Path(sys.executable).parent
# One BLAS/OpenMP thread per process, as evogen-dist itself sets (cli.py); the user's
# OPENBLAS_CORETYPE, if any, is passed through untouched.
SINGLE_THREAD = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
for _var, _value in SINGLE_THREAD.items():
    os.environ.setdefault(_var, _value)

PACKAGES = ("evogen-dist", "mujoco", "cma", "numpy", "mpi4py", "mpich", "h5py", "hydra-core")


def compose_config(*overrides: str):
    """The typed Config that `evogen-dist OVERRIDES` would run with (conf/ defaults), as in
    tests/conftest.py."""
    from hydra import compose, initialize_config_module

    from evogen_dist.config import register_configs, to_typed

    register_configs()
    with initialize_config_module("evogen_dist.conf", version_base="1.3"):
        return to_typed(compose("config", overrides=list(overrides)))


def evaluator(*overrides: str):
    """An Evaluator built exactly as a rank builds it, for the config of `overrides`."""
    from evogen_dist.creatures import build_creature
    from evogen_dist.evaluate import Evaluator

    cfg = compose_config(*overrides)
    return Evaluator(cfg, build_creature(cfg.creature, timestep=cfg.sim.timestep))


def interleave(cases: dict[str, Callable[[], Any]], *, reps: int, warmup: int = 1
               ) -> dict[str, dict[str, list[float]]]:
    """Time each case `reps` times, interleaved A B A B ..., after `warmup` untimed rounds.

    Returns name -> {"wall": seconds per rep, "cpu": this thread's CPU seconds per rep}. On a
    shared machine the wall time includes the time other tenants' processes held the core;
    the CPU time does not (it still includes the cache refills their switches cause)."""
    for _ in range(warmup):
        for fn in cases.values():
            fn()
    times: dict[str, dict[str, list[float]]] = {name: {"wall": [], "cpu": []} for name in cases}
    for _ in range(reps):
        for name, fn in cases.items():
            cpu, wall = time.thread_time(), time.perf_counter()
            fn()
            times[name]["wall"].append(time.perf_counter() - wall)
            times[name]["cpu"].append(time.thread_time() - cpu)
    return times


def involuntary_switches() -> int:
    """This process's involuntary context switches so far (Linux; 0 elsewhere): how often
    another process took the core from it."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("nonvoluntary_ctxt_switches"):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def median(values: Sequence[float]) -> float:
    return float(statistics.median(values))


def quartiles(values: Sequence[float]) -> tuple[float, float]:
    """(25th, 75th) percentile; both the value itself for fewer than two values."""
    if len(values) < 2:
        return float(values[0]), float(values[0])
    q = statistics.quantiles(values, n=4, method="inclusive")
    return float(q[0]), float(q[2])


def paired_ratio(numerator: Sequence[float], denominator: Sequence[float]) -> dict[str, float]:
    """Median and quartiles of the per-repetition ratios numerator[i] / denominator[i] (each
    pair measured back to back), and the ratio of the medians."""
    ratios = [n / d for n, d in zip(numerator, denominator, strict=True)]
    lo, hi = quartiles(ratios)
    return {"median": median(ratios), "q25": lo, "q75": hi, "n": len(ratios),
            "ratio_of_medians": median(numerator) / median(denominator)}


def load_average() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _version(package: str) -> str | None:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return None


def code_state() -> dict[str, Any]:
    """The commit measured, and which files of the package differ from it (the working tree
    is shared and changes under the benchmarks)."""
    def git(*args: str) -> str:
        try:
            return subprocess.run(["git", *args], cwd=REPO, capture_output=True, text=True,
                                  timeout=30).stdout.rstrip("\n")
        except (OSError, subprocess.SubprocessError):
            return ""
    changed = git("status", "--porcelain", "--", "evogen_dist", "conf", "analysis")
    return {"commit": git("rev-parse", "HEAD").strip() or None,
            "changed_since_commit": [line[3:] for line in changed.splitlines()]}


def machine_info() -> dict[str, Any]:
    """CPU, cores, load, OS, date and package versions of this process's machine."""
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    return {
        "cpu": _cpu_model(),
        "cores": os.cpu_count(),
        "usable_cores": usable,
        "machine": platform.machine(),
        "os": platform.platform(),
        "python": platform.python_version(),
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "load_average_at_start": load_average(),
        "openblas_coretype": os.environ.get("OPENBLAS_CORETYPE"),
        "packages": {p: _version(p) for p in PACKAGES},
        "code": code_state(),
    }


def figure(name: str, value: float | None, *, unit: str, how: str, goal: str | None = None,
           at_least: float | None = None, at_most: float | None = None) -> dict[str, Any]:
    """One row of the README table. A bound (at_least or at_most) is its goal, and whether
    value meets it; `goal` alone is a goal in words, not checked."""
    met = None
    if at_least is not None:
        goal, met = f">= {at_least}", value >= at_least
    elif at_most is not None:
        goal, met = f"<= {at_most}", value <= at_most
    return {"figure": name, "value": value, "unit": unit, "goal": goal, "met": met, "how": how}


def write_result(name: str, title: str, machine: dict[str, Any], figures: list[dict[str, Any]],
                 details: dict[str, Any]) -> Path:
    """bench/results/<name>.json; returns its path."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    machine = {**machine, "load_average_at_end": load_average()}
    payload = {"benchmark": name, "title": title, "machine": machine, "figures": figures,
               "details": details}
    path = RESULTS / f"{name}.json"
    path.write_text(json.dumps(payload, indent=2, default=_jsonable) + "\n")
    return path


def finish(name: str, title: str, machine: dict[str, Any], figures: list[dict[str, Any]],
           details: dict[str, Any]) -> None:
    """Every benchmark's last step: write its JSON, say where, print its figures last."""
    path = write_result(name, title, machine, figures, details)
    print(f"wrote {path}", file=sys.stderr)
    print_figures(figures)


def method(doc: str) -> str:
    """A benchmark module's docstring without its first and last paragraphs: how it measures."""
    return doc.split("\n\n", 1)[1].rsplit("\n\n", 1)[0]


def _jsonable(value: Any) -> Any:
    import numpy as np

    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def print_figures(figures: list[dict[str, Any]]) -> None:
    """The benchmark's figures, last thing on stdout."""
    for row in figures:
        if row["value"] is None:
            print(f"{row['figure']}: {row['how']}")
            continue
        value = f"{row['value']:.3g}"
        goal = f"  (goal {row['goal']}: {'met' if row['met'] else 'NOT met'})" \
            if row["goal"] and row["met"] is not None else ""
        print(f"{row['figure']}: {value} {row['unit']}{goal}")


# -- subprocesses -----------------------------------------------------------------------------

def mpirun(n: int, args: Sequence[str]) -> list[str]:
    """`mpirun -n n ARGS` with the venv's launcher (the mpich wheel)."""
    launcher = BIN / "mpirun"
    if not launcher.exists():
        found = shutil.which("mpirun")
        if found is None:
            raise FileNotFoundError("mpirun: not found next to the interpreter or on PATH")
        launcher = Path(found)
    return [str(launcher), "-n", str(n), *args]


def evogen_dist_command(n: int, overrides: Sequence[str]) -> list[str]:
    return mpirun(n, [str(BIN / "evogen-dist"), *overrides])


def run_timed(cmd: Sequence[str], *, cwd: Path, timeout: float = 900
              ) -> tuple[float, subprocess.CompletedProcess]:
    """Run cmd to completion; (wall seconds, completed process). Raises on a non-zero exit."""
    start = time.perf_counter()
    proc = subprocess.run(list(cmd), cwd=cwd, capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, **SINGLE_THREAD})
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: exit code {proc.returncode}\n"
                           f"{proc.stderr[-2000:]}")
    return wall, proc
