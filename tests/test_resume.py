"""Interrupt real `mpirun -n 2` runs (kill -9 of every rank, SIGTERM), resume, compare bitwise."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from conftest import command, run_cli, uninterrupted_run, wait_for_generations
from evogen_dist.runlog import open_run

pytestmark = pytest.mark.integration  # real mpirun / SLURM / subprocess jobs

BUDGET = ["optimizer.popsize=6", "optimizer.max_generations=8", "sim.duration=0.5", "seed=4"]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    run = uninterrupted_run(tmp_path_factory, BUDGET)
    return (run.genomes, run.costs, run.terms, run.best.genome, run.header.genome_names,
            run.gait)


def start(path, extra=()):
    return subprocess.Popen(command([*BUDGET, f"run.path={path}", *extra], ranks=2),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def killed_after(path, generations):
    """Start a run and kill -9 the launcher and every rank once it logged `generations`
    (0: about 1.5 s in, during start-up or the first generation)."""
    proc = start(path)
    if generations:
        wait_for_generations(path, generations, proc)
    else:
        time.sleep(1.5)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)


def resume_matches(reference, path, ranks):
    proc = run_cli([f"resume={path}"], ranks=ranks)
    assert proc.returncode == 0, proc.stderr
    assert_same_as(reference, path)


def assert_same_as(reference, path):
    with open_run(path) as run:
        assert run.status == "finished"
        np.testing.assert_array_equal(run.genomes, reference[0])
        np.testing.assert_array_equal(run.costs, reference[1])
        np.testing.assert_array_equal(run.terms, reference[2])
        np.testing.assert_array_equal(run.best.genome, reference[3])
        assert run.gait is not None and run.gait == reference[5]


def test_the_runs_here_cross_the_prior_switch(uninterrupted):
    """per_joint's default mirrored prior holds the deviations at zero for round(0.6 * 8) = 5
    generations and searches them after, so every resume below replays across that switch."""
    genomes, names = uninterrupted[0], uninterrupted[4]
    deviations = [i for i, name in enumerate(names) if name.endswith(".deviation")]
    assert len(deviations) == 27
    assert np.all(genomes[:5][..., deviations] == 0.5)
    assert np.all(genomes[5:][..., deviations] != 0.5)


@pytest.mark.parametrize("after_generations", [0, 1, 5])
def test_kill_minus_nine_of_every_rank_then_resume_is_bitwise_identical(
        tmp_path, uninterrupted, after_generations):
    path = tmp_path / "run.h5"
    killed_after(path, after_generations)
    if not path.exists():  # killed before the file was created: start again
        proc = run_cli([*BUDGET, f"run.path={path}"], ranks=2)
        assert proc.returncode == 0, proc.stderr
        assert_same_as(uninterrupted, path)
    else:
        resume_matches(uninterrupted, path, ranks=2)


def test_sigterm_stops_cleanly_with_code_75_and_resumes(tmp_path, uninterrupted):
    path = tmp_path / "run.h5"
    proc = start(path)
    wait_for_generations(path, 2, proc)
    os.kill(proc.pid, signal.SIGTERM)  # to mpirun, which forwards it to the ranks
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 75, err
    assert f"resume={path}" in out + err
    with open_run(path) as run:
        assert run.status == "interrupted" and run.n_generations < 8
    resume_matches(uninterrupted, path, ranks=3)  # another number of ranks is fine


def test_resume_refuses_a_changed_problem(tmp_path, uninterrupted):
    path = tmp_path / "run.h5"
    killed_after(path, 1)
    for override in ("creature=hexapod", "sharing=mirrored", "seed=5"):
        refused = run_cli([f"resume={path}", override], timeout=60)
        assert refused.returncode == 2
        assert "differs from the logged run" in refused.stderr and len(
            refused.stderr.strip().splitlines()) == 1
    # More generations: the prior's switch stays where the run started it (round(0.6 * 8) = 5,
    # not round(0.6 * 12) = 7), so the first 8 generations are the uninterrupted run's.
    more = run_cli([f"resume={path}", "optimizer.max_generations=12"], ranks=2)
    assert more.returncode == 0, more.stderr
    with open_run(path) as run:
        assert run.n_generations == 12
        np.testing.assert_array_equal(run.costs[:8], uninterrupted[1])


def test_resume_of_garbage_or_missing_file_is_one_line(tmp_path):
    garbage = tmp_path / "garbage.h5"
    garbage.write_bytes(b"not hdf5 at all" * 100)
    for path in (garbage, tmp_path / "missing.h5"):
        proc = run_cli([f"resume={path}"], timeout=60)
        assert proc.returncode == 2
        assert len(proc.stderr.strip().splitlines()) == 1 and str(path) in proc.stderr
    assert garbage.read_bytes() == b"not hdf5 at all" * 100


def test_resume_of_a_schema_1_file_is_refused_in_one_line_and_touches_nothing(tmp_path):
    old = tmp_path / "old.h5"
    shutil.copy(Path(__file__).parent / "data" / "schema1_quadruped.h5", old)
    before = old.read_bytes()
    proc = run_cli([f"resume={old}"], timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and f"{old}: schema 'evogen-dist/1' is read, not resumed" in lines[0]
    assert "evogen-analyze" in lines[0] and old.read_bytes() == before


def test_resume_of_a_run_with_other_cost_terms_is_one_line_and_touches_nothing(tmp_path):
    """A file whose cost terms are not this version's (as from an older evogen-dist, here
    made by renaming one) is refused before the resume rewrites anything."""
    path = tmp_path / "old.h5"
    proc = run_cli([*BUDGET, "optimizer.max_generations=1", f"run.path={path}"])
    assert proc.returncode == 0, proc.stderr
    with h5py.File(path, "a") as f:
        names = [n.decode() for n in f["term_names"][()]]
        f["term_names"][names.index("turn")] = b"spin"
    before = path.read_bytes()
    refused = run_cli([f"resume={path}", "optimizer.max_generations=2"], timeout=60)
    assert refused.returncode == 2, refused.stderr
    lines = refused.stderr.strip().splitlines()
    assert len(lines) == 1 and "cost terms" in lines[0] and "spin" in lines[0], lines
    assert "Traceback" not in refused.stdout + refused.stderr
    assert path.read_bytes() == before


def test_resume_of_a_run_whose_model_is_built_otherwise_now_is_refused_unless_insisted(
        tmp_path):
    """A run file whose logged model is not what this version builds from its config (as
    after a change of the servos, here made by editing the logged XML) is refused in one
    line before the file is touched; run.allow_other_versions=true continues it, warning."""
    path = tmp_path / "run.h5"
    proc = run_cli([*BUDGET, "optimizer.max_generations=1", f"run.path={path}"])
    assert proc.returncode == 0, proc.stderr
    with h5py.File(path, "a") as f:
        xml = f.attrs["model_xml"]
        edited = re.sub(r'forcerange="-([0-9.e+-]+) ', 'forcerange="-1 ', xml, count=1)
        assert edited != xml
        f.attrs["model_xml"] = edited
    before = path.read_bytes()
    refused = run_cli([f"resume={path}", "optimizer.max_generations=2"], timeout=60)
    assert refused.returncode == 2, refused.stderr
    lines = refused.stderr.strip().splitlines()
    assert len(lines) == 1 and "another creature model" in lines[0], lines
    assert "run.allow_other_versions=true" in lines[0] and "Traceback" not in refused.stderr
    assert path.read_bytes() == before
    insisted = run_cli([f"resume={path}", "optimizer.max_generations=2",
                        "run.allow_other_versions=true"])
    assert insisted.returncode == 0, insisted.stderr
    assert "simulates this version's model" in insisted.stdout + insisted.stderr
    with open_run(path) as run:
        assert run.n_generations == 2


def test_resume_under_other_physics_versions_is_refused_unless_insisted(tmp_path, uninterrupted):
    """A run started under another MuJoCo (here: its logged versions say 4.0.0 and numpy 1.0)
    is refused in one line naming both, before the file is touched; with
    run.allow_other_versions=true it continues, says so, and says where it continues from."""
    path = tmp_path / "run.h5"
    proc = start(path)
    wait_for_generations(path, 2, proc)
    os.killpg(proc.pid, signal.SIGTERM)  # a clean stop: a closed file, which h5py may edit
    proc.wait(timeout=60)
    with h5py.File(path, "a") as f:
        versions = json.loads(f.attrs["versions"])
        f.attrs["versions"] = json.dumps({**versions, "mujoco": "4.0.0", "numpy": "1.0"})
    before = path.read_bytes()
    refused = run_cli([f"resume={path}"], timeout=60)
    assert refused.returncode == 2, refused.stderr
    lines = refused.stderr.strip().splitlines()
    assert len(lines) == 1, lines
    assert f"mujoco 4.0.0 -> {versions['mujoco']}" in lines[0] and "numpy 1.0" in lines[0]
    assert "run.allow_other_versions=true" in lines[0]
    assert path.read_bytes() == before
    insisted = run_cli([f"resume={path}", "run.allow_other_versions=true"], ranks=2)
    assert insisted.returncode == 0, insisted.stderr
    said = insisted.stdout + insisted.stderr
    assert "may simulate other physics" in said
    with open_run(path) as run:
        n_logged = int(re.search(r"resuming .*: (\d+) generation\(s\) logged", said)[1])
        assert f"simulating from generation {n_logged} of 8" in said and n_logged >= 2
        # same machine, so the continuation is in fact the uninterrupted run
        np.testing.assert_array_equal(run.costs, uninterrupted[1])
