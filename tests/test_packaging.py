"""The configs travel with the package: a wheel, not only this checkout, runs `evogen-dist`."""

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.integration
def test_wheel_carries_the_configs_and_the_analysis(tmp_path):
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps",
                    "-q", "-w", str(tmp_path), str(ROOT)], check=True, capture_output=True)
    wheel = next(tmp_path.glob("evogen_dist-*.whl"))
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    assert (site / "evogen_dist/conf/creature/quadruped.yaml").exists()
    env = {**os.environ, "PYTHONPATH": str(site)}
    where = subprocess.run(
        [sys.executable, "-c", "import evogen_dist.conf as c; print(c.__file__)"],
        env=env, capture_output=True, text=True, check=True, cwd=tmp_path)
    assert where.stdout.startswith(str(site))  # the wheel's copy, not the checkout's
    cfg = subprocess.run([sys.executable, "-m", "evogen_dist.cli", "--cfg", "job",
                          "creature=hexapod", "sharing=mirrored"],
                         env=env, capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert cfg.returncode == 0, cfg.stderr
    assert "name: hexapod" in cfg.stdout and "mode: mirrored" in cfg.stdout
    analyze = subprocess.run([sys.executable, "-m", "evogen_dist.analysis.cli", "--help"],
                             env=env, capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert analyze.returncode == 0 and "summary" in analyze.stdout


def _bounds() -> dict[str, str]:
    """{package: lowest allowed version} of pyproject.toml's runtime and test dependencies."""
    import tomllib

    from packaging.requirements import Requirement

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    lowest = {}
    for line in project["dependencies"] + project["optional-dependencies"]["test"]:
        requirement = Requirement(line)
        floors = [s.version for s in requirement.specifier if s.operator == ">="]
        assert len(floors) == 1, f"{line}: expected one lower bound"
        lowest[requirement.name] = floors[0]
    return lowest


def test_ci_tests_the_lowest_version_of_every_dependency():
    """.ci/oldest.txt pins each dependency at its lower bound, so CI's second run of the
    suite tests the bounds that pyproject.toml promises."""
    from packaging.version import Version

    pins = {}
    for line in (ROOT / ".ci" / "oldest.txt").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, version = line.split("==")
            pins[name.strip()] = version.strip()
    lowest = _bounds()
    assert set(pins) == set(lowest)
    for name, floor in lowest.items():
        assert Version(pins[name]) == Version(floor), f"{name}: {pins[name]}, floor {floor}"


def test_installed_versions_lie_within_the_bounds():
    """The environment the suite runs in is one that pyproject.toml allows (a venv set up by
    hand with a newer MuJoCo would test a version no user gets)."""
    from importlib.metadata import version

    import tomllib
    from packaging.requirements import Requirement

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    for line in project["dependencies"]:
        requirement = Requirement(line)
        assert requirement.specifier.contains(version(requirement.name)), \
            f"{requirement.name} {version(requirement.name)} is outside {requirement.specifier}"
