"""Tests of the run log on real HDF5 files: round trip, live reading, kill -9, corrupt files.

Some tests run a writer or a reader in a subprocess; those import this module for the same
deterministic generations (`make_generation`, `make_best`), so every value can be checked
exactly.
"""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from evogen_dist import runlog
from evogen_dist.runlog import (
    SCHEMA,
    Best,
    Gait,
    Generation,
    Run,
    RunHeader,
    RunLogError,
    RunWriter,
    open_run,
)

P, D, K, J, NU, T = 6, 5, 3, 4, 3, 50  # popsize, genome, terms, joints, actuators, steps
TERMS = ("distance", "jump", "fall")


def make_header(**changes: object) -> RunHeader:
    fields = {
        "config_yaml": "seed: 0\noptimizer:\n  popsize: 6\n",
        "model_xml": "<mujoco model='crab'><worldbody/></mujoco>",
        "assets": {"meshes/leg.stl": bytes(range(256)) * 3, "empty.obj": b""},
        "genome_names": tuple(f"param{i}.joint{i % J}" for i in range(D)),
        "term_names": TERMS,
        "popsize": P,
        "joint_names": tuple(f"joint{j}" for j in range(J)),
        "actuator_joints": tuple(f"joint{j}" for j in range(NU)),
        "init_qpos": np.linspace(0.0, 1.0, 7 + J),
        "init_qvel": np.zeros(6 + J),
        "regulator": "atanh",
        "timestep": 0.002,
        "duration": T * 0.002,
        "n_ctrl_steps": T,
        "command": "evogen-dist creature=crab seed=0",
        "n_ranks": 3,
        "hosts": ("node1", "node2"),
        "versions": {"evogen-dist": "0.1.0", "h5py": h5py.__version__, "MPI": "MPICH 4.2"},
        "start_time": "2026-01-02T03:04:05+00:00",
    }
    return RunHeader(**{**fields, **changes})


def make_generation(g: int) -> Generation:
    rng = np.random.default_rng(g)
    return Generation(
        genomes=rng.random((P, D)),
        costs=rng.random(P),
        terms=rng.random((P, K)),
        diverged=rng.random(P) < 0.2,
        fell=rng.random(P) < 0.3,
        distance=rng.normal(size=P),
        eval_time_s=rng.random(P),
        rank=rng.integers(0, 3, P).astype(np.int32),
        mean=rng.random(D),
        sigma=float(rng.random()),
        wall_time_s=0.01 + float(rng.random()) * 0.01,
        elapsed_s=0.5 * g,
    )


def improves(g: int) -> bool:
    """Whether the best improves at generation g (the writers below pass a Best then)."""
    return g % 3 == 0


def make_best(g: int) -> Best:
    rng = np.random.default_rng(10_000 + g)
    return Best(
        generation=g,
        index=g % P,
        genome=rng.random(D),
        cost=1.0 / (g + 1),
        terms=rng.random(K),
        joint_params=rng.random((J, 5)),
        ctrl=rng.random((T, NU)),
    )


def expected_best(n_generations: int) -> Best | None:
    improved = [g for g in range(n_generations) if improves(g)]
    return make_best(improved[-1]) if improved else None


def write_run(path: Path, n_generations: int, *, finish: bool = True) -> None:
    with RunWriter.create(path, make_header(), overwrite=True) as writer:
        for g in range(n_generations):
            writer.append(make_generation(g), make_best(g) if improves(g) else None)
        if finish:
            writer.set_status("finished", "max_generations reached")


def assert_run_matches(run: Run, n_generations: int) -> None:
    """Every logged value of `run` is exactly what the deterministic writer wrote."""
    assert run.n_generations == n_generations
    for g in range(n_generations):
        expected, got = make_generation(g), run.generation(g)
        for name in expected.__dataclass_fields__:
            np.testing.assert_array_equal(getattr(got, name), getattr(expected, name), name)
    best = expected_best(n_generations)
    if best is None:
        assert run.best is None
    else:
        assert run.best is not None
        for name in best.__dataclass_fields__:
            np.testing.assert_array_equal(getattr(run.best, name), getattr(best, name), name)


# -- subprocess bodies ---------------------------------------------------------------------

SUBPROCESS = """
import importlib.util, sys
spec = importlib.util.spec_from_file_location("test_runlog", sys.argv[1])
module = importlib.util.module_from_spec(spec)
spec.loader.exec_module(module)
getattr(module, sys.argv[2])(*sys.argv[3:])
"""


def run_python(function: str, *args: object) -> subprocess.Popen[str]:
    command = [sys.executable, "-c", SUBPROCESS, __file__, function, *map(str, args)]
    return subprocess.Popen(command, stdout=subprocess.PIPE, text=True)


def writer_main(path: str, n_total: str, pause_s: str) -> None:
    """Create or resume `path`, then append up to n_total generations, reporting each."""
    print("start", flush=True)
    if Path(path).exists():
        writer, _ = RunWriter.resume(path)
    else:
        writer = RunWriter.create(path, make_header())
    print("ready", writer.n_generations, flush=True)
    with writer:
        for g in range(writer.n_generations, int(n_total)):
            writer.append(make_generation(g), make_best(g) if improves(g) else None)
            print("appended", g, flush=True)
            time.sleep(float(pause_s))
        writer.set_status("finished", "done")


def crash_mid_generation_main(path: str) -> None:
    """Append 3 generations, write the rows of a 4th but not its counter, and die."""
    writer = RunWriter.create(path, make_header())
    for g in range(3):
        writer.append(make_generation(g), make_best(g) if improves(g) else None)
    rows = runlog._checked_rows(make_generation(3), writer._header)
    rows["best_cost"] = np.float64(0.0)
    for name, value in rows.items():
        runlog._append_row(writer._rows[name], 3, value)
    writer._flush()
    os._exit(0)


def reader_main(path: str, timeout_s: str) -> None:
    """Poll `path` until it is finished, checking every snapshot; report each new one."""
    seen, inconsistent = [], 0
    deadline = time.monotonic() + float(timeout_s)
    run = open_run(path)
    while time.monotonic() < deadline:
        try:
            assert_run_matches(run, run.n_generations)
        except AssertionError:
            inconsistent += 1
        if not seen or seen[-1] != (run.n_generations, run.state):
            seen.append((run.n_generations, run.state))
            print("seen", run.n_generations, run.state, flush=True)
        if run.state == "finished":
            break
        time.sleep(0.005)
        run.refresh()
    print(json.dumps({"seen": seen, "inconsistent": inconsistent}), flush=True)


# -- round trip ----------------------------------------------------------------------------


def test_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "deep" / "dir" / "run.h5"  # the parent directories are created
    write_run(path, 7)
    with open_run(path) as run:
        assert_run_matches(run, 7)
        header, expected = run.header, make_header()
        for name in expected.__dataclass_fields__:
            np.testing.assert_array_equal(getattr(header, name), getattr(expected, name), name)
        assert header.assets == expected.assets
        assert run.schema == SCHEMA
        assert run.config_yaml == expected.config_yaml and run.model_xml == expected.model_xml
        np.testing.assert_array_equal(run.term("jump"), run.terms[:, :, 1])
        assert run.genomes.shape == (7, P, D) and run.rank.dtype == np.int32
        np.testing.assert_array_equal(
            run.best_cost, [make_best(g - g % 3).cost for g in range(7)])
        assert (run.status, run.status_reason, run.state) == (
            "finished", "max_generations reached", "finished")
        assert not run.is_live
        with pytest.raises(KeyError, match="no cost term"):
            run.term("speed")


def test_the_gait_is_recorded_and_a_resume_drops_it(tmp_path: Path) -> None:
    path = tmp_path / "run.h5"
    with RunWriter.create(path, make_header()) as writer:
        for g in range(3):
            writer.append(make_generation(g), make_best(g) if improves(g) else None)
        assert open_run(path).gait is None  # not chosen yet
        with pytest.raises(ValueError, match="generation 3, index 0 is not a logged"):
            writer.set_gait(Gait(3, 0, validated=True, tried=1))
        with pytest.raises(ValueError, match="index 6"):
            writer.set_gait(Gait(1, P, validated=True, tried=1))
        writer.set_gait(Gait(1, 4, validated=False, tried=16))
        writer.set_status("finished")
    assert open_run(path).gait == Gait(1, 4, validated=False, tried=16)
    writer, logged = RunWriter.resume(path)  # a resume chooses again when it finishes
    with writer:
        assert logged.gait == Gait(1, 4, validated=False, tried=16)
        assert open_run(path).gait is None
    with h5py.File(path, "a") as f:  # files from before the gait was recorded
        del f["gait"]
    assert open_run(path).gait is None and open_run(path).n_generations == 3


def test_interchange_names(tmp_path: Path) -> None:
    """The names other tools read, exactly as the issue fixes them."""
    path = tmp_path / "run.h5"
    write_run(path, 4)
    with h5py.File(path, "r") as f:
        assert f.attrs["schema"] == "evogen-dist/1"
        assert f.attrs["config"] == make_header().config_yaml
        assert f.attrs["model_xml"] == make_header().model_xml
        assert f["genomes"].shape == (4, P, D) and f["costs"].shape == (4, P)
        assert f["genome_names"].shape == (D,)
        best = f["best"]
        assert best["genome"].shape == (D,) and best["cost"].shape == ()
        assert best["joint_names"].shape == (J,) and best["joint_params"].shape == (J, 5)
        assert best["joint_params"].attrs["columns"] == "a, omega, theta, lambda, center"
        assert best.attrs["regulator"] == "atanh"
        assert best["ctrl"].shape == (T, NU)
        assert best["ctrl"].attrs["timestep"] == 0.002
        assert best["ctrl"].attrs["duration"] == T * 0.002
        assert best["actuator_joints"].shape == (NU,)
        assert best["init_qpos"].shape == (7 + J,) and best["init_qvel"].shape == (6 + J,)
        assert f["n_generations"][()] == 4
        assert f["distance"].attrs["units"] == "m"


def test_no_pickle_only_numbers_and_strings(tmp_path: Path) -> None:
    path = tmp_path / "run.h5"
    write_run(path, 4)
    kinds: set[str] = set()

    def check(dtype: np.dtype, where: str) -> None:
        is_string = h5py.check_string_dtype(dtype) is not None
        assert dtype.kind in "fiub" or is_string, f"{where} has dtype {dtype}"
        kinds.add("str" if is_string else dtype.kind)

    def visit(name: str, obj: h5py.HLObject) -> None:
        if isinstance(obj, h5py.Dataset):
            check(obj.dtype, name)
        for attr in obj.attrs:
            check(obj.attrs.get_id(attr).dtype, f"{name}@{attr}")

    with h5py.File(path, "r") as f:
        visit("/", f)
        f.visititems(visit)
    assert kinds == {"f", "i", "u", "b", "str"}


# -- live reading --------------------------------------------------------------------------


@pytest.mark.integration
def test_reader_in_another_process_sees_a_consistent_prefix(tmp_path: Path) -> None:
    path = tmp_path / "run.h5"
    with RunWriter.create(path, make_header()) as writer:
        reader = None
        for g in range(60):
            writer.append(make_generation(g), make_best(g) if improves(g) else None)
            if g + 1 in (5, 30):  # let the reader see the run at 5 and at 30 generations
                reader = reader or run_python("reader_main", path, 60)
                assert reader.stdout is not None
                for line in reader.stdout:
                    if line.split()[1:] == [str(g + 1), "live"]:
                        break
            time.sleep(0.005)
        writer.set_status("finished", "done")
    assert reader is not None
    result = json.loads(reader.communicate(timeout=60)[0].splitlines()[-1])
    seen = result["seen"]
    assert result["inconsistent"] == 0
    assert [5, "live"] in seen and [30, "live"] in seen and seen[-1] == [60, "finished"]
    assert [n for n, _ in seen] == sorted(n for n, _ in seen)


def test_in_process_reader_sees_a_live_run(tmp_path: Path) -> None:
    path = tmp_path / "run.h5"
    with RunWriter.create(path, make_header()) as writer:
        writer.append(make_generation(0), make_best(0))
        run = open_run(path)
        assert (run.n_generations, run.state, run.is_live) == (1, "live", True)
        writer.append(make_generation(1))
        run.refresh()
        assert_run_matches(run, 2)


@pytest.mark.integration
@pytest.mark.skipif(shutil.which("h5ls") is None, reason="h5ls (Debian hdf5-tools) not installed")
def test_h5ls_lists_a_live_file(tmp_path: Path) -> None:
    path = tmp_path / "run.h5"
    with RunWriter.create(path, make_header()) as writer:
        for g in range(3):
            writer.append(make_generation(g), make_best(g) if improves(g) else None)
        listing = subprocess.run(["h5ls", "-r", str(path)], capture_output=True, text=True,
                                 check=False)
        assert listing.returncode == 0, listing.stdout + listing.stderr
        assert f"Dataset {{3/Inf, {P}, {D}}}" in listing.stdout
        assert "/best/ctrl" in listing.stdout
        counter = subprocess.run(["h5ls", "-d", f"{path}/n_generations"], capture_output=True,
                                 text=True, check=False)
        assert counter.returncode == 0 and counter.stdout.split()[-1] == "3"
        writer.set_status("finished")
    finished = subprocess.run(["h5ls", "-r", str(path)], capture_output=True, check=False)
    assert finished.returncode == 0


# -- crashes and resume --------------------------------------------------------------------


@pytest.mark.integration
def test_kill9_at_random_moments_loses_nothing_complete(tmp_path: Path) -> None:
    """SIGKILL a writer 20 times at random moments (also mid-append, also mid-resume); after
    every kill the file must hold at least every generation whose append had returned,
    value for value, and the next writer resumes it."""
    path = tmp_path / "run.h5"
    rng = random.Random(20260102)
    committed = 0  # generations whose append returned before a kill
    kills_mid_generation = kills_before_ready = 0
    for _ in range(20):
        writer = run_python("writer_main", path, 1_000_000, 0.0)
        assert writer.stdout is not None and writer.stdout.readline().strip() == "start"
        time.sleep(rng.uniform(0.0, 0.25))
        writer.send_signal(signal.SIGKILL)
        lines = writer.communicate()[0].split("\n")[:-1]  # the kill may cut the last one short
        assert writer.returncode == -signal.SIGKILL
        ready = [int(line.split()[1]) for line in lines if line.startswith("ready")]
        assert all(n >= committed for n in ready), (ready, committed)
        kills_before_ready += not ready
        appended = [int(line.split()[1]) for line in lines if line.startswith("appended")]
        committed = max([committed, *(g + 1 for g in appended)])
        if not path.exists():
            assert committed == 0  # killed before the first file was complete
            continue
        run = open_run(path)
        assert run.n_generations >= committed
        assert_run_matches(run, run.n_generations)
        assert run.state == "interrupted" and not run.is_live
        with h5py.File(path, "r", swmr=True) as f:
            kills_mid_generation += f["genomes"].shape[0] > run.n_generations
    assert committed > 0
    writer_, run = RunWriter.resume(path)
    with writer_:
        assert run.n_generations >= committed
        g = run.n_generations
        writer_.append(make_generation(g), make_best(g) if improves(g) else None)
        writer_.set_status("finished")
    assert_run_matches(open_run(path), g + 1)
    print(f"\n20 kills: {kills_before_ready} while creating or resuming, "
          f"{kills_mid_generation} with a generation half-written; {g + 1} generations intact")


def test_resume_drops_the_unfinished_generation(tmp_path: Path) -> None:
    path = tmp_path / "run.h5"
    crashed = run_python("crash_mid_generation_main", path)
    crashed.communicate(timeout=30)
    with h5py.File(path, "r", swmr=True) as f:
        assert (f["genomes"].shape[0], f["n_generations"][()]) == (4, 3)
    run = open_run(path)
    assert_run_matches(run, 3)
    assert run.state == "interrupted"
    writer, resumed = RunWriter.resume(path)
    assert resumed.n_generations == 3 and writer.n_generations == 3
    with writer:
        with h5py.File(path, "r", swmr=True) as f:
            assert f["genomes"].shape[0] == 3
        writer.append(make_generation(3), make_best(3))
        writer.set_status("finished")
    assert_run_matches(open_run(path), 4)
    assert open_run(path).status_reason == ""  # cleared by set_status("finished")


def test_resume_of_a_cleanly_closed_run_continues_it(tmp_path: Path) -> None:
    path = tmp_path / "run.h5"
    write_run(path, 4, finish=False)
    assert open_run(path).state == "interrupted"
    writer, run = RunWriter.resume(path)
    assert run.status_reason == "closed before the run finished"
    with writer:
        assert open_run(path).status_reason.startswith("resumed; before: interrupted")
        for g in range(4, 6):
            writer.append(make_generation(g), make_best(g) if improves(g) else None)
        writer.set_status("finished")
    assert_run_matches(open_run(path), 6)


def test_resume_refuses_a_live_run(tmp_path: Path) -> None:
    path = tmp_path / "run.h5"
    with RunWriter.create(path, make_header()) as writer:
        writer.append(make_generation(0))
        with pytest.raises(RunLogError, match="is being written by process"):
            RunWriter.resume(path)


def test_writer_on_another_host_counts_as_gone_once_its_heartbeat_is_stale(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "run.h5"
    writer = run_python("writer_main", path, 1_000_000, 0.05)
    assert writer.stdout is not None
    for line in writer.stdout:
        if line.startswith("appended 2"):
            break
    monkeypatch.setattr(runlog.socket, "gethostname", lambda: "elsewhere")
    monkeypatch.setattr(runlog, "_STALE_AFTER_MIN_S", 1.0)
    # a file system that shares no locks between the hosts: the heartbeat is all there is
    monkeypatch.setattr(runlog, "_lock", lambda path: os.open(os.devnull, os.O_RDONLY))
    assert open_run(path).state == "live"  # judged by the heartbeat alone
    with pytest.raises(RunLogError, match="is being written on host"):
        RunWriter.resume(path)  # the heartbeat moves: a live writer
    writer.send_signal(signal.SIGKILL)
    writer.communicate()
    resumed, run = RunWriter.resume(path)  # waits until the heartbeat is stale
    resumed.close()
    assert run.n_generations >= 3


def test_a_torn_best_falls_back_to_the_previous_one(tmp_path: Path) -> None:
    path = tmp_path / "run.h5"
    write_run(path, 7)  # bests at generations 0, 3, 6
    with h5py.File(path, "r+") as f:
        f["best/ctrl"][0, 0] += 1.0  # as if killed while rewriting the best
    best = open_run(path).best
    assert best is not None and best.generation == 3
    np.testing.assert_array_equal(best.ctrl, make_best(3).ctrl)
    with h5py.File(path, "r+") as f:
        f["best_previous/genome"][0] += 1.0
    assert open_run(path).best is None


def test_a_file_left_flagged_by_a_crashed_writer_is_read_and_resumed(tmp_path: Path) -> None:
    """HDF5's consistency flags, set as a crashed SWMR writer leaves them."""
    path = tmp_path / "run.h5"
    write_run(path, 4, finish=False)
    fd = os.open(path, os.O_RDWR)
    superblock = bytearray(os.pread(fd, 48, 0))
    superblock[11] = 0b101  # write access | SWMR write access
    superblock[44:] = runlog._lookup3(bytes(superblock[:44])).to_bytes(4, "little")
    os.pwrite(fd, bytes(superblock), 0)
    os.close(fd)
    with pytest.raises(OSError, match="already open for write"):
        h5py.File(path, "r")
    assert_run_matches(open_run(path), 4)
    writer, _ = RunWriter.resume(path)
    writer.close()
    with h5py.File(path, "r") as f:  # the rewritten file has its flags clear
        assert f["n_generations"][()] == 4


# -- broken files --------------------------------------------------------------------------


@pytest.mark.parametrize("keep", [0.5, 0.9, -1])
def test_truncated_file(tmp_path: Path, keep: float) -> None:
    path = tmp_path / "run.h5"
    write_run(path, 5)
    size = path.stat().st_size
    os.truncate(path, size - 1 if keep == -1 else int(size * keep))
    for attempt in (open_run, RunWriter.resume):
        with pytest.raises(RunLogError, match="truncated or corrupt") as error:
            attempt(path)
        assert str(path) in str(error.value) and "\n" not in str(error.value)


@pytest.mark.parametrize("content", [b"", b"not hdf5 at all" * 100])
def test_not_an_hdf5_file(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "run.h5"
    path.write_bytes(content)
    for attempt in (open_run, RunWriter.resume):
        with pytest.raises(RunLogError, match="not an HDF5 file") as error:
            attempt(path)
        assert str(path) in str(error.value) and "\n" not in str(error.value)


def test_another_schema_version(tmp_path: Path) -> None:
    path = tmp_path / "run.h5"
    write_run(path, 2)
    with h5py.File(path, "r+") as f:
        f.attrs["schema"] = "evogen-dist/2"
    for attempt in (open_run, RunWriter.resume):
        with pytest.raises(RunLogError, match="schema 'evogen-dist/2'") as error:
            attempt(path)
        assert str(path) in str(error.value)


def test_another_hdf5_file(tmp_path: Path) -> None:
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f["x"] = 1
    with pytest.raises(RunLogError, match="not an evogen-dist run log"):
        open_run(path)
    with pytest.raises(RunLogError, match="no such file"):
        open_run(tmp_path / "missing.h5")


# -- never lose data -----------------------------------------------------------------------


def test_create_refuses_an_existing_file(tmp_path: Path) -> None:
    path = tmp_path / "run.h5"
    path.write_bytes(b"precious")
    with pytest.raises(RunLogError, match="exists; replace it with run.overwrite=true"):
        RunWriter.create(path, make_header())
    assert path.read_bytes() == b"precious"


def test_overwrite_replaces_only_once_the_new_file_is_complete(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "run.h5"
    path.write_bytes(b"precious")

    def fail(file: h5py.File, header: RunHeader) -> None:
        raise OSError(28, "No space left on device")

    with monkeypatch.context() as patch:
        patch.setattr(runlog, "_write_layout", fail)
        with pytest.raises(RunLogError, match="No space left on device"):
            RunWriter.create(path, make_header(), overwrite=True)
    assert path.read_bytes() == b"precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.h5"]  # no temporary left
    RunWriter.create(path, make_header(), overwrite=True).close()
    assert open_run(path).n_generations == 0


def test_unwritable_path_is_a_one_line_error(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_bytes(b"")
    with pytest.raises(RunLogError, match="cannot create its directory") as error:
        RunWriter.create(blocker / "run.h5", make_header())
    assert "\n" not in str(error.value)
    with pytest.raises(RunLogError, match="cannot create"):
        RunWriter.create(tmp_path, make_header(), overwrite=True)  # a directory


def test_wrong_shapes_are_refused_before_anything_is_written(tmp_path: Path) -> None:
    path = tmp_path / "run.h5"
    with RunWriter.create(path, make_header()) as writer:
        writer.append(make_generation(0), make_best(0))
        good = make_generation(1)
        with pytest.raises(ValueError, match=r"Generation\.costs has shape"):
            writer.append(Generation(**{**vars(good), "costs": np.zeros(P + 1)}))
        with pytest.raises(ValueError, match=r"Best\.ctrl has shape"):
            writer.append(good, Best(**{**vars(make_best(1)), "ctrl": np.zeros((T, NU + 1))}))
        assert writer.n_generations == 1
        writer.append(good)
    assert_run_matches(open_run(path), 2)
    with pytest.raises(ValueError, match="term_names must not be empty"):
        RunWriter.create(tmp_path / "other.h5", make_header(term_names=()))


# -- status --------------------------------------------------------------------------------


def test_an_exception_in_the_with_block_marks_the_run_interrupted(tmp_path: Path) -> None:
    path = tmp_path / "run.h5"
    with pytest.raises(KeyboardInterrupt), RunWriter.create(path, make_header()) as writer:
        writer.append(make_generation(0))
        raise KeyboardInterrupt
    run = open_run(path)
    assert (run.status, run.status_reason, run.state) == (
        "interrupted", "KeyboardInterrupt", "interrupted")
    with RunWriter.resume(path)[0] as writer:
        with pytest.raises(ValueError, match="status 'done'"):
            writer.set_status("done")
        writer.set_status("interrupted", "SIGTERM " + "é" * 2000)  # cut to 1 KiB of UTF-8
    reason = open_run(path).status_reason
    assert reason.startswith("SIGTERM é") and len(reason.encode()) <= 1024
