"""One writer per run file, and whether it is still at work: an fcntl lock and a heartbeat.

The writer holds an open-file-description lock (Linux F_OFD_SETLK, which, unlike lockf, also
keeps a second writer in the same process out) on `.NAME.lock` beside the run file, from
before it touches anything until it closes. The lock dies with its process. Whoever sees the
lock held knows a writer is alive. A writer on a host whose locks this one cannot see (a file
system that shares no locks between hosts) is alive while its heartbeat, the time of its last
commit, is fresh.
"""

from __future__ import annotations

import errno
import fcntl
import os
import socket
import struct
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

from evogen_dist.runlog.records import RunLogError, one_line

STALE_AFTER_MIN_S = 60.0  # a heartbeat older than this (or 10 generations) means no writer
_FLOCK = struct.Struct("@hhqqi4x")  # struct flock (Linux): type, whence, start, len, pid


@dataclass(frozen=True)
class Site:
    """Where a reader or writer runs. `shares_locks=False` stands for a file system whose
    locks are not seen across hosts: the locks of this site are then its own."""

    host: str = field(default_factory=socket.gethostname)
    shares_locks: bool = True
    stale_after_min_s: float = STALE_AFTER_MIN_S


class WriterView(Protocol):
    """What liveness reads of a run (runlog.Run)."""

    path: Path
    status: str
    heartbeat: float
    writer_host: str
    writer_pid: int
    stale_after_s: float

    def refresh(self) -> None: ...


def lock_path(path: Path, site: Site | None = None) -> Path:
    """The lock file beside a run file, held by its writer while it writes."""
    site = site or Site()
    return path.with_name(f".{path.name}.lock" if site.shares_locks
                          else f".{path.name}.lock.{site.host}")


def take_lock(path: Path, site: Site) -> int:
    """Take the run file's writer lock: an fd, released by `release_lock` or by the process's
    end, so a writer that died never leaves it held. RunLogError naming the holder's host and
    process if another writer holds it."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise RunLogError(f"{path}: cannot create its directory: {one_line(e)}") from None
    lock = lock_path(path, site)
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as e:
            raise RunLogError(f"{path}: cannot create its lock file {lock.name}: "
                              f"{one_line(e)}") from None
        try:
            fcntl.fcntl(fd, fcntl.F_OFD_SETLK, _FLOCK.pack(fcntl.F_WRLCK, os.SEEK_SET, 0, 0, 0))
        except OSError as e:
            holder = os.pread(fd, 256, 0).decode(errors="replace").split()
            os.close(fd)
            if e.errno not in (errno.EACCES, errno.EAGAIN):
                raise RunLogError(f"{path}: cannot lock {lock.name}: {one_line(e)}") from None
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
    os.pwrite(fd, f"{site.host} {os.getpid()}\n".encode(), 0)
    return fd


def release_lock(path: Path, fd: int, site: Site) -> None:
    """Release the writer lock taken by `take_lock`, and remove its file."""
    lock_path(path, site).unlink(missing_ok=True)
    os.close(fd)


def lock_held(path: Path, site: Site) -> bool:
    """Whether a writer holds the run file's lock (F_OFD_GETLK: nothing is taken)."""
    try:
        fd = os.open(lock_path(path, site), os.O_RDONLY)
    except OSError:
        return False  # no lock file: no writer (a writer creates it before anything else)
    try:
        probe = _FLOCK.pack(fcntl.F_WRLCK, os.SEEK_SET, 0, 0, 0)
        lock_type = _FLOCK.unpack(fcntl.fcntl(fd, fcntl.F_OFD_GETLK, probe))[0]
    except OSError:
        return False  # a file system without locks: the heartbeat decides
    finally:
        os.close(fd)
    return lock_type != fcntl.F_UNLCK


def is_live(run: WriterView, site: Site) -> bool:
    """Whether a writer still appends to `run`'s file: status "running" and either its lock
    held or, for a writer on another host, a heartbeat younger than `run.stale_after_s`."""
    return run.status == "running" and (lock_held(run.path, site) or _beating(run, site))


def _beating(run: WriterView, site: Site) -> bool:
    """Whether `run`'s writer is on another host and its heartbeat is fresh."""
    return run.writer_host != site.host and time.time() - run.heartbeat < run.stale_after_s


def wait_for_writer_exit(run: WriterView, site: Site) -> None:
    """Return once no writer appends to `run`'s file; RunLogError if one visibly does.

    Called with the lock taken, so no writer whose lock this site sees is left. One on another
    host may have died with its node: wait until its heartbeat is stale, and refuse if the
    heartbeat moves meanwhile.
    """
    if run.status != "running" or not _beating(run, site):
        return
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


def refuse_a_live_run(run: WriterView | None, site: Site) -> None:
    """RunLogError if `run` (None: not a readable run log) has a live writer on another host;
    called with the lock taken, which keeps out every writer whose lock this site sees."""
    if run is not None and run.status == "running" and _beating(run, site):
        raise RunLogError(f"{run.path}: is being written by process {run.writer_pid} on host "
                          f"{run.writer_host}; a run file has one writer: wait for that run "
                          "to end, or choose another run.path")
