"""Regenerate the README's benchmark section from bench/results/*.json.

Only the text between `<!-- bench:start -->` and `<!-- bench:end -->` is replaced.

    python bench/report.py [--readme README.md] [--print]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import readme

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "bench" / "results"
START, END = readme.markers("bench")
ORDER = ("sim_efficiency", "feedback_cost", "early_stop", "parallel", "vs_evalparallel",
         "time_to_gait")


def _results() -> list[dict]:
    """The benchmark result files (benchlib.write_result's schema); other JSON files in
    bench/results (gaits.json has its own README section) are left out."""
    found = {}
    for path in sorted(RESULTS.glob("*.json")):
        data = json.loads(path.read_text())
        if isinstance(data, dict) and {"benchmark", "figures", "machine"} <= data.keys():
            found[path.stem] = data
    names = [n for n in ORDER if n in found] + sorted(n for n in found if n not in ORDER)
    return [found[n] for n in names]


def _value(row: dict) -> str:
    v = row["value"]
    if v is None:
        return "not reached"
    if isinstance(v, int) or (isinstance(v, float) and v.is_integer() and abs(v) >= 10):
        return f"{int(v):,}"
    if row["unit"] == "fraction":
        return f"{v:.2%}"
    return f"{v:.3g}"


def _met(row: dict) -> str:
    if row["goal"] is None:
        return ""
    if row["met"] is None:
        return row["goal"]
    return f"{row['goal']} {'✅' if row['met'] else '❌ below goal'}"


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _machine_line(results: list[dict]) -> str:
    m = results[0]["machine"]
    dates = sorted(r["machine"]["date"][:10] for r in results)
    span = dates[0] if dates[0] == dates[-1] else f"{dates[0]} to {dates[-1]}"
    loads = [x for r in results for k in ("load_average_at_start", "load_average_at_end")
             for x in r["machine"].get(k, [])[:1]]
    versions = ", ".join(_versions(results, k) for k in ("mujoco", "cma", "numpy", "mpi4py",
                                                         "mpich", "h5py")
                         if any(r["machine"]["packages"].get(k) for r in results))
    at: dict[str, list[str]] = {}  # commit (+ if changed since) -> the benchmarks run there
    for r in results:
        c = r["machine"].get("code") or {}
        if c.get("commit"):
            key = f"`{c['commit'][:8]}`" + (" plus uncommitted work in progress"
                                             if c.get("changed_since_commit") else "")
            at.setdefault(key, []).append(r["benchmark"])
    code = (f" at commit {next(iter(at))}" if len(at) == 1 else
            " at commits " + "; ".join(f"{k} ({', '.join(v)})" for k, v in at.items())) \
        if at else ""
    load = f"; 1-minute load average {min(loads):.1f} to {max(loads):.1f}" if loads else ""
    return (f"Measured on {m['cpu']} ({m['cores']} cores, {m['os']}), {span}, Python "
            f"{m['python']}, {versions}{code}{load}.")


def _versions(results: list[dict], package: str) -> str:
    """"mujoco 4.1.0", or, where the benchmarks ran on several releases, each with its own:
    "mujoco 4.0.1 (sim_efficiency, ...), 4.1.0 (parallel)"."""
    ran: dict[str, list[str]] = {}
    for r in results:
        if version := r["machine"]["packages"].get(package):
            ran.setdefault(version, []).append(r["benchmark"])
    if len(ran) == 1:
        return f"{package} {next(iter(ran))}"
    return f"{package} " + ", ".join(f"{v} ({', '.join(ran[v])})" for v in sorted(ran))


def _ranks_table(parallel: dict) -> list[str]:
    paper = parallel["details"]["on_paper"]
    s = paper["master_s_per_generation"]
    d = paper["dispatch_s_per_generation"]
    lines = [
        "",
        "Ranks one master keeps busy, on paper (`bench/parallel.py`): one candidate per rank "
        f"(popsize = max({paper['default_popsize']}, N)), synchronous generations, generation "
        "time = t_eval × candidates per rank + S(P) + D(N), with the master's own work "
        f"S(P) = {s['overlapped']['s0'] * 1e3:.2f} ms + "
        f"{s['overlapped']['s1_per_candidate'] * 1e6:.0f} µs × P as measured (CMA-ES ask/tell; "
        "the driver appends to the run log and prints the progress line once the next "
        f"generation is handed out, while the ranks evaluate; {s['on_path']['s0'] * 1e3:.1f} ms + "
        f"{s['on_path']['s1_per_candidate'] * 1e6:.0f} µs × P with the durable append on the "
        f"master's path, as before) and the dispatch D(N) = {d['one_rank'] * 1e6:.0f} µs + "
        f"{d['per_extra_rank'] * 1e6:.0f} µs × (N − 1) (every extra rank charged what the "
        "first worker costs a generation, its polling latency included: linear, conservative) "
        f"or {d['two_ranks'] * 1e6:.0f} µs + {d['per_worker_master_work'] * 1e6:.0f} µs × "
        "(N − 2) (every further rank charged the master's measured MPI work for one worker).",
        "",
        "| evaluation time per candidate | ranks ≥ 90 % busy | same, extra ranks at the "
        "master's work per worker | ranks at ≤ 2 % master share | ≥ 90 % busy, durable log "
        "on the master's path | ≥ 90 % busy, this box's oversubscribed dispatch |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for row in paper["table"]:
        over = row.get("this_box_oversubscribed", {}).get("ranks_90pct_busy")
        lines.append(
            f"| {row['eval_time_s']:g} s | {row['as_is']['ranks_90pct_busy']:,} | "
            f"{row['as_is_by_work']['ranks_90pct_busy']:,} | "
            f"{row['as_is']['ranks_master_share_2pct']:,} | "
            f"{row['log_on_path']['ranks_90pct_busy']:,} | "
            f"{'–' if over is None else f'{over:,}'} |")
    return lines


def section(results: list[dict]) -> str:
    lines = [
        START,
        "## Benchmarks",
        "",
        _machine_line(results) + " The machine is shared with other work, so every figure "
        "is a ratio of two things measured side by side in one run (repetitions interleaved "
        "A B A B …, medians), never an absolute time compared across runs. Run one benchmark "
        "with `python bench/<name>.py` (each prints its figure last and writes "
        "`bench/results/<name>.json`, with the machine, the raw timings and the method), "
        "all with `bash bench/run_all.sh`; `python bench/report.py` rewrites this section.",
        "",
        "| benchmark | figure | value | goal | how it is measured |",
        "| --- | --- | --- | --- | --- |",
    ]
    for r in results:
        for row in r["figures"]:
            unit = "" if row["value"] is None or row["unit"] == "fraction" else f" {row['unit']}"
            lines.append(f"| {_cell(r['title'])} | {_cell(row['figure'])} | "
                         f"{_cell(_value(row) + unit)} | {_cell(_met(row))} | "
                         f"{_cell(row['how'])} |")
    parallel = next((r for r in results if r["benchmark"] == "parallel"), None)
    if parallel is not None:
        lines += _ranks_table(parallel)
    notes = [r["details"]["readme_note"] for r in results if r["details"].get("readme_note")]
    if notes:
        lines += [""] + [f"- {n}" for n in notes]
    lines.append(END)
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--readme", type=Path, default=REPO / "README.md")
    parser.add_argument("--print", action="store_true", help="print the section, change nothing")
    args = parser.parse_args()
    results = _results()
    if not results:
        sys.exit(f"report: no results in {RESULTS}; run a benchmark first")
    text = section(results)
    if args.print:
        print(text)
        return
    readme.write_section("bench", text, args.readme)
    print(f"wrote the benchmark section of {args.readme}", file=sys.stderr)


if __name__ == "__main__":
    main()
