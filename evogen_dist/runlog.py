"""The run log: one HDF5 file per run, the record of the run and its checkpoint at once.

This is the only module that knows the file's layout (docs/runlog.md shows it). Rank 0 writes
the file with `RunWriter`, one generation at a time; `open_run` reads it, also while the run
goes on; `RunWriter.resume` continues it after any interruption, kill -9 included.

Crash safety rests on HDF5's SWMR mode, whose writer orders its writes so that the file on
disk is consistent at every instant, and on three rules of this module:
- a generation is complete once the `n_generations` counter, written and flushed after the
  generation's rows, counts it; rows past the counter are an unfinished generation;
- the best candidate, the only record rewritten in place, has two checksummed slots: the old
  best is copied to `best_previous` before `best` is overwritten, so a torn write of one slot
  leaves the other;
- after every flush the writer zeroes the superblock's consistency flags (what `h5clear -s`
  does), so that readers without SWMR support, such as h5ls, can open the file mid-run.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import re
import socket
import struct
import time
import zlib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Self

import h5py
import numpy as np
from numpy.typing import NDArray

SCHEMA = "evogen-dist/1"
STATUSES = ("running", "finished", "interrupted", "failed")
JOINT_PARAM_COLUMNS = ("a", "omega", "theta", "lambda", "center")
JOINT_PARAM_UNITS = ("rad", "rad/s", "rad", "-", "rad")

_LIBVER = ("v110", "v110")  # superblock v3, which SWMR needs; readable by HDF5 >= 1.10
_CHUNK_BYTES = 64 * 1024  # target chunk size of the per-generation datasets
_MAX_CHUNK_ROWS = 256
_STATUS_BYTES = 16
_REASON_BYTES = 1024  # fixed-size strings: rewritten in place, they never allocate space
_STALE_AFTER_MIN_S = 60.0  # a heartbeat older than this (or 10 generations) means no writer
_READ_ATTEMPTS = 5  # over ~0.3 s: a live file caught mid-flush settles well within that
_STRING = h5py.string_dtype()
_EXISTS = "exists; replace it with run.overwrite=true, or choose another run.path"


class RunLogError(ValueError):
    """A run log cannot be created, read or resumed; the message names the file and why."""


class RunLogWriteError(RunLogError):
    """Writing to a run log failed (a full disk, a quota, an I/O error, a file system gone
    read-only); the generations complete before it are safe in the file."""

    def __init__(self, path: Path, cause: BaseException, complete: int) -> None:
        self.path, self.complete = path, complete
        self.cause = _write_failure(cause)
        super().__init__(f"{path}: cannot write ({self.cause}); its {complete} complete "
                         f"generation(s) are safe in it")


@dataclass(frozen=True)
class RunHeader:
    """What is known when the run starts; stored once, at the file's creation."""

    config_yaml: str  # the resolved configuration
    model_xml: str  # the compiled creature model (MJCF)
    assets: dict[str, bytes]  # mesh and other files that model_xml names
    genome_names: tuple[str, ...]  # (D,)
    term_names: tuple[str, ...]  # (K,) cost terms
    popsize: int  # P, fixed for the whole run
    joint_names: tuple[str, ...]  # (J,)
    actuator_joints: tuple[str, ...]  # (nu,) the joint each actuator drives
    init_qpos: NDArray[np.float64]  # (nq,) start pose, MuJoCo qpos (m, rad, quaternion)
    init_qvel: NDArray[np.float64]  # (nv,) start velocity, MuJoCo qvel (m/s, rad/s)
    regulator: str  # impulse-shape regulator of the joint signals
    timestep: float  # s, physics step
    duration: float  # s, learning episode
    n_ctrl_steps: int  # T, physics steps of the learning episode
    command: str  # the command line
    n_ranks: int  # MPI ranks
    hosts: tuple[str, ...]  # host names of the ranks
    versions: dict[str, str]  # package -> version, the MPI library included
    start_time: str  # ISO 8601
    # The creature's legs as the run used them: (name, joint names hip to foot, side +1 left,
    # -1 right, 0 midline); None in files written before the legs were logged.
    legs: tuple[tuple[str, tuple[str, ...], int], ...] | None = None


@dataclass(frozen=True)
class Generation:
    """One complete generation: the population as evaluated, and CMA-ES after `tell`."""

    genomes: NDArray[np.float64]  # (P, D) genome space
    costs: NDArray[np.float64]  # (P,)
    terms: NDArray[np.float64]  # (P, K) cost terms, in RunHeader.term_names order
    diverged: NDArray[np.bool_]  # (P,) the simulation diverged
    fell: NDArray[np.bool_]  # (P,) the creature fell
    distance: NDArray[np.float64]  # (P,) m, forward displacement of the learning episode
    eval_time_s: NDArray[np.float64]  # (P,) s, evaluation time of each candidate
    rank: NDArray[np.int32]  # (P,) the MPI rank that evaluated each candidate
    mean: NDArray[np.float64]  # (D,) CMA-ES mean after tell
    sigma: float  # CMA-ES step size after tell
    wall_time_s: float  # s, this generation's wall time
    elapsed_s: float  # s since the run's start, summed over resumed sessions


@dataclass(frozen=True)
class Best:
    """The best candidate so far, with what replaying it needs."""

    generation: int  # the generation it was evaluated in
    index: int  # its index in that generation's population
    genome: NDArray[np.float64]  # (D,)
    cost: float
    terms: NDArray[np.float64]  # (K,)
    joint_params: NDArray[np.float64]  # (J, 5) columns JOINT_PARAM_COLUMNS, JOINT_PARAM_UNITS
    ctrl: NDArray[np.float64]  # (T, nu) actuator targets at every physics step, rad


@dataclass(frozen=True)
class Gait:
    """The candidate the run delivers, chosen once the run finished (evogen_dist/gait_choice.py)."""

    generation: int
    index: int  # in that generation's population
    validated: bool  # it passed the long validation episodes (else: the lowest cost)
    tried: int  # candidates replayed to choose it


_GENERATION_FIELDS = tuple(f.name for f in fields(Generation))
_BEST_FIELDS = tuple(f.name for f in fields(Best))
_ROW_NAMES = (*_GENERATION_FIELDS, "best_cost")  # datasets with one row per generation


def _row_layout(header: RunHeader) -> dict[str, tuple[type, tuple[int, ...], str]]:
    """Per-generation datasets: name -> (dtype, shape of one generation's row, units)."""
    p, d, k = header.popsize, len(header.genome_names), len(header.term_names)
    return {
        "genomes": (np.float64, (p, d), "-"),
        "costs": (np.float64, (p,), "-"),
        "terms": (np.float64, (p, k), "-"),
        "diverged": (np.bool_, (p,), "-"),
        "fell": (np.bool_, (p,), "-"),
        "distance": (np.float64, (p,), "m"),
        "eval_time_s": (np.float64, (p,), "s"),
        "rank": (np.int32, (p,), "-"),
        "mean": (np.float64, (d,), "-"),
        "sigma": (np.float64, (), "-"),
        "wall_time_s": (np.float64, (), "s"),
        "elapsed_s": (np.float64, (), "s"),
        "best_cost": (np.float64, (), "-"),  # best cost so far after each generation
    }


def _best_layout(header: RunHeader) -> dict[str, tuple[type, tuple[int, ...]]]:
    """Datasets of a best slot: name -> (dtype, shape)."""
    d, k, j = len(header.genome_names), len(header.term_names), len(header.joint_names)
    return {
        "generation": (np.int64, ()),
        "index": (np.int64, ()),
        "genome": (np.float64, (d,)),
        "cost": (np.float64, ()),
        "terms": (np.float64, (k,)),
        "joint_params": (np.float64, (j, len(JOINT_PARAM_COLUMNS))),
        "ctrl": (np.float64, (header.n_ctrl_steps, len(header.actuator_joints))),
    }


class RunWriter:
    """Appends generations to a run log; rank 0's only handle on the file.

    Make one with `create` or `resume`. Every method leaves the file flushed, and a generation
    is complete when `append` returns. Use it as a context manager, or call `close`.
    """

    def __init__(self, file: h5py.File, path: Path, header: RunHeader, n_generations: int,
                 best: Best | None, durable: bool, lock: int) -> None:
        self._file = file
        self._fd: int = file.id.get_vfd_handle()
        self.path = path
        self._header = header
        self._rows = {name: file[name] for name in _ROW_NAMES}
        self._slots = {slot: {name: file[slot][name] for name in (*_BEST_FIELDS, "checksum")}
                       for slot in ("best", "best_previous")}
        self._scalars = {name: file[name] for name in
                         ("n_generations", "heartbeat", "status", "status_reason", "gait")}
        self._n = n_generations
        self._best = best
        self._durable = durable
        self._status = "running"
        self._failed: BaseException | None = None  # a write failed: nothing more is written
        self._lock: int | None = lock  # the writer lock's fd (_lock), until close

    @classmethod
    def create(
        cls, path: str | os.PathLike[str], header: RunHeader, *, overwrite: bool = False,
        durable: bool = True,
    ) -> RunWriter:
        """Start the run log of a new run at `path`.

        An existing file is kept unless `overwrite`; even then it is replaced only once the new
        file is complete (built under a temporary name, then renamed). `durable` fsyncs at
        every commit, so that a lost node or power cut loses nothing complete either.
        """
        path = Path(path)
        if path.exists() and not overwrite:
            raise RunLogError(f"{path}: {_EXISTS}")
        _check_header(header)
        # under the lock: a live writer elsewhere that the lock cannot see
        return cls._build(path, header, None, replace=overwrite, durable=durable,
                          check=lambda: path.exists() and _refuse_a_live_run(path))

    @classmethod
    def resume(
        cls, path: str | os.PathLike[str], *, durable: bool = True
    ) -> tuple[RunWriter, Run]:
        """Continue the run log at `path` after any interruption.

        Returns the writer and a reader view of the complete generations, from which the caller
        rebuilds CMA-ES. An unfinished generation is dropped. The file is rewritten under a
        temporary name with the complete generations and renamed over the old one, so the old
        file stays whole until the new one is. Refuses a file whose writer is still alive.
        """
        path = Path(path)
        run = open_run(path)
        return cls._build(path, run.header, run, replace=True, durable=durable,
                          check=lambda: _wait_for_writer_exit(run)), run

    @classmethod
    def _build(
        cls, path: Path, header: RunHeader, previous: Run | None, *, replace: bool,
        durable: bool, check: Callable[[], object],
    ) -> RunWriter:
        """Take the writer lock, run `check` (raises to refuse), and write the file under a
        temporary name; the lock stays with the writer, or is released on any failure."""
        lock = _lock(path)
        try:
            check()
            return cls._write_new(path, header, previous, replace=replace, durable=durable,
                                  lock=lock)
        except BaseException:
            _unlock(path, lock)
            raise

    @classmethod
    def _write_new(
        cls, path: Path, header: RunHeader, previous: Run | None, *, replace: bool,
        durable: bool, lock: int,
    ) -> RunWriter:
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        try:
            file = h5py.File(tmp, "w", libver=_LIBVER, locking="best-effort")
        except OSError as e:
            raise RunLogError(f"{path}: cannot create: {_one_line(e)}") from None
        try:
            _write_layout(file, header)
            n, best = (0, None) if previous is None else _copy_run(file, previous)
            file.swmr_mode = True
            writer = cls(file, path, header, n, best, durable, lock)
            writer._flush()
            if replace:
                os.replace(tmp, path)
            else:
                os.link(tmp, path)  # unlike a rename, fails if the path appeared meanwhile
                os.unlink(tmp)
            _fsync_directory(path.parent)
        except BaseException as e:
            tmp.unlink(missing_ok=True)
            try:
                file.close()
            except (OSError, RuntimeError):
                pass  # the write that failed fails again: the file is gone already
            if isinstance(e, FileExistsError):
                raise RunLogError(f"{path}: {_EXISTS}") from None
            if isinstance(e, (OSError, RuntimeError)):
                raise RunLogError(f"{path}: cannot create: {_write_failure(e)}") from None
            raise
        return writer

    @property
    def n_generations(self) -> int:
        """Complete generations in the file."""
        return self._n

    @property
    def best(self) -> Best | None:
        """The best candidate logged so far."""
        return self._best

    def append(self, generation: Generation, best: Best | None = None) -> None:
        """Log the next generation, with `best` when it improved; complete once this returns."""
        g = self._n
        rows = _checked_rows(generation, self._header)
        best_values = None if best is None else _checked_best(best, self._header, g)
        current = best if best is not None else self._best
        rows["best_cost"] = np.float64(np.nan if current is None else current.cost)
        with self._writing():
            if best_values is not None:
                if self._best is not None:  # keep the old best whole while `best` is rewritten
                    _write_slot(self._slots["best_previous"], _best_values(self._best))
                    self._flush()
                _write_slot(self._slots["best"], best_values)
            for name, value in rows.items():
                _append_row(self._rows[name], g, value)
            self._flush()
            _write(self._scalars["n_generations"], np.int64(g + 1))  # the commit
            _write(self._scalars["heartbeat"], np.float64(time.time()))
            self._flush()
        self._n, self._best = g + 1, current

    def set_gait(self, gait: Gait) -> None:
        """Record the run's gait, a candidate of a complete generation."""
        if not (0 <= gait.generation < self._n and 0 <= gait.index < self._header.popsize):
            raise ValueError(f"gait: generation {gait.generation}, index {gait.index} is not "
                             f"a logged candidate ({self._n} generations of "
                             f"{self._header.popsize})")
        with self._writing():
            _write(self._scalars["gait"], np.array(
                [gait.generation, gait.index, gait.validated, gait.tried], np.int64))
            self._flush()

    def set_status(self, status: str, reason: str = "") -> None:
        """Record "running", "finished", "interrupted" (resumable) or "failed" (an evaluation
        raised), with a reason (<= 1 KiB of UTF-8)."""
        if status not in STATUSES:
            raise ValueError(f"status {status!r} is not one of {STATUSES}")
        with self._writing():
            _write(self._scalars["status_reason"], _fixed_string(reason, _REASON_BYTES))
            _write(self._scalars["status"], _fixed_string(status, _STATUS_BYTES))
            _write(self._scalars["heartbeat"], np.float64(time.time()))
            self._flush()
        self._status = status

    def close(self) -> None:
        """Close the file; a run not marked finished is marked interrupted. After a failed
        write the file is left as it is on disk (its complete generations are safe): HDF5
        would only fail again, flushing, so the handle is kept until the process exits."""
        if self._failed or not self._file:
            return
        try:
            if self._status == "running":
                self.set_status("interrupted", "closed before the run finished")
            with self._writing():
                self._file.close()  # writes the final superblock, consistency flags cleared
                if self._durable:
                    fd = os.open(self.path, os.O_RDONLY)
                    try:
                        os.fsync(fd)
                    finally:
                        os.close(fd)
        finally:
            if self._lock is not None:
                _unlock(self.path, self._lock)
                self._lock = None

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: object) -> None:
        if exc_type is not None and self._status == "running" and not self._failed:
            self.set_status("interrupted", f"{exc_type.__name__}: {exc}".removesuffix(": "))
        self.close()

    @contextmanager
    def _writing(self) -> Iterator[None]:
        """Around every write: a failure of the file system (ENOSPC, EDQUOT, EIO, EROFS, ...,
        raised by h5py as OSError or RuntimeError) becomes RunLogWriteError, and the writer
        writes nothing more."""
        if self._failed:
            raise RunLogError(f"{self.path}: a write failed before; nothing more is written")
        try:
            yield
        except (OSError, RuntimeError) as e:
            self._failed = e  # kept, with the h5py objects its frames hold: freed, they fail
            raise RunLogWriteError(self.path, e, self._n) from None  # again, noisily

    def _flush(self) -> None:
        """Make everything written visible to readers (and durable, if asked)."""
        self._file.flush()
        _clear_consistency_flags(self._fd, self.path)
        if self._durable:
            os.fsync(self._fd)


def open_run(path: str | os.PathLike[str]) -> Run:
    """Read the run log at `path`; safe while a writer appends to it."""
    return Run(Path(path))


class Run:
    """A snapshot of a run log's complete generations, as numpy arrays.

    Arrays have the generation axis first (G = n_generations); `refresh` re-reads a live file.
    No file handle is held between reads, so a reader never holds up the writer.
    """

    header: RunHeader
    schema: str
    n_generations: int
    genomes: NDArray[np.float64]  # (G, P, D)
    costs: NDArray[np.float64]  # (G, P)
    terms: NDArray[np.float64]  # (G, P, K)
    diverged: NDArray[np.bool_]  # (G, P)
    fell: NDArray[np.bool_]  # (G, P)
    distance: NDArray[np.float64]  # (G, P) m
    eval_time_s: NDArray[np.float64]  # (G, P) s
    rank: NDArray[np.int32]  # (G, P)
    mean: NDArray[np.float64]  # (G, D)
    sigma: NDArray[np.float64]  # (G,)
    wall_time_s: NDArray[np.float64]  # (G,) s
    elapsed_s: NDArray[np.float64]  # (G,) s
    best_cost: NDArray[np.float64]  # (G,) best cost so far after each generation
    best: Best | None
    gait: Gait | None  # chosen when the run finished; None before (or a resume drops it)
    status: str  # as stored: "running", "finished", "interrupted" or "failed"
    status_reason: str
    heartbeat: float  # s since the Unix epoch: the writer's last commit or status change
    writer_host: str
    writer_pid: int
    _writer_start_ticks: int  # the writer process's start time, -1 if unknown

    def __init__(self, path: Path) -> None:
        self.path = path
        self.refresh()

    def refresh(self) -> None:
        """Re-read the file: a live run may have logged more generations."""
        for attempt in range(_READ_ATTEMPTS):
            try:
                snapshot = _read_file(self.path)
                break
            except _Unsettled as e:  # a file being flushed can look torn for an instant
                if attempt == _READ_ATTEMPTS - 1:
                    raise RunLogError(f"{self.path}: {e}") from None
                time.sleep(0.02 * 2**attempt)
        vars(self).update(snapshot)

    @property
    def config_yaml(self) -> str:
        return self.header.config_yaml

    @property
    def model_xml(self) -> str:
        return self.header.model_xml

    def term(self, name: str) -> NDArray[np.float64]:
        """(G, P) one cost term of every candidate."""
        if name not in self.header.term_names:
            raise KeyError(f"{self.path}: no cost term {name!r}; terms: {self.header.term_names}")
        return self.terms[:, :, self.header.term_names.index(name)]

    def generation(self, g: int) -> Generation:
        """Generation `g` as it was appended."""
        if not -self.n_generations <= g < self.n_generations:
            raise IndexError(f"{self.path}: generation {g} of {self.n_generations}")
        return Generation(**{name: getattr(self, name)[g] for name in _GENERATION_FIELDS})

    @property
    def stale_after_s(self) -> float:
        """s without a heartbeat after which a writer on another host counts as gone."""
        longest = float(self.wall_time_s.max()) if self.n_generations else 0.0
        return max(_STALE_AFTER_MIN_S, 10.0 * longest)

    @property
    def is_live(self) -> bool:
        """Whether a writer is still at work: status "running" and the writer alive.

        On the writer's host the writer's process is looked up (Linux /proc); from another host
        the heartbeat must be younger than `stale_after_s`.
        """
        if self.status != "running":
            return False
        if self.writer_host == socket.gethostname() and self._writer_start_ticks >= 0:
            return _process_start_ticks(self.writer_pid) == self._writer_start_ticks
        return time.time() - self.heartbeat < self.stale_after_s

    @property
    def state(self) -> str:
        """What the run is: "live", "finished", "failed" or "interrupted" (also when its writer
        died)."""
        if self.is_live:
            return "live"
        return "interrupted" if self.status == "running" else self.status

    def close(self) -> None:
        """Nothing to release (no file is held open); here for the context-manager protocol."""

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# -- writing ---------------------------------------------------------------------------------


def _check_header(header: RunHeader) -> None:
    for name, size in (("popsize", header.popsize), ("genome_names", len(header.genome_names)),
                       ("term_names", len(header.term_names))):
        if size < 1:
            raise ValueError(f"RunHeader.{name} must not be empty (got {size})")


def _write_layout(file: h5py.File, header: RunHeader) -> None:
    """Create every group, dataset and attribute: SWMR allows no new ones later."""
    pid = os.getpid()
    start_ticks = _process_start_ticks(pid)
    file.attrs.update({
        "schema": SCHEMA,
        "config": header.config_yaml,
        "model_xml": header.model_xml,
        "versions": json.dumps(header.versions, sort_keys=True),
        "command": header.command,
        "n_ranks": header.n_ranks,
        "hosts": np.array(header.hosts, dtype=_STRING),
        "start_time": header.start_time,
        "writer_host": socket.gethostname(),
        "writer_pid": pid,
        "writer_start_ticks": -1 if start_ticks is None else start_ticks,
    })
    if header.legs is not None:
        file.attrs["legs"] = json.dumps([[name, list(joints), side]
                                         for name, joints, side in header.legs])
    assets = file.create_group("assets")
    for i, (name, data) in enumerate(sorted(header.assets.items())):
        asset = assets.create_dataset(f"{i:03d}", data=np.frombuffer(data, np.uint8))
        asset.attrs["filename"] = name
    file.create_dataset("genome_names", data=np.array(header.genome_names, dtype=_STRING))
    file.create_dataset("term_names", data=np.array(header.term_names, dtype=_STRING))
    for name, (dtype, row, units) in _row_layout(header).items():
        row_bytes = np.dtype(dtype).itemsize * int(np.prod(row))
        rows = min(_MAX_CHUNK_ROWS, max(1, _CHUNK_BYTES // row_bytes))
        dataset = file.create_dataset(
            name, shape=(0, *row), maxshape=(None, *row), chunks=(rows, *row), dtype=dtype)
        dataset.attrs["units"] = units
    file.create_dataset("n_generations", data=np.int64(0))
    file.create_dataset("heartbeat", data=np.float64(time.time())).attrs["units"] = (
        "s since the Unix epoch")
    file.create_dataset("status", data=_fixed_string("running", _STATUS_BYTES))
    file.create_dataset("status_reason", data=b"",
                        dtype=h5py.string_dtype("utf-8", _REASON_BYTES))
    file.create_dataset("gait", data=np.full(4, -1, np.int64)).attrs["columns"] = (
        "generation, index, validated, tried")

    best = file.create_group("best")
    best.attrs["regulator"] = str(header.regulator)
    best.create_dataset("joint_names", data=np.array(header.joint_names, dtype=_STRING))
    best.create_dataset("actuator_joints", data=np.array(header.actuator_joints, dtype=_STRING))
    for name, units in (("init_qpos", "MuJoCo qpos: m, rad, quaternion"),
                        ("init_qvel", "MuJoCo qvel: m/s, rad/s")):
        values = np.asarray(getattr(header, name), np.float64)
        best.create_dataset(name, data=values).attrs["units"] = units
    for group in (best, file.create_group("best_previous")):
        for name, (dtype, shape) in _best_layout(header).items():
            empty = -1 if np.issubdtype(dtype, np.integer) else np.nan
            group.create_dataset(name, data=np.full(shape, empty, dtype))  # allocated now
        group.create_dataset("checksum", data=np.uint32(0))
    best["joint_params"].attrs.update(
        {"columns": ", ".join(JOINT_PARAM_COLUMNS), "units": ", ".join(JOINT_PARAM_UNITS)})
    best["ctrl"].attrs.update(
        {"timestep": header.timestep, "duration": header.duration, "units": "rad"})


def _copy_run(file: h5py.File, run: Run) -> tuple[int, Best | None]:
    """Fill a new file with `run`'s complete generations and best: the resume's rewrite."""
    n = run.n_generations
    for name in _ROW_NAMES:
        if n:
            file[name].resize(n, axis=0)
            file[name][...] = getattr(run, name)
    file["n_generations"][()] = n
    if run.best is not None:
        _write_slot({name: file["best"][name] for name in (*_BEST_FIELDS, "checksum")},
                    _best_values(run.best))
    before = f"{run.state} ({run.status_reason})" if run.status_reason else run.state
    reason = f"resumed; before: {before}"
    _write(file["status_reason"], _fixed_string(reason, _REASON_BYTES))
    return n, run.best


def _checked_rows(generation: Generation, header: RunHeader) -> dict[str, NDArray[Any]]:
    rows = {}
    for name, (dtype, shape, _) in _row_layout(header).items():
        if name == "best_cost":
            continue
        value = np.asarray(getattr(generation, name), dtype=dtype)
        if value.shape != shape:
            raise ValueError(f"Generation.{name} has shape {value.shape}, expected {shape}")
        rows[name] = value
    return rows


def _checked_best(best: Best, header: RunHeader, generation: int) -> dict[str, NDArray[Any]]:
    values = _best_values(best)
    for name, (_, shape) in _best_layout(header).items():
        if values[name].shape != shape:
            raise ValueError(f"Best.{name} has shape {values[name].shape}, expected {shape}")
    if not (0 <= best.generation <= generation and 0 <= best.index < header.popsize):
        raise ValueError(f"Best is generation {best.generation} index {best.index}; "
                         f"expected a generation <= {generation}, an index < {header.popsize}")
    return values


def _best_values(best: Best) -> dict[str, NDArray[Any]]:
    dtypes = {"generation": np.int64, "index": np.int64}
    return {name: np.asarray(getattr(best, name), dtypes.get(name, np.float64))
            for name in _BEST_FIELDS}


def _write_slot(slot: dict[str, h5py.Dataset], values: dict[str, NDArray[Any]]) -> None:
    for name, value in values.items():
        _write(slot[name], value)
    _write(slot["checksum"], np.uint32(_checksum(values)))


# h5py's indexing costs ~0.3 ms a call on a SWMR file; its low-level calls, ~0.01 ms.
def _write(dataset: h5py.Dataset, value: NDArray[Any] | np.generic) -> None:
    """Overwrite the whole of `dataset` with `value` (of its shape and dtype)."""
    value = np.ascontiguousarray(value)
    string_type = dataset.id.get_type() if value.dtype.kind == "S" else None  # keeps UTF-8
    dataset.id.write(h5py.h5s.ALL, h5py.h5s.ALL, value, mtype=string_type)


def _append_row(dataset: h5py.Dataset, g: int, row: NDArray[Any]) -> None:
    """Grow `dataset` to g + 1 rows and write `row` (of its row shape and dtype) as row g."""
    shape = (1, *row.shape)
    dataset.id.set_extent((g + 1, *row.shape))
    file_space = dataset.id.get_space()
    file_space.select_hyperslab((g, *(0,) * row.ndim), shape)
    memory = np.ascontiguousarray(row).reshape(shape)
    dataset.id.write(h5py.h5s.create_simple(shape), file_space, memory)


def _checksum(values: dict[str, NDArray[Any]]) -> int:
    """CRC-32 of a best slot's values, in little-endian byte order."""
    crc = 0
    for name in _BEST_FIELDS:
        value = np.asarray(values[name])
        crc = zlib.crc32(value.astype(value.dtype.newbyteorder("<")).tobytes(), crc)
    return crc


def _fixed_string(text: str, size: int) -> NDArray[np.bytes_]:
    """`text` in UTF-8 as a fixed-size string, cut at a character boundary to fit."""
    return np.array(text.encode()[:size].decode(errors="ignore").encode(), dtype=f"S{size}")


def _fsync_directory(directory: Path) -> None:
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


# -- the superblock's consistency flags --------------------------------------------------------

_SIGNATURE = b"\x89HDF\r\n\x1a\n"
_SUPERBLOCK_V3 = struct.Struct("<8sBBBB4QI")  # signature, version, 2 sizes, flags, 4 addresses


def _clear_consistency_flags(fd: int, path: Path) -> None:
    """Zero the file consistency flags of the superblock at offset 0, as `h5clear -s` does.

    HDF5 sets them while a writer holds the file, and readers without SWMR (h5ls, h5dump,
    h5py without swmr=True) then refuse to open it. SWMR's write ordering keeps the file
    consistent for them anyway. HDF5 sets the flags again when it rewrites the superblock at a
    flush, hence a call after every flush. The writer never reads its superblock back.
    """
    raw = os.pread(fd, _SUPERBLOCK_V3.size, 0)
    signature, version, offset_size, length_size, flags, *_ = _SUPERBLOCK_V3.unpack(raw)
    if flags == 0:
        return
    if signature != _SIGNATURE or version != 3 or (offset_size, length_size) != (8, 8):
        raise RunLogError(f"{path}: unexpected HDF5 superblock (version {version})")
    body = raw[:11] + b"\0" + raw[12:-4]
    os.pwrite(fd, body + struct.pack("<I", _lookup3(body)), 0)


def _lookup3(data: bytes) -> int:
    """Bob Jenkins' lookup3 hashlittle with seed 0: HDF5's metadata checksum."""
    mask = 0xFFFFFFFF

    def rot(x: int, k: int) -> int:
        return ((x << k) | (x >> (32 - k))) & mask

    v = [(0xDEADBEEF + len(data)) & mask] * 3  # a, b, c
    tail = len(data) - (len(data) - 1) // 12 * 12 if data else 0  # the last 1..12 bytes
    for i in range(0, len(data) - tail, 12):
        v = [(x + y) & mask for x, y in zip(v, struct.unpack_from("<3I", data, i), strict=True)]
        for step, k in enumerate((4, 6, 8, 16, 19, 4)):  # mix(a, b, c)
            x, y, z = step % 3, (step + 2) % 3, (step + 1) % 3
            v[x] = ((v[x] - v[y]) & mask) ^ rot(v[y], k)
            v[y] = (v[y] + v[z]) & mask
    if not tail:
        return v[2]
    words = struct.unpack("<3I", data[len(data) - tail:].ljust(12, b"\0"))
    v = [(x + y) & mask for x, y in zip(v, words, strict=True)]
    for step, k in enumerate((14, 11, 25, 16, 4, 14, 24)):  # final(a, b, c)
        x = (step + 2) % 3
        y = (x + 2) % 3
        v[x] = ((v[x] ^ v[y]) - rot(v[y], k)) & mask
    return v[2]


# -- reading ---------------------------------------------------------------------------------


class _Unsettled(Exception):
    """A read failed in a way that a file caught mid-flush shows too: worth another try."""


def _read_file(path: Path) -> dict[str, Any]:
    """Everything a Run holds, read from the file at `path`.

    A file whose consistency flags are clear (closed, or written by RunWriter) is opened the
    plain way, which checks the file's length and fails fast on damage. A flagged file (its
    writer crashed between a flush and the clearing) needs SWMR-read mode, which skips the
    length check and retries damaged metadata for minutes; its length is checked here first.
    """
    superblock = _read_superblock(path)
    flagged = superblock is not None and superblock[0] != 0
    if flagged and path.stat().st_size < superblock[1]:
        raise _Unsettled("truncated or corrupt HDF5 file (shorter than its superblock says)")
    try:
        file = h5py.File(path, "r", swmr=flagged, locking="best-effort")
    except FileNotFoundError:
        raise RunLogError(f"{path}: no such file") from None
    except OSError as e:
        if "signature not found" in str(e):
            raise RunLogError(f"{path}: not an HDF5 file ({_one_line(e)})") from None
        raise _Unsettled(f"truncated or corrupt HDF5 file ({_one_line(e)})") from None
    with file:
        try:
            return _read_snapshot(file, path)
        except RunLogError:
            raise
        except (OSError, RuntimeError, KeyError, ValueError, TypeError, IndexError) as e:
            raise _Unsettled(f"corrupt run log: {_one_line(e)}") from None


def _read_superblock(path: Path) -> tuple[int, int] | None:
    """(consistency flags, end-of-file address) of a v2/v3 superblock at offset 0, or None."""
    try:
        with open(path, "rb") as f:
            raw = f.read(_SUPERBLOCK_V3.size)
    except FileNotFoundError:
        raise RunLogError(f"{path}: no such file") from None
    except OSError:
        return None  # h5py will say what is wrong
    if len(raw) < _SUPERBLOCK_V3.size:
        return None
    signature, version, offset_size, _, flags, _, _, eoa, _, _ = _SUPERBLOCK_V3.unpack(raw)
    if signature != _SIGNATURE or version not in (2, 3) or offset_size != 8:
        return None
    return flags, eoa


def _read_snapshot(file: h5py.File, path: Path) -> dict[str, Any]:
    """Everything a Run holds, read from an open file.

    The status comes before the counter and the counter before the rows, the reverse of the
    writer's order, so a snapshot never mixes a later status with earlier generations.
    """
    schema = file.attrs.get("schema")
    if schema is None:
        raise RunLogError(f"{path}: not an evogen-dist run log (no schema attribute)")
    if schema != SCHEMA:
        raise RunLogError(f"{path}: schema {schema!r}, this reader knows {SCHEMA!r}")
    snapshot: dict[str, Any] = {
        "schema": schema,
        "status": file["status"][()].decode(),
        "status_reason": file["status_reason"][()].decode(),
        "heartbeat": float(file["heartbeat"][()]),
    }
    n = snapshot["n_generations"] = int(file["n_generations"][()])
    for name in _ROW_NAMES:
        dataset = file[name]
        if dataset.shape[0] < n:
            raise _Unsettled(f"corrupt run log: {name} has {dataset.shape[0]} rows, "
                             f"n_generations is {n}")
        snapshot[name] = dataset[:n]
    snapshot.update(
        header=_read_header(file),
        best=_read_best(file, n),
        gait=_read_gait(file, n),
        writer_host=str(file.attrs["writer_host"]),
        writer_pid=int(file.attrs["writer_pid"]),
        _writer_start_ticks=int(file.attrs["writer_start_ticks"]),
    )
    return snapshot


def _read_header(file: h5py.File) -> RunHeader:
    attrs, best = file.attrs, file["best"]
    return RunHeader(
        config_yaml=attrs["config"],
        model_xml=attrs["model_xml"],
        assets={str(d.attrs["filename"]): d[()].tobytes() for d in file["assets"].values()},
        genome_names=_strings(file["genome_names"]),
        term_names=_strings(file["term_names"]),
        popsize=file["genomes"].shape[1],
        joint_names=_strings(best["joint_names"]),
        actuator_joints=_strings(best["actuator_joints"]),
        init_qpos=best["init_qpos"][()],
        init_qvel=best["init_qvel"][()],
        regulator=str(best.attrs["regulator"]),
        timestep=float(best["ctrl"].attrs["timestep"]),
        duration=float(best["ctrl"].attrs["duration"]),
        n_ctrl_steps=best["ctrl"].shape[0],
        command=str(attrs["command"]),
        n_ranks=int(attrs["n_ranks"]),
        hosts=tuple(str(h) for h in attrs["hosts"]),
        versions=json.loads(attrs["versions"]),
        start_time=str(attrs["start_time"]),
        legs=(tuple((name, tuple(joints), side) for name, joints, side in
                    json.loads(attrs["legs"])) if "legs" in attrs else None),
    )


def _read_best(file: h5py.File, n_generations: int) -> Best | None:
    """The newest whole best slot of a complete generation, if any.

    Raises _Unsettled when both slots already hold later generations than the counter read
    before them: the writer appended twice meanwhile, and the caller reads afresh. (A file
    whose writer died never looks like that: its previous slot is always committed.)"""
    moved_on = True
    for name in ("best", "best_previous"):
        group = file[name]
        values = {field: group[field][()] for field in _BEST_FIELDS}
        if (0 <= values["generation"] < n_generations
                and _checksum(values) == group["checksum"][()]):
            return Best(**{**values, "generation": int(values["generation"]),
                           "index": int(values["index"]), "cost": float(values["cost"])})
        moved_on &= bool(values["generation"] >= n_generations)
    if moved_on:
        raise _Unsettled("the best so far changed while reading")
    return None


def _read_gait(file: h5py.File, n_generations: int) -> Gait | None:
    """The run's gait, if chosen (files from before the gait was recorded have none)."""
    if "gait" not in file:
        return None
    generation, index, validated, tried = (int(v) for v in file["gait"][()])
    if not 0 <= generation < n_generations:
        return None
    return Gait(generation, index, bool(validated), tried)


def _strings(dataset: h5py.Dataset) -> tuple[str, ...]:
    return tuple(dataset.asstr()[()])


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split())


def _write_failure(error: BaseException) -> str:
    """The cause of a failed write in a few words: "No space left on device (errno 28)"."""
    if isinstance(error, OSError) and error.errno:
        return f"{os.strerror(error.errno)} (errno {error.errno})"
    found = re.search(r"errno = (\d+)", str(error))  # h5py's RuntimeError carries it in text
    if found:
        number = int(found[1])
        return f"{os.strerror(number)} (errno {number})"
    return _one_line(error)


# -- one writer --------------------------------------------------------------------------------


def lock_path(path: Path) -> Path:
    """The lock file beside a run file, held (fcntl) by its writer while it writes."""
    return path.with_name(f".{path.name}.lock")


def _lock(path: Path) -> int:
    """Take the run file's writer lock (fcntl, on the lock file beside it): an fd, released
    by `_unlock` or by the process's end, so a writer that died never leaves it held.
    RunLogError naming the holder's host and process if another writer holds it."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise RunLogError(f"{path}: cannot create its directory: {_one_line(e)}") from None
    lock = lock_path(path)
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as e:
            raise RunLogError(f"{path}: cannot create its lock file {lock.name}: "
                              f"{_one_line(e)}") from None
        try:
            fcntl.lockf(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            holder = os.pread(fd, 256, 0).decode(errors="replace").split()
            os.close(fd)
            if e.errno not in (errno.EACCES, errno.EAGAIN):
                raise RunLogError(f"{path}: cannot lock {lock.name}: {_one_line(e)}") from None
            who = (f"process {holder[1]} on host {holder[0]}" if len(holder) == 2
                   else "another process")
            raise RunLogError(f"{path}: is being written by {who}; a run file has one "
                              "writer: wait for that run to end, or choose another run.path"
                              ) from None
        try:
            if os.stat(lock).st_ino == os.fstat(fd).st_ino:
                break  # still the lock file: no writer unlinked it as we took it
        except FileNotFoundError:
            pass
        os.close(fd)
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{socket.gethostname()} {os.getpid()}\n".encode(), 0)
    return fd


def _unlock(path: Path, fd: int) -> None:
    """Release the writer lock taken by `_lock`, and remove its file."""
    lock_path(path).unlink(missing_ok=True)
    os.close(fd)


def _refuse_a_live_run(path: Path) -> None:
    """RunLogError if `path` holds a run whose writer is alive (seen by its heartbeat, for a
    writer on a host whose locks this one cannot see); anything else may be replaced."""
    try:
        run = open_run(path)
    except RunLogError:
        return
    if run.is_live:
        raise RunLogError(f"{path}: is being written by process {run.writer_pid} on host "
                          f"{run.writer_host}; a run file has one writer: wait for that run to "
                          "end, or choose another run.path")


# -- is the writer alive? ----------------------------------------------------------------------


def _process_start_ticks(pid: int) -> int | None:
    """Start time of a running process, in clock ticks since boot (Linux); None if none runs."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    state, *rest = stat.rsplit(")", 1)[1].split()
    return None if state in ("Z", "X") else int(rest[18])  # field 22 of proc_pid_stat(5)


def _wait_for_writer_exit(run: Run) -> None:
    """Return once no writer appends to `run`'s file; RunLogError if one visibly does.

    A writer on this host is looked up directly. One on another host may have died with its
    node: wait until its heartbeat is stale, and refuse if the heartbeat moves meanwhile.
    """
    if not run.is_live:
        return
    if run.writer_host == socket.gethostname() and run._writer_start_ticks >= 0:
        raise RunLogError(f"{run.path}: is being written by process {run.writer_pid} on this "
                          "host; stop that run first")
    beat = run.heartbeat
    deadline = time.monotonic() + run.stale_after_s - max(0.0, time.time() - beat)
    while time.monotonic() < deadline:
        time.sleep(min(1.0, max(0.0, deadline - time.monotonic())))
        run.refresh()
        if run.status != "running":
            return
        if run.heartbeat != beat:
            raise RunLogError(f"{run.path}: is being written on host {run.writer_host} "
                              f"(process {run.writer_pid}); stop that run first")
