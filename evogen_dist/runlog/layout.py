"""Schema 2's HDF5 layout (docs/runlog.md lists it): what is where, created all at once.

A SWMR writer can create no group, dataset or attribute, so `write_layout` makes every one
when the file is made: the per-generation rows empty and resizable, the gait's datasets
allocated and empty (`choice` = -1) until the run's end writes them once.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Iterable
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray

from evogen_dist.runlog.records import (
    JOINT_PARAM_COLUMNS,
    JOINT_PARAM_UNITS,
    SCHEMA,
    BodyRecord,
    LegRecord,
    RunHeader,
)

LIBVER = ("v110", "v110")  # superblock v3, which SWMR needs; readable by HDF5 >= 1.10
STATUS_BYTES = 16
REASON_BYTES = 1024  # fixed-size strings: rewritten in place, they never allocate space
_CHUNK_BYTES = 64 * 1024  # target chunk size of the per-generation datasets
_MAX_CHUNK_ROWS = 256
_STRING = h5py.string_dtype()
GAIT_CHOICE_COLUMNS = ("generation", "index", "validated", "tried")


def row_layout(header: RunHeader) -> dict[str, tuple[type, tuple[int, ...], str]]:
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
    }


def gait_layout(header: RunHeader) -> dict[str, tuple[int, ...]]:
    """The gait's float64 datasets written once: path under /gait -> shape."""
    return {
        "genome": (len(header.genome_names),),
        "joint_params": (len(header.joint_names), len(JOINT_PARAM_COLUMNS)),
        "targets": (header.n_ctrl_steps, len(header.actuator_joints)),
        "init_qpos": np.shape(header.init_qpos),
        "init_qvel": np.shape(header.init_qvel),
        **{f"controller/{name}": tuple(shape)
           for name, shape in sorted(header.controller_shapes.items())},
    }


def check_header(header: RunHeader) -> None:
    for name, size in (("popsize", header.popsize), ("genome_names", len(header.genome_names)),
                       ("term_names", len(header.term_names))):
        if size < 1:
            raise ValueError(f"RunHeader.{name} must not be empty (got {size})")
    if header.body is not None and len(header.body.center) != len(header.joint_names):
        raise ValueError(f"RunHeader.body has {len(header.body.center)} joints, "
                         f"joint_names {len(header.joint_names)}")


def write_layout(file: h5py.File, header: RunHeader, writer_host: str) -> None:
    """Create every group, dataset and attribute, the header's values written."""
    file.attrs.update({
        "schema": SCHEMA,
        "config": header.config_yaml,
        "model_xml": header.model_xml,
        "versions": json.dumps(header.versions, sort_keys=True),
        "command": header.command,
        "n_ranks": header.n_ranks,
        "hosts": np.array(header.hosts, dtype=_STRING),
        "start_time": header.start_time,
        "regulator": str(header.regulator),
        "timestep": header.timestep,
        "duration": header.duration,
        "n_ctrl_steps": header.n_ctrl_steps,
        "writer_host": writer_host,
        "writer_pid": os.getpid(),
    })
    assets = file.create_group("assets")
    for i, (name, data) in enumerate(sorted(header.assets.items())):
        asset = assets.create_dataset(f"{i:03d}", data=np.frombuffer(data, np.uint8))
        asset.attrs["filename"] = name
    file.create_dataset("genome_names", data=np.array(header.genome_names, dtype=_STRING))
    file.create_dataset("term_names", data=np.array(header.term_names, dtype=_STRING))
    _write_creature(file.create_group("creature"), header)
    for name, (dtype, row, units) in row_layout(header).items():
        row_bytes = np.dtype(dtype).itemsize * int(np.prod(row))
        rows = min(_MAX_CHUNK_ROWS, max(1, _CHUNK_BYTES // row_bytes))
        dataset = file.create_dataset(
            name, shape=(0, *row), maxshape=(None, *row), chunks=(rows, *row), dtype=dtype)
        dataset.attrs["units"] = units
    file.create_dataset("n_generations", data=np.int64(0))
    file.create_dataset("heartbeat", data=np.float64(time.time())).attrs["units"] = (
        "s since the Unix epoch")
    file.create_dataset("status", data=fixed_string("running", STATUS_BYTES))
    file.create_dataset("status_reason", data=b"",
                        dtype=h5py.string_dtype("utf-8", REASON_BYTES))
    _create_gait(file.create_group("gait"), header)


def _write_creature(group: h5py.Group, header: RunHeader) -> None:
    """/creature: the joints, the start state and, in `body`'s datasets, the description."""
    group.create_dataset("joint_names", data=np.array(header.joint_names, dtype=_STRING))
    group.create_dataset("actuator_joints",
                         data=np.array(header.actuator_joints, dtype=_STRING))
    for name, units in (("init_qpos", "MuJoCo qpos: m, rad, quaternion"),
                        ("init_qvel", "MuJoCo qvel: m/s, rad/s")):
        values = np.asarray(getattr(header, name), np.float64)
        group.create_dataset(name, data=values).attrs["units"] = units
    body = header.body
    if body is None:
        return
    group.attrs.update({
        "legs": json.dumps([[leg.name, list(leg.joints), leg.side] for leg in body.legs]),
        "root_qposadr": body.root_qposadr, "standing_height": body.standing_height,
        "body_length": body.body_length, "mass": body.mass, "held": json.dumps(list(body.held)),
    })
    for name, units in (("joint_axes", "world frame, standing pose"), ("center", "rad"),
                        ("joint_range", "rad")):
        values = np.asarray(getattr(body, name), np.float64)
        group.create_dataset(name, data=values).attrs["units"] = units


def _create_gait(group: h5py.Group, header: RunHeader) -> None:
    group.attrs["controller_law"] = header.controller_law
    group.create_dataset("choice", data=np.full(len(GAIT_CHOICE_COLUMNS), -1, np.int64)
                         ).attrs["columns"] = ", ".join(GAIT_CHOICE_COLUMNS)
    group.create_dataset("actuator_joints",
                         data=np.array(header.actuator_joints, dtype=_STRING))
    group.create_group("controller")
    for name, shape in gait_layout(header).items():
        group.create_dataset(name, data=np.full(shape, np.nan))  # allocated now
    group["joint_params"].attrs.update(
        {"columns": ", ".join(JOINT_PARAM_COLUMNS), "units": ", ".join(JOINT_PARAM_UNITS)})
    group["targets"].attrs["units"] = "rad"


def session_fields(file: h5py.File) -> dict[str, Any]:
    """The RunHeader fields that schemas 1 and 2 keep alike: config, model, names, session."""
    attrs = file.attrs
    return dict(
        config_yaml=attrs["config"],
        model_xml=attrs["model_xml"],
        assets={str(d.attrs["filename"]): d[()].tobytes() for d in file["assets"].values()},
        genome_names=strings(file["genome_names"]),
        term_names=strings(file["term_names"]),
        popsize=file["genomes"].shape[1],
        command=str(attrs["command"]),
        n_ranks=int(attrs["n_ranks"]),
        hosts=tuple(str(h) for h in attrs["hosts"]),
        versions=json.loads(attrs["versions"]),
        start_time=str(attrs["start_time"]),
    )


def read_rows(file: h5py.File, names: Iterable[str], n_generations: int
              ) -> dict[str, NDArray[Any]]:
    """The first `n_generations` rows of the per-generation datasets `names`; ValueError if
    one has fewer (the file is damaged)."""
    rows = {}
    for name in names:
        dataset = file[name]
        if dataset.shape[0] < n_generations:
            raise ValueError(f"{name} has {dataset.shape[0]} rows, n_generations is "
                             f"{n_generations}")
        rows[name] = dataset[:n_generations]
    return rows


def read_header(file: h5py.File) -> RunHeader:
    attrs, creature = file.attrs, file["creature"]
    return RunHeader(
        **session_fields(file),
        joint_names=strings(creature["joint_names"]),
        actuator_joints=strings(creature["actuator_joints"]),
        init_qpos=creature["init_qpos"][()],
        init_qvel=creature["init_qvel"][()],
        regulator=str(attrs["regulator"]),
        timestep=float(attrs["timestep"]),
        duration=float(attrs["duration"]),
        n_ctrl_steps=int(attrs["n_ctrl_steps"]),
        body=_read_body(creature),
        controller_law=str(file["gait"].attrs["controller_law"]),
        controller_shapes={name: d.shape for name, d in file["gait/controller"].items()},
    )


def _read_body(creature: h5py.Group) -> BodyRecord | None:
    if "legs" not in creature.attrs:
        return None
    attrs = creature.attrs
    return BodyRecord(
        legs=tuple(LegRecord(name, tuple(joints), int(side))
                   for name, joints, side in json.loads(attrs["legs"])),
        joint_axes=creature["joint_axes"][()], center=creature["center"][()],
        joint_range=creature["joint_range"][()], root_qposadr=int(attrs["root_qposadr"]),
        standing_height=float(attrs["standing_height"]),
        body_length=float(attrs["body_length"]), mass=float(attrs["mass"]),
        held=tuple(json.loads(attrs.get("held", "[]"))))  # absent before creature.limbs


def strings(dataset: h5py.Dataset) -> tuple[str, ...]:
    return tuple(dataset.asstr()[()])


def fixed_string(text: str, size: int) -> NDArray[np.bytes_]:
    """`text` in UTF-8 as a fixed-size string, cut at a character boundary to fit."""
    return np.array(text.encode()[:size].decode(errors="ignore").encode(), dtype=f"S{size}")


def write_whole(dataset: h5py.Dataset, value: NDArray[Any] | np.generic) -> None:
    """Overwrite the whole of `dataset` with `value` (of its shape and dtype). h5py's indexing
    costs ~0.3 ms a call on a SWMR file; its low-level calls, ~0.01 ms."""
    value = np.ascontiguousarray(value)
    string_type = dataset.id.get_type() if value.dtype.kind == "S" else None  # keeps UTF-8
    dataset.id.write(h5py.h5s.ALL, h5py.h5s.ALL, value, mtype=string_type)


def append_row(dataset: h5py.Dataset, g: int, row: NDArray[Any]) -> None:
    """Grow `dataset` to g + 1 rows and write `row` (of its row shape and dtype) as row g."""
    shape = (1, *row.shape)
    dataset.id.set_extent((g + 1, *row.shape))
    file_space = dataset.id.get_space()
    file_space.select_hyperslab((g, *(0,) * row.ndim), shape)
    memory = np.ascontiguousarray(row).reshape(shape)
    dataset.id.write(h5py.h5s.create_simple(shape), file_space, memory)
