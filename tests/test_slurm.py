"""End-to-end on a real one-node SLURM (slurm/testbed): a sweep as a job array, its summary
naming the task that failed, and a run requeued by the pre-timeout signal that resumes and ends
bitwise like an uninterrupted run.

The session fixture starts the test cluster (slurm/testbed/up.sh) and stops it afterwards if it
was not running before. Without the Debian packages (slurm/testbed/install.sh) or root the tests
skip, except in CI (CI=true), where they fail. Every wait has a deadline; on a timeout the test
fails with squeue, scontrol and the jobs' logs.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from evogen_dist.runlog import open_run
from evogen_dist.sweep import expand, format_status, read_sweep, sweep_status
from evogen_dist.sweep import main as sweep_main

pytestmark = pytest.mark.integration  # real mpirun / SLURM / subprocess jobs

REPO = Path(__file__).resolve().parents[1]
TESTBED = REPO / "slurm" / "testbed"
STATE = Path(os.environ.get("EVOGEN_SLURM_DIR", "/tmp/evogen-slurm"))
BIN = Path(sys.executable).parent
IN_CI = os.environ.get("CI") == "true"

PROGRAM = "evogen-dist"
TINY = ["optimizer.popsize=4", "sim.duration=0.5"]
GRID = ["sharing=per_joint,mirrored", "seed=0,1", "optimizer.max_generations=3", *TINY]
# About 5 s of generations, so that the signal lands mid-run; also the sweep's last good task.
LONG = ["seed=7", "optimizer.max_generations=100", "optimizer.popsize=8", "sim.duration=1.0",
        "sim.early_stop=false"]
BAD = "no_such.key=1 seed=0"  # a sweep line that must fail alone, with a one-line error


def missing() -> str | None:
    """Why the test cluster cannot run here, or None."""
    path = f"{os.environ.get('PATH', '')}{os.pathsep}/usr/sbin{os.pathsep}/sbin"
    absent = [c for c in ("munged", "slurmctld", "slurmd", "sbatch")
              if not shutil.which(c, path=path)]
    if absent:
        return f"SLURM test cluster not installed ({', '.join(absent)} missing): run " \
               "slurm/testbed/install.sh as root"
    if os.geteuid() != 0:
        return "the SLURM test cluster (slurm/testbed/up.sh) needs root"
    return None


def alive(pidfile: Path) -> bool:
    try:
        os.kill(int(pidfile.read_text()), 0)
        return True
    except (OSError, ValueError):
        return False


@pytest.fixture(scope="session")
def slurm_env() -> dict[str, str]:
    """The environment for SLURM clients and jobs, with the test cluster up."""
    reason = missing()
    if reason:
        (pytest.fail if IN_CI else pytest.skip)(reason)
    was_up = alive(STATE / "run" / "slurmctld.pid")
    env = {**os.environ, "EVOGEN_SLURM_DIR": str(STATE),
           "SLURM_CONF": str(STATE / "etc" / "slurm.conf"),
           "PATH": f"{BIN}{os.pathsep}{os.environ['PATH']}", "EVOGEN_CMD": PROGRAM}
    up = subprocess.run(["bash", str(TESTBED / "up.sh")], env=env, capture_output=True,
                        text=True, timeout=90)
    if up.returncode:
        pytest.fail(f"slurm/testbed/up.sh failed:\n{up.stdout}\n{up.stderr}")
    yield env
    if not was_up:
        subprocess.run(["bash", str(TESTBED / "down.sh")], env=env, timeout=90)


def sh(env: dict[str, str], *cmd: str, cwd: Path | None = None, check: bool = True,
       timeout: float = 30) -> subprocess.CompletedProcess:
    result = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True,
                            timeout=timeout)
    if check and result.returncode:
        pytest.fail(f"{' '.join(cmd)}: exit {result.returncode}\n{result.stdout}{result.stderr}")
    return result


def sbatch(env: dict[str, str], cwd: Path, *args: str) -> str:
    return sh(env, "sbatch", "--parsable", *args, cwd=cwd).stdout.strip().split(";")[0]


def diagnostics(env: dict[str, str], job: str, logs: list[Path]) -> str:
    parts = [sh(env, "squeue", check=False).stdout,
             sh(env, "scontrol", "show", "job", job, check=False).stdout]
    for path in [*logs, STATE / "log" / "slurmctld.log"]:
        text = path.read_text(errors="replace") if path.exists() else "(none)\n"
        parts.append(f"--- {path}\n" + "\n".join(text.splitlines()[-30:]))
    return "\n".join(parts)


def wait_until(done, timeout: float, what: str, env: dict[str, str], job: str,
               logs: list[Path]) -> None:
    """Poll done() every 0.5 s; fail with the cluster's state after timeout seconds."""
    deadline = time.monotonic() + timeout
    while not done():
        if time.monotonic() > deadline:
            pytest.fail(f"{what}: not after {timeout:.0f} s\n{diagnostics(env, job, logs)}")
        time.sleep(0.5)


def job_gone(env: dict[str, str], job: str) -> bool:
    """True once no part of the job is pending, running or completing."""
    result = sh(env, "squeue", "-h", "-j", job, "-o", "%i %T", check=False)
    if result.returncode and "Invalid job id" not in result.stderr:
        pytest.fail(f"squeue failed: {result.stderr}")
    return not result.stdout.strip()


def job_field(env: dict[str, str], job: str, name: str) -> str:
    for word in sh(env, "scontrol", "show", "job", "-o", job).stdout.split():
        if word.startswith(f"{name}="):
            return word.split("=", 1)[1]
    return ""


def read_run(path: Path) -> tuple[str, int, np.ndarray]:
    """(status, generations, costs (G, P)) of a run file."""
    with open_run(path) as run:
        return run.status, run.n_generations, run.costs


def generations_done(path: Path) -> int:
    try:
        return read_run(path)[1]
    except Exception:  # not created yet, or caught mid-write
        return 0


@pytest.fixture(scope="module")
def jobs(slurm_env: dict[str, str], tmp_path_factory) -> dict[str, object]:
    """Submit the requeue job, then the sweep (its good tasks, LONG, and the BAD line)."""
    work = tmp_path_factory.mktemp("slurm")
    requeue = sbatch(slurm_env, work, "--job-name=requeue", str(REPO / "slurm/evogen.sbatch"),
                     *LONG)
    sweep = work / "sweep" / "sweep.txt"
    made = sh(slurm_env, "evogen-sweep", *GRID, "-o", str(sweep), cwd=work)
    with sweep.open("a") as f:
        f.write(f"# the last good task equals the requeue job\n{' '.join(LONG)}\n{BAD}\n")
    n_tasks = len(read_sweep(sweep))
    array = sbatch(slurm_env, work, f"--array=0-{n_tasks - 1}",
                   f"--output={sweep.parent}/task-%a.log", str(REPO / "slurm/sweep.sbatch"),
                   str(sweep))
    return {"work": work, "requeue": requeue, "array": array, "sweep": sweep.parent,
            "n_tasks": n_tasks, "submit": made.stdout}


def test_sweep_file_and_submit_command(jobs) -> None:
    assert f"--array=0-{jobs['n_tasks'] - 3}" in jobs["submit"]
    assert "slurm/sweep.sbatch" in jobs["submit"]


def test_requeued_run_resumes_bitwise(slurm_env, jobs) -> None:
    job, work = jobs["requeue"], jobs["work"]
    run, log = work / "runs" / f"slurm-{job}" / "run.h5", work / f"slurm-requeue-{job}.out"
    wait_until(lambda: generations_done(run) >= 1, 120, f"job {job}: a first generation",
               slurm_env, job, [log])
    sh(slurm_env, "scancel", "--signal=USR1", "--batch", job)
    wait_until(lambda: job_gone(slurm_env, job), 120, f"job {job} done", slurm_env, job, [log])
    text = log.read_text()
    assert "exit 75 (requeued)" in text, text
    assert job_field(slurm_env, job, "JobState") == "COMPLETED", text
    assert job_field(slurm_env, job, "Restarts") == "1", text
    status, n_gen, costs = read_run(run)
    assert (status, n_gen) == ("finished", 100), text
    wait_until(lambda: job_gone(slurm_env, jobs["array"]), 180, "sweep done", slurm_env,
               jobs["array"], [])
    reference = read_run(jobs["sweep"] / f"task-{jobs['n_tasks'] - 2}.h5")[2]
    assert np.array_equal(costs, reference)
    assert costs.tobytes() == reference.tobytes()


def test_sweep_runs_and_summary(slurm_env, jobs) -> None:
    sweep, n_tasks = jobs["sweep"], jobs["n_tasks"]
    logs = [sweep / f"task-{i}.log" for i in range(n_tasks)]
    wait_until(lambda: job_gone(slurm_env, jobs["array"]), 180, "sweep done", slurm_env,
               jobs["array"], logs)
    bad = n_tasks - 1
    for i in range(bad):
        status, n_gen, _ = read_run(sweep / f"task-{i}.h5")
        expected = 100 if i == bad - 1 else 3
        assert (status, n_gen) == ("finished", expected), logs[i].read_text()
        assert (sweep / f"task-{i}.overrides").read_text().strip()
    assert not (sweep / f"task-{bad}.h5").exists()
    errors = [line for line in logs[bad].read_text().splitlines()
              if "no_such" in line and not line.startswith("evogen.sbatch:")]
    assert len(errors) == 1, logs[bad].read_text()

    summary = sh(slurm_env, "evogen-sweep", "status", str(sweep), check=False)
    assert summary.returncode == 1, summary.stdout + summary.stderr
    assert f"{n_tasks - 1} finished, 1 failed" in summary.stdout
    failed = [line for line in summary.stdout.splitlines() if "failed" in line][1:]
    assert failed and failed[0].split()[:3] == ["task", str(bad), "failed"], summary.stdout
    assert "exit 2" in summary.stdout and "no_such" in summary.stdout


# Without SLURM: the sweep file and the summary's reading of logs.

def test_expand_is_the_cartesian_product_first_key_slowest() -> None:
    tasks = expand(["sharing=per_joint,mirrored", "seed=range(0,3)", "sim.duration=0.5"])
    assert len(tasks) == 6
    assert tasks[0] == ["sharing=per_joint", "seed=0", "sim.duration=0.5"]
    assert tasks[3] == ["sharing=mirrored", "seed=0", "sim.duration=0.5"]
    assert expand(["sim.extra_durations=[1,2]"]) == [["sim.extra_durations=[1,2]"]]


def test_sweep_file_round_trip_and_cli(tmp_path: Path, capsys) -> None:
    out = tmp_path / "s" / "sweep.txt"
    assert sweep_main(["seed=0,1,2", "sharing=per_joint,mirrored", "-o", str(out)]) == 0
    assert "--array=0-5" in capsys.readouterr().out
    assert len(read_sweep(out)) == 6
    assert sweep_main(["seed=0,1", "-o", str(out)]) == 2  # refuses to replace it
    out.write_text("# a comment\n\n  seed=1 '+note=\"a b\"'\nseed=2\n")
    assert read_sweep(out) == [["seed=1", '+note="a b"'], ["seed=2"]]
    assert sweep_main(["task", str(out), "0"]) == 0
    assert capsys.readouterr().out.split("\n")[:2] == [str(out.parent / "task-0.h5"), "seed=1"]
    assert (out.parent / "task-0.overrides").read_text() == "seed=1 '+note=\"a b\"'\n"
    assert sweep_main(["task", str(out), "2"]) == 2
    assert "expected 0..1" in capsys.readouterr().err
    assert sweep_main(["seed=interval(0,1)", "-o", str(tmp_path / "x.txt")]) == 2


def test_status_from_logs(tmp_path: Path) -> None:
    (tmp_path / "sweep.txt").write_text("seed=0\nseed=1\nbad=1\nseed=3\n")
    start = "evogen.sbatch: job 7 (restart 0) on vm: srun evogen-dist run.path=x"
    (tmp_path / "task-1.log").write_text(
        f"{start}\nevogen.sbatch: SIGUSR1, passing it to the ranks\n"
        "evogen.sbatch: job 8 exit 75 (requeued)\n")
    (tmp_path / "task-2.log").write_text(
        f"{start}\nevogen-dist: error: bad: unknown key\nsrun: error: vm: tasks 0-1: Exited "
        "with exit code 2\nevogen.sbatch: job 9 exit 2\n")
    (tmp_path / "task-3.log").write_text(f"{start}\n")
    states = sweep_status(tmp_path)
    assert [t.state for t in states] == ["pending", "interrupted", "failed", "running"]
    assert states[2].detail == "exit 2: evogen-dist: error: bad: unknown key"
    text = format_status(tmp_path, states)
    assert "4 tasks: 1 failed, 1 interrupted, 1 running, 1 pending" in text


def test_submitit_launcher_starts_an_n_rank_run(slurm_env, tmp_path: Path) -> None:
    """`evogen-dist -m hydra/launcher=evogen_submitit`: one SLURM job of 3 srun tasks, one
    MPI world across them, the same run bitwise as on one rank here. Skipped without the
    test extra (hydra-submitit-launcher)."""
    if importlib.util.find_spec("hydra_plugins.hydra_submitit_launcher") is None:
        pytest.skip("Hydra's submitit launcher is not installed: pip install -e '.[slurm]'")
    # 12 candidates, an equal share of 4 at most for each rank (workqueue.py)
    budget = ["optimizer.popsize=12", "sim.duration=0.5", "optimizer.max_generations=3",
              "seed=3", "validation.candidates=2"]
    local = tmp_path / "local.h5"
    here = sh(slurm_env, str(BIN / PROGRAM), *budget, f"run.path={local}", cwd=tmp_path,
              timeout=120)
    assert here.returncode == 0
    remote = tmp_path / "runs" / "quadruped-per_joint-seed3.h5"  # the default run.path
    submitted = sh(slurm_env, str(BIN / PROGRAM), "-m", "--config-dir", str(REPO / "slurm"),
                   "hydra/launcher=evogen_submitit", "hydra.launcher.tasks_per_node=3",
                   "hydra.launcher.timeout_min=5", *budget, cwd=tmp_path, timeout=240)
    assert submitted.returncode == 0
    logs = sorted(tmp_path.glob("multirun/*/*/.submitit/*/*_log.*"))
    assert remote.exists(), "\n".join(f"--- {p}\n{p.read_text()[-2000:]}" for p in logs)
    with open_run(remote) as run, open_run(local) as reference:
        assert run.status == "finished" and run.header.n_ranks == 3
        assert set(np.unique(run.rank)) <= {0, 1, 2} and len(np.unique(run.rank)) > 1
        np.testing.assert_array_equal(run.genomes, reference.genomes)
        np.testing.assert_array_equal(run.costs, reference.costs)
        assert run.gait == reference.gait
