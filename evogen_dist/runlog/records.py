"""The records of a run log, as numpy values: what is written, and what is read back.

Shapes: G generations, P popsize, D genome entries, K cost terms, J joints, nu actuators,
T physics steps of the learning episode.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

SCHEMA = "evogen-dist/2"
STATUSES = ("running", "finished", "interrupted", "failed")
JOINT_PARAM_COLUMNS = ("a", "omega", "theta", "lambda", "center")
JOINT_PARAM_UNITS = ("rad", "rad/s", "rad", "-", "rad")
OPEN_LOOP = "open_loop"  # the controller law of a gait with no feedback: servo targets only


class RunLogError(ValueError):
    """A run log cannot be created, read or resumed; the message names the file and why."""


class RunLogWriteError(RunLogError):
    """Writing to a run log failed (a full disk, a quota, an I/O error, a file system gone
    read-only); the generations complete before it are safe in the file."""

    def __init__(self, path: Path, cause: BaseException, complete: int) -> None:
        self.path, self.complete = path, complete
        self.cause = write_failure(cause)
        super().__init__(f"{path}: cannot write ({self.cause}); its {complete} complete "
                         f"generation(s) are safe in it")


@dataclass(frozen=True)
class LegRecord:
    """One leg as the run used it."""

    name: str
    joints: tuple[str, ...]  # joint names, hip to foot
    side: int  # +1 left, -1 right, 0 midline


@dataclass(frozen=True)
class BodyRecord:
    """The creature as it was built for the run (evogen_dist.creatures.Creature), J actuated
    joints in RunHeader.joint_names order; what analysis needs without re-deriving it."""

    legs: tuple[LegRecord, ...]
    joint_axes: NDArray[np.float64]  # (J, 3) world-frame unit axes at the standing pose
    center: NDArray[np.float64]  # (J,) rad, standing-pose angle of each joint
    joint_range: NDArray[np.float64]  # (J, 2) rad; [-pi, pi] for unlimited joints
    root_qposadr: int  # qpos address of the free root joint: x y z qw qx qy qz
    standing_height: float  # m, root z at init_qpos
    body_length: float  # m, x-extent of the creature at the standing pose
    mass: float  # kg
    held: tuple[str, ...] = ()  # joints held at their standing angle (creature.limbs=hold)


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
    # The creature as built; None only in schema-1 files, whose body analysis re-derives.
    body: BodyRecord | None = None
    # The gait's controller: its law, and name -> shape of its arrays (Gait.controller).
    controller_law: str = OPEN_LOOP
    controller_shapes: dict[str, tuple[int, ...]] = field(default_factory=dict)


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


GENERATION_FIELDS = tuple(f.name for f in fields(Generation))


@dataclass(frozen=True)
class Best:
    """The best candidate so far: derived from the logged rows (`best_so_far`)."""

    generation: int  # the generation it was evaluated in
    index: int  # its index in that generation's population
    genome: NDArray[np.float64]  # (D,)
    cost: float
    terms: NDArray[np.float64]  # (K,)


@dataclass(frozen=True, eq=False)
class Gait:
    """The candidate the run delivers, chosen once the run finished
    (evogen_dist/gait_choice.py), with everything that replays it; written once."""

    generation: int
    index: int  # in that generation's population
    validated: bool  # it passed the long validation episodes (else: the lowest cost)
    tried: int  # candidates replayed to choose it
    genome: NDArray[np.float64]  # (D,)
    # (J, 5) columns JOINT_PARAM_COLUMNS, JOINT_PARAM_UNITS, and (T, nu) rad, the servo
    # targets of the learning episode; None only in schema-1 files whose gait was no best
    joint_params: NDArray[np.float64] | None
    targets: NDArray[np.float64] | None
    init_qpos: NDArray[np.float64]  # (nq,) the start state of its episodes
    init_qvel: NDArray[np.float64]  # (nv,)
    actuator_joints: tuple[str, ...]  # (nu,) the joint each column of `targets` drives
    controller_law: str = OPEN_LOOP  # how the servo targets are corrected while it walks
    controller: dict[str, NDArray[np.float64]] = field(default_factory=dict)  # law's arrays

    def __eq__(self, other: object) -> bool:
        """Equal when every field is, arrays bitwise (NaN equal to NaN: an unset value)."""
        if not isinstance(other, Gait):
            return NotImplemented
        if self.controller.keys() != other.controller.keys():
            return False
        pairs = [(getattr(self, f.name), getattr(other, f.name)) for f in fields(Gait)
                 if f.name != "controller"]
        pairs += [(value, other.controller[name]) for name, value in self.controller.items()]
        return all(a is b or (a is not None and b is not None
                              and np.array_equal(a, b, equal_nan=_is_float(a)))
                   for a, b in pairs)

    __hash__ = None  # type: ignore[assignment]  # holds arrays


def _is_float(value: object) -> bool:
    return np.asarray(value).dtype.kind == "f"


def improves_on(best_cost: float, costs: NDArray[np.float64],
                diverged: NDArray[np.bool_]) -> int | None:
    """The best-so-far rule, for one generation: the index of its lowest cost (the first
    candidate of that cost) if that is below `best_cost` and did not diverge, else None.
    costs, diverged (P,)."""
    i = int(np.argmin(costs))
    return i if costs[i] < best_cost and not diverged[i] else None


def best_so_far(costs: NDArray[np.float64], diverged: NDArray[np.bool_]
                ) -> tuple[NDArray[np.float64], tuple[int, int] | None]:
    """`improves_on` over a run: costs, diverged (G, P) -> (the best cost after each
    generation (G,), NaN before the first best; (generation, index) of the last best, or
    None)."""
    curve = np.full(len(costs), np.nan)
    best_cost, where = np.inf, None
    for g in range(len(costs)):
        i = improves_on(best_cost, costs[g], diverged[g])
        if i is not None:
            best_cost, where = float(costs[g, i]), (g, i)
        curve[g] = best_cost if where is not None else np.nan
    return curve, where


def one_line(error: BaseException) -> str:
    return " ".join(str(error).split())


def write_failure(error: BaseException) -> str:
    """The cause of a failed write in a few words: "No space left on device (errno 28)"."""
    if isinstance(error, OSError) and error.errno:
        return f"{os.strerror(error.errno)} (errno {error.errno})"
    found = re.search(r"errno = (\d+)", str(error))  # h5py's RuntimeError carries it in text
    if found:
        number = int(found[1])
        return f"{os.strerror(number)} (errno {number})"
    return one_line(error)
