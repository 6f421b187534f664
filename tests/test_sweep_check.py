"""`evogen-sweep` checks every line of a grid as `evogen-dist` would before it writes the sweep
file: a bad line is one line on stderr naming the task and the key, exit 2, and no file written
(an existing one left byte for byte as it was). Runs the installed command, as a user would."""

from __future__ import annotations

import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from evogen_dist.sweep import expand, read_sweep, write_sweep

pytestmark = pytest.mark.integration  # real mpirun / SLURM / subprocess jobs

SWEEP = Path(sys.executable).parent / "evogen-sweep"
GOOD = ["creature=quadruped,hexapod", "seed=range(0,2)", "optimizer.popsize=8",
        "hydra.run.dir=x", "run.path='runs/a b-${seed}.h5'"]


def sweep(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(SWEEP), *args], capture_output=True, text=True, timeout=120)


def assert_one_line_error(done: subprocess.CompletedProcess, *names: str) -> None:
    """Exit 2 and a single `evogen-sweep: error:` line that contains every one of names."""
    assert done.returncode == 2, done.stdout + done.stderr
    lines = done.stderr.splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith("evogen-sweep: error: "), done.stderr
    assert "Traceback" not in done.stderr
    for name in names:
        assert name in lines[0], (name, lines[0])
    assert done.stdout == ""


BAD = [  # a grid, what the error line must name: the task, the key and what is allowed
    (["creatur=quadruped", "seed=0,1"],
     ["task 0 (creatur=quadruped seed=0)", "creatur: unknown key; did you mean creature?"]),
    (["optimizer.popsize=abc,24"], ["task 0", "optimizer.popsize=abc", "Integer"]),
    (["seed=0,1", "optimizer.popsize=24,abc"],
     ["task 1 (seed=0 optimizer.popsize=abc)", "optimizer.popsize=abc"]),
    (["creature=nope"], ["task 0", "creature/nope", "hexapod, mjcf, quadruped"]),
    (["sharing=per_joint,mirrored", "optimizer.popsize=1"],
     ["task 0", "optimizer.popsize: expected an integer >= 2, got 1"]),
]


@pytest.mark.parametrize("grid, names", BAD, ids=[" ".join(g) for g, _ in BAD])
def test_a_bad_line_writes_no_sweep_file(tmp_path: Path, grid: list[str],
                                         names: list[str]) -> None:
    out = tmp_path / "new" / "sweep.txt"
    assert_one_line_error(sweep(*grid, "-o", str(out)), *names)
    assert not out.parent.exists()


def test_a_bad_line_leaves_an_existing_sweep_file_alone(tmp_path: Path) -> None:
    out = tmp_path / "sweep.txt"
    out.write_bytes(b"# by hand\nseed=3 optimizer.popsize=16\n")
    before = out.read_bytes(), out.stat().st_mtime_ns
    assert_one_line_error(sweep("seed=0,1", "creatur=quadruped", "-o", str(out), "--force"),
                          "task 0", "did you mean creature?")
    assert (out.read_bytes(), out.stat().st_mtime_ns) == before


def test_a_good_grid_writes_the_same_sweep_file_as_before(tmp_path: Path) -> None:
    out = tmp_path / "s" / "sweep.txt"
    done = sweep(*GOOD, "-o", str(out))
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""
    assert done.stdout.startswith(f"wrote 4 tasks to {out}; submit with:")
    assert "--array=0-3" in done.stdout
    assert read_sweep(out) == expand(GOOD)
    reference = tmp_path / "reference.txt"
    write_sweep(reference, expand(GOOD), shlex.join(["evogen-sweep", *GOOD]))
    assert out.read_bytes() == reference.read_bytes()
