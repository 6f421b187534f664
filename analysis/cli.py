"""`evogen-analyze`: summaries, figures, comparisons, the 60 s test, videos and a live view.

    evogen-analyze summary RUN.h5 [--json]
    evogen-analyze figures RUN.h5 -o DIR [--format png,pdf] [--only NAME,...]
    evogen-analyze compare SWEEP_DIR | RUN.h5 ... [-o DIR] [--by KEY,...]
    evogen-analyze test RUN.h5 [--seconds 60] [--generation G --index I] [thresholds] [--json]
                             [--heading DEG@T,...] [--footfall DIAGRAM.png]
    evogen-analyze atlas RUN.h5|DIR ... -o atlas.png [--seconds 60] [--json]
    evogen-analyze robust RUN.h5 --seed S [--starts 10] [--push 0.5] [-o paths.png] [--json]
    evogen-analyze video RUN.h5 [-o gait.mp4] [--gif] [--filmstrip strip.png] [--seconds S]
    evogen-analyze view RUN.h5
    evogen-analyze watch RUN.h5 [--interval 5] [--once]

Exit codes: 0 done (test: passed; robust: every replay passed), 1 test failed (or no display
for view, or rendering failed), 2 bad input (one line on stderr: `evogen-analyze: error:
...`), 130 Ctrl-C.
Heavy modules are imported per command: `video` must choose MUJOCO_GL before mujoco loads.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path
from typing import NoReturn, Sequence

from evogen_dist.analysis.errors import UsageError

PROG = "evogen-analyze"
EXIT_OK, EXIT_FAIL, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage block) raised instead of exiting."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{self.prog.removeprefix(PROG).strip() or 'usage'}: {message}"
                         if self.prog != PROG else message)


def _float_above(low: float, *, inclusive: bool):
    """An argparse type: a finite float > low (>= low when inclusive)."""
    bound = f">= {low:g}" if inclusive else f"> {low:g}"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not (math.isfinite(value) and (value >= low if inclusive else value > low)):
            raise argparse.ArgumentTypeError(f"expected a number {bound}, got {text!r}")
        return value

    return parse


_positive_float = _float_above(0.0, inclusive=False)
_non_negative_float = _float_above(0.0, inclusive=True)


def _heading_schedule(text: str) -> tuple[tuple[float, float], ...]:
    """An argparse type: `DEG@T,...` -> ((T s, DEG in rad), ...), sorted by time."""
    schedule = []
    for item in text.split(","):
        deg, sep, at = item.partition("@")
        try:
            value, time = float(deg), float(at)
        except ValueError:
            value = time = math.nan
        if not (sep and math.isfinite(value) and math.isfinite(time) and time >= 0):
            raise argparse.ArgumentTypeError(
                f"expected DEG@T with T >= 0 s, such as 90@20, got {item!r}")
        schedule.append((time, math.radians(value)))
    return tuple(sorted(schedule))


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return value


def _candidate_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--generation", "-g", type=int, metavar="G",
                   help="replay candidate I of generation G (0-based, as in the file) "
                        "instead of the run's gait (its validated one, or its best if none "
                        "passed); needs --index")
    p.add_argument("--index", "-i", type=int, metavar="I", help="see --generation")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, description="Analyse evogen-dist runs (HDF5 run files).",
                     epilog="Exit codes: 0 ok / test passed, 1 test failed, 2 bad input.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    p = sub.add_parser("summary", help="config, progress, best cost and terms, speed, time")
    p.add_argument("run", metavar="RUN.h5")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")

    p = sub.add_parser("figures", help="convergence, terms, sigma, trajectories, signal family")
    p.add_argument("run", metavar="RUN.h5")
    p.add_argument("-o", "--out", metavar="DIR", help="output folder (default: RUN_figures/)")
    p.add_argument("--format", default="png,pdf", metavar="FMT,...",
                   help="file formats (default png,pdf)")
    p.add_argument("--only", metavar="NAME,...",
                   help="a subset of: convergence, terms_sigma, trajectories, signal_family, "
                        "signal_map")

    p = sub.add_parser("compare", help="runs side by side, grouped by the settings that differ")
    p.add_argument("runs", nargs="+", metavar="SWEEP_DIR|RUN.h5")
    p.add_argument("-o", "--out", metavar="DIR",
                   help="write compare.md, compare.csv, compare_runs.csv, convergence.png here")
    p.add_argument("--by", metavar="KEY,...",
                   help="group by these config keys (default: every key whose value differs, "
                        "seed excluded)")

    p = sub.add_parser("test", help="the paper's test: replay for ~60 s, judge speed, "
                                    "drift, falls")
    p.add_argument("run", metavar="RUN.h5")
    p.add_argument("--seconds", "-s", type=_positive_float, default=None,
                   help="test duration in s (default: the run's validation.seconds, 60)")
    _candidate_options(p)
    p.add_argument("--min-speed-bl", type=_non_negative_float, default=None,
                   help="least mean forward speed, body lengths/s (default: the run's "
                        "validation.min_speed_bl, 1.0, or 90 %% of its target speed)")
    p.add_argument("--max-drift-ratio", type=_non_negative_float, default=None,
                   help="largest |sideways drift| / forward distance (default: the run's "
                        "validation.max_drift_ratio, 0.25)")
    p.add_argument("--max-yaw-deg", type=_non_negative_float, default=None,
                   help="largest |heading change| during the test, degrees (default: the "
                        "run's validation.max_yaw_deg, 45)")
    p.add_argument("--max-cot", type=_non_negative_float, default=None,
                   help="largest cost of transport W/(m g d) (default: not checked)")
    p.add_argument("--allow-fall", action="store_true", help="a fall does not fail the test")
    p.add_argument("--early-stop", action=argparse.BooleanOptionalAction, default=None,
                   help="stop at a fall (default: as the run's sim.early_stop)")
    p.add_argument("--heading", type=_heading_schedule, default=(), metavar="DEG@T,...",
                   help="command headings (feedback.law=reflex): e.g. 90@20 turns to +90 deg "
                        "(left) at t = 20 s; judged by reaching each within 10 deg in 10 s "
                        "and holding it")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument("--footfall", metavar="FILE",
                   help="also write the replay's footfall (Hildebrand) diagram, .png, .pdf or "
                        ".svg")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")

    p = sub.add_parser("atlas", help="one creature's gaits: cost of transport against speed, "
                                     "a curve per style, and each style's footfall")
    p.add_argument("runs", nargs="+", metavar="RUN.h5|DIR",
                   help="run files, or folders searched for *.h5, all of one creature")
    p.add_argument("-o", "--out", required=True, metavar="FILE",
                   help="the figure, .png, .pdf or .svg; the footfall diagrams go beside it "
                        "as FILE_footfall with the same suffix")
    p.add_argument("--seconds", "-s", type=_positive_float, default=None,
                   help="test duration in s (default: each run's validation.seconds, 60)")
    p.add_argument("--json", action="store_true", help="print the points as JSON")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")

    p = sub.add_parser("robust", help="the 60 s test from K random starts and with pushes")
    p.add_argument("run", metavar="RUN.h5")
    _candidate_options(p)
    p.add_argument("--seed", type=int, required=True,
                   help="seed of the random starts (not the run's sim.perturbation_seed)")
    p.add_argument("--starts", type=_positive_int, default=10, help="random starts (10)")
    p.add_argument("--scale", type=_positive_float, default=0.3,
                   help="std of the start hinge velocities, rad/s (0.3)")
    p.add_argument("--push", type=_non_negative_float, default=0.5,
                   help="sideways push, m/s of root velocity, left and right (0.5)")
    p.add_argument("--push-at", type=_non_negative_float, default=10.0,
                   help="time of the push, s (10)")
    p.add_argument("--seconds", "-s", type=_positive_float, default=None,
                   help="replay duration in s (default: the run's validation.seconds, 60)")
    p.add_argument("--min-speed-bl", type=_non_negative_float, default=None,
                   help="the speed check's floor, body lengths/s (default: the run's "
                        "validation.min_speed_bl, 1.0, or 90 %% of its target speed)")
    p.add_argument("-o", "--out", metavar="FILE", help="figure of the paths (.png or .pdf)")
    p.add_argument("--json", action="store_true", help="print the results as JSON")

    p = sub.add_parser("video", help="render the gait offscreen: mp4, gif, filmstrip")
    p.add_argument("run", metavar="RUN.h5")
    p.add_argument("-o", "--out", metavar="FILE",
                   help="video file, .mp4 or .gif (default: RUN.mp4, or RUN.gif with --gif)")
    p.add_argument("--gif", action="store_true", help="write an animated GIF")
    p.add_argument("--filmstrip", metavar="PNG", help="also (or only) write a filmstrip image")
    p.add_argument("--frames", type=_positive_int, default=6,
                   help="frames in the filmstrip (default 6)")
    p.add_argument("--seconds", "-s", type=_positive_float, default=None,
                   help="duration in s (default: the learning episode)")
    _candidate_options(p)
    p.add_argument("--fps", type=_positive_int, default=30, help="frames per second (30)")
    p.add_argument("--width", type=_positive_int, default=640, help="pixels (640)")
    p.add_argument("--height", type=_positive_int, default=360, help="pixels (360)")
    p.add_argument("--camera", default=None,
                   help="camera name (default: 'track' if the model has it, else a free "
                        "camera following the creature)")
    p.add_argument("--quality", choices=("fast", "high"), default="fast",
                   help="fast: no shadows, reflections, multisampling (~4x faster on CPU)")
    p.add_argument("--heading", type=_heading_schedule, default=(), metavar="DEG@T,...",
                   help="steer (feedback.law=reflex), as in test --heading, and draw the path")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")

    p = sub.add_parser("view", help="MuJoCo's interactive viewer (needs a display)")
    p.add_argument("run", metavar="RUN.h5")
    _candidate_options(p)
    p.add_argument("--seconds", "-s", type=_positive_float, default=60.0,
                   help="start over after this many s (default 60)")

    p = sub.add_parser("watch", help="follow a live run: summary and convergence")
    p.add_argument("run", metavar="RUN.h5")
    p.add_argument("--interval", type=_positive_float, default=5.0,
                   help="s between refreshes (default 5)")
    p.add_argument("--once", action="store_true", help="print once and exit")
    return parser


# -- commands --------------------------------------------------------------------------------


def _summary(args: argparse.Namespace) -> int:
    from evogen_dist.analysis import runs, summary

    s = summary.summarize(runs.load(args.run))
    print(json.dumps(s, indent=2) if args.json else summary.format_summary(s))
    return EXIT_OK


def _split(text: str | None) -> tuple[str, ...]:
    return tuple(part.strip() for part in (text or "").split(",") if part.strip())


def _figures(args: argparse.Namespace) -> int:
    from evogen_dist.analysis import figures, runs

    formats = _split(args.format)
    bad = [f for f in formats if f not in ("png", "pdf", "svg")]
    if not formats or bad:
        raise UsageError(f"--format: expected png, pdf or svg, got {args.format!r}")
    only = _split(args.only) or figures.FIGURES
    unknown = [name for name in only if name not in figures.FIGURES]
    if unknown:
        raise UsageError(f"--only: expected names from {', '.join(figures.FIGURES)}, got "
                         f"{', '.join(unknown)}")
    run = runs.load(args.run)
    out = Path(args.out) if args.out else Path(str(run.path).removesuffix(".h5") + "_figures")
    for path in figures.write_all(run, out, formats=formats, only=only):
        print(path)
    return EXIT_OK


def _compare(args: argparse.Namespace) -> int:
    from evogen_dist.analysis import compare

    result = compare.compare(args.runs, by=_split(args.by) or None)
    print(result.markdown)
    if args.out:
        for path in compare.write(result, Path(args.out)):
            print(path, file=sys.stderr)
    return EXIT_OK


def _test(args: argparse.Namespace) -> int:
    from evogen_dist.analysis import replay, runs

    diagram = Path(args.footfall) if args.footfall else None
    if diagram is not None and diagram.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise UsageError(f"--footfall: expected a .png, .pdf or .svg file, got "
                         f"{args.footfall!r}")
    run = runs.load(args.run)
    cand = runs.candidate(run, args.generation, args.index)
    limits = dict(min_speed_bl=args.min_speed_bl, max_drift_ratio=args.max_drift_ratio,
                  max_yaw_deg=args.max_yaw_deg, allow_fall=args.allow_fall,
                  max_cot=args.max_cot)
    result = replay.run_test(run, cand, seconds=args.seconds, limits=limits,
                             early_stop=args.early_stop, progress=not args.no_progress,
                             schedule=args.heading)
    print(json.dumps(result.as_dict(), indent=2) if args.json else replay.format_test(result))
    if diagram is not None and result.footfall is None:  # the test failed: no divergence
        print(f"{PROG}: no footfall diagram: the replay diverged", file=sys.stderr)
    elif diagram is not None:
        from evogen_dist.analysis import footfall_diagram

        print(footfall_diagram.write(result.footfall, diagram,
                                     f"{runs.run_name(run)}: {cand.label}"), file=sys.stderr)
    return EXIT_OK if result.passed else EXIT_FAIL


def _atlas(args: argparse.Namespace) -> int:
    from evogen_dist.analysis import atlas, runs

    out = Path(args.out)
    atlas.check_out(out)
    explicit, found = runs.find_run_files(args.runs)
    result = atlas.measure([*explicit, *found], seconds=args.seconds,
                           progress=not args.no_progress)
    print(json.dumps([p.as_dict() for p in result.points], indent=2) if args.json
          else atlas.format_atlas(result.points))
    for path in atlas.write(result, out):
        print(path, file=sys.stderr)
    return EXIT_OK


def _robust(args: argparse.Namespace) -> int:
    from evogen_dist.analysis import robust, runs

    if args.out and Path(args.out).suffix.lower() not in (".png", ".pdf"):
        raise UsageError(f"-o: expected a .png or .pdf file, got {args.out!r}")
    run = runs.load(args.run)
    cand = runs.candidate(run, args.generation, args.index)
    kept: list = []
    limits = dict(min_speed_bl=args.min_speed_bl)
    report = robust.robustness(run, cand, seed=args.seed, starts=args.starts,
                               scale=args.scale, push_speed=args.push,
                               push_at=args.push_at, seconds=args.seconds, limits=limits,
                               keep=kept)
    print(json.dumps(report.as_dict(), indent=2) if args.json
          else robust.format_robustness(report))
    if args.out:
        for path in robust.robustness_figure(report, kept, Path(args.out)):
            print(path, file=sys.stderr)
    return EXIT_OK if report.pass_rate == 1.0 else EXIT_FAIL


def _video(args: argparse.Namespace) -> int:
    from evogen_dist.analysis import render  # no mujoco yet: it chooses MUJOCO_GL first

    render.select_gl_backend()
    from evogen_dist.analysis import runs

    run = runs.load(args.run)
    cand = runs.candidate(run, args.generation, args.index)
    stem = str(run.path).removesuffix(".h5")
    video = args.out
    if video is None and (args.gif or not args.filmstrip):
        video = stem + (".gif" if args.gif else ".mp4")
    if video is not None:
        suffix = Path(video).suffix.lower()
        if args.gif and suffix != ".gif":
            raise UsageError(f"--gif: expected an output file ending .gif, got {video!r}")
        if suffix not in (".mp4", ".gif"):
            raise UsageError(f"-o: expected a .mp4 or .gif file, got {video!r}")
    if args.width % 2 or args.height % 2:
        raise UsageError(f"--width/--height: expected even numbers (video codecs need them), "
                         f"got {args.width}x{args.height}")
    written = render.render(run, cand, video=Path(video) if video else None,
                            filmstrip=Path(args.filmstrip) if args.filmstrip else None,
                            seconds=args.seconds, fps=args.fps, width=args.width,
                            height=args.height, camera=args.camera, quality=args.quality,
                            n_frames=args.frames, progress=not args.no_progress,
                            schedule=args.heading)
    for path in written:
        print(path)
    return EXIT_OK


def _view(args: argparse.Namespace) -> int:
    from evogen_dist.analysis import view

    view.require_display()
    from evogen_dist.analysis import runs

    run = runs.load(args.run)
    view.view(run, runs.candidate(run, args.generation, args.index), seconds=args.seconds)
    return EXIT_OK


def _watch(args: argparse.Namespace) -> int:
    from evogen_dist.analysis import watch

    return watch.watch(args.run, interval_s=args.interval, once=args.once)


COMMANDS = {"summary": _summary, "figures": _figures, "compare": _compare, "test": _test,
            "atlas": _atlas, "robust": _robust,
            "video": _video, "view": _view, "watch": _watch}


def fail(message: str) -> None:
    print(f"{PROG}: error: {' '.join(str(message).split())}", file=sys.stderr)


def run(argv: Sequence[str] | None = None) -> int:
    """Run one command; returns the exit code (no exceptions escape for bad input)."""
    from evogen_dist.analysis.errors import EnvironmentProblem, bad_input_errors

    try:
        args = build_parser().parse_args(argv)
        from evogen_dist.analysis.render import check_mujoco_gl  # no mujoco import

        check_mujoco_gl()
        return COMMANDS[args.command](args)
    except KeyboardInterrupt:
        print(file=sys.stderr)
        return EXIT_INTERRUPTED
    except EnvironmentProblem as exc:
        fail(str(exc))
        return EXIT_FAIL
    except bad_input_errors() as exc:
        fail(str(exc))
        return EXIT_BAD_INPUT
    except OSError as exc:  # an output path that cannot be written
        name = f"{exc.filename}: " if exc.filename else ""
        fail(f"{name}{exc.strerror or exc}")
        return EXIT_BAD_INPUT


def main() -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    sys.exit(run())


if __name__ == "__main__":
    main()
