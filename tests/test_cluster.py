"""The MPI cluster end to end: real `mpirun` jobs of the installed `evogen-dist`."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from conftest import BIN, TINY, command, run_cli
from evogen_dist.runlog import open_run

pytestmark = pytest.mark.integration  # real mpirun / SLURM / subprocess jobs


def costs_and_genomes(path):
    with open_run(path) as run:
        assert run.status == "finished" and run.gait is not None
        return run.genomes.copy(), run.costs.copy(), run.terms.copy(), run.gait


def test_same_run_on_one_two_and_three_ranks(workdir):
    results = {}
    for ranks in (None, 2, 3):
        path = workdir / f"n{ranks or 1}.h5"
        # 12 candidates, an equal share of 4 at most for each rank (workqueue.py)
        proc = run_cli([*TINY, "optimizer.popsize=12", "seed=0", f"run.path={path}"],
                       ranks=ranks)
        assert proc.returncode == 0, proc.stderr
        results[ranks] = costs_and_genomes(path)
    genomes, costs, terms, gait = results[None]
    assert genomes.shape == (3, 12, 40 + 12) and costs.shape == (3, 12)  # signals + gains
    assert np.all(np.isfinite(costs))
    for ranks in (2, 3):
        np.testing.assert_array_equal(results[ranks][0], genomes)
        np.testing.assert_array_equal(results[ranks][1], costs)
        np.testing.assert_array_equal(results[ranks][2], terms)
        assert results[ranks][3] == gait
    with open_run(workdir / "n3.h5") as run:
        assert sorted(set(run.rank.ravel().tolist())) == [0, 1, 2]


def test_the_validation_spread_over_ranks_chooses_the_same_gait(workdir):
    """No candidate keeps 100 body lengths/s, so all 6 are replayed (in waves of one per rank)
    and the fallback's ranking decides; the same at 1, 2 and 3 ranks."""
    gaits = {}
    for ranks in (None, 2, 3):
        path = workdir / f"v{ranks or 1}.h5"
        proc = run_cli([*TINY, "optimizer.popsize=12", "seed=3", "validation.candidates=6",
                        "validation.seconds=5", "validation.push_at=2",
                        "validation.min_speed_bl=100", f"run.path={path}"], ranks=ranks)
        assert proc.returncode == 0, proc.stderr
        gaits[ranks] = costs_and_genomes(path)[3]
    assert not gaits[None].validated and gaits[None].tried == 6
    assert gaits[2] == gaits[None] and gaits[3] == gaits[None]


def test_seeds_differ_and_seed_zero_is_deterministic(workdir):
    runs = []
    for name, seed in (("a", 0), ("b", 0), ("c", 1)):
        path = workdir / f"{name}.h5"
        assert run_cli([*TINY, "optimizer.max_generations=1", f"seed={seed}",
                        f"run.path={path}"]).returncode == 0
        runs.append(costs_and_genomes(path)[0])
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])


def test_threads_per_rank_give_the_same_run(workdir):
    paths = [workdir / "t1.h5", workdir / "t2.h5"]
    for threads, path in zip((1, 2), paths):
        proc = run_cli([*TINY, f"sim.threads={threads}", f"run.path={path}"], ranks=2)
        assert proc.returncode == 0, proc.stderr
    np.testing.assert_array_equal(costs_and_genomes(paths[0])[1], costs_and_genomes(paths[1])[1])


def test_progress_lines_and_summary(workdir):
    path = workdir / "p.h5"
    proc = run_cli([*TINY, f"run.path={path}"], ranks=2)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    for word in ("gen    0", "evals", "best", "median", "dist", "sigma", "evals/s", "elapsed",
                 "eta", f"evogen-analyze summary {path}", "best cost", "validating",
                 "gait: "):
        assert word in out, out
    assert out.count("gen ") >= 3
    assert proc.stderr.strip() == ""  # nothing stray from the other ranks


MEANWHILE = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    import numpy as np
    from evogen_dist.cluster import Cluster
    marker = Path(sys.argv[1])
    cluster = Cluster()
    items = np.arange(12.0).reshape(6, 2) if cluster.is_master else None

    def double(part):
        # A worker's chunk waits for the master's meanwhile() (at most 20 s), and gives
        # wrong rows without it: meanwhile must run while the workers evaluate.
        if not cluster.is_master:
            deadline = time.monotonic() + 20
            while not marker.exists() and time.monotonic() < deadline:
                time.sleep(0.01)
            if not marker.exists():
                return part * 0.0
        return part * 2.0

    def say(line):  # one write per line: the ranks share stdout
        sys.stdout.write(line + "\\n")
        sys.stdout.flush()

    def report(rows, calls):
        if cluster.is_master:
            say(f"rows equal: {np.array_equal(rows[0], items * 2.0)} calls: {calls}")

    calls = []
    rows = cluster.map_rows(double, items, 6, 2, 2, meanwhile=lambda: (calls.append("first"),
                                                                       marker.touch()))
    report(rows, calls)

    def failing():
        calls.append("failing")
        raise OSError(28, "injected by the test")

    try:
        cluster.map_rows(double, items, 6, 2, 2, meanwhile=failing)
        say(f"not raised on rank {cluster.rank}")
    except OSError as exc:
        say(f"raised: {exc}")
    report(cluster.map_rows(double, items, 6, 2, 2), calls)
""")


@pytest.mark.parametrize("ranks", [1, 2, 3])
def test_the_masters_meanwhile_runs_while_the_ranks_evaluate_and_raises_after(workdir, ranks):
    """Cluster.map_rows' meanwhile (the driver's logging of the last generation) runs once,
    while the workers evaluate; its exception comes once every rank has answered, and the
    next collective works."""
    script = workdir / "meanwhile.py"
    script.write_text(MEANWHILE)
    marker = workdir / f"marker{ranks}"
    proc = subprocess.run([str(BIN / "mpirun"), "-n", str(ranks), sys.executable, str(script),
                           str(marker)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines.count("rows equal: True calls: ['first']") == 1, proc.stdout
    assert lines.count("raised: [Errno 28] injected by the test") == 1, proc.stdout
    assert sum(line.startswith("not raised on rank") for line in lines) == ranks - 1  # workers
    assert lines.count("rows equal: True calls: ['first', 'failing']") == 1, proc.stdout


FAULT = textwrap.dedent("""
    import sys
    from mpi4py import MPI
    from evogen_dist import rollout
    rank = MPI.COMM_WORLD.Get_rank()
    failing_rank, target, nth = int(sys.argv.pop(1)), sys.argv.pop(1), int(sys.argv.pop(1))
    owner = rollout.EpisodeStream if target == "step" else rollout.Simulator
    real = getattr(owner, target)
    calls = []
    def failing(self, *args, **kwargs):
        calls.append(1)
        if rank == failing_rank and len(calls) == nth:
            raise FloatingPointError("injected by the test")
        return real(self, *args, **kwargs)
    setattr(owner, target, failing)
    from evogen_dist.cli import main
    main()
""")


@pytest.mark.parametrize("failing_rank, law", [(0, "open_loop"), (1, "open_loop"),
                                               (0, "reflex"), (1, "reflex")])
def test_exception_on_a_rank_ends_the_job_with_a_message(workdir, failing_rank, law):
    """A failure in an open-loop episode (Simulator.run, the 5th: the 2nd generation, 2nd
    candidate) or in a control tick of a rank's closed-loop stream (EpisodeStream.step, the
    30th: the first generation's episodes are 25 ticks long) names the rank, generation and
    candidate, and the run file keeps the generations before."""
    script = workdir / "fault.py"
    script.write_text(FAULT)
    path = workdir / "f.h5"
    started = time.monotonic()
    target = ("run", "5") if law == "open_loop" else ("step", "30")
    proc = subprocess.run(
        [str(BIN / "mpirun"), "-n", "2", sys.executable, str(script), str(failing_rank),
         *target, *TINY, "optimizer.max_generations=5", "sim.perturbations=0",
         f"feedback.law={law}", f"run.path={path}"],
        capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1, proc.stderr
    assert time.monotonic() - started < 60
    # Which candidates a rank evaluates follows the work (the queue), so its 5th is in any
    # generation, any of the 6 candidates; the message says which.
    found = re.search(rf"rank {failing_rank}: generation (\d+), candidate (\d+): "
                      "FloatingPointError: injected by the test", proc.stdout + proc.stderr)
    assert found, proc.stdout + proc.stderr
    generation, candidate = map(int, found.groups())
    assert 0 <= generation < 5 and 0 <= candidate < 6
    with open_run(path) as run:  # every generation before the failed one, and not it
        assert run.status == "failed" and run.n_generations == generation
        assert f"candidate {candidate}" in run.status_reason


def children(pid: int) -> list[int]:
    found = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True)
    return [int(p) for p in found.stdout.split()]


def test_kill_minus_nine_of_a_rank_ends_the_job(workdir):
    path = workdir / "k.h5"
    proc = subprocess.Popen(command(["optimizer.popsize=6", "optimizer.max_generations=200",
                                     "sim.duration=0.5", f"run.path={path}"], ranks=2),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if path.exists():
                with open_run(path) as run:
                    if run.n_generations >= 1:
                        break
            time.sleep(0.2)
        # mpirun -> hydra_pmi_proxy -> the ranks: kill the last-started rank of this job.
        proxies = children(proc.pid)
        ranks = [rank for proxy in proxies for rank in children(proxy)]
        assert len(ranks) == 2, (proxies, ranks)
        candidates = ranks
        os.kill(max(candidates), signal.SIGKILL)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode != 0


@pytest.mark.parametrize("override, key", [
    ("creature=dragon", "creature"),
    ("sharing=diagonal", "sharing"),
    ("optimizer.popsize=1", "optimizer.popsize"),
    ("optimizer.popsize=many", "optimizer.popsize"),
    ("sim.duration=-1", "sim.duration"),
    ("cost.w_fall=-3", "cost.w_fall"),
    ("creature.servo_frequency_ratio=-1", "creature.servo_frequency_ratio"),
    ("optimizer.popsiz=8", "popsiz"),
    ("+optimizer.max_generation=30", "did you mean optimizer.max_generations?"),
    ("optimizer.max_generation=30", "did you mean optimizer.max_generations?"),
    ("creature=mjcf creature.path=/nonexistent.xml creature.legs=[a,b]", "creature.legs"),
    ("run.path=/proc/forbidden/run.h5", "/proc/forbidden/run.h5"),
    ("creature=mjcf", "creature.path"),
    ("creature=mjcf creature.path=/nonexistent.xml", "/nonexistent.xml"),
    ("sharing.prior_fraction=1.5", "sharing.prior_fraction"),
    ("validation.candidates=-1", "validation.candidates"),
    ("validation.seconds=0", "validation.seconds"),
    ("validation.seed=1", "validation.seed"),  # sim.perturbation_seed's
    ("validation.steer_deg=270", "validation.steer_deg"),
    ("validation.steer_deg=90 validation.steer_at=60", "validation.steer_at"),
    ("cost.target_speed=1 cost.target_speed_bl=2", "cost.target_speed_bl"),
])
@pytest.mark.parametrize("ranks", [None, 2])
def test_bad_input_is_one_line_exit_two_and_no_rank_left(workdir, override, key, ranks):
    proc = run_cli([*override.split(), "optimizer.max_generations=1"], ranks=ranks, timeout=60)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("evogen-dist: error: ") and key in lines[0], lines[0]
    assert "Traceback" not in proc.stdout + proc.stderr


def test_existing_run_file_is_never_overwritten(workdir):
    path = workdir / "keep.h5"
    path.write_bytes(b"precious")
    proc = run_cli([*TINY, f"run.path={path}"])
    assert proc.returncode == 2 and "keep.h5" in proc.stderr
    assert path.read_bytes() == b"precious"


def test_hydra_help_cfg_and_multirun(workdir):
    help_ = run_cli(["--help"], timeout=60)
    assert help_.returncode == 0
    assert "creature: biped_ball, hexapod, mjcf, quadruped" in help_.stdout
    cfg = run_cli(["--cfg", "job", "creature=hexapod", "optimizer.popsize=8"], ranks=2,
                  timeout=60)
    assert cfg.returncode == 0, cfg.stderr
    assert "name: hexapod" in cfg.stdout and "popsize: 8" in cfg.stdout
    multi = run_cli(["-m", *TINY, "optimizer.max_generations=1", "seed=0,1",
                     f"run.path={workdir}/multi-${{seed}}.h5"], ranks=2)
    assert multi.returncode == 0, multi.stderr
    assert (workdir / "multi-0.h5").exists() and (workdir / "multi-1.h5").exists()
