"""`evogen-analyze atlas` end to end (issue 19): real tiny runs of two styles of the
quadruped (style.mode=constraint, a target speed each) and one hexapod run, made in parallel
by the installed `evogen-dist`; the atlas's JSON is checked against `evogen-analyze test
--json` of each run, its figures as images.
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from conftest import command
from evogen_dist.analysis.atlas import AtlasPoint, agrees, format_atlas, middle
from evogen_dist.analysis.gait_pattern import Pattern
from test_analysis import ANALYZE, analyze, assert_real_image, one_error_line

TINY = ["optimizer.popsize=6", "optimizer.max_generations=2", "sim.duration=0.5",
        "validation.candidates=0"]
RUNS = {  # file stem: overrides
    "trot": ["sharing=mirrored", "style=trot", "style.mode=constraint",
             "cost.distance=steady", "cost.target_speed_bl=0.5"],
    "pace": ["sharing=mirrored", "style=pace", "style.mode=constraint",
             "cost.distance=steady", "cost.target_speed_bl=1.0", "seed=1"],
    "hexapod": ["creature=hexapod", "optimizer.max_generations=1"],
}
ROOT = Path(__file__).resolve().parents[1]
SECONDS = "1.5"  # the test's length: enough for a few strides of the footfall


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("atlas")
    procs = [subprocess.Popen(command([*TINY, *overrides, f"run.path={root / stem}.h5"]),
                              cwd=root, text=True, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE) for stem, overrides in RUNS.items()]
    for proc in procs:
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
    return root


@pytest.mark.integration
def test_the_atlas_is_the_test_of_each_run_grouped_by_style(run_dir, tmp_path):
    quadrupeds = [run_dir / "trot.h5", run_dir / "pace.h5"]
    tests = [subprocess.Popen([ANALYZE, "test", str(path), "--seconds", SECONDS, "--json",
                               "--no-progress"], text=True, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE) for path in quadrupeds]
    out = tmp_path / "atlas.png"
    proc = analyze("atlas", *quadrupeds, "-o", out, "--seconds", SECONDS, "--json",
                   "--no-progress")
    assert proc.returncode == 0, proc.stderr
    points = json.loads(proc.stdout)
    assert [p["file"] for p in points] == [str(path) for path in quadrupeds]
    for point, test, style, target in zip(points, tests, ("trot", "pace"), (0.5, 1.0)):
        stdout, _ = test.communicate(timeout=180)
        report = json.loads(stdout)
        footfall = report["footfall"]
        label = (f"{footfall['pattern']} ({footfall['variant']})" if footfall["variant"]
                 else footfall["pattern"])
        assert point == {
            "file": point["file"], "style": style,
            "target_speed_m_s": pytest.approx(target * report["body_length_m"]),
            "target_speed_bl_s": pytest.approx(target),
            "speed_m_s": report["speed_m_s"], "speed_bl_s": report["speed_bl_s"],
            "cost_of_transport": report["cost_of_transport"], "pattern": label,
            "pattern_reason": footfall["reason"],
            "agreed": footfall["pattern"] == style, "passed": report["passed"]}
        assert test.returncode == (0 if report["passed"] else 1)
    image = assert_real_image(out)
    assert image.shape[1] > image.shape[0]  # the plot and its legends beside it
    diagrams = assert_real_image(tmp_path / "atlas_footfall.png")
    assert diagrams.shape[1] > 1.5 * diagrams.shape[0]  # two styles side by side
    assert sorted(p.name for p in tmp_path.iterdir()) == ["atlas.png", "atlas_footfall.png"]



@pytest.mark.integration
def test_the_styles_table_is_the_atlas_of_the_finished_runs(run_dir, tmp_path):
    out, figures = tmp_path / "styles.json", tmp_path / "img"
    proc = subprocess.run([sys.executable, str(ROOT / "bench" / "styles.py"),
                           str(run_dir / "hexapod.h5"), str(run_dir / "pace.h5"),
                           str(run_dir / "trot.h5"), "--seconds", SECONDS, "--no-readme",
                           "--out", str(out), "--figures", str(figures)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    saved = json.loads(out.read_text())
    # a part per creature, the quadruped's first; in each, the legend's order and the
    # table's (walk trot pace bound pronk), whatever the command's
    quadruped, hexapod = saved["creatures"]
    assert (quadruped["creature"], hexapod["creature"]) == ("quadruped", "hexapod")
    assert [Path(p["file"]).name for p in quadruped["points"]] == ["trot.h5", "pace.h5"]
    assert [Path(p["file"]).name for p in hexapod["points"]] == ["hexapod.h5"]
    assert quadruped["left_out"] == [] and quadruped["ranks"] == 1
    assert "style=… " in quadruped["how"] and "cost.target_speed_bl=…" in quadruped["how"]
    assert "cost.distance=steady" in quadruped["how"] and "run.path" not in quadruped["how"]
    assert proc.stdout.index("### The quadruped") < proc.stdout.index("### The hexapod")
    rows = [line for line in proc.stdout.splitlines() if line.startswith("| trot")
            or line.startswith("| pace")]
    assert [row.split(" | ")[0] for row in rows] == ["| trot", "| pace"]
    for row, p in zip(rows, quadruped["points"]):
        cells = row.strip("| ").split(" | ")
        assert cells[1:4] == [f"{p['target_speed_bl_s']:.1f}", f"{p['speed_bl_s']:.2f}",
                              f"{p['speed_m_s']:.2f}"]
        assert cells[-1] == ("pass" if p["passed"] else "**fail**")
    for creature in ("quadruped", "hexapod"):
        assert_real_image(figures / f"{creature}.png")
        assert_real_image(figures / f"{creature}_footfall.png")


@pytest.mark.integration
def test_runs_of_different_creatures_are_refused_in_one_line(run_dir, tmp_path):
    out = tmp_path / "atlas.png"
    proc = analyze("atlas", run_dir / "trot.h5", run_dir / "hexapod.h5", "-o", out)
    assert proc.returncode == 2
    line = one_error_line(proc)
    assert "expected runs of one creature" in line
    assert f"{run_dir / 'trot.h5'} (quadruped" in line
    assert f"{run_dir / 'hexapod.h5'} (hexapod" in line
    assert proc.stdout == "" and not any(tmp_path.iterdir())


@pytest.mark.integration
def test_a_bad_figure_name_is_refused_before_any_replay(run_dir, tmp_path):
    proc = analyze("atlas", run_dir / "trot.h5", "-o", tmp_path / "atlas.txt")
    assert proc.returncode == 2
    assert "-o: expected a .png, .pdf or .svg file" in one_error_line(proc)
    assert not any(tmp_path.iterdir())


def test_a_style_agrees_with_its_pattern_by_name_and_a_gallop_by_its_variant():
    assert agrees("trot", Pattern("trot")) is True
    assert agrees("walk", Pattern("walk", "diagonal sequence")) is True
    assert agrees("gallop_rotary", Pattern("gallop", "rotary")) is True
    assert agrees("gallop_rotary", Pattern("gallop", "transverse")) is False
    assert agrees("pace", Pattern("unclassified", reason="nearest: trot")) is False
    assert agrees("bound", None) is False  # the replay diverged
    assert agrees("none", Pattern("trot")) is None


def _point(speed: float, pattern: str | None) -> AtlasPoint:
    return AtlasPoint(file=f"{speed}.h5", style="trot", target_speed_m_s=None,
                      target_speed_bl_s=None, speed_m_s=speed, speed_bl_s=speed,
                      cost_of_transport=1.0, pattern=pattern, pattern_reason=None,
                      agreed=False, passed=False)


def test_the_footfall_shown_is_the_run_nearest_the_median_speed():
    points = [_point(0.9, "trot"), _point(0.2, "trot"), _point(0.5, "pace"),
              _point(0.45, None)]
    assert middle(points, [1, 3, 2, 0]) == 2  # 0.45 diverged: not drawn, not counted
    assert middle(points, [3]) is None


def test_the_text_lists_the_runs_by_style_and_speed():
    points = [_point(0.9, "trot"), replace(_point(0.5, "pace"), style="pace"),
              _point(0.2, None)]
    lines = format_atlas(points).splitlines()
    assert [line.split()[0] for line in lines[1:]] == ["trot", "trot", "pace"]
    assert "0.20" in lines[1] and "diverged" in lines[1] and "0.90" in lines[2]
