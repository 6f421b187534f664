"""Search intervals from the shape, for imported models: what a gait of this body can use.

- Magnitude a of each joint: from 0 up to half the joint's range (a sweep of the whole range),
  at most MAX_MAGNITUDE rad (an unlimited hinge, or a range of several radians, would else
  be searched mostly where the target is clipped to the range).
- Frequency omega: a leg swings like a pendulum of its hip height l, at f0 = sqrt(g / l) / 2 pi
  (the Froude-number argument: gaits of geometrically similar walkers at equal Froude number
  v^2 / (g l) have equal strides per leg length, so their frequencies scale as sqrt(g / l)).
  The lower end, 0.6 f0, is the built-in creatures' 0.5 Hz for their 0.34 m legs. The upper
  end is 5 f0: at the built-ins' 3.5 f0 (their 3 Hz) the robot dogs of bench/models.py (go1,
  spot) pinned their gaits' frequency to the bound, and at 5 f0 go1 went from 1.14 to 1.75
  body lengths/s and spot from 0.75 to 1.06 (seed 0). A 0.1 m insect gets 0.9 to 7.9 Hz, a
  1 m dog 0.3 to 2.5 Hz.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numpy.typing import NDArray

from evogen_dist.creatures.records import joint_range_of

MAX_MAGNITUDE = 1.0  # rad
FREQUENCY_RANGE = (0.6, 5.0)  # x f0 (module docstring)


def pendulum_frequency(hip_height: float, gravity: float) -> float:
    """f0 = sqrt(g / l) / 2 pi, Hz, of a leg of length l = hip_height (m); g in m/s^2."""
    return math.sqrt(gravity / hip_height) / (2.0 * math.pi)


def shape_bounds(joint_range: NDArray[np.float64], hip_height: float,
                 gravity: float) -> dict[str, NDArray[np.float64]]:
    """{"a": (J, 2) rad, "omega": (J, 2) rad/s}: each joint's search intervals, from its range
    (J, 2) rad and the legs' mean hip height (m) above the floor at the standing pose."""
    n_joints = len(joint_range)
    half_span = 0.5 * (joint_range[:, 1] - joint_range[:, 0])
    magnitude = np.column_stack([np.zeros(n_joints), np.minimum(half_span, MAX_MAGNITUDE)])
    omega0 = 2.0 * math.pi * pendulum_frequency(hip_height, gravity)
    omega = np.tile(np.array(FREQUENCY_RANGE) * omega0, (n_joints, 1))
    return {"a": magnitude, "omega": omega}


def top_frequency(hip_height: float, gravity: float) -> float:
    """Hz, the top of the frequency search interval for legs of hip_height (m)."""
    return FREQUENCY_RANGE[1] * pendulum_frequency(hip_height, gravity)


def hip_height_of(model: mujoco.MjModel, data: mujoco.MjData, hips: list[int],
                  root_joint: int) -> float:
    """m, the mean height of the legs' first joints `hips` (ids) in `data` (after
    mj_kinematics, floor at z = 0), or the root's height for a creature without legs."""
    return (float(np.mean(data.xanchor[hips, 2])) if hips
            else float(data.qpos[model.jnt_qposadr[root_joint] + 2]))


def from_model(model: mujoco.MjModel, data: mujoco.MjData, joints: NDArray[np.int_],
               hips: list[int], root_joint: int
               ) -> tuple[dict[str, NDArray[np.float64]], float]:
    """shape_bounds of the actuated `joints` (ids) of `model` standing as in `data` (after
    mj_forward, floor at z = 0), and the hip height used (`hip_height_of`)."""
    joint_range = np.array([joint_range_of(model, int(j)) for j in joints])
    hip_height = hip_height_of(model, data, hips, root_joint)
    gravity = float(np.linalg.norm(model.opt.gravity))
    return shape_bounds(joint_range, hip_height, gravity), hip_height


def describe(bounds: dict[str, NDArray[np.float64]], hip_height: float) -> str:
    """One log line: the intervals and where they come from."""
    a_max = bounds["a"][:, 1]
    low, high = bounds["omega"][0] / (2.0 * math.pi)
    return (f"search intervals from the shape: a up to half each joint's range, at most "
            f"{MAX_MAGNITUDE:g} rad ({a_max.min():.2f} to {a_max.max():.2f} rad); frequency "
            f"{low:.2f} to {high:.2f} Hz, {FREQUENCY_RANGE[0]:g} to {FREQUENCY_RANGE[1]:g} x "
            f"sqrt(g / l) / 2 pi for hip height l = {hip_height:.3f} m")
