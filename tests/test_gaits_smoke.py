"""A one-creature, one-seed, small-budget run of bench/gaits.py: the table comes from real runs."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration  # real mpirun / SLURM / subprocess jobs

ROOT = Path(__file__).resolve().parents[1]


def test_gaits_script_learns_tests_and_tabulates(tmp_path):
    out = tmp_path / "gaits.json"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "gaits.py"), "--creatures", "hexapod",
         "--sharing", "mirrored", "--seeds", "0", "--generations", "2", "--no-readme",
         "--out", str(out), "--runs-dir", str(tmp_path / "runs")],
        capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    rows = json.loads(out.read_text())["rows"]
    assert len(rows) == 1 and rows[0]["creature"] == "hexapod" and rows[0]["seed"] == 0
    # the row is the 60 s test of the run it learned, as anyone reruns it from the file
    test = subprocess.run([str(Path(sys.executable).parent / "evogen-analyze"), "test",
                           str(tmp_path / "runs" / "hexapod-mirrored-seed0.h5"), "--json",
                           "--no-progress"], capture_output=True, text=True, timeout=300)
    report = json.loads(test.stdout)
    assert test.returncode == (0 if report["passed"] else 1)
    for key in ("speed_bl_s", "drift_ratio", "max_abs_yaw_deg", "fell", "passed", "checks"):
        assert rows[0][key] == report[key], key
    assert "| hexapod | mirrored | " in proc.stdout
    # the footfall column: the pattern the test classified, counted in the group's cell
    footfall = report["footfall"]
    assert rows[0]["pattern"] == (f"{footfall['pattern']} ({footfall['variant']})"
                                  if footfall["variant"] else footfall["pattern"])
    assert "| footfall pattern |" in proc.stdout
    assert proc.stdout.splitlines()[-1].endswith(f"| {rows[0]['pattern']} 1 |")

    # A creature that is neither a built-in nor a file is refused before anything is learned,
    # and the rows are kept as they are.
    before = out.read_text()
    for wrong in ("dm_quadruped", str(tmp_path / "missing.xml")):
        proc = subprocess.run(
            [sys.executable, str(ROOT / "bench" / "gaits.py"), "--creatures", wrong,
             "--seeds", "0", "--no-readme", "--out", str(out), "--update"],
            capture_output=True, text=True, timeout=60, cwd=tmp_path)
        assert proc.returncode != 0 and len(proc.stderr.strip().splitlines()) == 1
        assert "--creatures" in proc.stderr and out.read_text() == before
    # --update keeps that row; a run that cannot start becomes a failing row with its error,
    # and the grid goes on.
    broken = tmp_path / "broken.xml"
    broken.write_text("<mujoco><worldbody><body>")
    proc = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "gaits.py"), "--creatures", str(broken),
         "--sharing", "mirrored", "--seeds", "0", "--generations", "2", "--no-readme",
         "--out", str(out), "--update"], capture_output=True, text=True, timeout=300,
        cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    rows = json.loads(out.read_text())["rows"]
    assert [r["creature"] for r in rows] == ["hexapod", "broken.xml"]
    assert rows[1]["passed"] is False and "evogen-dist exited 2" in rows[1]["error"]
    assert "| broken.xml | mirrored | 0/1 (none; error: 0) |" in proc.stdout
