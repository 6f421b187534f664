"""`view`: MuJoCo's interactive viewer on the replayed gait, where a display exists.

The candidate's signals run in real time from the logged start state and start over every
`seconds`; the camera tracks the creature and can be turned with the mouse.
"""

from __future__ import annotations

import os
import sys
import time

from evogen_dist.runlog import Run

from evogen_dist.analysis.errors import EnvironmentProblem
from evogen_dist.analysis.runs import Candidate

_SYNC_HZ = 60.0


def require_display() -> None:
    """Raise EnvironmentProblem (one line) where no window can be opened."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                 or os.environ.get("WAYLAND_DISPLAY")):
        raise EnvironmentProblem("view: no display here (DISPLAY is not set); render the gait "
                                 "offscreen instead: evogen-analyze video RUN.h5")


def view(run: Run, cand: Candidate, *, seconds: float) -> None:
    """Show `cand` walking until the viewer window is closed."""
    import mujoco
    import mujoco.viewer

    from evogen_dist.analysis.body import body_of, joint_params
    from evogen_dist.analysis.replay import reference_ctrl
    from evogen_dist.analysis.runs import config

    cfg = config(run)
    body = body_of(run, cfg)
    params = cand.joint_params
    if params is None:
        params = joint_params(run, cfg, body, cand.genome)
    model, dt = body.model, body.timestep
    n_steps = max(1, round(seconds / dt))
    ctrl = reference_ctrl(params, n_steps=n_steps, timestep=dt, signal=cfg.signal,
                          actuator_joint=body.actuator_joint, ctrl_range=body.ctrl_range)
    data = mujoco.MjData(model)

    def reset() -> None:
        mujoco.mj_resetData(model, data)
        data.qpos[:] = run.header.init_qpos
        data.qvel[:] = run.header.init_qvel
        mujoco.mj_forward(model, data)

    reset()
    try:
        handle = mujoco.viewer.launch_passive(model, data)
    except Exception as exc:  # glfw: no display, no OpenGL
        raise EnvironmentProblem(f"view: cannot open MuJoCo's viewer: {type(exc).__name__}: "
                                 f"{' '.join(str(exc).split())}") from None
    steps_per_sync = max(1, round(1.0 / (_SYNC_HZ * dt)))
    with handle:
        handle.cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        handle.cam.trackbodyid = body.root_body
        handle.cam.distance = max(1.0, 3.0 * body.body_length)
        k, start = 0, time.perf_counter()
        while handle.is_running():
            if k == n_steps:
                reset()
                k, start = 0, time.perf_counter()
            with handle.lock():
                data.ctrl[:] = ctrl[k]
                mujoco.mj_step(model, data)
            k += 1
            if k % steps_per_sync == 0:
                handle.sync()
                lag = start + k * dt - time.perf_counter()
                if lag > 0:
                    time.sleep(lag)
