"""The run log: one HDF5 file per run, the record of the run and its checkpoint at once.

This package is the only code that knows the file's layout (docs/runlog.md shows it). Rank 0
writes the file with `RunWriter`, one generation at a time; `open_run` reads it, also while
the run goes on; `RunWriter.resume` continues it after any interruption, kill -9 included.

- records.py: the dataclasses written and read, the best-so-far rule, the errors;
- layout.py: where schema 2 keeps what, created at once when the file is made;
- writer.py: `RunWriter`, the append and commit order;
- reader.py: `open_run` / `Run`, SWMR snapshots;
- liveness.py: the one-writer lock and the heartbeat;
- legacy.py: files of schema 1, read for analysis.
"""

from evogen_dist.runlog.legacy import SCHEMA as LEGACY_SCHEMA, LegacyBody
from evogen_dist.runlog.liveness import Site, lock_path
from evogen_dist.runlog.reader import Run, open_run
from evogen_dist.runlog.records import (
    JOINT_PARAM_COLUMNS,
    JOINT_PARAM_UNITS,
    OPEN_LOOP,
    SCHEMA,
    STATUSES,
    Best,
    BodyRecord,
    Gait,
    Generation,
    LegRecord,
    RunHeader,
    RunLogError,
    RunLogWriteError,
    best_so_far,
    improves_on,
)
from evogen_dist.runlog.writer import RunWriter, check_resumable_schema

__all__ = [
    "JOINT_PARAM_COLUMNS", "JOINT_PARAM_UNITS", "LEGACY_SCHEMA", "OPEN_LOOP", "SCHEMA",
    "STATUSES", "Best", "BodyRecord", "Gait", "Generation", "LegRecord", "LegacyBody",
    "Run", "RunHeader", "RunLogError", "RunLogWriteError", "RunWriter", "Site",
    "best_so_far", "check_resumable_schema", "improves_on", "lock_path", "open_run",
]
