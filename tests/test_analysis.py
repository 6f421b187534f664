"""`evogen-analyze` end to end: real runs of the installed `evogen-dist` (one under mpirun),
every command as a subprocess, real offscreen rendering.

The session makes one small sweep (2 sharing modes x 2 seeds, one run on 2 MPI ranks) in
parallel; the other tests read it. The replay tests check the 60 s test against the log and
against a plain mj_step loop over the logged model.
"""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import subprocess
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest

from conftest import BIN, command
from evogen_dist.runlog import open_run

pytestmark = pytest.mark.integration  # every test reads runs made by real mpirun jobs

ANALYZE = str(BIN / "evogen-analyze")
TINY = ["optimizer.popsize=6", "optimizer.max_generations=3", "sim.duration=0.5"]
SWEEP = [("per_joint", 0, None), ("per_joint", 1, None), ("mirrored", 0, 2), ("mirrored", 1, None)]
SCHEMA_1_FILE = Path(__file__).parent / "data" / "schema1_quadruped.h5"  # evogen-dist 9ba13ea


def analyze(*args: str, env: dict | None = None, timeout: float = 180
            ) -> subprocess.CompletedProcess:
    return subprocess.run([ANALYZE, *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env={**os.environ, **(env or {})})


def one_error_line(proc: subprocess.CompletedProcess) -> str:
    """The stderr of a failed command: exactly one line, `evogen-analyze: error: ...`."""
    lines = [line for line in proc.stderr.replace("\r", "\n").splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("evogen-analyze: error: "), lines[0]
    assert "Traceback" not in proc.stderr
    return lines[0]


@pytest.fixture(scope="session")
def sweep(tmp_path_factory) -> Path:
    """A SLURM-like sweep folder: one run per subfolder, made in parallel."""
    root = tmp_path_factory.mktemp("sweep")
    procs = []
    for sharing, seed, ranks in SWEEP:
        folder = root / f"{sharing}-seed{seed}"
        folder.mkdir()
        args = [*TINY, f"sharing={sharing}", f"seed={seed}", f"run.path={folder / 'run.h5'}"]
        procs.append(subprocess.Popen(command(args, ranks), cwd=folder, text=True,
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE))
    for proc in procs:
        out, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
    return root


@pytest.fixture(scope="session")
def run_path(sweep) -> Path:
    return sweep / "per_joint-seed0" / "run.h5"


@pytest.fixture(scope="session")
def run(run_path):
    with open_run(run_path) as logged:
        return logged


# -- summary ---------------------------------------------------------------------------------


def test_summary_text_and_json(run_path, run, sweep):
    proc = analyze("summary", run_path)
    assert proc.returncode == 0, proc.stderr
    assert "finished" in proc.stdout and "quadruped" in proc.stdout
    assert "body lengths/s" in proc.stdout

    s = json.loads(analyze("summary", run_path, "--json").stdout)
    g, i = run.best.generation, run.best.index
    assert s["state"] == "finished" and s["generations"] == 3 and s["evaluations"] == 18
    assert s["best"]["cost"] == run.best.cost
    assert s["best"]["distance_m"] == run.distance[g, i]
    assert s["best"]["speed_m_s"] == pytest.approx(run.distance[g, i] / 0.5)
    assert s["best"]["terms"]["distance"] == run.best.terms[0]
    assert s["wall_time_s"] == run.elapsed_s[-1]
    assert s["n_ranks"] == 1 and s["popsize"] == 6
    gait = run.gait
    assert s["gait"] == {"generation": gait.generation, "index": gait.index,
                         "cost": run.costs[gait.generation, gait.index],
                         "validated": gait.validated, "tried": gait.tried, "validation_s": 60.0}
    assert f"gait      generation {gait.generation}, index {gait.index}" in proc.stdout

    mpi = json.loads(analyze("summary", sweep / "mirrored-seed0" / "run.h5", "--json").stdout)
    assert mpi["n_ranks"] == 2 and mpi["sharing"] == "mirrored"


# -- figures ---------------------------------------------------------------------------------


def assert_real_image(path: Path, min_width: int = 400, min_height: int = 250) -> np.ndarray:
    """An image file of a reasonable size that is not one flat colour."""
    import imageio.v3 as iio

    image = iio.imread(path)
    assert image.ndim == 3 and image.shape[0] >= min_height and image.shape[1] >= min_width
    rgb = image[..., :3].reshape(-1, 3)
    assert rgb.std(axis=0).max() > 10, f"{path} is nearly one colour"
    assert len(np.unique(rgb[::7], axis=0)) > 50, f"{path} has almost no distinct colours"
    return image


def test_figures_png_and_pdf(run_path, tmp_path):
    out = tmp_path / "figs"
    proc = analyze("figures", run_path, "-o", out)
    assert proc.returncode == 0, proc.stderr
    names = ("convergence", "terms_sigma", "trajectories", "signal_family", "signal_map")
    for name in names:
        assert_real_image(out / f"{name}.png")
        pdf = (out / f"{name}.pdf").read_bytes()
        assert pdf.startswith(b"%PDF") and len(pdf) > 2000
    assert sorted(p.name for p in out.iterdir()) == sorted(
        f"{n}.{ext}" for n in names for ext in ("png", "pdf"))
    # Figure 3's colour map: red where f > 0, blue where f < 0, in similar amounts.
    image = assert_real_image(out / "signal_map.png")[..., :3].astype(int)
    red = ((image[..., 0] > 200) & (image[..., 1] < 60) & (image[..., 2] < 60)).mean()
    blue = ((image[..., 2] > 200) & (image[..., 0] < 60) & (image[..., 1] < 60)).mean()
    assert red > 0.05 and blue > 0.05 and 0.5 < red / blue < 2


# -- the 60 s test ---------------------------------------------------------------------------


def plain_replay(run, ctrl: np.ndarray, n_steps: int) -> float:
    """Forward distance of the root after n_steps of a plain mj_step loop over the logged
    model from init_qpos/init_qvel with ctrl (T, nu)."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(run.header.model_xml, run.header.assets)
    data = mujoco.MjData(model)
    data.qpos[:] = run.header.init_qpos
    data.qvel[:] = run.header.init_qvel
    root = int(np.flatnonzero(model.jnt_type == mujoco.mjtJoint.mjJNT_FREE)[0])
    x = model.jnt_qposadr[root]
    for k in range(n_steps):
        data.ctrl[:] = ctrl[k]
        mujoco.mj_step(model, data)
    return float(data.qpos[x] - run.header.init_qpos[x])


def learning_episode_test(run_path) -> tuple[dict, float]:
    """`test` of the run's gait over its learning episode, and the logged distance."""
    with open_run(run_path) as run:
        gait = run.gait  # what `test` replays by default
        proc = analyze("test", run_path, "--seconds", run.header.duration, "--json")
        assert proc.returncode in (0, 1), proc.stderr
        result = json.loads(proc.stdout)
        assert result["planned_s"] == pytest.approx(run.header.duration)
        assert (result["generation"], result["index"]) == (gait.generation, gait.index)
        return result, run.distance[gait.generation, gait.index]


def test_test_over_the_learning_episode_equals_the_log(run_path):
    result, logged = learning_episode_test(run_path)  # the default: reflex
    assert result["distance_m"] == logged  # bitwise: the same physics and feedback


def test_an_open_loop_test_equals_the_log_and_mj_step(tmp_path):
    path = tmp_path / "open.h5"
    proc = subprocess.run(command([*TINY, "feedback.law=open_loop", "validation.candidates=0",
                                   f"run.path={path}"]), capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    result, logged = learning_episode_test(path)
    assert result["distance_m"] == logged
    with open_run(path) as run:
        n_steps = round(result["simulated_s"] / run.header.timestep)
        assert n_steps <= run.header.n_ctrl_steps
        assert plain_replay(run, run.gait.targets, n_steps) == logged


def test_continued_signal_equals_the_logged_targets(run):
    from evogen_dist.analysis import body, replay, runs
    from evogen_dist.creatures import build_creature

    cfg = runs.config(run)
    b = body.body_of(run, cfg)
    ctrl = replay.reference_ctrl(run.gait.joint_params, n_steps=run.header.n_ctrl_steps,
                                 timestep=b.timestep, signal=cfg.signal,
                                 actuator_joint=b.actuator_joint, ctrl_range=b.ctrl_range)
    np.testing.assert_array_equal(ctrl, run.gait.targets)
    # the replay clips where the learning did: the creature's joint ranges, as built
    creature = build_creature(cfg.creature, timestep=cfg.sim.timestep)
    np.testing.assert_array_equal(b.ctrl_range, creature.joint_range[b.actuator_joint])


def _assert_body_is_the_creatures(b, creature) -> None:
    assert b.body_length == creature.body_length
    assert b.mass == creature.mass and b.standing_height == creature.standing_height
    assert b.legs == creature.legs and b.root_qposadr == creature.root_qposadr
    np.testing.assert_array_equal(b.joint_axes, creature.joint_axes)


def test_body_from_the_file_is_the_creature_as_built(run):
    from evogen_dist.analysis import body, runs
    from evogen_dist.creatures import build_creature

    cfg = runs.config(run)
    assert run.header.body is not None  # schema 2 logs the description: nothing re-derived
    creature = build_creature(cfg.creature, timestep=cfg.sim.timestep)
    _assert_body_is_the_creatures(body.body_of(run, cfg), creature)


def test_a_schema_1_files_body_is_re_derived_as_the_creature_was_built():
    from evogen_dist.analysis import body, runs
    from evogen_dist.creatures import build_creature

    old = open_run(SCHEMA_1_FILE)
    cfg = runs.config(old)
    assert old.header.body is None
    creature = build_creature(cfg.creature, timestep=cfg.sim.timestep)
    _assert_body_is_the_creatures(body.body_of(old, cfg), creature)


@pytest.mark.parametrize("command", [["summary"], ["test", "--seconds", "0.5", "--json"],
                                     ["figures", "--only", "convergence,trajectories"]])
def test_evogen_analyze_reads_a_schema_1_file(command, tmp_path):
    extra = ["-o", str(tmp_path)] if command[0] == "figures" else []
    proc = analyze(*command, SCHEMA_1_FILE, *extra)
    assert proc.returncode in (0, 1), proc.stderr  # 1: the test's verdict, not an error
    if command[0] == "test":
        result = json.loads(proc.stdout)
        gait = open_run(SCHEMA_1_FILE).gait
        assert (result["generation"], result["index"]) == (gait.generation, gait.index)
        logged = open_run(SCHEMA_1_FILE)
        distance = logged.distance[gait.generation, gait.index]
        if logged.header.versions["mujoco"] == mujoco.__version__:  # the same physics: bitwise
            assert result["distance_m"] == distance
        else:  # MuJoCo's releases differ in the last digits (4.0.1 vs 4.1.0: about 1e-12)
            assert result["distance_m"] == pytest.approx(distance, rel=1e-9)
    if command[0] == "figures":
        assert sorted(p.name for p in tmp_path.iterdir()) == [
            "convergence.pdf", "convergence.png", "trajectories.pdf", "trajectories.png"]


def test_any_logged_candidate_replays_to_its_logged_distance(sweep):
    for name in ("per_joint-seed1", "mirrored-seed0"):
        path = sweep / name / "run.h5"
        with open_run(path) as logged:
            g, i = 0, 1 if (logged.best.generation, logged.best.index) == (0, 0) else 0
            expected = logged.distance[g, i]
            seconds = logged.header.duration
        proc = analyze("test", path, "--generation", g, "--index", i, "--seconds", seconds,
                       "--json", "--no-progress")
        assert proc.returncode in (0, 1), proc.stderr
        assert json.loads(proc.stdout)["distance_m"] == expected


def test_sixty_seconds_and_the_exit_code(run_path, run):
    proc = analyze("test", run_path, "--json")
    assert proc.returncode in (0, 1), proc.stderr
    result = json.loads(proc.stdout)
    assert result["planned_s"] == pytest.approx(60.0)
    gait = run.gait  # what the test replays by default: the run's gait
    assert (result["generation"], result["index"]) == (gait.generation, gait.index)
    assert result["candidate"].startswith("gait, ")
    assert result["passed"] == (proc.returncode == 0)
    assert result["body_length_m"] > 0.3 and result["mass_kg"] > 0
    if not result["fell"]:
        assert result["simulated_s"] == pytest.approx(60.0)
        assert result["speed_m_s"] == pytest.approx(result["distance_m"] / 60.0)
    assert set(result["checks"]) >= {"no fall", "speed", "drift", "heading"}
    if not result["diverged"]:
        assert np.isfinite(result["turn_rate_deg_min"])

    text = analyze("test", run_path)
    assert ("PASS" if text.returncode == 0 else "FAIL") == text.stdout.strip().splitlines()[-1]
    assert "turning" in text.stdout and "deg/min" in text.stdout

    # Thresholds decide the exit code: lax ones pass over the learning episode (the best moved
    # forward), an impossible speed fails.
    assert run.distance[run.best.generation, run.best.index] > 0
    lax = ["--seconds", run.header.duration, "--min-speed-bl", 0, "--max-drift-ratio", 1e9,
           "--max-yaw-deg", 1e9, "--allow-fall"]
    assert analyze("test", run_path, *lax).returncode == 0
    assert analyze("test", run_path, *lax, "--min-speed-bl", 1e6).returncode == 1


# -- video -----------------------------------------------------------------------------------


def creature_colour_fractions(frame: np.ndarray, rgba: np.ndarray) -> dict[tuple, float]:
    """Share of the frame's pixels whose chromaticity (rgb / sum) is that of each saturated
    geom colour: shading scales the channels, it keeps their ratios."""
    pixels = frame[..., :3].astype(float)
    total = pixels.sum(axis=-1)
    chroma = pixels / np.maximum(total, 1)[..., None]
    shares = {}
    for colour in np.unique(np.round(rgba[:, :3], 3), axis=0):
        if colour.max() - colour.min() < 0.3:  # greys and near-greys: the floor has them too
            continue
        ref = colour / colour.sum()
        match = (np.abs(chroma - ref).max(axis=-1) < 0.03) & (total > 60)
        shares[tuple(round(float(c), 2) for c in colour)] = float(match.mean())
    return shares


def test_video_gif_and_filmstrip_show_the_creature(run_path, run, tmp_path):
    import imageio.v3 as iio

    from evogen_dist.analysis import body, runs

    rgba = body.body_of(run, runs.config(run)).geom_rgba
    mp4, strip, gif = tmp_path / "gait.mp4", tmp_path / "strip.png", tmp_path / "gait.gif"
    proc = analyze("video", run_path, "-o", mp4, "--filmstrip", strip, "--seconds", 0.5,
                   "--fps", 10)
    assert proc.returncode == 0, proc.stderr
    frames = iio.imread(mp4)
    assert frames.shape == (6, 360, 640, 3)  # t = 0, 0.1, ..., 0.5 s
    first = creature_colour_fractions(frames[0], rgba)  # the standing pose, seen from behind
    assert len(first) >= 3 and sum(share > 0.001 for share in first.values()) >= 3, first
    assert first[(0.93, 0.55, 0.18)] > 0.003  # the orange torso
    last = creature_colour_fractions(frames[-1], rgba)  # wherever the gait turned it
    assert sum(share > 0.0003 for share in last.values()) >= 3 and sum(last.values()) > 0.005, last
    assert not np.array_equal(frames[0], frames[-1])  # it moved
    assert_real_image(strip, min_width=1000, min_height=150)

    proc = analyze("video", run_path, "--gif", "-o", gif, "--seconds", 0.3, "--fps", 10,
                   "--width", 320, "--height", 180, "--no-progress")
    assert proc.returncode == 0, proc.stderr
    frames = iio.imread(gif)
    assert frames.shape[:3] == (4, 180, 320)
    assert creature_colour_fractions(frames[0], rgba)[(0.93, 0.55, 0.18)] > 0.003


def test_view_without_a_display_is_one_line(run_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    proc = subprocess.run([ANALYZE, "view", str(run_path)], capture_output=True, text=True,
                          env=env, timeout=60)
    assert proc.returncode == 1
    assert "display" in one_error_line(proc)


# -- compare ---------------------------------------------------------------------------------


def test_compare_a_sweep_folder(sweep, tmp_path):
    out = tmp_path / "cmp"
    proc = analyze("compare", sweep, "-o", out)
    assert proc.returncode == 0, proc.stderr
    assert "| sharing.mode |" in proc.stdout
    rows = list(csv.DictReader(io.StringIO((out / "compare.csv").read_text())))
    assert [r["sharing.mode"] for r in rows] == ["mirrored", "per_joint"]
    for row in rows:
        assert row["n_runs"] == "2"
        costs = []
        for seed in (0, 1):
            with open_run(sweep / f"{row['sharing.mode']}-seed{seed}" / "run.h5") as logged:
                costs.append(logged.best.cost)
        assert float(row["final_cost_mean"]) == pytest.approx(np.mean(costs), rel=1e-12)
        assert float(row["final_cost_std"]) == pytest.approx(np.std(costs, ddof=1), rel=1e-9)
        assert 1 <= float(row["generations_to_90_mean"]) <= 3
    per_run = list(csv.DictReader(io.StringIO((out / "compare_runs.csv").read_text())))
    assert len(per_run) == 4
    assert (out / "compare.md").read_text().startswith("| sharing.mode |")
    assert_real_image(out / "convergence.png")


def test_compare_named_runs_pools_seeds(sweep):
    proc = analyze("compare", sweep / "per_joint-seed0" / "run.h5",
                   sweep / "per_joint-seed1" / "run.h5")
    assert proc.returncode == 0, proc.stderr
    assert "| all runs | 2 | 2 finished |" in proc.stdout


def test_compare_skips_a_broken_file_in_a_folder(sweep, tmp_path):
    folder = tmp_path / "mixed"
    shutil.copytree(sweep / "per_joint-seed0", folder / "a")
    (folder / "b").mkdir()
    (folder / "b" / "run.h5").write_text("not a run")
    proc = analyze("compare", folder)
    assert proc.returncode == 0, proc.stderr
    assert "skipped" in proc.stderr and "| all runs | 1 |" in proc.stdout


# -- watch -----------------------------------------------------------------------------------


def test_watch_once_on_a_finished_run(run_path):
    proc = analyze("watch", run_path, "--once")
    assert proc.returncode == 0, proc.stderr
    assert "finished" in proc.stdout and "best so far" in proc.stdout


def test_watch_follows_a_live_run_until_it_finishes(tmp_path):
    path = tmp_path / "live.h5"
    args = ["optimizer.popsize=6", "optimizer.max_generations=60", "sim.duration=0.5",
            f"run.path={path}"]
    writer = subprocess.Popen(command(args), cwd=tmp_path, stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not path.exists() and time.monotonic() < deadline and writer.poll() is None:
            time.sleep(0.05)
        proc = analyze("watch", path, "--interval", 0.3, timeout=180)
        assert proc.returncode == 0, proc.stderr
        assert "LIVE" in proc.stdout  # it saw the run while it was written
        assert proc.stdout.count("progress  ") >= 2  # and refreshed
        assert "the run is finished; stopped watching" in proc.stdout
        assert writer.wait(timeout=60) == 0
    finally:
        if writer.poll() is None:
            writer.kill()
            writer.wait()


# -- bad input -------------------------------------------------------------------------------


@pytest.fixture(scope="session")
def bad_files(run_path, tmp_path_factory) -> dict[str, Path]:
    import h5py

    folder = tmp_path_factory.mktemp("bad")
    text = folder / "text.h5"
    text.write_text("this is not HDF5\n")
    truncated = folder / "truncated.h5"
    data = run_path.read_bytes()
    truncated.write_bytes(data[:len(data) // 2])
    schema = folder / "schema.h5"
    shutil.copy(run_path, schema)
    with h5py.File(schema, "r+") as f:  # the test's own fixture; analysis never does this
        f.attrs["schema"] = "evogen-dist/999"
    return {"text": text, "truncated": truncated, "schema": schema,
            "missing": folder / "missing.h5", "folder": folder}


@pytest.mark.parametrize("args, expected", [
    (["summary", "{text}"], "not an HDF5 file"),
    (["summary", "{truncated}"], "truncated"),
    (["summary", "{schema}"], "schema"),
    (["summary", "{missing}"], "no such file"),
    (["summary", "{folder}"], "is a directory"),
    (["figures", "{schema}", "-o", "{folder}/x"], "schema"),
    (["test", "{run}", "--generation", "3", "--index", "0"], "--generation: expected 0 to 2"),
    (["test", "{run}", "--generation", "0", "--index", "6"], "--index: expected 0 to 5"),
    (["test", "{run}", "--generation", "0"], "both or neither"),
    (["test", "{run}", "--seconds", "0"], "expected a number > 0"),
    (["test", "{truncated}"], "truncated"),
    (["video", "{run}", "-o", "{folder}/x.avi"], "expected a .mp4 or .gif"),
    (["video", "{missing}"], "no such file"),
    (["compare", "{missing}"], "no such file"),
    (["compare", "{text}"], "not an HDF5 file"),
    (["watch", "{schema}"], "schema"),
    (["summary"], "required"),
    (["frobnicate", "{run}"], "invalid choice"),
])
def test_bad_input_is_one_line_and_exit_2(args, expected, bad_files, run_path):
    names = {**{k: str(v) for k, v in bad_files.items()}, "run": str(run_path)}
    proc = analyze(*(a.format(**names) for a in args), timeout=60)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert expected in one_error_line(proc)


def test_the_package_parser_and_help():
    proc = analyze("--help")
    assert proc.returncode == 0 and "summary" in proc.stdout and "compare" in proc.stdout
    proc = analyze("test", "--help")
    assert proc.returncode == 0 and "--min-speed-bl" in proc.stdout


HEADLIGHT_PROBE = """
from evogen_dist.analysis import render
render.select_gl_backend()  # before mujoco is imported
import mujoco, numpy as np
xml = '''<mujoco><visual><headlight active="0"/></visual><worldbody>
  <light pos="0 0 3" dir="0 0 -1" attenuation="1 0.5 0.5"/>
  <geom type="plane" size="50 50 .1" rgba=".2 .2 .2 1"/>
  <body name="root" pos="20 0 .3"><freejoint/>
    <geom type="box" size=".2 .1 .1" rgba=".05 .05 .05 1"/></body></worldbody></mujoco>'''
model = mujoco.MjModel.from_xml_string(xml)
off = int(model.vis.headlight.active)
renderer = render.FrameRenderer(model, width=96, height=64, camera=None, quality="fast",
                                root_body=1, body_length=0.4)
data = mujoco.MjData(model)
mujoco.mj_forward(model, data)
state = np.empty(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
mujoco.mj_getState(model, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
print(off, int(model.vis.headlight.active), float(model.vis.headlight.diffuse.min()),
      float(renderer.frame(state).astype(float).mean()))
renderer.close()
"""


def test_the_headlight_lights_a_dark_creature_wherever_it_walks():
    """A black box 20 m from the model's only light, the headlight switched off in the file:
    the renderer's headlight (it moves with the camera) is on, at least HEADLIGHT_DIFFUSE
    bright, and the frame is not black."""
    import sys

    from evogen_dist.analysis import render

    proc = subprocess.run([sys.executable, "-c", HEADLIGHT_PROBE], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    off, on, diffuse, brightness = proc.stdout.split()
    assert (off, on) == ("0", "1")
    assert float(diffuse) >= render.HEADLIGHT_DIFFUSE
    assert float(brightness) > 10  # of 255: the floor and the box are seen
