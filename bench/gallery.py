"""README's gallery of bring-your-own models: a filmstrip of each run's gait, with its 60 s test.

For every run file given (runs of `creature=mjcf`, e.g. those `bench/gaits.py --section byo
--runs-dir DIR` keeps), renders a filmstrip of the gait's first 4 s with `evogen-analyze video
--filmstrip` into docs/img/gallery/, replays the 60 s test (`evogen-analyze test --json`) and
writes README's gallery (between <!-- gallery:start --> and <!-- gallery:end -->) from its
entries, which bench/results/gallery.json keeps.

    python bench/gallery.py DIR/*.h5 [--no-readme]
    python bench/gallery.py DIR/go1-mirrored-seed0.h5 --update   # the others' entries kept
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from datetime import datetime, timezone
from pathlib import Path

import readme

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
IMAGES = ROOT / "docs" / "img" / "gallery"
RESULTS = ROOT / "bench" / "results" / "gallery.json"
MARKERS = readme.markers("gallery")


def model_name(run: Path) -> str:
    """The model's name from the run file's: go1-mirrored-seed0.h5 -> go1."""
    return run.stem.split("-")[0]


def settings(run: Path) -> str:
    """The overrides beyond the defaults that bench/gaits.py wrote into the run file's name
    (go1-mirrored-seed0-cost.distance_steady.h5 -> cost.distance=steady), or ""."""
    return " ".join(part.replace("_", "=", 1) for part in run.stem.split("-")[3:])


def picture(run: Path) -> dict:
    """Render the run's filmstrip and test its gait for 60 s: one gallery entry."""
    image = IMAGES / f"{model_name(run)}.png"
    image.parent.mkdir(parents=True, exist_ok=True)
    render = subprocess.run(
        [str(BIN / "evogen-analyze"), "video", str(run), "--filmstrip", str(image),
         "--frames", "4", "--seconds", "4", "--width", "320", "--height", "180",
         "--no-progress", "-o", str(image.with_suffix(".mp4"))],
        capture_output=True, text=True)
    if render.returncode != 0:
        raise SystemExit(f"{run}: evogen-analyze video exited {render.returncode}: "
                         f"{render.stderr.strip()[-300:]}")
    image.with_suffix(".mp4").unlink(missing_ok=True)  # the filmstrip is what README shows
    test = subprocess.run([str(BIN / "evogen-analyze"), "test", str(run), "--seconds", "60",
                           "--json", "--no-progress"], capture_output=True, text=True)
    if test.returncode not in (0, 1):
        raise SystemExit(f"{run}: evogen-analyze test exited {test.returncode}: "
                         f"{test.stderr.strip()[-300:]}")
    report = json.loads(test.stdout)
    return {"name": model_name(run), "settings": settings(run),
            "image": image.relative_to(ROOT).as_posix(),
            "passed": report["passed"], "speed_bl_s": report["speed_bl_s"],
            "speed_m_s": report["speed_m_s"], "fell": report["fell"]}


def block(entries: list[dict]) -> str:
    """README's gallery: one filmstrip per model, its 60 s test in the caption."""
    made = list(dict.fromkeys((e["made_by"], e["date"]) for e in entries))
    provenance = ", then ".join(f"`{command}` on {date}" for command, date in made)
    lines = [MARKERS[0], "### Gallery: the models above, walking", "",
             f"The first 4 s of each model's gait (`sharing=mirrored`, seed 0, the defaults "
             f"but for the settings named), and its 60 s test. Made by {provenance}.", ""]
    for e in entries:
        verdict = "passes" if e["passed"] else "fails"
        named = f" (`{e['settings']}`)" if e["settings"] else ""
        lines += [f"**{e['name']}**{named}: {e['speed_bl_s']:.2f} body lengths/s "
                  f"({e['speed_m_s']:.2f} m/s){', fell' if e['fell'] else ''}; {verdict} "
                  f"the 60 s test", "", f"![{e['name']}]({e['image']})", ""]
    return "\n".join(lines + [MARKERS[1]])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, metavar="RUN.h5")
    parser.add_argument("--no-readme", action="store_true")
    parser.add_argument("--update", action="store_true",
                        help=f"keep the entries of {RESULTS.relative_to(ROOT)} of the models "
                             "these runs do not picture again")
    args = parser.parse_args()
    command = " ".join(["python bench/gallery.py", *sys.argv[1:]])
    date = datetime.now(timezone.utc).strftime("%Y-%m-%d")
    names = {model_name(run) for run in args.runs}
    entries = [e for e in json.loads(RESULTS.read_text())["entries"]
               if e["name"] not in names] if args.update else []
    for run in args.runs:
        entries.append({**picture(run), "made_by": command, "date": date})
        print(f"{entries[-1]['name']}: {entries[-1]['image']}", flush=True)
    entries.sort(key=lambda e: e["name"])
    text = block(entries)
    if args.no_readme:
        print(text)
        return
    RESULTS.write_text(json.dumps({"entries": entries}, indent=1) + "\n")
    readme.write_section("gallery", text)


if __name__ == "__main__":
    main()
