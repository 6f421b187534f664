"""`evogen-sweep`: grids of Hydra overrides as SLURM job arrays, one MPI run per array task.

    evogen-sweep sharing=per_joint,mirrored seed=range(0,5) -o sweeps/gait/sweep.txt
        writes the cartesian product to the sweep file, one line of overrides per array task,
        and prints the sbatch command that submits it (slurm/sweep.sbatch, --array=0-9);
        first it checks every line as evogen-dist would, and writes nothing if one is bad
    evogen-sweep status sweeps/gait
        which tasks finished, failed (and why), were interrupted, run or wait; exit 1 if any failed
    evogen-sweep task sweeps/gait/sweep.txt 3
        what array task 3 runs (for the job script): its run file, then one override per line

A sweep file is a plain text file: each line a shell-style list of overrides; blank lines and
lines starting with # are skipped; array index i is the i-th remaining line. Task i of a sweep
in folder DIR keeps its run in DIR/task-<i>.h5, its overrides in DIR/task-<i>.overrides and
its log in DIR/task-<i>.log.
"""

from __future__ import annotations

import argparse
import datetime
import itertools
import os
import re
import shlex
import sys
from dataclasses import dataclass
from pathlib import Path

SWEEP_FILE = "sweep.txt"
JOB_SCRIPT = Path(__file__).resolve().parent.parent / "slurm" / "sweep.sbatch"
# The job script's own lines in the log (slurm/evogen.sbatch).
START_LINE = re.compile(r"^evogen\.sbatch: job \S+ \(restart \d+\)")
EXIT_LINE = re.compile(r"^evogen\.sbatch: job \S+ exit (\d+)(?: \((.*)\))?$")
NOT_AN_ERROR = re.compile(r"^(srun:|slurmstepd|evogen\.sbatch: (job |SIG|the ranks))")
RESUMABLE = 75


class SweepError(ValueError):
    """A sweep file or a command-line grid is not usable; the message says why."""


def expand(overrides: list[str]) -> list[list[str]]:
    """Hydra-style overrides with sweeps (`k=a,b`, `k=range(0,5)`) -> their cartesian product.

    The first override varies slowest. Values keep Hydra's spelling (quotes, lists).
    """
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.core.override_parser.types import ValueType
    from hydra.errors import HydraException

    try:
        parsed = OverridesParser.create().parse_overrides(overrides)
    except HydraException as exc:
        raise SweepError(str(exc).splitlines()[0]) from exc
    axes: list[list[str]] = []
    for text, override in zip(overrides, parsed, strict=True):
        if not override.is_sweep_override():
            axes.append([text])
            continue
        if not override.is_discrete_sweep():
            raise SweepError(f"{text}: expected a list of values (a,b or range), got an interval")
        if override.value_type is ValueType.GLOB_CHOICE_SWEEP:
            raise SweepError(f"{text}: expected a list of values (a,b or range), got a glob")
        key = override.get_key_element()
        axes.append([f"{key}={value}" for value in override.sweep_string_iterator()])
    return [list(task) for task in itertools.product(*axes)]


def check_tasks(tasks: list[list[str]]) -> None:
    """Check each task's overrides as `evogen-dist` would (compose the config, convert and
    check it: cli.check_command_line); raise SweepError naming the first bad task and why."""
    from evogen_dist.cli import check_command_line

    for index, task in enumerate(tasks):
        try:
            check_command_line(task)
        except ValueError as exc:
            reason = " ".join(str(exc).split())
            raise SweepError(f"task {index} ({shlex.join(task)}): {reason}") from exc


def read_sweep(path: Path) -> list[list[str]]:
    """The tasks of a sweep file: one list of overrides per non-blank, non-comment line."""
    try:
        lines = path.read_text().splitlines()
    except OSError as exc:
        raise SweepError(f"sweep file {path}: {exc.strerror}") from exc
    tasks = []
    for number, line in enumerate(lines, 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        try:
            tasks.append(shlex.split(line))
        except ValueError as exc:
            raise SweepError(f"{path}:{number}: {exc}") from exc
    return tasks


def write_sweep(path: Path, tasks: list[list[str]], header: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [f"# {header}", "# one array task per line (index = line number among these lines)"]
    path.write_text("\n".join(lines + [shlex.join(task) for task in tasks]) + "\n")


def task_file(sweep_dir: Path, index: int, suffix: str) -> Path:
    return sweep_dir / f"task-{index}{suffix}"


def submit_command(sweep_file: Path, n_tasks: int) -> str:
    script = "slurm/sweep.sbatch"  # from the repository's top folder
    if JOB_SCRIPT.exists():
        script = os.path.relpath(JOB_SCRIPT)
        script = str(JOB_SCRIPT) if script.startswith("..") else script
    log = sweep_file.parent / "task-%a.log"
    return shlex.join(["sbatch", f"--array=0-{n_tasks - 1}", f"--output={log}", script,
                       str(sweep_file)])


@dataclass
class TaskState:
    index: int
    overrides: list[str]
    state: str  # finished | failed | interrupted | running | pending
    generations: int | None = None
    detail: str = ""


def read_run(path: Path) -> tuple[str, int]:
    """(state, generations done) of a run file; state is runlog's: live, finished or
    interrupted (stopped, or its writer is gone)."""
    from evogen_dist.runlog import open_run

    with open_run(path) as run:
        return run.state, run.n_generations


def log_outcome(log: Path) -> tuple[str, str]:
    """What the task's log says last: ("running", "") after a start line, ("exit N", note,
    or the last error line) after the job script's exit line, ("", "") with no log."""
    try:
        lines = log.read_text(errors="replace").splitlines()
    except OSError:
        return "", ""
    outcome, detail, last_error = "", "", ""
    for line in lines:
        if START_LINE.match(line):
            outcome, detail, last_error = "running", "", ""
        elif m := EXIT_LINE.match(line):
            outcome, detail = f"exit {m[1]}", m[2] or last_error
        elif line.strip() and not NOT_AN_ERROR.match(line):
            last_error = line.strip()
    return outcome, detail


def task_state(sweep_dir: Path, index: int, overrides: list[str]) -> TaskState:
    """A task's state from its run file and its log (see the module docstring for names)."""
    outcome, detail = log_outcome(task_file(sweep_dir, index, ".log"))
    run, generations = "", None
    if task_file(sweep_dir, index, ".h5").exists():
        try:
            run, generations = read_run(task_file(sweep_dir, index, ".h5"))
        except Exception as exc:  # being created, or broken: say so and go on
            run, detail = "unreadable", f"{type(exc).__name__}: {exc}"
    if run == "finished":
        state, detail = "finished", ""
    elif outcome == "running":  # unless killed without a word (scancel -9, a lost node)
        state = "interrupted" if run == "interrupted" else "running"
    elif outcome == f"exit {RESUMABLE}":
        state = "interrupted"  # waiting to be requeued, or cancelled: the detail says which
    elif outcome:
        state, detail = "failed", f"{outcome}: {detail}" if detail else outcome
    else:  # no log (submitted without the --output of `evogen-sweep`), or not started
        state = {"": "pending", "live": "running", "interrupted": "interrupted"}.get(run, "failed")
    return TaskState(index, overrides, state, generations, detail)


def sweep_status(path: Path) -> list[TaskState]:
    sweep_file = path / SWEEP_FILE if path.is_dir() else path
    tasks = read_sweep(sweep_file)
    return [task_state(sweep_file.parent, i, task) for i, task in enumerate(tasks)]


def format_status(where: Path, states: list[TaskState]) -> str:
    counts = {s: sum(t.state == s for t in states)
              for s in ("finished", "failed", "interrupted", "running", "pending")}
    head = ", ".join(f"{n} {s}" for s, n in counts.items() if n)
    lines = [f"{where}: {len(states)} tasks: {head}"]
    for t in states:
        gens = "-" if t.generations is None else str(t.generations)
        line = f"  task {t.index:<3} {t.state:<11} {gens:>5} gen  {shlex.join(t.overrides)}"
        lines.append(line + (f"\n      {t.detail}" if t.detail else ""))
    return "\n".join(lines)


def cmd_make(args: argparse.Namespace) -> int:
    tasks = expand(args.overrides)
    out = Path(args.output or f"sweeps/{datetime.datetime.now():%Y%m%d-%H%M%S}/{SWEEP_FILE}")
    if out.exists() and not args.force:
        raise SweepError(f"{out} exists (its tasks may have run); use another -o, or --force")
    check_tasks(tasks)
    write_sweep(out, tasks, shlex.join(["evogen-sweep", *args.overrides]))
    print(f"wrote {len(tasks)} tasks to {out}; submit with:")
    print(f"  {submit_command(out, len(tasks))}")
    return 0


def cmd_task(args: argparse.Namespace) -> int:
    sweep_file = Path(args.sweep_file)
    tasks = read_sweep(sweep_file)
    if not 0 <= args.index < len(tasks):
        raise SweepError(f"array task {args.index}: expected 0..{len(tasks) - 1} "
                         f"({len(tasks)} tasks in {sweep_file})")
    task_file(sweep_file.parent, args.index, ".overrides").write_text(
        shlex.join(tasks[args.index]) + "\n")
    print("\n".join([str(task_file(sweep_file.parent, args.index, ".h5")), *tasks[args.index]]))
    return 0


def cmd_status(args: argparse.Namespace) -> int:
    states = sweep_status(Path(args.sweep))
    print(format_status(Path(args.sweep), states))
    return 1 if any(t.state == "failed" for t in states) else 0


def parser(command: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=f"evogen-sweep {command}".strip(), description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    if command == "status":
        p.add_argument("sweep", help=f"sweep folder (with {SWEEP_FILE}) or sweep file")
        p.set_defaults(run=cmd_status)
    elif command == "task":
        p.add_argument("sweep_file")
        p.add_argument("index", type=int)
        p.set_defaults(run=cmd_task)
    else:
        p.add_argument("overrides", nargs="+", help="Hydra overrides; k=a,b or k=range(0,5) sweep")
        p.add_argument("-o", "--output", help=f"sweep file (default sweeps/<time>/{SWEEP_FILE})")
        p.add_argument("--force", action="store_true", help="replace an existing sweep file")
        p.set_defaults(run=cmd_make)
    return p


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    command = argv[0] if argv and argv[0] in ("status", "task") else ""
    args = parser(command).parse_args(argv[1:] if command else argv)
    try:
        return args.run(args)
    except SweepError as exc:
        print(f"evogen-sweep: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
