"""Shared helpers: run the real `evogen-dist` (optionally under the mpich wheel's mpirun)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

BIN = Path(sys.executable).parent
# A budget small enough for tests: a few generations of short episodes.
TINY = ["optimizer.popsize=6", "optimizer.max_generations=3", "sim.duration=0.5"]


def command(args: list[str], ranks: int | None = None) -> list[str]:
    """The evogen-dist command line, under `mpirun -n ranks` when ranks is given."""
    prefix = [str(BIN / "mpirun"), "-n", str(ranks)] if ranks else []
    return prefix + [str(BIN / "evogen-dist"), *args]


def run_cli(args: list[str], ranks: int | None = None, timeout: float = 300,
            cwd: Path | None = None, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(command(args, ranks), capture_output=True, text=True, timeout=timeout,
                          cwd=cwd, env={**os.environ, **(env or {})})


def uninterrupted_run(tmp_path_factory, budget: list[str]):
    """`evogen-dist BUDGET` under mpirun -n 2 from start to end: the reference that
    interrupted and resumed runs must equal bitwise (a runlog.Run snapshot)."""
    from evogen_dist.runlog import open_run

    path = tmp_path_factory.mktemp("reference") / "ref.h5"
    proc = run_cli([*budget, f"run.path={path}"], ranks=2)
    assert proc.returncode == 0, proc.stderr
    return open_run(path)


def wait_for_generations(path: Path, n: int, proc: subprocess.Popen,
                         timeout: float = 120) -> None:
    """Wait until the run file at `path` holds `n` complete generations, while `proc` (the
    job writing it) runs."""
    from evogen_dist.runlog import open_run

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists():
            try:
                with open_run(path) as run:
                    if run.n_generations >= n:
                        return
            except ValueError:
                pass  # not yet created completely
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError(f"{path} did not reach {n} generations")


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    """A scratch cwd, so Hydra's outputs/ land in tmp."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


def compose_config(*overrides: str):
    """The typed Config that `evogen-dist OVERRIDES` would run with (conf/ defaults)."""
    from hydra import compose, initialize_config_module

    from evogen_dist.config import register_configs, to_typed

    register_configs()
    with initialize_config_module("evogen_dist.conf", version_base="1.3"):
        return to_typed(compose("config", overrides=list(overrides)))


DATA = Path(__file__).parent / "data"


def with_margins(tmp_path: Path, margin: float = 0.01) -> Path:
    """tests/data/ant_like.xml with every geom's contact margin set to `margin` m (as in
    gymnasium's ant: 0.01), written into tmp_path: its feet stand a little apart from the
    floor, inside the margin, where MuJoCo's contacts already act."""
    import mujoco

    spec = mujoco.MjSpec.from_file(str(DATA / "ant_like.xml"))
    for geom in spec.geoms:
        geom.margin = margin
    path = tmp_path / "ant_like_margins.xml"
    path.write_text(spec.to_xml())
    return path
