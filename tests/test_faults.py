"""Faults of a real cluster, each against the real thing: a full disk (a 1 MiB tmpfs), a hung
rank (SIGSTOP of a real MPI rank), two jobs on one run file, and resuming a finished run.
Each ends with one line, nothing lost, and a resume that finishes bitwise like an
uninterrupted run."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import BIN, command, run_cli, uninterrupted_run, wait_for_generations
from evogen_dist.runlog import RunLogWriteError, lock_path, open_run

pytestmark = pytest.mark.integration  # real mpirun jobs, a real tmpfs

# per_joint, so that a 1 MiB disk fills up around generation 70 (before the prior's switch at
# 72); short episodes, so that the run takes seconds.
BUDGET = ["optimizer.popsize=24", "optimizer.max_generations=120", "sim.duration=0.3",
          "validation.candidates=0", "seed=5"]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted run: genomes and costs."""
    run = uninterrupted_run(tmp_path_factory, BUDGET)
    return run.genomes, run.costs


def assert_same_as(reference, path: Path) -> None:
    with open_run(path) as run:
        assert run.status == "finished"
        np.testing.assert_array_equal(run.genomes, reference[0])
        np.testing.assert_array_equal(run.costs, reference[1])


def one_error_line(proc: subprocess.CompletedProcess) -> str:
    assert "Traceback" not in proc.stdout + proc.stderr, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.startswith("evogen-dist:")]
    assert len(lines) == 1, proc.stderr
    return lines[0]


@pytest.fixture
def small_disk(tmp_path):
    """A 1 MiB tmpfs, mounted for the test (root only), unmounted after."""
    disk = tmp_path / "disk"
    disk.mkdir()
    mount = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(disk)],
                           capture_output=True, text=True)
    if mount.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({mount.stderr.strip()}): needs root")
    yield disk
    subprocess.run(["umount", "-l", str(disk)], check=False)


def test_a_full_disk_ends_the_job_in_one_line_and_resume_finishes_bitwise(small_disk, reference):
    path = small_disk / "run.h5"
    full = run_cli([*BUDGET, f"run.path={path}"], ranks=2)
    assert full.returncode == 75, full.stderr
    line = one_error_line(full)
    assert line.startswith(f"evogen-dist: error: {path}: cannot write (No space left on "
                           "device (errno 28)); its ")
    safe = int(line.split("its ")[1].split(" complete")[0])
    assert f"continue with: evogen-dist resume={path}" in line
    assert "Segmentation fault" not in full.stdout + full.stderr
    with open_run(path) as run:  # what the line promises is there
        assert 0 < run.n_generations == safe < 120
        np.testing.assert_array_equal(run.costs, reference[1][:safe])
    subprocess.run(["mount", "-o", "remount,size=64m", str(small_disk)], check=True)
    resumed = run_cli([f"resume={path}"], ranks=2)
    assert resumed.returncode == 0, resumed.stderr
    assert_same_as(reference, path)


def rank_pids(path: Path) -> dict[int, int]:
    """{MPI rank: pid} of the evogen-dist processes writing `path` (PMI_RANK of each)."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes().split(b"\0")
            environ = (entry / "environ").read_bytes().split(b"\0")
        except OSError:
            continue
        if any(b"evogen-dist" in part for part in cmdline[:2]) and \
                f"run.path={path}".encode() in cmdline:
            for variable in environ:
                if variable.startswith(b"PMI_RANK="):
                    found[int(variable.split(b"=")[1])] = int(entry.name)
    return found


def gone(pid: int, timeout: float = 30) -> bool:
    """Whether process `pid` ends (or is a zombie) within `timeout` s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            return True
        if state in ("Z", "X"):
            return True
        time.sleep(0.1)
    return False


def test_a_hung_rank_ends_the_job_naming_it_and_resume_finishes_bitwise(tmp_path, reference):
    path = tmp_path / "run.h5"
    proc = subprocess.Popen(command([*BUDGET, f"run.path={path}", "cluster.watchdog_floor=5"],
                                    ranks=2), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        wait_for_generations(path, 3, proc)
        worker = rank_pids(path)[1]
        os.kill(worker, signal.SIGSTOP)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 75, err
    line = one_error_line(subprocess.CompletedProcess([], 75, out, err))
    assert "rank 1 on host " in line and "has not answered for" in line
    assert "cluster.watchdog_floor 5 s" in line and f"resume={path}" in line
    assert int(line.split("has not answered for ")[1].split(" s")[0]) >= 5  # not sooner
    assert gone(worker), "the stopped rank outlived its job"
    with open_run(path) as run:
        assert run.state == "interrupted" and "rank 1" in run.status_reason
    resumed = run_cli([f"resume={path}"], ranks=2)
    assert resumed.returncode == 0, resumed.stderr
    assert_same_as(reference, path)


# Rank 1 stops itself between two populations, before it takes the second one's genomes:
# the master's send of (24, 52) float64 goes by rendezvous, and must not wait past its timeout.
STOPS_BEFORE_THE_GENOMES = textwrap.dedent("""
    import os, signal, sys
    import numpy as np
    from evogen_dist.cluster import Cluster, RankUnresponsive
    from evogen_dist.evaluate import Evaluation

    def evaluate(genomes):
        n = len(genomes)
        return Evaluation(costs=genomes[:, 0], terms=np.zeros((n, 2)), diverged=np.zeros(n, bool),
                          fell=np.zeros(n, bool), distance=np.zeros(n), eval_time_s=np.zeros(n))

    cluster = Cluster()
    genomes = np.random.default_rng(0).random((24, 52))
    for generation in range(2):
        if cluster.is_master:
            cluster.broadcast(("evaluate", generation))
            try:
                cluster.evaluate(evaluate, genomes, generation, 24, 52, 2, chunk=4, timeout=3)
            except RankUnresponsive as exc:  # into a file: MPI_Abort may cut mpirun's output
                with open(sys.argv[1], "w") as out:
                    out.write(f"unresponsive: {exc}")
                cluster.abort(75)
        else:
            cluster.broadcast()
            if generation == 1:
                os.kill(os.getpid(), signal.SIGSTOP)
            cluster.evaluate(evaluate, None, generation, 24, 52, 2, chunk=4)
""")


def run_script(path: Path, text: str, *args: str) -> subprocess.CompletedProcess:
    """Python `text`, written to `path`, under mpirun -n 2 with args; killed, all its ranks,
    if it has not ended within 120 s (a hang guard, not a timing)."""
    path.write_text(text)
    proc = subprocess.Popen([str(BIN / "mpirun"), "-n", "2", sys.executable, str(path), *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def test_a_rank_stopped_before_it_takes_the_genomes_is_named_within_the_timeout(tmp_path):
    said = tmp_path / "said.txt"
    proc = run_script(tmp_path / "stops.py", STOPS_BEFORE_THE_GENOMES, str(said))
    assert proc.returncode == 75, proc.stderr
    text = said.read_text()
    assert text.startswith("unresponsive: rank 1 on host ") and \
        "has not answered for 3 s" in text, text


# The real evogen-dist, but rank 1 stops itself when it is told the job ended, before it
# leaves: MPI_Finalize on rank 0 would wait for it for ever.
STOPS_AT_THE_END = textwrap.dedent("""
    import os, signal
    from mpi4py import MPI
    from evogen_dist import protocol
    from evogen_dist.cluster import Cluster

    if MPI.COMM_WORLD.Get_rank() == 1:
        leave = Cluster.leave

        def stop_then_leave(self, timeout=0.0):
            os.kill(os.getpid(), signal.SIGSTOP)
            return leave(self, timeout)

        Cluster.leave = stop_then_leave
    protocol.LEAVE_WITHIN_S = 3.0
    from evogen_dist.cli import main
    main()
""")


def test_a_rank_stopped_at_the_end_of_the_job_is_named_and_the_job_ends(tmp_path):
    path = tmp_path / "run.h5"
    proc = run_script(tmp_path / "stops_at_the_end.py", STOPS_AT_THE_END, *BUDGET[:4],
                      "optimizer.max_generations=3", f"run.path={path}")
    assert proc.returncode == 0, proc.stderr  # the job's own code: its run finished
    line = one_error_line(proc)
    assert line.startswith("evogen-dist: error: rank 1 on host ") and \
        line.endswith("did not leave the job within 3 s of its end; ending it"), line
    with open_run(path) as run:
        assert run.status == "finished" and run.n_generations == 3


def test_a_second_job_on_a_live_run_file_is_refused_whatever_overwrite_says(tmp_path):
    path = tmp_path / "run.h5"
    budget = [*BUDGET, "optimizer.max_generations=400"]
    first = subprocess.Popen(command([*budget, f"run.path={path}"], ranks=2),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for_generations(path, 2, first)
    writer = open_run(path).writer_pid
    for extra in ([], ["run.overwrite=true"]):
        second = run_cli([*BUDGET, f"run.path={path}", "seed=6", *extra], ranks=2, timeout=120)
        assert second.returncode == 2, second.stderr
        line = one_error_line(second)
        if extra:
            assert f"is being written by process {writer} on host " in line, line
        else:
            assert "exists" in line
    out, err = first.communicate(timeout=300)
    assert first.returncode == 0, err
    with open_run(path) as run:  # the first run's, whole
        assert run.status == "finished" and run.n_generations == 400
        assert "seed: 5" in run.config_yaml
    assert not lock_path(path).exists()


def test_a_writer_killed_by_sigkill_leaves_no_lock_that_blocks(tmp_path, reference):
    path = tmp_path / "run.h5"
    proc = subprocess.Popen(command([*BUDGET, f"run.path={path}"], ranks=2),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    wait_for_generations(path, 2, proc)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    assert lock_path(path).exists()  # left behind, but held by no one
    resumed = run_cli([f"resume={path}"], ranks=2)
    assert resumed.returncode == 0, resumed.stderr
    assert_same_as(reference, path)


def test_resume_of_a_finished_run_changes_nothing_unless_the_budget_grew(tmp_path):
    short = ["sharing=mirrored", "optimizer.popsize=6", "sim.duration=0.3", "seed=2"]
    path, longer = tmp_path / "run.h5", tmp_path / "longer.h5"
    assert run_cli([*short, "optimizer.max_generations=4", f"run.path={path}"]).returncode == 0
    before = path.read_bytes()
    again = run_cli([f"resume={path}"])
    assert again.returncode == 0, again.stderr
    assert "the run is finished (max_generations, 4 generations); nothing to do" in \
        again.stdout + again.stderr
    assert path.read_bytes() == before
    grown = run_cli([f"resume={path}", "optimizer.max_generations=7"], ranks=2)
    assert grown.returncode == 0, grown.stderr
    assert run_cli([*short, "optimizer.max_generations=7", f"run.path={longer}"]).returncode == 0
    with open_run(path) as run, open_run(longer) as fresh:
        assert run.status == "finished" and run.n_generations == 7
        np.testing.assert_array_equal(run.genomes, fresh.genomes)
        np.testing.assert_array_equal(run.costs, fresh.costs)
        assert run.gait == fresh.gait  # chosen again, over all 7 generations


@pytest.mark.parametrize("text, cause", [
    ("Unable to flush (file write failed: errno = 5, error message = 'x')",
     "Input/output error (errno 5)"),
    ("Unable to flush (file write failed: errno = 30, error message = 'x')",
     "Read-only file system (errno 30)"),
    ("Unable to flush (file write failed: errno = 122, error message = 'x')",
     "Disk quota exceeded (errno 122)"),
])
def test_every_write_failure_names_its_cause(text, cause):
    """The same path as the full disk above, for the failures a test cannot cause for real
    here (EIO, a file system gone read-only, a quota): h5py reports them all this way."""
    error = RunLogWriteError(Path("run.h5"), RuntimeError(text), 3)
    assert str(error) == f"run.h5: cannot write ({cause}); its 3 complete generation(s) are " \
                         "safe in it"
    assert RunLogWriteError(Path("r"), OSError(28, "x"), 0).cause == \
        "No space left on device (errno 28)"
