"""The configs travel with the package: a wheel, not only this checkout, runs `evogen-dist`."""

import os
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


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
