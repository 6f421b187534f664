"""Styles on request: README's styles table and gait atlas from real runs (issue 19).

    python bench/styles.py /work/runs/atlas      # its *.h5 files; the finished ones count
    python bench/styles.py --table-only                      # README from bench/results/

Runs `evogen-analyze atlas RUNS -o docs/img/atlas/CREATURE.png --seconds 60 --json` on the
finished run files among RUNS of each creature (a live or interrupted one is left out, and
named), keeps the points in bench/results/styles.json, and writes README's section between
<!-- styles:start --> and <!-- styles:end -->, a part per creature: per style and target
speed, the speed the gait kept over the 60 s test, how far off its target, the cost of
transport, the footfall pattern the classifier found, and the test's verdict; then the atlas
and its footfall diagrams. The runs' own command lines (from the files) say how they were
learned.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from datetime import datetime, timezone
from pathlib import Path

import readme
from evogen_dist.analysis.runs import config, find_run_files
from evogen_dist.runlog import open_run

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
RESULTS = ROOT / "bench" / "results" / "styles.json"
FIGURES = Path("docs/img/atlas")  # CREATURE.png, relative to ROOT as README links them
MARKERS = readme.markers("styles")
ORDER = ("walk", "trot", "pace", "bound", "pronk", "tripod", "ripple", "wave")  # the tables'
CREATURES = ("quadruped", "hexapod", "biped_ball")  # the section's order; others after these


def finished(paths: list[Path]) -> tuple[list[Path], list[Path]]:
    """The finished run files among `paths`, and the others."""
    done = [p for p in paths if open_run(p).state == "finished"]
    return done, [p for p in paths if p not in done]


def how_learned(paths: list[Path]) -> str:
    """The runs' command lines (each file's header) as one: the words they share, and KEY=…
    for the overrides that differ between them; run.path (the file) left out."""
    commands = [[w for w in open_run(p).header.command.split() if not w.startswith("run.path=")]
                for p in paths]
    shared = [word for word in commands[0] if all(word in c for c in commands[1:])]
    varying = dict.fromkeys(word.split("=", 1)[0] + "=…" for c in commands for word in c
                            if word not in shared and "=" in word)
    return " ".join([*shared, *varying])


def order(style: str) -> tuple[int, str]:
    """A style's place: in ORDER, then the others by name."""
    return (ORDER.index(style) if style in ORDER else len(ORDER), style)


def table(points: list[dict]) -> str:
    """Markdown: one row per run, styles in ORDER (then by name), targets ascending."""
    rows = sorted(points, key=lambda p: (order(p["style"]), p["target_speed_bl_s"] or 0.0))
    lines = ["| style | target (BL/s) | speed (BL/s) | speed (m/s) | off target "
             "| cost of transport | footfall pattern | as asked | 60 s test |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for p in rows:
        target = p["target_speed_bl_s"]
        off = "-" if target is None else f"{round(100 * (p['speed_bl_s'] / target - 1)):+d} %"
        cot = "-" if p["cost_of_transport"] is None else f"{p['cost_of_transport']:.2f}"
        asked = {True: "yes", False: "**no**", None: "-"}[p["agreed"]]
        lines.append(f"| {p['style']} | {'-' if target is None else f'{target:.1f}'} | "
                     f"{p['speed_bl_s']:.2f} | {p['speed_m_s']:.2f} | {off} | {cot} | "
                     f"{pattern(p)} | {asked} | "
                     f"{'pass' if p['passed'] else '**fail**'} |")
    return "\n".join(lines)


def pattern(point: dict) -> str:
    """The classified footfall, and for an unclassified one the classifier's reason."""
    if point["pattern"] is None:
        return "diverged"
    if point["pattern"] == "unclassified":
        return f"unclassified ({point['pattern_reason']})"
    return point["pattern"]


def part(atlas: dict) -> list[str]:
    """README's lines for one creature: how its runs were made, the table, the two figures."""
    points, figure = atlas["points"], Path(atlas["figure"])
    diagrams = figure.with_name(f"{figure.stem}_footfall{figure.suffix}")
    passed = sum(p["passed"] for p in points)
    agreed = sum(bool(p["agreed"]) for p in points)
    left_out = (f" Not finished when this was made, left out: "
                f"{', '.join(f'`{Path(p).name}`' for p in atlas['left_out'])}."
                if atlas["left_out"] else "")
    return [
        f"### The {atlas['creature']}", "",
        f"Each row: `mpirun -n {atlas['ranks']} {atlas['how']}` (the runs' own command "
        f"lines; {len(points)} runs). {passed}/{len(points)} pass the test; "
        f"{agreed}/{len(points)} are classified as the style asked for.{left_out}", "",
        table(points), "",
        "Cost of transport against speed, one curve per style; filled: classified as asked, "
        "cross: failed the test, grey tick: the target speed:", "",
        f"![gait atlas of the {atlas['creature']}]({figure.as_posix()})", "",
        "The footfall of each style, the run nearest the middle of its speeds:", "",
        f"![footfall diagrams of the {atlas['creature']}]({diagrams.as_posix()})", ""]


def block(saved: dict) -> str:
    """README's section: what each row is, then a part per creature."""
    return "\n".join([
        MARKERS[0], "## Styles on request: a gait atlas", "",
        "Each row is a run learned with a style fixed (`style.mode=constraint`) and a target "
        "speed, then the 60 s test of the run's gait as `evogen-analyze test RUN.h5` does it "
        "(pass: no fall, at least 90 % of the target speed, sideways drift <= 0.25 of the "
        "distance, yaw within 45°) and the footfall pattern of that replay "
        "([docs/analysis.md](docs/analysis.md#atlas-cost-of-transport-against-speed-"
        "one-curve-per-style)). The atlases plot cost of transport against speed, one curve "
        "per style, after Hoyt and Taylor (1981), whose horses have an energy-optimal speed "
        f"in each gait. Made by `{saved['made_by']}` on {saved['date']}.", "",
        *[line for atlas in saved["creatures"] for line in part(atlas)], MARKERS[1]])


def creature_of(path: Path) -> str:
    """The run's creature: the built-in's name, or the MJCF file's stem."""
    cfg = config(open_run(path)).creature
    return Path(cfg.path).stem if cfg.name == "mjcf" else str(cfg.name)


def measure(paths: list[str], seconds: str, figures: Path) -> dict:
    """The atlas of each creature's finished runs among `paths` (files, or folders of *.h5),
    drawn into figures/CREATURE.png, and how it was made."""
    explicit, found = find_run_files(paths)
    done, left_out = finished([*explicit, *found])
    if not done:
        raise SystemExit("no finished run among the files given")
    creature = {p: creature_of(p) for p in [*done, *left_out]}
    style = {p: config(open_run(p)).style.name for p in done}
    atlases = []
    for name in sorted({creature[p] for p in done}, key=lambda c: (
            CREATURES.index(c) if c in CREATURES else len(CREATURES), c)):
        runs = sorted((p for p in done if creature[p] == name),  # the legend's order
                      key=lambda p: order(style[p]))
        figure = figures / f"{name}.png"
        atlas = subprocess.run([str(BIN / "evogen-analyze"), "atlas", *map(str, runs), "-o",
                                str(ROOT / figure), "--seconds", seconds, "--json"],
                               capture_output=True, text=True)
        if atlas.returncode != 0:
            raise SystemExit(f"evogen-analyze atlas exited {atlas.returncode}: "
                             f"{atlas.stderr.strip()[-300:]}")
        atlases.append({"creature": name, "points": json.loads(atlas.stdout),
                        "figure": figure.as_posix(), "how": how_learned(runs),
                        "ranks": open_run(runs[0]).header.n_ranks,
                        "left_out": [str(p) for p in left_out if creature[p] == name]})
    return {"creatures": atlases,
            "made_by": " ".join(["python bench/styles.py", *sys.argv[1:]]),
            "date": datetime.now(timezone.utc).strftime("%Y-%m-%d")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="*", metavar="RUN.h5|DIR")
    parser.add_argument("--seconds", default="60", help="the test's length, s (60)")
    parser.add_argument("--out", type=Path, default=RESULTS,
                        help=f"the points JSON (default {RESULTS.relative_to(ROOT)})")
    parser.add_argument("--figures", type=Path, default=FIGURES,
                        help=f"the atlases' folder, relative to the checkout (default "
                             f"{FIGURES}): CREATURE.png and CREATURE_footfall.png")
    parser.add_argument("--table-only", action="store_true",
                        help="README's section from --out")
    parser.add_argument("--no-readme", action="store_true")
    args = parser.parse_args()
    if args.table_only:
        saved = json.loads(args.out.read_text())
    elif not args.runs:
        parser.error("expected run files (or --table-only)")
    else:
        saved = measure(args.runs, args.seconds, args.figures)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(saved, indent=1))
    if not args.no_readme:
        readme.write_section("styles", block(saved))
    print(block(saved))


if __name__ == "__main__":
    main()
