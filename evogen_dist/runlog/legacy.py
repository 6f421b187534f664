"""Reading schema-1 run files (evogen-dist before 2026-12-17), for analysis; never resumed.

Schema 1 kept the header's joints and start state under /best, the best candidate in two
checksummed slots (/best, /best_previous), the gait as four integers (/gait), and the legs,
when at all, as a root attribute. The best is derived from the rows here too (the slots
held the same one); the slots serve only for the gait's joint parameters and targets when the
gait was the best, the only candidate schema 1 stored them for.
"""

from __future__ import annotations

import json
import zlib
from dataclasses import dataclass
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray

from evogen_dist.runlog.layout import read_rows, row_layout, session_fields, strings
from evogen_dist.runlog.records import Gait, RunHeader

SCHEMA = "evogen-dist/1"
_SLOT_FIELDS = ("generation", "index", "genome", "cost", "terms", "joint_params", "ctrl")


@dataclass(frozen=True)
class LegacyBody:
    """What a schema-1 file says of its creature beyond the model: the legs as the run used
    them, or None in files written before they were logged (analysis re-derives them)."""

    legs: tuple[tuple[str, tuple[str, ...], int], ...] | None  # (name, joints, side)


def read_rest(file: h5py.File, n_generations: int) -> dict[str, Any]:
    """A schema-1 file's header, its first `n_generations` rows, gait and writer."""
    header = _read_header(file)
    snapshot: dict[str, Any] = {"header": header,
                                **read_rows(file, row_layout(header), n_generations)}
    legs = file.attrs.get("legs")
    snapshot.update(
        gait=_read_gait(file, header, snapshot["genomes"]),
        legacy_body=LegacyBody(None if legs is None else tuple(
            (name, tuple(joints), int(side)) for name, joints, side in json.loads(legs))),
        writer_host=str(file.attrs["writer_host"]), writer_pid=int(file.attrs["writer_pid"]))
    return snapshot


def _read_header(file: h5py.File) -> RunHeader:
    best = file["best"]
    return RunHeader(
        **session_fields(file),
        joint_names=strings(best["joint_names"]),
        actuator_joints=strings(best["actuator_joints"]),
        init_qpos=best["init_qpos"][()],
        init_qvel=best["init_qvel"][()],
        regulator=str(best.attrs["regulator"]),
        timestep=float(best["ctrl"].attrs["timestep"]),
        duration=float(best["ctrl"].attrs["duration"]),
        n_ctrl_steps=best["ctrl"].shape[0],
    )


def _read_gait(file: h5py.File, header: RunHeader, genomes: NDArray[np.float64]
               ) -> Gait | None:
    """The gait, if chosen; its joint parameters and targets only if it was a stored best."""
    if "gait" not in file:
        return None
    generation, index, validated, tried = (int(v) for v in file["gait"][()])
    if not 0 <= generation < len(genomes):
        return None
    slot = _slot_of(file, generation, index)
    return Gait(generation=generation, index=index, validated=bool(validated), tried=tried,
                genome=genomes[generation, index].copy(),
                joint_params=None if slot is None else slot["joint_params"],
                targets=None if slot is None else slot["ctrl"],
                init_qpos=header.init_qpos, init_qvel=header.init_qvel,
                actuator_joints=header.actuator_joints)


def _slot_of(file: h5py.File, generation: int, index: int) -> dict[str, NDArray[Any]] | None:
    """The whole best slot (its CRC-32 matches) of candidate (generation, index), if any."""
    for name in ("best", "best_previous"):
        values = {field: file[name][field][()] for field in _SLOT_FIELDS}
        crc = 0
        for field in _SLOT_FIELDS:
            value = np.asarray(values[field])
            crc = zlib.crc32(value.astype(value.dtype.newbyteorder("<")).tobytes(), crc)
        if (values["generation"], values["index"]) == (generation, index) and (
                crc == file[name]["checksum"][()]):
            return values
    return None
