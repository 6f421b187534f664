"""`open_run` and `Run`: a snapshot of a run file's complete generations, live or not.

Every read opens the file afresh with HDF5's SWMR read mode, which reads a file while its
SWMR writer appends, one left by a killed writer, and a closed one alike. The order of reads
is the reverse of the writer's (status, counter, rows, gait), so a snapshot never mixes a
later status with earlier generations. Files of schema 1 are read by `legacy`.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any, Self

import h5py
import numpy as np
from numpy.typing import NDArray

from evogen_dist.runlog import legacy, liveness
from evogen_dist.runlog.layout import (
    GAIT_CHOICE_COLUMNS,
    read_header,
    read_rows,
    row_layout,
    strings,
)
from evogen_dist.runlog.liveness import Site
from evogen_dist.runlog.records import (
    GENERATION_FIELDS,
    SCHEMA,
    Best,
    Gait,
    Generation,
    RunHeader,
    RunLogError,
    best_so_far,
    one_line,
)

LEGACY_SCHEMAS = (legacy.SCHEMA,)
_READ_ATTEMPTS = 5  # over ~0.3 s: a live file caught mid-flush settles well within that


class Unsettled(Exception):
    """A read failed in a way that a file caught mid-flush shows too: worth another try."""


def open_run(path: str | os.PathLike[str], *, site: Site | None = None) -> Run:
    """Read the run log at `path`; safe while a writer appends to it. `site`: this host
    (liveness.Site), which judges whether the writer is alive."""
    return Run(Path(path), site or Site())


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
    best_cost: NDArray[np.float64]  # (G,) best cost so far after each generation (derived)
    best: Best | None  # derived from the rows (records.best_so_far)
    gait: Gait | None  # chosen when the run finished; None before (or a resume drops it)
    status: str  # as stored: "running", "finished", "interrupted" or "failed"
    status_reason: str
    heartbeat: float  # s since the Unix epoch: the writer's last commit or status change
    writer_host: str
    writer_pid: int
    legacy_body: legacy.LegacyBody | None  # schema-1 files only: body is not in their header

    def __init__(self, path: Path, site: Site) -> None:
        self.path, self.site = path, site
        self.refresh()

    def refresh(self) -> None:
        """Re-read the file: a live run may have logged more generations."""
        for attempt in range(_READ_ATTEMPTS):
            try:
                snapshot = _read_file(self.path)
                break
            except Unsettled as e:  # a file being flushed can look torn for an instant
                if attempt == _READ_ATTEMPTS - 1:
                    raise RunLogError(f"{self.path}: {e}") from None
                time.sleep(0.02 * 2**attempt)
        self.best_cost, where = best_so_far(snapshot["costs"], snapshot["diverged"])
        snapshot["best"] = None if where is None else Best(
            generation=where[0], index=where[1], genome=snapshot["genomes"][where].copy(),
            cost=float(snapshot["costs"][where]), terms=snapshot["terms"][where].copy())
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
        return Generation(**{name: getattr(self, name)[g] for name in GENERATION_FIELDS})

    @property
    def stale_after_s(self) -> float:
        """s without a heartbeat after which a writer on another host counts as gone."""
        longest = float(self.wall_time_s.max()) if self.n_generations else 0.0
        return max(self.site.stale_after_min_s, 10.0 * longest)

    @property
    def is_live(self) -> bool:
        """Whether a writer is still at work (liveness.is_live: its lock, or its heartbeat).

        A writer writes its last status before it lets go of the lock, so a "running" read
        before the lock was seen free may be stale: then the file is read again, once."""
        if liveness.is_live(self, self.site):
            return True
        if self.status != "running":
            return False
        self.refresh()
        return liveness.is_live(self, self.site)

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


def _read_file(path: Path) -> dict[str, Any]:
    """Everything a Run holds but the derived best, read from the file at `path`.

    SWMR read mode does not compare the file's length with the end its superblock records,
    so that is checked here: a shorter file is truncated (or caught mid-flush).
    """
    try:
        file = h5py.File(path, "r", swmr=True, locking="best-effort")
    except FileNotFoundError:
        raise RunLogError(f"{path}: no such file") from None
    except OSError as e:
        if "signature not found" in str(e):
            raise RunLogError(f"{path}: not an HDF5 file ({one_line(e)})") from None
        raise Unsettled(f"truncated or corrupt HDF5 file ({one_line(e)})") from None
    with file:
        if os.fstat(file.id.get_vfd_handle()).st_size < file.id.get_filesize():
            raise Unsettled("truncated or corrupt HDF5 file (shorter than its superblock says)")
        try:
            return _read_snapshot(file, path)
        except RunLogError:
            raise
        except (OSError, RuntimeError, KeyError, ValueError, TypeError, IndexError) as e:
            raise Unsettled(f"corrupt run log: {one_line(e)}") from None


def _read_snapshot(file: h5py.File, path: Path) -> dict[str, Any]:
    schema = file.attrs.get("schema")
    if schema is None:
        raise RunLogError(f"{path}: not an evogen-dist run log (no schema attribute)")
    if schema not in (SCHEMA, *LEGACY_SCHEMAS):
        raise RunLogError(f"{path}: schema {schema!r}, this reader knows {SCHEMA!r} and "
                          f"{', '.join(map(repr, LEGACY_SCHEMAS))}")
    snapshot: dict[str, Any] = {
        "schema": schema,
        "status": file["status"][()].decode(),
        "status_reason": file["status_reason"][()].decode(),
        "heartbeat": float(file["heartbeat"][()]),
    }
    n = snapshot["n_generations"] = int(file["n_generations"][()])
    if schema != SCHEMA:
        return {**snapshot, **legacy.read_rest(file, n)}
    header = read_header(file)
    snapshot.update(read_rows(file, row_layout(header), n))
    snapshot.update(header=header, gait=_read_gait(file["gait"], header, n), legacy_body=None,
                    writer_host=str(file.attrs["writer_host"]),
                    writer_pid=int(file.attrs["writer_pid"]))
    return snapshot


def _read_gait(group: h5py.Group, header: RunHeader, n_generations: int) -> Gait | None:
    """The run's gait, if chosen: its choice first, which commits the rest."""
    choice = dict(zip(GAIT_CHOICE_COLUMNS, (int(v) for v in group["choice"][()]), strict=True))
    if not 0 <= choice["generation"] < n_generations:
        return None
    return Gait(
        generation=choice["generation"], index=choice["index"],
        validated=bool(choice["validated"]), tried=choice["tried"],
        genome=group["genome"][()], joint_params=group["joint_params"][()],
        targets=group["targets"][()], init_qpos=group["init_qpos"][()],
        init_qvel=group["init_qvel"][()], actuator_joints=strings(group["actuator_joints"]),
        controller_law=str(group.attrs["controller_law"]),
        controller={name: group[f"controller/{name}"][()] for name in header.controller_shapes})
